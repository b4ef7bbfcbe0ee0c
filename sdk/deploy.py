"""The deploy runner: a robot's LowState in, LowCmd out, in Booster's modes.

    config = load_deploy_config("littledog")         # a ready config's name (sdk/configs) or a path
    runner = DeployRunner(config, make_channel_factory("dds", domain_id=37))
    summary = runner.run(seconds=10)      # realtime, 500 Hz; or runner.tick(now) from your own loop
    runner.save_log("runs/littledog.npz")

From the command line (beside a robot, or `stridelab bridge` on the same transport and domain):

    stridelab deploy --config littledog --transport dds --vx 0.2 --seconds 15 [--log runs/x.npz] [--json runs/x.json]

It waits for the robot's first LowState (`first_state_timeout`, 10 s) and counts `--seconds` from
it; Ctrl-C or SIGTERM ends the run early the same way `--seconds` does (damping sent, summary
printed, files written). Nothing is written unless `--log` / `--json` name a file.

Modes (robot-mode numbers of the Booster SDK, messages.MODE_*):
- DAMPING: zero stiffness, the config's damping gains. The runner starts here and ends here.
- PREPARE: on the first LowState, a linear ramp from the measured joint pose to the config's prepare
  pose (by default the default pose) over `prepare.duration_s`, with the prepare gains.
- CUSTOM: the controller, called every round(control_dt / command dt) command ticks; the newest
  JointCommand is published every command tick (500 Hz). Where the controller is a policy
  (`controller.filter_targets`), its joint targets are low-passed, 0.8 old + 0.2 new.
- DAMPING again on exit, or on a safety trip (latched: the runner never leaves it by itself).

Safety trips, each recorded as {time_s, reason, mode, state_age_s} in `safety_trips`:
|roll| or |pitch| above the limit (1 rad), a LowState older than `safety.stale_s` (50 ms: no new
message, or messages whose stamp no longer advances), a NaN / undecodable LowState, a joint outside its
MJCF range by more than `safety.joint_limit_margin_rad` (0.1 rad), a controller error, and (on a
transport with robot-mode calls) the robot refusing or not answering a mode change.

Robot modes on the robot itself (the booster transport, docs/deploy_t1.md): on the first good
LowState the runner asks for prepare then custom mode (B1LocoClient.ChangeMode, on a worker thread)
and holds the measured pose until the robot is in custom mode, then ramps; damping mode is asked
for on exit and on every trip. Other transports carry the runner's mode in MotorCmd.mode instead.

Effort limits: before publishing, every command is made safe for the measured state: tau_ff is clipped
to +-effort, and when tau_ff + kp (q* - q) + kd (dq* - dq) at the newest measured q, dq would exceed the
effort limit, q* is pulled towards q (or kd lowered where kp is 0) so that it does not; every such
change is counted in `clip_events` (per joint) and flagged per row of the log.

What the controller sees: robot_state_from_low_state of the newest LowState. A robot reports no base
position, base linear velocity or foot contacts: "stand" needs none of them; "reference" (unchanged),
"reference_integral" (the same with offset-free velocity tracking, control/integral.py), "policy" and
"residual" (control/policy.py, from a TorchScript export whose layout is checked against
the robot) run behind the IMU + leg-kinematics Kalman filter (control/estimated.py), which fills them in.
The JSON's walk keys (distance_m, mean_vx, ...) are then the estimator's, over custom mode, and say so
in `metrics_source`. Against `stridelab bridge` the honest numbers are the bridge's own --json
(ground truth over the same window).

Timing: the runner ticks on each new LowState (`common.sync_to_state`, see DeployRunner.run). The
controller needs a CPU core to itself: on a shared machine a tick that takes longer than 2 ms makes
the runner skip LowStates (it always acts on the newest), and the reference trot degrades.

The log holds one row per published command: the LowState it was computed from and the LowCmd
(packed arrays, messages.py layouts), the runner's clock, the mode and whether anything was clipped;
plus the joint names, effort limits, controller, gait and gait period (`stridelab compare-logs`).

`stridelab deploy --sim` runs the runner against an in-process bridge (`fast`), lock-step on simulated time.

Config files (sdk/configs/*.yaml) mirror Booster's T1.yaml; see load_deploy_config for the fields.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stridelab.control.base import Controller
from stridelab.control.commands import CommandSchedule, check_command, load_commands
from stridelab.control.metrics import MetricsRecorder
from stridelab.models import Command, JointCommand, UserError, load_robot

from .channels import DEFAULT_DOMAIN_ID, TOPIC_JOINT_CTRL, TOPIC_LOW_STATE, TRANSPORTS, make_channel_factory
from .messages import (MODE_CUSTOM, MODE_DAMPING, MODE_PREPARE, MOTOR_FIELDS, LowCmd, LowState, pack_low_cmd,
                       robot_state_from_low_state)
from .realtime import freeze_heap

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
CONTROLLERS = ("stand", "reference", "reference_integral", "policy", "residual")
MODE_NAMES = {MODE_DAMPING: "damping", MODE_PREPARE: "prepare", MODE_CUSTOM: "custom"}


# --------------------------------------------------------------------------------------------
# config


@dataclass
class DeployConfig:
    """A validated deploy config; every per-joint array is in the robot spec's joint order."""

    path: str
    robot_name: str
    variant: str | None
    robot: object
    command_dt: float
    stiffness: np.ndarray
    damping: np.ndarray
    default_qpos: np.ndarray
    prepare_duration_s: float
    prepare_stiffness: np.ndarray
    prepare_damping: np.ndarray
    prepare_qpos: np.ndarray
    damping_kd: np.ndarray
    controller: str
    control_dt: float
    filter_targets: bool
    policy_path: str | None
    gait: str | None = None
    command: Command = field(default_factory=Command)
    sync_to_state: bool = True
    max_roll_rad: float = 1.0
    max_pitch_rad: float = 1.0
    stale_s: float = 0.05
    joint_limit_margin_rad: float = 0.1
    defer_mpc: bool = True
    extra: dict = field(default_factory=dict)


