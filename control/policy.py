"""Learned controllers: `PolicyController` (pure RL) and `ResidualController` (reference + policy).

Both turn an action in [-1, 1]^m into what drives the robot, through one `ActionMap` that training
(envs/locomotion_env.py) and deployment (sdk/deploy.py) share, so a policy acts the same in both:

direct mode (the Ji-Dog proposal's three action stages)
    position   q* = home + scale a,        kp, kd from the spec           (legged_gym style)
    velocity   dq* = scale a,              kp = 0, kd from the spec
    torque     tau_ff = scale a effort,    kp = kd = 0
`joints` names the joints a direct policy drives and observes (the T1 thesis's 12 leg joints);
every other joint is held by its PD at the home pose. None: all of them.
residual mode (the ReferenceController acts; the policy adds a bounded correction)
    joint_targets   q* += scale a (rad) on the reference's own joint targets and gains
    torques         tau_ff += scale a effort
    reference       the reference's command: vx += sv a0, vy += sv a1, yaw_rate += sw a2 and body
                    height = h (1 + sh a3), h the height the reference keeps without the policy
                    (its gait's own, else the spec's nominal); the MPC then plans for it

A policy is called every `policy_dt` (50 Hz); between calls its action is held while the controller
runs at its own rate (500 Hz), as on the robot.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from stridelab.models import Command, JointCommand, RobotState, UserError

from .base import Controller
from .observation import actor_observation, controller_phase

DIRECT_ACTIONS = ("position", "velocity", "torque")
RESIDUAL_ACTIONS = ("joint_targets", "torques", "reference")


@dataclass
class ActionConfig:
    mode: str = "residual"                 # "residual" | "direct"
    kind: str | None = None                # None: "torques" for residual, "position" for direct
    scale: float | None = None             # None: the kind's default below
    # reference-kind scales: velocity (m/s), yaw rate (rad/s), body height (share of nominal)
    reference_scales: tuple[float, float, float, float] = (0.2, 0.2, 0.4, 0.1)
    joints: tuple[str, ...] | None = None  # direct mode: the joints the policy drives; None: all

    DEFAULT_SCALE = {"position": 0.4, "velocity": 4.0, "torque": 0.5,
                     "joint_targets": 0.1, "torques": 0.15, "reference": 1.0}

    def resolved(self) -> "ActionConfig":
        if self.mode not in ("residual", "direct"):
            raise UserError(f"mode must be 'residual' or 'direct', got {self.mode!r}")
        allowed = RESIDUAL_ACTIONS if self.mode == "residual" else DIRECT_ACTIONS
        kind = self.kind or allowed[1 if self.mode == "residual" else 0]
        if kind not in allowed:
            raise UserError(f"{self.mode} action kind must be one of {', '.join(allowed)}; got {kind!r}")
        scale = self.DEFAULT_SCALE[kind] if self.scale is None else float(self.scale)
        joints = tuple(self.joints) if self.joints is not None else None
        if joints is not None and self.mode != "direct":
            raise UserError("only a direct policy drives a subset of the joints; a residual corrects them all")
        return replace(self, kind=kind, scale=scale, reference_scales=tuple(self.reference_scales), joints=joints)

    def dim(self, n_joints: int) -> int:
        if self.kind == "reference":
            return 4
        return n_joints if self.joints is None else len(self.joints)

    def joint_index(self, joint_names) -> np.ndarray:
        """Indices (into the spec's joint order) of the joints the policy drives and observes."""
        names = list(joint_names)
        if self.joints is None:
            return np.arange(len(names))
        unknown = [j for j in self.joints if j not in names]
        if unknown:
            raise UserError(f"action joints {', '.join(unknown)} are not joints of this robot")
        return np.array([names.index(j) for j in self.joints])

    def to_dict(self) -> dict:
        return asdict(self)


class ActionMap:
    """Applies an action of an (already resolved) ActionConfig."""

    def __init__(self, config: ActionConfig, spec):
        self.config = config.resolved()
        self.spec = spec
        self.home = np.asarray(spec.home, dtype=float)
        self.effort = np.asarray(spec.effort, dtype=float)
        self.kp = np.asarray(spec.kp, dtype=float)
        self.kd = np.asarray(spec.kd, dtype=float)
        self.dim = self.config.dim(len(self.home))
        self.joint_idx = self.config.joint_index(spec.joint_names)    # driven and observed
        self.driven = np.zeros(len(self.home), dtype=bool)
        self.driven[self.joint_idx] = True
        self._residual_key, self._residual = None, None     # residual(): the last action's correction

    def _on_driven(self, values: np.ndarray) -> np.ndarray:
        """Per-joint values of the driven joints (one row or a batch) spread over all joints, 0 on the held."""
        if self.config.joints is None:
            return values
        out = np.zeros(np.shape(values)[:-1] + (len(self.home),))
        out[..., self.joint_idx] = values
        return out

    def position_targets(self, action: np.ndarray) -> np.ndarray:
        """The position kind's q* = home + scale a, for one action or a batch (K x n); a held joint's
        target is its home."""
        return self.home + self._on_driven(self.config.scale * np.clip(action, -1.0, 1.0))

    def direct(self, action: np.ndarray) -> JointCommand:
        c, a, n = self.config, np.clip(action, -1.0, 1.0), len(self.home)
        if c.kind == "position":
            return JointCommand(self.position_targets(a), np.zeros(n), np.zeros(n), self.kp.copy(), self.kd.copy())
        held = ~self.driven          # held joints keep their PD about home under every kind
        if c.kind == "velocity":
            return JointCommand(self.home.copy(), self._on_driven(c.scale * a), np.zeros(n),
                                np.where(held, self.kp, 0.0), self.kd.copy())
        return JointCommand(self.home.copy(), np.zeros(n), self._on_driven(c.scale * a * self.effort[self.joint_idx]),
                            np.where(held, self.kp, 0.0), np.where(held, self.kd, 0.0))

    def command(self, command: Command, action: np.ndarray, height: float | None = None) -> Command:
        """The reference kind: the corrected command the reference controller is given. The
        body height is scaled from `height`, the one the reference would keep without the
        policy (a gait's own, e.g. the T1 walking on bent knees); None: the spec's nominal."""
        if self.config.kind != "reference":
            return command
        a = np.clip(action, -1.0, 1.0)
        sv, svy, sw, sh = self.config.reference_scales
        base = self.spec.nominal_base_height if height is None else height
        return replace(command, vx=command.vx + sv * a[0], vy=command.vy + svy * a[1],
                       yaw_rate=command.yaw_rate + sw * a[2], body_height=base * (1.0 + sh * a[3]))

    def residual(self, cmd: JointCommand, action: np.ndarray) -> JointCommand:
        """The joint_targets and torques kinds: the corrected JointCommand."""
        kind = self.config.kind
        if kind == "reference":
            return cmd
        # The correction depends on the action alone, which is held for a policy step (ten
        # control ticks): computed once per action value (compared by its bytes, so an action
        # changed in place is seen too).
        key = action.tobytes()
        if key != self._residual_key:
            a = np.clip(action, -1.0, 1.0)
            self._residual = self.config.scale * a if kind == "joint_targets" else self.config.scale * a * self.effort
            self._residual_key = key
        # built directly: dataclasses.replace cost as much as the rest of this, every tick
        if kind == "joint_targets":
            return JointCommand(cmd.q_des + self._residual, cmd.dq_des, cmd.tau_ff, cmd.kp, cmd.kd)
        return JointCommand(cmd.q_des, cmd.dq_des, cmd.tau_ff + self._residual, cmd.kp, cmd.kd)


class _PolicyClock:
    """Runs a policy (obs tensor -> action tensor, e.g. a TorchScript export) every policy_dt."""

    def __init__(self, policy, policy_dt: float, control_dt: float, action_dim: int):
        import torch  # deploy-time only; training drives set_action() directly
        self.torch = torch
        self.policy = policy
        self.every = max(1, int(round(policy_dt / control_dt)))
        self.action = np.zeros(action_dim)
        self.tick = 0

    def reset(self) -> None:
        self.action[:] = 0.0
        self.tick = 0

    def due(self) -> bool:
        due = self.tick % self.every == 0
        self.tick += 1
        return due

    def evaluate(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            out = self.policy(self.torch.as_tensor(obs, dtype=self.torch.float32).unsqueeze(0))
        action = np.asarray(out.squeeze(0).cpu().numpy(), dtype=float)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError("the policy returned a non-finite action")
        self.action = np.clip(action, -1.0, 1.0)
        return self.action


class _LearnedController(Controller):
    """What both learned controllers share: the held action (and the one before it, which the
    observation reports), and the policy clock that refreshes it every policy_dt at deploy time."""

    def _init_policy(self, policy, policy_dt: float, base_velocity: bool) -> None:
        self.clock = _PolicyClock(policy, policy_dt, self.control_dt, self.map.dim) if policy is not None else None
        self.action = np.zeros(self.map.dim)
        self.last_action = np.zeros(self.map.dim)
        self.base_velocity = base_velocity

    def _reset_policy(self) -> None:
        self.action[:] = 0.0
        self.last_action[:] = 0.0
        if self.clock is not None:
            self.clock.reset()

    def set_action(self, action: np.ndarray) -> None:
        self.last_action = self.action.copy()
        self.action = np.minimum(np.maximum(np.asarray(action, dtype=float), -1.0), 1.0)   # np.clip, without its overhead

    def take_action(self, action: np.ndarray) -> None:
        """set_action for an action already in [-1, 1] as float64, which this controller then
        owns (a batch's row: envs/locomotion_env.py's advance_servo; the caller writes no more
        to it)."""
        self.last_action = self.action
        self.action = action

    def _run_policy_if_due(self, state: RobotState, command: Command) -> None:
        if self.clock is not None and self.clock.due():
            obs = actor_observation(state, self.map.home, command_vector(command), self.phase, self.action,
                                    self.base_velocity, joints=self.map.joint_idx)
            self.set_action(self.clock.evaluate(obs))


class PolicyController(_LearnedController):
    """Pure RL: the policy's action is the joint command (ActionMap.direct). Phase: a clock with
    `phase_period` (the gait period the policy was trained with)."""

    filter_targets = True     # deploy low-passes its joint targets (sdk/deploy.py)

    def __init__(self, robot, action: ActionConfig, policy=None, policy_dt: float = 0.02,
                 control_dt: float = 0.002, phase_period: float = 0.5, base_velocity: bool = False):
        self.robot, self.spec = robot, robot.spec
        self.map = ActionMap(replace(action, mode="direct"), robot.spec)
        self.control_dt = control_dt
        self.phase_period = phase_period
        self.phase = 0.0
        self._init_policy(policy, policy_dt, base_velocity)

    def reset(self, state: RobotState) -> None:
        self._reset_policy()
        self.phase = 0.0

    def act(self, state: RobotState, command: Command) -> JointCommand:
        self._run_policy_if_due(state, command)
        self.advance_phase(1)
        return self.map.direct(self.action)

    def advance_phase(self, ticks: int) -> None:
        """The phase clock moved on by `ticks` control ticks."""
        self.phase = (self.phase + ticks * self.control_dt / self.phase_period) % 1.0

    def stats(self) -> dict:
        """walk's controller keys: a policy solves no QP (so it never fails one)."""
        return {"mpc_solve_ms_median": None, "mpc_solve_ms_p99": None, "wbc_solve_ms_median": None,
                "wbc_solve_ms_p99": None, "qp_failures": 0}


class ResidualController(_LearnedController):
    """The reference controller plus a bounded learned correction (ActionMap, residual mode)."""

    def __init__(self, reference: Controller, action: ActionConfig, policy=None, policy_dt: float = 0.02,
                 base_velocity: bool = False):
        self.reference = reference
        self.robot, self.spec = reference.robot, reference.robot.spec
        self.map = ActionMap(replace(action, mode="residual"), self.spec)
        self.control_dt = reference.control_dt
        self.last_reference: JointCommand | None = None
        self._init_policy(policy, policy_dt, base_velocity)

    @property
    def phase(self) -> float:
        return controller_phase(self.reference) or 0.0

    def reset(self, state: RobotState) -> None:
        self.reference.reset(state)
        self._reset_policy()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        self._run_policy_if_due(state, command)
        height = command.body_height
        if height is None and hasattr(self.reference, "gait_body_height"):
            height = self.reference.gait_body_height()
        cmd = self.reference.act(state, self.map.command(command, self.action, height))
        self.last_reference = cmd
        return self.map.residual(cmd, self.action)

    def after_command(self) -> None:
        self.reference.after_command()

    def stats(self) -> dict:
        return self.reference.stats()


def command_vector(command: Command) -> np.ndarray:
    return np.array([command.vx, command.vy, command.yaw_rate])


def load_policy_controller(path, robot) -> Controller:
    """The controller a `stridelab export` file describes, for `robot`: a PolicyController (direct)
    or a ResidualController on the robot's reference (residual). The file's recorded layout must
    match the robot; otherwise one UserError names each difference."""
    import json
    from pathlib import Path

    from .factory import make_reference_controller
    from .observation import actor_names

    p = Path(path)
    if not p.is_file():
        raise UserError(f"policy file '{path}' not found; export one with `stridelab export --checkpoint ... --out {p.name}`")
    from stridelab.rl.export import load_exported_policy

    try:
        module = load_exported_policy(p)         # a .pt2 export, or a TorchScript one of earlier versions
        layout = json.loads(module.layout_json)
    except Exception as exc:
        raise UserError(f"'{path}' is not a policy exported by `stridelab export` ({exc.__class__.__name__})") from None
    meta = layout.get("metadata", {})
    if "action" not in meta:
        raise UserError(f"'{path}' records no environment (robot, action); export it from a `stridelab train` checkpoint")
    action = ActionConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["action"].items()})
    spec = robot.spec
    diffs = []
    if meta.get("robot") != spec.name:
        diffs.append(f"robot: policy {meta.get('robot')!r}, config {spec.name!r}")
    if meta.get("variant") != spec.variant:
        diffs.append(f"variant: policy {meta.get('variant')!r}, config {spec.variant!r}")
    base_velocity = bool(meta.get("actor_base_velocity", False))
    resolved = action.resolved()
    observed = [spec.joint_names[i] for i in resolved.joint_index(spec.joint_names)]
    expected = actor_names(observed, resolved.dim(len(spec.joint_names)), base_velocity)
    names = list(layout.get("actor_obs_names") or [])
    if names != expected:
        diffs.append(f"actor observation: policy has {len(names)} entries, this robot gives {len(expected)}"
                     + (f" (first difference: {next(a for a, b in zip(names + [''], expected + ['']) if a != b)!r})"
                        if names else ""))
    if diffs:
        raise UserError(f"policy '{path}' does not match this robot: {'; '.join(diffs)}")
    policy_dt = float(meta.get("policy_dt", 0.02))
    if action.mode == "residual":
        reference = make_reference_controller(robot, meta.get("gait") or "trot",
                                              kind=(meta.get("env") or {}).get("base_controller", "reference"))
        return ResidualController(reference, action, policy=module, policy_dt=policy_dt, base_velocity=base_velocity)
    return PolicyController(robot, action, policy=module, policy_dt=policy_dt,
                            control_dt=float(meta.get("control_dt", 0.002)),
                            phase_period=float(meta.get("phase_period") or 0.5), base_velocity=base_velocity)