def _read_config_file(path: Path) -> dict:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the config ({getattr(exc, 'strerror', None) or exc})") from None
    if path.suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise UserError(f"{path}: reading YAML configs needs PyYAML (pip install pyyaml)") from None
        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise UserError(f"{path}: not valid YAML ({exc})") from None
    elif path.suffix == ".toml":
        import tomllib
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise UserError(f"{path}: not valid TOML ({exc})") from None
    else:
        raise UserError(f"{path}: a deploy config is a .yaml (or .toml) file")
    if not isinstance(raw, dict):
        raise UserError(f"{path}: the config must be a mapping of sections (robot, joints, common, ...)")
    return raw


def ready_configs() -> list[str]:
    """The names of the ready configs: the .yaml / .toml files in sdk/configs."""
    return sorted({c.stem for c in CONFIG_DIR.iterdir() if c.suffix in (".yaml", ".toml") and c.is_file()})


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A path, or the name of a ready config in sdk/configs (e.g. "littledog")."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.is_dir():
        raise UserError(f"deploy config {str(name_or_path)!r} is a folder; give a .yaml file or one of: "
                        f"{', '.join(ready_configs())}")
    for suffix in (".yaml", ".toml"):
        candidate = CONFIG_DIR / f"{name_or_path}{suffix}"
        if candidate.is_file():
            return candidate
    raise UserError(f"deploy config {str(name_or_path)!r} not found; give a path or one of: "
                    f"{', '.join(ready_configs())}")


def _flag(sec: dict, key: str, default: bool, where: str) -> bool:
    value = sec.get(key, default)
    if not isinstance(value, bool):
        raise UserError(f"{where}: {key} must be true or false; given {value!r}")
    return value


def load_deploy_config(source, base_dir: Path | None = None) -> DeployConfig:
    """Read and validate a deploy config (a path / ready-config name, or an already parsed dict).

    Fields:
      robot: NAME, variant: V (optional)
      joints: [names]                     every joint of the robot once, any order; the arrays below follow it
      common: {dt, stiffness[], damping[], default_qpos[], sync_to_state}
                                           dt = command period (0.002: 500 Hz); sync_to_state (default
                                           true): tick on each new LowState (see DeployRunner.run)
      prepare: {duration_s, stiffness[], damping[], default_qpos[] (optional: the default pose)}
      damping_mode: {damping[]}            (optional: common.damping)
      controller: {name: stand | reference | policy | residual, control_dt, policy_path, filter_targets,
                   gait (reference: the gait it starts with; default trot for quadrupeds, stand for bipeds),
                   defer_mpc (default true: a due MPC is solved after the tick's LowCmd went out and
                   its plan used from the next tick; ReferenceConfig.defer_mpc)}
      command: {vx, vy, yaw_rate}         (optional: the velocity command when no flag / file gives one)
      safety: {max_roll_rad, max_pitch_rad, stale_s, joint_limit_margin_rad}   (optional)
    """
    if isinstance(source, dict):
        raw, where = source, "config"
        base = base_dir or Path.cwd()
    else:
        path = resolve_config_path(source)
        raw, where = _read_config_file(path), str(path)
        base = path.parent
    sections = {"robot", "variant", "joints", "common", "prepare", "damping_mode", "controller", "command", "safety"}
    unknown = sorted(set(raw) - sections)
    if unknown:
        raise UserError(f"{where}: unknown section(s) {', '.join(unknown)}; known: {', '.join(sorted(sections))}")
    if "robot" not in raw:
        raise UserError(f"{where}: missing 'robot' (the robot's name, e.g. littledog)")
    robot = load_robot(str(raw["robot"]), raw.get("variant"))
    spec = robot.spec
    names = raw.get("joints")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise UserError(f"{where}: 'joints' must be a list of joint names (the order of every per-joint list)")
    missing_in_robot = [n for n in names if n not in spec.joint_names]
    if missing_in_robot:
        raise UserError(f"{where}: joints {', '.join(missing_in_robot)} are not joints of {spec.label}; "
                        f"its joints are: {', '.join(spec.joint_names)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"{where}: joints listed twice: {', '.join(dup)}")
    not_listed = [n for n in spec.joint_names if n not in names]
    if not_listed:
        raise UserError(f"{where}: 'joints' must list every joint of {spec.label}; missing: {', '.join(not_listed)}")
    order = np.array([names.index(n) for n in spec.joint_names])  # config index of each spec joint

    def section(name: str, required: bool = True) -> dict:
        value = raw.get(name)
        if value is None and not required:
            return {}
        if not isinstance(value, dict):
            raise UserError(f"{where}: missing section '{name}' (a mapping)")
        return value

    def number(sec: dict, sname: str, key: str, default=None, positive: bool = True) -> float:
        value = sec.get(key, default)
        if value is None:
            raise UserError(f"{where}: missing {sname}.{key}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) \
                or (positive and value <= 0):
            raise UserError(f"{where}: {sname}.{key} must be a {'positive ' if positive else ''}number; given {value!r}")
        return float(value)

    def per_joint(sec: dict, sname: str, key: str, default=None, nonneg: bool = False) -> np.ndarray:
        value = sec.get(key, default)
        if value is None:
            raise UserError(f"{where}: missing {sname}.{key} (one number per joint, {len(names)} in all)")
        if isinstance(value, np.ndarray):
            return value
        if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise UserError(f"{where}: {sname}.{key} must be a list of {len(names)} numbers")
        if len(value) != len(names):
            raise UserError(f"{where}: {sname}.{key} has {len(value)} values but 'joints' names {len(names)} "
                            f"(expected {len(names)}, given {len(value)}); give one per joint in that order")
        arr = np.array(value, dtype=float)
        if not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0)):
            raise UserError(f"{where}: {sname}.{key} must be finite{' and >= 0' if nonneg else ''}")
        return arr[order]

    common, prepare = section("common"), section("prepare")
    damping_mode, ctrl, safety = section("damping_mode", False), section("controller"), section("safety", False)
    stiffness = per_joint(common, "common", "stiffness", nonneg=True)
    damping = per_joint(common, "common", "damping", nonneg=True)
    default_qpos = per_joint(common, "common", "default_qpos")
    prepare_qpos = per_joint(prepare, "prepare", "default_qpos") if "default_qpos" in prepare else default_qpos.copy()
    cfg_name = str(ctrl.get("name", ""))
    if cfg_name not in CONTROLLERS:
        raise UserError(f"{where}: controller.name is {cfg_name!r}; choose one of {', '.join(CONTROLLERS)}")
    policy_path = ctrl.get("policy_path")
    if cfg_name in ("policy", "residual"):
        if not policy_path:
            raise UserError(f"{where}: controller {cfg_name!r} needs controller.policy_path (a TorchScript file)")
        p = Path(policy_path)
        if not p.is_absolute():
            p = base / p
        if not p.is_file():
            raise UserError(f"{where}: policy file {str(p)!r} not found (controller.policy_path)")
        policy_path = str(p)
    gait = None
    if cfg_name in ("reference", "reference_integral"):
        from stridelab.mpc import make_gait
        gait = str(ctrl.get("gait") or ("trot" if spec.kind == "quadruped" else "stand"))
        try:
            make_gait(gait, spec)
        except UserError as exc:
            raise UserError(f"{where}: controller.gait: {exc}") from None
    elif ctrl.get("gait") is not None:
        raise UserError(f"{where}: controller.gait applies to the reference controllers only; "
                        f"remove it or set controller.name: reference")
    cmd_sec = section("command", False)
    unknown_cmd = sorted(set(cmd_sec) - {"vx", "vy", "yaw_rate"})
    if unknown_cmd:
        raise UserError(f"{where}: unknown key(s) in command: {', '.join(unknown_cmd)}; known: vx, vy, yaw_rate")
    command = Command(*(number(cmd_sec, "command", k, 0.0, positive=False) for k in ("vx", "vy", "yaw_rate")),
                      gait=gait)
    check_command(command, spec, f"{where}: command")
    command_dt = number(common, "common", "dt", 0.002)
    control_dt = number(ctrl, "controller", "control_dt", 0.02 if cfg_name == "policy" else command_dt)
    if control_dt < command_dt - 1e-12:
        raise UserError(f"{where}: controller.control_dt {control_dt} is shorter than the command period {command_dt}")
    return DeployConfig(
        path=where, robot_name=spec.name, variant=raw.get("variant"), robot=robot, command_dt=command_dt,
        stiffness=stiffness, damping=damping, default_qpos=default_qpos,
        prepare_duration_s=number(prepare, "prepare", "duration_s"),
        prepare_stiffness=per_joint(prepare, "prepare", "stiffness", nonneg=True),
        prepare_damping=per_joint(prepare, "prepare", "damping", nonneg=True),
        prepare_qpos=prepare_qpos,
        damping_kd=per_joint(damping_mode, "damping_mode", "damping", default=damping, nonneg=True),
        controller=cfg_name, control_dt=control_dt,
        filter_targets=bool(ctrl.get("filter_targets", cfg_name == "policy")), policy_path=policy_path,
        gait=gait, command=command, sync_to_state=_flag(common, "sync_to_state", True, where),
        defer_mpc=_flag(ctrl, "defer_mpc", True, where),
        max_roll_rad=number(safety, "safety", "max_roll_rad", 1.0),
        max_pitch_rad=number(safety, "safety", "max_pitch_rad", 1.0),
        stale_s=number(safety, "safety", "stale_s", 0.05),
        joint_limit_margin_rad=number(safety, "safety", "joint_limit_margin_rad", 0.1, positive=False),
    )


# --------------------------------------------------------------------------------------------
# controllers


class StandController(Controller):
    """PD hold of the config's default pose with its stiffness and damping."""

    def __init__(self, q_des: np.ndarray, kp: np.ndarray, kd: np.ndarray, control_dt: float = 0.002):
        self.q_des, self.kp, self.kd = np.asarray(q_des, float), np.asarray(kp, float), np.asarray(kd, float)
        self.control_dt = control_dt

    def act(self, state, command) -> JointCommand:
        return JointCommand.hold(self.q_des, self.kp, self.kd)


def make_controller(config: DeployConfig) -> Controller:
    """The config's controller, ready for what a robot reports. `reference` (gait -> MPC -> WBC,
    unchanged) runs behind the linear Kalman filter (IMU + leg kinematics), which supplies the
    base position, base velocity and contacts a robot does not report."""
    if config.controller == "stand":
        return StandController(config.default_qpos, config.stiffness, config.damping, config.control_dt)
    if config.controller in ("reference", "reference_integral"):
        from stridelab.control.estimated import EstimatedController
        from stridelab.control.factory import make_reference_controller
        from stridelab.estimation.kalman import LegKinematicsKF

        inner = make_reference_controller(config.robot, config.gait, kind=config.controller)
        if abs(inner.control_dt - config.control_dt) > 1e-12:
            raise UserError(f"{config.path}: controller.control_dt is {config.control_dt} s but the reference "
                            f"controller ticks every {inner.control_dt} s; set controller.control_dt: {inner.control_dt}")
        return _defer_mpc(EstimatedController(LegKinematicsKF(config.robot, dt=inner.control_dt), inner), config)
    if config.controller in ("policy", "residual"):
        return make_learned_controller(config)
    raise UserError(f"controller {config.controller!r} is not available in the deploy runner; "
                    f"choose one of {', '.join(CONTROLLERS)}")


def _defer_mpc(controller: Controller, config: DeployConfig) -> Controller:
    """The config's `defer_mpc` on the reference controller `controller` runs (gait_owner finds it
    inside the estimator and residual wrappers); a controller without one is left as it is."""
    from stridelab.control.estimated import gait_owner
    owner = gait_owner(controller)
    if owner is not None and hasattr(owner.config, "defer_mpc"):
        owner.config.defer_mpc = config.defer_mpc
    return controller


def make_learned_controller(config: DeployConfig) -> Controller:
    """`policy` (direct RL) or `residual` (the reference + a learned correction) from a `stridelab
    export` file, built by control.policy.load_policy_controller (the one loader, which checks the
    file's layout against the robot: one UserError naming each difference, before anything moves);
    both run behind the estimator, so an actor that observes base velocity gets the estimate."""
    from stridelab.control.estimated import EstimatedController
    from stridelab.estimation.kalman import LegKinematicsKF

    try:
        import torch  # noqa: F401
    except ImportError:
        raise UserError(f"{config.path}: controller {config.controller!r} needs PyTorch (pip install torch)") from None
    import warnings

    from stridelab.control.policy import ResidualController, load_policy_controller

    with warnings.catch_warnings():   # torch >= 2.10 marks torch.jit deprecated; TorchScript still loads
        warnings.simplefilter("ignore", DeprecationWarning)
        inner = load_policy_controller(config.policy_path, config.robot)
    residual = isinstance(inner, ResidualController)
    if residual != (config.controller == "residual"):
        kind = "residual" if residual else "direct"
        raise UserError(f"{config.path}: policy {Path(config.policy_path).name} is a {kind} policy; use "
                        f"controller.name: {'residual' if residual else 'policy'} for it")
    return _defer_mpc(EstimatedController(LegKinematicsKF(config.robot, dt=inner.control_dt), inner), config)


# --------------------------------------------------------------------------------------------
# runner


class KeyboardCommands:
    """Velocity commands typed on stdin, one line at a time (Enter sends it), read by a thread:

        w / s   vx +- 0.05 m/s        a / d   vy +- 0.05 m/s        q / e   yaw rate +- 0.1 rad/s
        x or 0  stop (all zero)       three numbers "VX VY YAW"  set them     (several keys per line add up)

    A command beyond the robot's limits is refused with a message and the previous one kept."""

    STEPS = {"w": (0.05, 0, 0), "s": (-0.05, 0, 0), "a": (0, 0.05, 0), "d": (0, -0.05, 0),
             "q": (0, 0, 0.1), "e": (0, 0, -0.1)}

    def __init__(self, spec, start: Command, stream=None, echo=None):
        import threading

        self.spec = spec
        self.current = start
        self._stream = stream if stream is not None else sys.stdin
        self._echo = echo or (lambda text: print(text, file=sys.stderr, flush=True))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def apply(self, line: str) -> Command:
        """The command after one typed line (also what the reader thread does with each line)."""
        from dataclasses import replace

        text = line.strip().lower()
        if not text:
            return self.current
        c = self.current
        parts = text.replace(",", " ").split()
        try:
            if len(parts) == 3:
                new = replace(c, vx=float(parts[0]), vy=float(parts[1]), yaw_rate=float(parts[2]))
            else:
                raise ValueError
        except ValueError:
            vx, vy, wz = c.vx, c.vy, c.yaw_rate
            for ch in text.replace(" ", ""):
                if ch in ("x", "0"):
                    vx = vy = wz = 0.0
                elif ch in self.STEPS:
                    dx, dy, dw = self.STEPS[ch]
                    vx, vy, wz = vx + dx, vy + dy, wz + dw
                else:
                    self._echo(f"deploy: keyboard: unknown key {ch!r} (w/s a/d q/e x, or 'VX VY YAW')")
                    return self.current
            new = replace(c, vx=round(vx, 6), vy=round(vy, 6), yaw_rate=round(wz, 6))
        try:
            check_command(new, self.spec, "keyboard")
        except UserError as exc:
            self._echo(f"deploy: {exc}; keeping vx {c.vx}, vy {c.vy}, yaw rate {c.yaw_rate}")
            return self.current
        self.current = new
        self._echo(f"deploy: command vx {new.vx:+.2f} m/s, vy {new.vy:+.2f} m/s, yaw rate {new.yaw_rate:+.2f} rad/s")
        return new

    def _read(self) -> None:
        for line in self._stream:
            self.apply(line)

    def __call__(self, t: float) -> Command:
        return self.current


def _command_source(command):
    """Command | CommandSchedule | callable(t) -> Command  as a callable of custom-mode time."""
    if command is None:
        command = Command()
    if isinstance(command, Command):
        return lambda t, c=command: c, (command.vx, command.vy, command.yaw_rate)
    if isinstance(command, CommandSchedule):
        return command.at, command.constant
    if callable(command):
        return command, None
    raise UserError(f"DeployRunner command must be a Command, a CommandSchedule or a callable; given {command!r}")


class DeployRunner:
    def __init__(self, config: DeployConfig, factory, controller: Controller | None = None,
                 command=None, clock=None, log: bool = True):
        """`command`: a Command, a CommandSchedule (times from the start of custom mode) or a
        callable(t) -> Command (e.g. KeyboardCommands); default the config's command."""
        self.config = config
        self.robot = config.robot
        spec = self.robot.spec
        self.n = spec.n_joints
        self.controller = controller if controller is not None else make_controller(config)
        self.command_at, self._constant = _command_source(config.command if command is None else command)
        self.command = self.command_at(0.0)
        self._recorder: MetricsRecorder | None = None
        self._custom_t0: float | None = None
        self._custom_end: float | None = None
        self._est_fall: str | None = None
        self.clock = clock or time.monotonic
        self.effort = spec.effort.astype(float)
        m = self.robot.mj_model
        rng = np.array([m.joint(nm).range for nm in spec.joint_names], dtype=float)
        limited = np.array([bool(m.jnt_limited[m.joint(nm).id]) for nm in spec.joint_names])
        self.q_low = np.where(limited, rng[:, 0], -np.inf)
        self.q_high = np.where(limited, rng[:, 1], np.inf)
        self.state_sub = factory.subscriber(TOPIC_LOW_STATE, LowState)
        self.cmd_pub = factory.publisher(TOPIC_JOINT_CTRL, LowCmd)
        self.transport = getattr(factory, "transport", None)
        # robot-mode calls (the booster transport: B1LocoClient.ChangeMode, on a worker thread)
        self.modes = getattr(factory, "robot_modes", None)
        self._awaiting_custom = False
        self._damping_requested = False
        self.decimation = max(1, int(round(self.controller.control_dt / config.command_dt)))
        self.mode = MODE_DAMPING
        self.safety_trips: list[dict] = []
        self.clip_events = np.zeros(self.n, dtype=int)
        self.ticks = 0
        self._log_on = log
        self._log: dict[str, list] = {"t": [], "mode": [], "clipped": [], "low_state": [], "low_cmd": [],
                                      "state_age": []}
        self._t0: float | None = None
        self._seen = 0
        self._low: LowState | None = None
        self._low_arr: np.ndarray | None = None
        self._last_stamp = None
        self._fresh_at = -np.inf      # runner clock when the stamp last advanced
        self._prepare_t0 = 0.0
        self._q0 = None
        self._custom_ticks = 0
        self._ctrl_cmd: JointCommand | None = None
        self._bad_decode: str | None = None

    # --- helpers -----------------------------------------------------------------------------
    def _rel(self, now: float) -> float:
        return now - (self._t0 if self._t0 is not None else now)

    def _read_state(self, now: float) -> None:
        count = self.state_sub.count
        if count == self._seen:
            return
        self._seen = count
        try:
            low, arr = self.state_sub.read_latest_packed()
        except (ValueError, UserError) as exc:  # a NaN in an integer field cannot even be decoded
            self._bad_decode = f"NaN or invalid LowState ({exc})"
            return
        if self._last_stamp is None or low.stamp != self._last_stamp:
            self._last_stamp = low.stamp
            self._fresh_at = now
        self._set_low(low, arr)

    def _set_low(self, low: LowState, arr: np.ndarray) -> None:
        """The newest LowState and its packed array; the serial motors' q and dq are read out
        once here (the checks and make_safe use them every tick)."""
        self._low, self._low_arr = low, arr
        rows = arr[12:12 + MOTOR_FIELDS * len(low.motor_state_serial)].reshape(-1, MOTOR_FIELDS)
        self._low_q, self._low_dq = rows[:, 1].copy(), rows[:, 2].copy()

    def state_age(self, now: float | None = None) -> float:
        """Seconds (runner clock) since a LowState with a new stamp arrived."""
        return (self.clock() if now is None else now) - self._fresh_at

    def _check(self, now: float) -> str | None:
        cfg = self.config
        if self._bad_decode:
            return self._bad_decode
        age = now - self._fresh_at
        if age > cfg.stale_s:
            return f"stale LowState: the newest is {age * 1000:.0f} ms old (limit {cfg.stale_s * 1000:.0f} ms)"
        a = self._low_arr
        if not np.all(np.isfinite(a)):
            return f"NaN in LowState ({int(np.sum(~np.isfinite(a)))} values not finite)"
        low = self._low
        if len(low.motor_state_serial) != self.n:
            return f"LowState has {len(low.motor_state_serial)} motors; {self.robot.spec.label} has {self.n}"
        roll, pitch, _ = low.imu_state.rpy
        if abs(roll) > cfg.max_roll_rad:
            return f"|roll| {abs(roll):.2f} rad above {cfg.max_roll_rad} rad"
        if abs(pitch) > cfg.max_pitch_rad:
            return f"|pitch| {abs(pitch):.2f} rad above {cfg.max_pitch_rad} rad"
        q = self._low_q
        margin = cfg.joint_limit_margin_rad
        out = np.flatnonzero((q < self.q_low - margin) | (q > self.q_high + margin))
        if out.size:
            j = int(out[0])
            return (f"joint {self.robot.spec.joint_names[j]} at {q[j]:.3f} rad outside its limits "
                    f"[{self.q_low[j]:.3f}, {self.q_high[j]:.3f}] by more than {margin} rad")
        return None

    def trip(self, now: float, reason: str) -> None:
        self.safety_trips.append({"time_s": round(self._rel(now), 6), "reason": reason,
                                  "mode": MODE_NAMES.get(self.mode, str(self.mode)),
                                  "state_age_s": round(now - self._fresh_at, 6)})
        self.mode = MODE_DAMPING
        self._request_damping()
        print(f"deploy: SAFETY TRIP at {self._rel(now):.3f} s: {reason} -> damping", file=sys.stderr, flush=True)

    def _request_damping(self) -> None:
        """Ask the robot for damping mode (once), where the transport has robot-mode calls."""
        if self.modes is not None and not self._damping_requested:
            self._damping_requested = True
            self.modes.request("damping", (MODE_DAMPING,))

    def damping_command(self) -> JointCommand:
        return JointCommand.damping(self.n, self.config.damping_kd)

    def make_safe(self, cmd: JointCommand) -> tuple[JointCommand, bool]:
        """Clip a command so that neither tau_ff nor the joint law at the measured state exceeds the
        effort limits (see the module docstring). Returns (command, whether anything changed)."""
        eff = self.effort
        q_des, dq_des, tau, kp, kd = (np.array(getattr(cmd, k), dtype=float)
                                      for k in ("q_des", "dq_des", "tau_ff", "kp", "kd"))
        kp, kd = np.maximum(kp, 0.0), np.maximum(kd, 0.0)
        changed = np.zeros(self.n, dtype=bool)
        over = np.abs(tau) > eff
        tau = np.clip(tau, -eff, eff)
        changed |= over
        if self._low is not None and np.all(np.isfinite(self._low_arr)):
            q, dq = self._low_q, self._low_dq
            pred = tau + kp * (q_des - q) + kd * (dq_des - dq)
            bad = np.abs(pred) > eff * (1 - 1e-9)
            if bad.any():
                target = np.clip(pred, -eff * 0.999, eff * 0.999)
                damp = kd * (dq_des - dq)
                with np.errstate(divide="ignore", invalid="ignore"):
                    use_kp = bad & (kp > 0)
                    q_des = np.where(use_kp, q + (target - tau - damp) / np.where(kp > 0, kp, 1.0), q_des)
                    # kp = 0: lower kd until tau_ff + the damping torque fits; where tau_ff alone
                    # is already at the target (|tau_ff| in (0.999, 1] effort), no damping of that
                    # sign is left (the unsigned ratio gave such a joint a small kd that pushed the
                    # torque past the limit: seen in the T1 walk, whose QP joints have kp 0)
                    rest = bad & ~use_kp
                    delta = np.where(np.abs(dq_des - dq) > 1e-12, dq_des - dq, 1e-12)
                    need = np.clip((target - tau) / delta, 0.0, None)
                    kd = np.where(rest, np.minimum(kd, need), kd)
                changed |= bad
        self.clip_events += changed
        return JointCommand(q_des, dq_des, tau, kp, kd), bool(changed.any())

    # --- one command tick --------------------------------------------------------------------
    def tick(self, now: float | None = None) -> JointCommand:
        now = self.clock() if now is None else now
        if self._t0 is None:
            self._t0 = now
        self._read_state(now)
        cfg = self.config
        if self.mode in (MODE_PREPARE, MODE_CUSTOM):
            reason = self._check(now)
            if reason:
                self.trip(now, reason)
        elif not self.safety_trips and self._low is not None and self._check(now) is None:
            # initial damping with a good, fresh state: start the prepare ramp
            self.mode = MODE_PREPARE
            self._prepare_t0 = now
            self._q0 = self._low.q()
            if self.modes is not None:   # robot: prepare, then custom; the ramp starts once it is in custom
                self._awaiting_custom = True
                self.modes.request("custom", (MODE_PREPARE, MODE_CUSTOM))

        if self.mode == MODE_PREPARE and self._awaiting_custom:
            result = self.modes.state("custom")
            self._prepare_t0 = now       # hold the measured pose (alpha 0) until the robot is in custom
            if result is not None:
                self._awaiting_custom = False
                if not result[0]:
                    self.trip(now, result[1])
        if self.mode == MODE_PREPARE:
            alpha = min(1.0, (now - self._prepare_t0) / cfg.prepare_duration_s)
            q_des = (1 - alpha) * self._q0 + alpha * cfg.prepare_qpos
            cmd = JointCommand.hold(q_des, cfg.prepare_stiffness, cfg.prepare_damping)
            if alpha >= 1.0:
                self.mode = MODE_CUSTOM
                self._custom_ticks = 0
                self._ctrl_cmd = None
                self._custom_t0 = now
                self.controller.reset(robot_state_from_low_state(self._low, robot=self.robot))
                est = getattr(self.controller, "last_estimate", None)
                if est is not None:
                    self._recorder = MetricsRecorder(len(self.robot.spec.feet), est.base_pos[:2].copy())
        acted = False
        if self.mode == MODE_CUSTOM:
            if self._custom_ticks % self.decimation == 0:
                state = robot_state_from_low_state(self._low, robot=self.robot)
                t_custom = now - self._custom_t0
                command = self.command_at(t_custom)
                if command != self.command and self._recorder is not None:
                    old = self.command
                    self._recorder.command_changed(t_custom, command.gait != old.gait,
                                                   (command.vx, command.vy, command.yaw_rate) !=
                                                   (old.vx, old.vy, old.yaw_rate))
                self.command = command
                try:
                    new = self.controller.act(state, command)
                    if new.n != self.n or not new.is_finite():
                        raise ValueError("the controller's JointCommand does not fit the robot or is not finite")
                except Exception as exc:  # any controller failure stops the robot, never the process
                    self.trip(now, f"controller error: {exc}")
                    new = None
                if new is not None:
                    acted = True
                    self._record_metrics(t_custom, command)
                    if cfg.filter_targets and self._ctrl_cmd is not None:
                        q_f = 0.8 * self._ctrl_cmd.q_des + 0.2 * new.q_des
                        new = JointCommand(q_f, new.dq_des, new.tau_ff, new.kp, new.kd)
                    self._ctrl_cmd = new
            self._custom_ticks += 1
            if self.mode == MODE_CUSTOM:
                cmd = self._ctrl_cmd
        if self.mode == MODE_DAMPING:
            cmd = self.damping_command()
        cmd, clipped = self.make_safe(cmd)
        self.publish(cmd, now, clipped)
        if acted and self.mode == MODE_CUSTOM:
            try:   # what the controller put off (a deferred MPC solve): the LowCmd is already out
                self.controller.after_command()
            except Exception as exc:  # as in act: a controller failure trips, never crashes
                self.trip(now, f"controller error: {exc}")
        self.ticks += 1
        return cmd

    def _record_metrics(self, t: float, command: Command) -> None:
        """The walk metrics from the estimator's state (what a robot knows about itself)."""
        est = getattr(self.controller, "last_estimate", None)
        if self._recorder is None or est is None:
            return
        self._recorder.record(t, est, command, est.base_pos[:2], np.zeros((0, 3)))
        self._custom_end = t
        if self._est_fall is None:
            estimator = getattr(self.controller, "estimator", None)
            ground = getattr(getattr(estimator, "config", None), "ground_height", 0.0)
            height = float(est.base_pos[2]) - ground
            if height < self.robot.spec.fall_height:
                self._est_fall = (f"estimated base height {height:.3f} m below fall height "
                                  f"{self.robot.spec.fall_height} m")

    def publish(self, cmd: JointCommand, now: float, clipped: bool = False) -> None:
        low_cmd = pack_low_cmd(cmd, self.robot, stamp=now, mode=self.mode)
        self.cmd_pub.write_packed(low_cmd)
        if self._log_on:
            lg = self._log
            lg["t"].append(self._rel(now))
            lg["mode"].append(self.mode)
            lg["clipped"].append(clipped)
            lg["state_age"].append(now - self._fresh_at)
            n_state = 12 + 7 * self.n
            lg["low_state"].append(self._low_arr if self._low_arr is not None else np.full(n_state, np.nan))
            lg["low_cmd"].append(low_cmd)

    # --- loop --------------------------------------------------------------------------------
    def wait_for_state(self, timeout: float, stop=None) -> bool:
        """Wait for the robot's first LowState (at most `timeout` s); False if `stop` was set first."""
        deadline = time.monotonic() + timeout
        while not self.state_sub.wait_for_message(min(0.1, max(0.0, deadline - time.monotonic()))):
            if stop is not None and stop.is_set():
                return False
            if time.monotonic() >= deadline:
                raise UserError(f"no LowState on {TOPIC_LOW_STATE} within {timeout:g} s: start the robot (or "
                                "`stridelab bridge`) on the same transport and domain")
        return True

    def run(self, seconds: float, first_state_timeout: float = 10.0, stop_after_trip_s: float | None = None,
            stop=None) -> dict:
        """Realtime loop for `seconds` (from the first LowState); returns a summary. With
        `stop_after_trip_s`, it returns that long after a safety trip (still sending damping).

        With `common.sync_to_state` (the default) each tick starts when a new LowState arrives (or
        1.5 command periods after the last tick when none does, so a silent robot still gets damping
        and trips as stale): every state is acted on once, as soon as it is there, and the command
        reaches the robot before its next tick. Without it the loop runs on its own 500 Hz clock,
        acting on whatever state is newest (some twice, some never: that jitter made the LittleDog
        trot 16% faster than commanded). `stop` (a threading.Event) ends the run early, as
        `seconds` does."""
        if not self.wait_for_state(first_state_timeout, stop):
            self.shutdown()
            return self.summary(0.0)
        freeze_heap()        # no 45 ms full collections inside the loop (sdk/realtime.py)
        period = self.config.command_dt
        sync = self.config.sync_to_state
        start = self.clock()
        deadline = start
        try:
            while self.clock() - start < seconds and not (stop is not None and stop.is_set()):
                if sync:
                    self.state_sub.wait_newer(self._seen, 1.5 * period)
                now = self.clock()
                self.tick(now)
                if self.safety_trips and stop_after_trip_s is not None and \
                        now - (self._t0 + self.safety_trips[0]["time_s"]) >= stop_after_trip_s:
                    break
                if sync:
                    continue
                deadline += period
                lag = deadline - self.clock()
                if lag > 0:
                    time.sleep(lag)
                elif lag < -0.05:
                    deadline = self.clock()
        finally:
            self.shutdown()
        return self.summary(self.clock() - start)

    def shutdown(self) -> None:
        """Back to damping: a few damping commands, so a robot that drops one still gets it; with
        robot-mode calls, damping mode too (waiting at most 6 s for the calls to finish)."""
        self.mode = MODE_DAMPING
        now = self.clock()
        for _ in range(3):
            self.publish(self.make_safe(self.damping_command())[0], now)
        if self.modes is not None:
            self._request_damping()
            self.modes.wait_idle(6.0)

    def summary(self, wall_s: float | None = None) -> dict:
        rpy = np.array([row[3:6] for row in self._log["low_state"]]) if self._log["low_state"] else np.zeros((0, 3))
        tilt = np.nanmax(np.abs(rpy[:, :2])) if len(rpy) and np.isfinite(rpy).any() else 0.0
        fall_reason = f"IMU tilt {tilt:.2f} rad above 1 rad" if tilt > 1.0 else self._est_fall
        out = {"robot": self.robot.spec.name, "variant": self.robot.spec.variant,
               "controller": self.config.controller, "gait": self.config.gait,
               "seconds": round(self._custom_end, 4) if self._custom_end is not None else 0.0,
               "fell": fall_reason is not None, "fall_reason": fall_reason}
        if self._recorder is not None and self._recorder.t:
            out["metrics_source"] = ("estimator: IMU + leg kinematics Kalman filter over custom mode "
                                     "(the bridge's --json has the ground truth)")
            out.update(self._recorder.summary(self._constant))
            out["min_stability_margin_m"] = None   # needs the true contact polygon: the bridge reports it
            out.pop("min_stability_margin_leg_up_m", None)
        out.update(self.controller.stats())
        out.update({"ticks": self.ticks, "wall_s": wall_s,
                    "command_rate_hz": (self.ticks / wall_s) if wall_s else None, "max_tilt_rad": float(tilt),
                    "mode": MODE_NAMES[self.mode], "safety_trips": list(self.safety_trips),
                    "clip_events": int(self.clip_events.sum()), "low_states_received": self.state_sub.count,
                    "transport": self.transport})
        if self.modes is not None:
            out["robot_mode_calls"] = list(self.modes.calls)
        return out

    def log_arrays(self) -> dict[str, np.ndarray]:
        lg = self._log
        out = {k: np.array(lg[k]) for k in ("t", "mode", "clipped", "state_age")}
        out["low_state"] = np.array(lg["low_state"]) if lg["low_state"] else np.zeros((0, 12 + 7 * self.n))
        out["low_cmd"] = np.array(lg["low_cmd"]) if lg["low_cmd"] else np.zeros((0, 3 + 7 * self.n))
        out["effort"] = self.effort.copy()
        out["joint_names"] = np.array(self.robot.spec.joint_names)
        out["safety_trips"] = np.array(json.dumps(self.safety_trips))
        inner = getattr(self.controller, "inner", self.controller)
        sched = getattr(inner, "scheduler", None)
        out["robot"] = np.array(self.robot.spec.label)
        out["controller"] = np.array(self.config.controller)
        out["gait"] = np.array(sched.gait.name if sched is not None else (self.config.gait or ""))
        out["gait_period_s"] = np.array(sched.gait.period if sched is not None and sched.gait.duty < 1 else np.nan)
        return out

    def save_log(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **self.log_arrays())
        return path

    def close(self) -> None:
        self.state_sub.close()
        self.cmd_pub.close()


def run_lockstep_sim(config: DeployConfig, command, seconds: float, stop=None) -> tuple[DeployRunner, dict]:
    """The runner against an in-process bridge (holding its home pose until the first LowCmd, like
    a robot in Prepare), one runner tick then one bridge tick on simulated time: what `stridelab
    deploy` does on a robot, minus transport and timing. `stop` (a threading.Event) ends it early.
    Returns the runner (for its log) and its summary with the bridge's ground truth under
    "ground_truth"."""
    from .bridge import Bridge   # the simulator: only this path of the deploy runner needs it

    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, fast=True)
    runner = DeployRunner(config, factory, command=command, clock=lambda: bridge.sim.t)
    wall = time.monotonic()
    try:
        bridge.publish_initial()
        while bridge.sim.t < seconds - 1e-9 and not (stop is not None and stop.is_set()):
            runner.tick()
            bridge.tick()
        runner.shutdown()
        bridge.tick()
    finally:
        runner.close()
        bridge.close()
    summary = runner.summary(None)
    summary["mode_of_run"] = "sim lock-step (in-process bridge, simulated time)"
    summary["sim_wall_s"] = round(time.monotonic() - wall, 2)
    summary["ground_truth"] = bridge.ground_truth()
    return runner, summary


def _finite_number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"'{text}' must be finite")
    return value


def _positive_number(text: str) -> float:
    value = _finite_number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"'{text}' must be a positive number")
    return value


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """--help with each option's default (none shown for flags and options without one) and the
    description / epilog as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.default is None or action.default is False or "(default" in text or action.default is argparse.SUPPRESS:
            return text
        return super()._get_help_string(action)


class _Stop(threading.Event):
    signal_name: str | None = None


def stop_on_signals():
    """(event, restore): the event is set by SIGINT (Ctrl-C) or SIGTERM, so a run ends as at its
    last second (files written, summary printed, exit 0); restore() puts the previous handlers
    back. Outside the main thread nothing is installed."""
    stop = _Stop()
    if threading.current_thread() is not threading.main_thread():
        return stop, lambda: None

    def handler(signum, frame):
        stop.signal_name = signal.Signals(signum).name
        stop.set()

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore():
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)

    return stop, restore


def check_output_path(path: str, flag: str, suffix: str | None = None) -> Path:
    """A file the user named for output: its folder is made now and must be writable, so a run is
    not lost at its end for want of a place to write."""
    p = Path(path)
    if suffix is not None and p.suffix != suffix:
        raise UserError(f"{flag} '{path}' must end in {suffix}")
    if p.is_dir():
        raise UserError(f"{flag} '{path}' is a folder; give a file name in it, e.g. {p / ('run' + (suffix or '.json'))}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{flag} '{path}': cannot make its folder ({exc.strerror}); choose a writable path") from None
    if not os.access(p.parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UserError(f"{flag} '{path}' is not writable; choose a writable path")
    return p


def build_parser() -> argparse.ArgumentParser:
    ready = ready_configs()
    p = argparse.ArgumentParser(
        prog="stridelab deploy", formatter_class=HelpFormatter,
        description="Run a controller on a robot (or `stridelab bridge`) through LowState / LowCmd:\n"
                    "damping, the prepare ramp, the controller in custom mode, damping again.\n\n"
                    f"ready configs (sdk/configs): {', '.join(ready)}",
        epilog="example, beside `stridelab bridge --robot littledog --transport dds`:\n"
               "  stridelab deploy --config littledog --transport dds --vx 0.2 --seconds 15 --json runs/deploy.json")
    p.add_argument("--config", required=True,
                   help=f"a deploy config file (.yaml) or a ready config's name: {', '.join(ready)}")
    p.add_argument("--transport", choices=TRANSPORTS, default="dds", help="channel transport")
    p.add_argument("--domain", type=int, default=DEFAULT_DOMAIN_ID, help="DDS domain (the robot's is 0)")
    p.add_argument("--interface", default="lo", help="DDS network interface")
    p.add_argument("--seconds", type=_positive_number, default=10.0,
                   help="run this long from the first LowState (the prepare ramp included); Ctrl-C ends it early")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--commands", default=None, metavar="FILE.toml",
                     help="timed [[command]] tables (as `stridelab walk --commands`), times from the start of custom mode")
    src.add_argument("--keyboard", action="store_true",
                     help="type commands on stdin: w/s vx, a/d vy, q/e yaw rate, x stop, or 'VX VY YAW' (Enter sends)")
    p.add_argument("--vx", type=_finite_number, default=None, help="forward speed (m/s) (default: the config's command)")
    p.add_argument("--vy", type=_finite_number, default=None, help="lateral speed (m/s) (default: the config's command)")
    p.add_argument("--yaw-rate", type=_finite_number, default=None,
                   help="yaw rate (rad/s) (default: the config's command)")
    p.add_argument("--sim", action="store_true",
                   help="no robot: run against an in-process `stridelab bridge`, lock-step on simulated time "
                        "(the deploy path without DDS or wall-clock timing); the JSON adds the bridge's ground truth")
    p.add_argument("--log", default=None, metavar="FILE.npz",
                   help="save every LowState/LowCmd pair to this .npz (default: no log)")
    p.add_argument("--json", default=None, metavar="FILE", help="write the summary here (default: printed only)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    stop, restore = stop_on_signals()
    try:
        if args.log:
            check_output_path(args.log, "--log", ".npz")
        if args.json:
            check_output_path(args.json, "--json")
        config = load_deploy_config(args.config)
        base = config.command
        given = {k: v for k, v in (("vx", args.vx), ("vy", args.vy), ("yaw_rate", args.yaw_rate)) if v is not None}
        if given and args.commands:
            raise UserError("give either --commands FILE or --vx/--vy/--yaw-rate, not both")
        from dataclasses import replace
        start = replace(base, **given)
        check_command(start, config.robot.spec, "command")
        if args.commands:
            command = load_commands(args.commands, config.robot.spec, start)
        elif args.keyboard:
            command = KeyboardCommands(config.robot.spec, start)
        else:
            command = start
        if args.sim:
            if args.keyboard:
                raise UserError("--sim runs faster than real time; use --commands or --vx with it, not --keyboard")
            runner, summary = run_lockstep_sim(config, command, args.seconds, stop=stop)
        else:
            factory = make_channel_factory(args.transport, args.domain, args.interface, robot=config.robot,
                                           side="controller")
            runner = DeployRunner(config, factory, command=command)
            try:
                summary = runner.run(args.seconds, stop=stop)
            finally:
                runner.close()
        if stop.is_set():
            summary["stopped_by"] = stop.signal_name
            print(f"deploy: stopped by {stop.signal_name}", file=sys.stderr, flush=True)
        if args.log:
            try:
                runner.save_log(args.log)
            except OSError as exc:
                raise UserError(f"cannot write '{args.log}': {exc.strerror}; choose a writable path") from None
        text = json.dumps(summary, indent=2)
        if args.json:
            try:
                Path(args.json).write_text(text + "\n")
            except OSError as exc:
                raise UserError(f"cannot write '{args.json}': {exc.strerror}; choose a writable path") from None
    except UserError as exc:
        print(f"stridelab deploy: error: {exc}", file=sys.stderr)
        return 2
    finally:
        restore()
    print(text)
    return 1 if summary["safety_trips"] or summary["fell"] else 0


if __name__ == "__main__":
    from stridelab.sdk.booster import leave_process
    sys.exit(leave_process(main()))
