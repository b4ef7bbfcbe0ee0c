"""The gymnasium environment for residual and pure-RL training: Simulator + task + rewards + obs groups.

    env = make("littledog", "residual", perturbation={"base_mass_scale": 1.4})
    obs, info = env.reset(seed=0)           # obs = {"actor": ..., "critic": ...} (rl/common.py)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

One policy step (policy_dt, 20 ms by default) runs the controller at its own rate (500 Hz) and the
physics at the robot's step in between, holding the policy's action, as on the robot:
- mode "residual": the ReferenceController (MPC + WBC, or the joint gait where a leg has one joint)
  acts and the action is a bounded correction (control/policy.py, ActionMap: joint targets, torques
  or the reference's command);
- mode "direct": the action is the joint command (position targets around home by default).

Tasks: "velocity" (a command (vx, vy, yaw_rate) resampled every `resample_s`, slow commands
included, or a fixed `command`) and "goal" (walk to a point `goal_distance` away, the Ji-Dog task;
the residual's reference then gets a goal-directed velocity command).

Observations: "actor" = control/observation.py (IMU gravity + gyro, command, phase, joints, last
action; no base linear velocity) with noise, "critic" = the noise-free actor group plus privileged
terms (accelerometer, base linear velocity, base height, push velocity, feet air time, contacts, feet
velocities, and for residual the reference's own joint targets and torques). Names: `obs_names`.

A step is `advance` (the physics, env by env) and then `finish_steps` (velocities, rewards, the
task, observations: numpy over a batch of envs of one config). `step` runs both for this env;
envs/vector_env.py runs them for all of a process's envs at once, with the same results.

Faults: a ControllerFault or a NaN state ends the episode (terminated, info["fault"]); a fall
(docs/metrics.md) ends it with info["fell"] = True.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import gymnasium as gym
import numpy as np

from stridelab.control import ControllerFault, make_reference_controller
from stridelab.control.observation import actor_features, actor_names, controller_phase, to_heading_frame
from stridelab.control.policy import ActionConfig, PolicyController, ResidualController
from stridelab.models import Command, JointCommand, RobotState, UserError, load_robot
from stridelab.models.types import quat_rows_to_rotmat, quat_yaw

from .randomization import DomainRandomization, Perturbation, restore_nominal
from .rewards import REWARD_SETS, REWARD_SHAPING, SIGMA_SHARE, StepInfo, check_weights, compute_reward, tracking_sigma
from .servo_batch import ServoBatch, ServoRows
from .simulator import Simulator

MODES = ("residual", "direct")
TASKS = ("velocity", "goal")


@dataclass
class EnvConfig:
    robot: str = "littledog"
    variant: str | None = None
    mode: str = "residual"
    action_kind: str | None = None          # control/policy.py ActionConfig.kind
    action_scale: float | None = None
    action_reference_scales: tuple[float, float, float, float] | None = None   # "reference" kind bounds
    action_joints: str | tuple[str, ...] | None = None   # direct mode: "all", "legs" (the joints of the
                                            # feet's chains) or joint names; the rest held by PD at home.
                                            # None: "legs" on a biped (the T1 thesis), else "all"
    base_controller: str = "reference"      # residual mode: "reference" | "reference_integral" (control/factory.py)
    base_mpc: str = "convex"                # residual mode: the base controller's MPC, "convex" | "nonlinear"
    task: str = "velocity"
    gait: str | None = None                 # None: trot (quadrupeds), walk (bipeds)
    clock_period: float | None = None       # direct mode: the gait clock's period (s); None: the gait's
    clock_duty: float | None = None         # direct mode: the clock's stance share; None: the gait's
    policy_dt: float = 0.02
    control_dt: float = 0.002               # direct mode; residual uses the reference's own rate
    physics_dt: float | None = None         # None: direct mode the control period, residual the MJCF's step
    episode_s: float = 10.0
    command: tuple[float, float, float] | None = None   # fixed (vx, vy, yaw_rate); None: resampled
    vx_range: tuple[float, float] | None = None         # None: +-the spec's limit (quadrupeds: its nominal)
    vy_range: tuple[float, float] | None = None
    yaw_rate_range: tuple[float, float] | None = None
    resample_s: float = 4.0
    still_share: float = 0.1                # share of resampled commands that are "stand still"
    joystick: bool | None = None            # None: on in direct mode. On, a resampled command moves one
                                            # axis alone in most draws (vx, vy or yaw rate, each uniform in
                                            # its range, slow ones as likely as fast), all three otherwise
    goal_distance: float = 2.0
    goal_radius: float = 0.15
    terrain: str = "flat"
    perturbation: dict = field(default_factory=dict)     # envs/randomization.py Perturbation fields
    randomization: dict = field(default_factory=dict)    # DomainRandomization fields or {"preset": "thesis"}
    obs_noise: dict = field(default_factory=lambda: {"gravity": 0.02, "gyro": 0.05, "q": 0.01, "dq": 0.2,
                                                     "base_vel": 0.05})   # std per actor group
    init_joint_noise: float = 0.0
    actor_base_velocity: bool | None = None  # None: quadrupeds yes (motion capture / the Ji-Dog state), bipeds no
    reward_set: str | None = None           # None: t1_thesis (T1), jidog_proposal (Ji-Dog), else locomotion
                                            # in direct mode and velocity_tracking in residual mode
    reward_weights: dict = field(default_factory=dict)   # overrides on top of the set
    reward_per_second: bool | None = None   # weights per second (x policy_dt); None: the set's (rewards.py)
    reward_clip_min: float | None = None    # the step total clipped from below; None: the set's
    tracking_sigma_share: float | None = None   # the tracking kernels' width as a share of the command
                                            # limits (rewards.py tracking_sigma); None: SIGMA_SHARE

    @classmethod
    def from_dict(cls, d: dict) -> "EnvConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise UserError(f"unknown environment setting(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**d)

    def to_dict(self) -> dict:
        return asdict(self)


def _from_table(build, table: dict, name: str):
    """A config table turned into its object, a wrong key or value being the user's error."""
    try:
        return build(table)
    except TypeError as exc:
        raise UserError(f"{name}: {exc}; see envs/randomization.py for its fields") from None


class LocomotionEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    # who steps a direct position policy's physics (envs/servo_batch.py): "auto" (the compiled
    # core where it is built), "native" or "python" (the reference, env by env)
    servo_backend = "auto"

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **overrides):
        config = replace(config or EnvConfig(), **overrides) if overrides else (config or EnvConfig())
        self.config = c = config
        if c.mode not in MODES:
            raise UserError(f"mode must be one of {', '.join(MODES)}; got {c.mode!r}")
        if c.task not in TASKS:
            raise UserError(f"task must be one of {', '.join(TASKS)}; got {c.task!r}")
        if not (0.001 <= c.policy_dt <= 0.2):
            raise UserError(f"policy_dt {c.policy_dt} s is outside [0.001, 0.2]")
        self.render_mode = render_mode
        self.robot = load_robot(c.robot, c.variant)
        spec = self.spec_ = self.robot.spec
        self.biped = spec.kind == "biped"
        physics_dt = c.physics_dt
        if physics_dt is None and c.mode == "direct":
            # A direct policy's PD law runs once per control tick (500 Hz), as Booster's T1
            # training does (physics 2 ms, 10 substeps a policy step). Every robot's MJCF says
            # 2 ms but LittleDog's 1 ms, which its reference controller is tuned at (residual
            # mode keeps it). At 2 ms the direct LittleDog follows its 1 ms dynamics to 0.2 mm
            # of base height under a held or a trotting command (tests/test_envs.py).
            physics_dt = c.control_dt
        self.sim = Simulator(self.robot, terrain=c.terrain, dt=physics_dt)
        self.gait_name = c.gait or ("walk" if self.biped else "trot")
        self.perturbation = _from_table(Perturbation.from_dict, c.perturbation, "perturbation")
        self.dr = _from_table(DomainRandomization.from_dict, c.randomization, "randomization")
        reward_set = c.reward_set or self._default_reward_set()
        if reward_set not in REWARD_SETS:
            raise UserError(f"unknown reward_set {reward_set!r}; choose one of {', '.join(REWARD_SETS)}")
        weights = dict(REWARD_SETS[reward_set])
        weights.update(c.reward_weights)
        check_weights(weights)
        self.weights = weights
        self.reward_set = reward_set
        shaping = REWARD_SHAPING.get(reward_set, {})
        self.reward_shaping = {
            "per_second": bool(shaping.get("per_second", False) if c.reward_per_second is None else c.reward_per_second),
            "clip_min": shaping.get("clip_min") if c.reward_clip_min is None else float(c.reward_clip_min)}
        lim = spec.limits
        if c.tracking_sigma_share is not None and not 0.0 < float(c.tracking_sigma_share) <= 4.0:
            raise UserError(f"tracking_sigma_share {c.tracking_sigma_share} must be in (0, 4]")
        self.tracking_sigma = tracking_sigma(float(lim.get("max_vx", 0.5)), float(lim.get("max_vy", 0.0)),
                                             float(lim.get("max_yaw_rate", 0.0)),
                                             SIGMA_SHARE if c.tracking_sigma_share is None else float(c.tracking_sigma_share))
        self.joystick = c.mode == "direct" if c.joystick is None else bool(c.joystick)
        action = ActionConfig(mode=c.mode, kind=c.action_kind, scale=c.action_scale,
                              joints=self._action_joints() if c.mode == "direct" else None)
        if c.action_reference_scales is not None:
            action.reference_scales = tuple(c.action_reference_scales)
        self.action_config = action.resolved()

        if c.mode == "residual":
            reference = make_reference_controller(self.robot, self.gait_name, terrain=self.sim.terrain,
                                                  kind=c.base_controller, mpc=c.base_mpc)
            self.controller = ResidualController(reference, self.action_config)
        else:
            from stridelab.mpc import make_gait
            gait = make_gait(self.gait_name, spec)
            if c.clock_period is not None or c.clock_duty is not None:
                if not (0.1 <= (c.clock_period or gait.period) <= 5.0 and 0.0 < (c.clock_duty or gait.duty) < 1.0):
                    raise UserError("clock_period must be in [0.1, 5] s and clock_duty in (0, 1)")
                gait = replace(gait, period=c.clock_period or gait.period, duty=c.clock_duty or gait.duty)
            self.controller = PolicyController(self.robot, self.action_config, control_dt=c.control_dt,
                                               phase_period=gait.period)
            self._clock_gait = gait
        self.control_dt = self.controller.control_dt
        self.n_sub = int(round(self.control_dt / self.sim.dt))
        self.n_control = int(round(c.policy_dt / self.control_dt))
        if self.n_sub < 1 or abs(self.n_sub * self.sim.dt - self.control_dt) > 1e-9 or self.n_control < 1 \
                or abs(self.n_control * self.control_dt - c.policy_dt) > 1e-9:
            raise UserError(f"policy_dt {c.policy_dt} s must be a multiple of the control period {self.control_dt} s, "
                            f"itself a multiple of the physics step {self.sim.dt} s")
        self.max_steps = int(round(c.episode_s / c.policy_dt))
        self._command_ranges()

        self.n = len(spec.joint_names)
        self.nf = len(spec.feet)
        self.act_dim = self.controller.map.dim
        self.obs_joint_idx = self.controller.map.joint_idx      # the joints the actor observes
        self.home = np.asarray(spec.home, dtype=float)
        self.q_low, self.q_high = self._joint_ranges()
        self.tau_max = np.asarray(spec.effort, dtype=float)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.act_dim,), dtype=np.float32)
        self.actor_base_velocity = (not self.biped) if c.actor_base_velocity is None else bool(c.actor_base_velocity)
        observed = [spec.joint_names[i] for i in self.obs_joint_idx]
        names = self.obs_names = {"actor": actor_names(observed, self.act_dim, self.actor_base_velocity),
                                  "critic": [], "action": self._action_names()}
        names["critic"] = names["actor"] + self._privileged_names()
        self.observation_space = gym.spaces.Dict({
            "actor": gym.spaces.Box(-np.inf, np.inf, (len(names["actor"]),), dtype=np.float32),
            "critic": gym.spaces.Box(-np.inf, np.inf, (len(names["critic"]),), dtype=np.float32),
        })
        self._noise = self._noise_vector()
        self._renderer = None
        self._nominal_foot_y = self._feet_pos()[:, 1].copy()
        self._clock_swing_start = self._clock_offsets() if c.mode == "direct" else None
        # a direct position policy holds one PD command per policy step: MuJoCo runs the law itself
        self.fast_physics = c.mode == "direct" and self.action_config.kind == "position"
        self._servo_batch = None
        # called every control tick as f(env, command): how studies/ measure docs/metrics.md numbers
        self.tick_callback = None

    # --- config helpers ----------------------------------------------------------------------
    def _default_reward_set(self) -> str:
        if self.biped:
            return "t1_thesis"
        if self.spec_.name.startswith("jidog"):
            return "jidog_proposal"
        return "locomotion" if self.config.mode == "direct" else "velocity_tracking"

    def _action_joints(self) -> tuple[str, ...] | None:
        """The direct policy's joints from `action_joints` (None: all)."""
        spec, want = self.spec_, self.config.action_joints
        if want is None:
            want = "legs" if self.biped else "all"
        if want == "all":
            return None
        if want == "legs":
            chain = {j for foot in spec.feet for j in foot.joints}
            return tuple(j for j in spec.joint_names if j in chain)
        if isinstance(want, str):
            raise UserError(f"action_joints must be 'all', 'legs' or a list of joint names; got {want!r}")
        unknown = [j for j in want if j not in spec.joint_names]
        if unknown:
            raise UserError(f"action_joints: {', '.join(unknown)} not joints of {spec.name}; "
                            f"its joints: {', '.join(spec.joint_names)}")
        return tuple(want)

    def _command_ranges(self) -> None:
        c, lim = self.config, self.spec_.limits
        nominal = self.controller.reference.scheduler.gait.nominal_vx if hasattr(
            getattr(self.controller, "reference", None), "scheduler") else None
        vx_max = float(lim.get("max_vx", 0.5))
        vmax = vx_max if not nominal else min(vx_max, float(nominal))
        vy, wz = 0.5 * float(lim.get("max_vy", 0.0)), 0.5 * float(lim.get("max_yaw_rate", 0.0))
        self.vx_range = tuple(c.vx_range or (-0.5 * vmax, vmax))
        self.vy_range = tuple(c.vy_range or (-vy, vy))
        self.yaw_range = tuple(c.yaw_rate_range or (-wz, wz))

    def _clock_offsets(self) -> np.ndarray:
        """Per foot, the phase where the direct policy's gait clock starts its swing (its gait's
        swing_start by the foot's role, from where the foot stands at home)."""
        from stridelab.mpc.gait import foot_roles
        roles = foot_roles(self.spec_, self._feet_pos() - self.sim.data.qpos[:3])
        return np.array([self._clock_gait.swing_start[r] for r in roles])

    def _joint_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.sim.model
        rng = np.array([m.jnt_range[m.joint(j).id] for j in self.spec_.joint_names])
        return rng[:, 0], rng[:, 1]

    def _action_names(self) -> list[str]:
        if self.action_config.kind == "reference":
            return ["d_vx", "d_vy", "d_yaw_rate", "d_body_height"]
        return [f"{self.action_config.kind}_{j}" for j in self.spec_.joint_names]

    def _privileged_names(self) -> list[str]:
        feet = [f.name for f in self.spec_.feet]
        names = ["acc_x", "acc_y", "acc_z", "vx", "vy", "vz", "base_height", "push_vx", "push_vy", "push_vz"]
        names += [f"air_time_{f}" for f in feet] + [f"contact_{f}" for f in feet]
        names += [f"foot_vel_{f}_{a}" for f in feet for a in "xyz"]
        if self.config.mode == "residual":
            names += [f"ref_q_{j}" for j in self.spec_.joint_names]
            names += [f"ref_tau_{j}" for j in self.spec_.joint_names]
        return names

    def _noise_vector(self) -> np.ndarray:
        noise = np.zeros(len(self.obs_names["actor"]), dtype=np.float32)
        cfg = self.config.obs_noise or {}
        n = len(self.obs_joint_idx)
        slices = {"gravity": slice(0, 3), "gyro": slice(3, 6), "q": slice(11, 11 + n), "dq": slice(11 + n, 11 + 2 * n),
                  "base_vel": slice(len(noise) - 3, len(noise))}
        for k, v in cfg.items():
            if k == "base_vel" and not self.actor_base_velocity:
                continue            # this robot's actor has no base velocity to make noisy
            if k not in slices:
                raise UserError(f"obs_noise key {k!r} unknown; use {', '.join(slices)}")
            noise[slices[k]] = v
        return noise

    @property
    def servo_batch(self) -> ServoBatch:
        """What steps this env's physics, and those of envs of its config stepped with it, under a
        direct position policy (advance_servo); made on first use."""
        if self._servo_batch is None:
            self._servo_batch = ServoBatch(self.sim, self.servo_backend)
        return self._servo_batch

    @property
    def vector_env_class(self):
        """The vector env that steps many of these at once (rl/vector.py's sync_vector_env)."""
        from .vector_env import LocomotionVectorEnv
        return LocomotionVectorEnv

    def layout_metadata(self) -> dict:
        """What a checkpoint records about this env, so deploy and eval rebuild the same thing."""
        return {"robot": self.spec_.name, "variant": self.spec_.variant, "env": self.config.to_dict(),
                "action": self.action_config.to_dict(), "policy_dt": self.config.policy_dt,
                "control_dt": self.control_dt, "gait": self.gait_name,
                "phase_period": getattr(self.controller, "phase_period", None),
                "actor_base_velocity": self.actor_base_velocity}

    # --- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        sim, c = self.sim, self.config
        restore_nominal(sim)
        self.perturbation.apply(sim)
        self.dr_sample = self.dr.apply(sim, rng, self.n)
        qpos = self.robot.home_qpos().copy()
        qpos[self.robot.mj_qpos_adr] += self.dr_sample.joint_offset
        if c.init_joint_noise > 0:
            qpos[self.robot.mj_qpos_adr] += rng.uniform(-c.init_joint_noise, c.init_joint_noise, self.n)
        self.state = sim.reset(qpos=qpos, seed=int(rng.integers(2**31)))
        self.controller.reset(self.state)
        self.steps = 0
        self.t_next_push = self._next_push_time(0.0)
        self.push_vel = np.zeros(3)
        self.air_time = np.zeros(self.nf)
        self.prev_feet = self._feet_pos()
        self.feet_vel = np.zeros((self.nf, 3))
        self.prev_dq = self.state.dq.copy()
        self.prev_lin_vel = self.state.base_lin_vel.copy()
        self.start_xy = self.state.base_pos[:2].copy()
        self.fault = None
        self._sample_task(rng, first=True)
        self.episode_return = 0.0
        return {k: v[0] for k, v in observe([self]).items()}, {"command": self.command_vec.copy()}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=float).reshape(self.act_dim), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise ValueError("the action contains NaN or inf")
        rows = advance([self], a[None])
        obs, rewards, terminated, truncated, out = finish_steps([self], a[None], rows)
        return {k: v[0] for k, v in obs.items()}, float(rewards[0]), bool(terminated[0]), bool(truncated[0]), \
            _one_info(out, 0)

    def _advance(self, a: np.ndarray) -> None:
        """The physics of one policy step under the (clipped) action `a`: the controller at its
        rate and the simulator between its ticks. Leaves the new state and what the step's ticks
        add up (yaw rate, torques) for finish_steps. (A direct position policy: advance_servo.)"""
        c, sim = self.config, self.sim
        self.controller.set_action(a)
        self._start_xy, self._start_yaw = self.state.base_pos[:2].copy(), self.state.yaw
        tau_sum = np.zeros(self.n)
        ticks = 0
        yaw_rate_sum = 0.0
        goal = c.task == "goal"           # a velocity task's command is held for the policy step
        command = None if goal else self._reference_command()
        air_time, dt = self.air_time.tolist(), self.control_dt      # per tick in floats, kept below
        for _ in range(self.n_control):
            self._maybe_push(sim.t)
            if goal:
                command = self._reference_command()
            try:
                jc = self.controller.act(self.state, command)
            except ControllerFault as exc:
                self.fault = str(exc)
                break
            if self.dr.kp_scale is not None or self.dr.kd_scale is not None:
                jc = JointCommand(jc.q_des, jc.dq_des, jc.tau_ff, jc.kp * self.dr_sample.kp_scale,
                                  jc.kd * self.dr_sample.kd_scale)
            sim.step(jc, self.n_sub)
            self.state = state = sim.state()
            if not state.is_finite():
                self.fault = f"t={sim.t:.3f} s: the simulated state became NaN"
                break
            ticks += 1
            # the world yaw rate, (R w)[2], in floats
            (r20, r21, r22), (wx, wy, wz) = state.rotation[2].tolist(), state.base_ang_vel.tolist()
            yaw_rate_sum += r20 * wx + r21 * wy + r22 * wz
            tau_sum += sim.last_tau
            air_time = [0.0 if down else t + dt for down, t in zip(state.foot_contact.tolist(), air_time)]
            if self.tick_callback is not None:
                self.tick_callback(self, command)
            if sim.fell() is not None:
                break
        self._ticks = ticks
        self.air_time = np.array(air_time)
        self._yaw_rate_mean, self._tau_mean = yaw_rate_sum / max(ticks, 1), tau_sum / max(ticks, 1)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from .render import SceneRenderer
            self._renderer = SceneRenderer(self.sim, 320, 240)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- task --------------------------------------------------------------------------------
    def _sample_task(self, rng, first: bool = False) -> None:
        if self.config.task == "goal":
            self._sample_goal(rng)
            self.command_vec = np.zeros(3)
        elif self.config.command is not None:
            self.command_vec = np.asarray(self.config.command, dtype=float)
            self.t_resample = np.inf
        else:
            self._sample_command(rng)

    def _sample_command(self, rng) -> None:
        if rng.uniform() < self.config.still_share:
            self.command_vec = np.zeros(3)
        else:
            self.command_vec = np.array([rng.uniform(*self.vx_range), rng.uniform(*self.vy_range),
                                         rng.uniform(*self.yaw_range)])
            if self.joystick:   # one axis alone: vx 40%, vy 15%, yaw rate 15%; all three 30%
                k = rng.choice(4, p=(0.4, 0.15, 0.15, 0.3))
                if k < 3:
                    self.command_vec = np.where(np.arange(3) == k, self.command_vec, 0.0)
        self.t_resample = self.steps * self.config.policy_dt + self.config.resample_s

    def _sample_goal(self, rng) -> None:
        angle = rng.uniform(-np.pi / 3, np.pi / 3) + self.state.yaw
        self.goal = self.state.base_pos[:2] + self.config.goal_distance * np.array([np.cos(angle), np.sin(angle)])
        self.goal_dist_prev = float(np.linalg.norm(self.goal - self.state.base_pos[:2]))

    def _goal_vector(self) -> np.ndarray:
        d = self.goal - self.state.base_pos[:2]
        c, s = np.cos(self.state.yaw), np.sin(self.state.yaw)
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], np.linalg.norm(d)])

    def _reference_command(self) -> Command:
        """The command the controller follows; for the goal task a goal-directed one."""
        if self.config.task == "goal":
            g = self._goal_vector()
            vmax = self.vx_range[1]
            heading = np.arctan2(g[1], g[0])
            vx = float(np.clip(g[0], 0.0, vmax)) if abs(heading) < 0.8 else 0.0
            wz = float(np.clip(1.5 * heading, *self.yaw_range))
            self.command_vec_ref = np.array([vx, 0.0, wz])
            return Command(vx=vx, vy=0.0, yaw_rate=wz, gait=self.gait_name)
        v = self.command_vec
        return Command(vx=float(v[0]), vy=float(v[1]), yaw_rate=float(v[2]), gait=self.gait_name)

    # --- pushes ------------------------------------------------------------------------------
    def _maybe_push(self, t: float) -> None:
        if self.t_next_push is not None and t >= self.t_next_push:
            kick = self._push_kick()
            self.sim.push(velocity=tuple(kick[:2]))
            self.push_vel = kick
            self.t_next_push = self._next_push_time(t)

    def _next_push_time(self, t: float) -> float | None:
        if self.dr.push_interval_s is None or self.dr.push_velocity <= 0:
            return None
        return t + float(self.np_random.uniform(*self.dr.push_interval_s))

    def _push_kick(self) -> np.ndarray:
        angle = self.np_random.uniform(-np.pi, np.pi)
        speed = self.np_random.uniform(0.0, self.dr.push_velocity)
        return np.array([speed * np.cos(angle), speed * np.sin(angle), 0.0])

    # --- observation and reward inputs -------------------------------------------------------
    def _feet_pos(self) -> np.ndarray:
        return self.sim.data.site_xpos[self.robot.foot_site_ids].copy()

    def _command_obs(self) -> np.ndarray:
        return self._goal_vector() if self.config.task == "goal" else self.command_vec

    def _phase(self) -> float:
        p = controller_phase(self.controller.reference) if self.config.mode == "residual" else self.controller.phase
        return p or 0.0


# --- the rest of a policy step, for one env or a batch ------------------------------------------
# LocomotionEnv.step runs these with one env; envs/vector_env.py with all of a process's envs at
# once, where the numpy work over the batch costs about what it costs for one env.

def _rows(values: list) -> np.ndarray:
    """One row per env (float64). One env's row is a view of its value (nothing here writes to
    it): that env's step is the common case and a copy costs more than the row's arithmetic."""
    if len(values) == 1:
        return np.asarray(values[0], dtype=float)[None]
    return np.array(values, dtype=float)


@dataclass
class _StateRows:
    """The envs' states as rows (K x ...), gathered once a step for the reward and the observation."""

    pos: np.ndarray
    lin: np.ndarray
    ang: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    contact: np.ndarray
    quat: np.ndarray
    rot: np.ndarray
    yaw: np.ndarray
    height: np.ndarray
    feet: np.ndarray        # the feet's site positions (K x feet x 3)
    bad: np.ndarray         # bad ground contacts (Simulator.bad_contact_count)

    @classmethod
    def of(cls, envs: list[LocomotionEnv]) -> "_StateRows":
        states = [e.state for e in envs]
        quat = _rows([s.base_quat for s in states])
        # many envs: the rotations at once (the same bits as each state's); one: its cached one
        rot = quat_rows_to_rotmat(quat) if len(states) > 1 else states[0].rotation[None]
        return cls(pos=_rows([s.base_pos for s in states]), lin=_rows([s.base_lin_vel for s in states]),
                   ang=_rows([s.base_ang_vel for s in states]), q=_rows([s.q for s in states]),
                   dq=_rows([s.dq for s in states]), gyro=_rows([s.imu_gyro for s in states]),
                   acc=_rows([s.imu_acc for s in states]),
                   contact=np.array([s.foot_contact for s in states], dtype=bool),
                   quat=quat, rot=rot, yaw=_rows([s.yaw for s in states]),
                   height=_rows([e.sim.base_height() for e in envs]),
                   feet=np.array([e._feet_pos() for e in envs]),
                   bad=_rows([e.sim.bad_contact_count() for e in envs]))

    @classmethod
    def of_servo(cls, envs: list[LocomotionEnv], out: ServoRows) -> "_StateRows":
        """The rows of a ServoBatch step (the same values `of` reads from the envs' states),
        and each env's new RobotState made of them."""
        sim = envs[0].sim
        qpos, qvel, sens = out.qpos, out.qvel, out.sensordata
        pos, quat, lin, ang = qpos[:, 0:3], qpos[:, 3:7], qvel[:, 0:3], qvel[:, 3:6]
        q, dq = qpos[:, sim._qadr], qvel[:, sim._dadr]
        gyro, acc = sens[:, sim._gyro_adr:sim._gyro_adr + 3], sens[:, sim._acc_adr:sim._acc_adr + 3]
        times = out.time.tolist()
        yaws = [quat_yaw(*wxyz) for wxyz in quat.tolist()]
        for k, e in enumerate(envs):
            e.state = state = RobotState(t=times[k], base_pos=pos[k], base_quat=quat[k], base_lin_vel=lin[k],
                                         base_ang_vel=ang[k], q=q[k], dq=dq[k], imu_gyro=gyro[k], imu_acc=acc[k],
                                         foot_contact=out.contact[k], foot_force=out.force[k], tau=out.tau[k])
            RobotState.yaw.known(state, yaws[k])
        if sim._flat:
            ground = 0.0
        else:
            ground = np.array([e.sim.terrain.height(x, y) for e, (x, y) in zip(envs, pos[:, :2].tolist())])
        return cls(pos=pos, lin=lin, ang=ang, q=q, dq=dq, gyro=gyro, acc=acc, contact=out.contact, quat=quat,
                   rot=quat_rows_to_rotmat(quat), yaw=np.array(yaws), height=pos[:, 2] - ground,
                   feet=out.feet, bad=out.bad.astype(float))

    def finite(self) -> np.ndarray:
        """Per env: RobotState.is_finite (base pose and velocity, joint positions and velocities)."""
        return np.isfinite(self.pos.sum(1) + self.quat.sum(1) + self.lin.sum(1) + self.ang.sum(1)
                           + self.q.sum(1) + self.dq.sum(1))


def advance(envs: list[LocomotionEnv], actions: np.ndarray) -> "_StateRows | None":
    """The physics of a policy step for envs of one config (`actions`: K x dim, clipped).
    Returns the new states as rows where it gathered them (advance_servo), else None."""
    if envs[0].fast_physics and all(e.tick_callback is None for e in envs):
        return advance_servo(envs, actions)
    for env, a in zip(envs, actions):
        env._advance(a)
    return None


def advance_servo(envs: list[LocomotionEnv], actions: np.ndarray) -> _StateRows:
    """`LocomotionEnv._advance` for a direct position policy: one PD command held for the policy
    step, the law inside MuJoCo (Simulator.step_servo). The action map (PolicyController.act:
    ActionMap.direct's q* = home + scale a with the spec's gains, times the env's randomised
    gain scales) in numpy over the batch; then every env's physics in one ServoBatch call
    (envs/servo_batch.py: the compiled core, or Simulator.step_servo env by env), which also
    reads the new states back as rows; then what the step leaves for finish_steps (the yaw rate,
    the heading's change over the step divided by its time, i.e. its average; the torques, sampled
    at its end; feet air time; the NaN check) over the batch again, from those rows, which it returns."""
    e0 = envs[0]
    amap = e0.controller.map
    q_des = amap.position_targets(actions)
    kp = amap.kp * np.array([e.dr_sample.kp_scale for e in envs])
    kd = amap.kd * np.array([e.dr_sample.kd_scale for e in envs])
    n_steps = e0.n_sub * e0.n_control
    goal = e0.config.task == "goal"
    for k, e in enumerate(envs):
        ctl, state = e.controller, e.state
        ctl.take_action(actions[k])
        e._start_xy, e._start_yaw = state.base_pos[:2].copy(), state.yaw
        if e.t_next_push is not None:
            e._maybe_push(e.sim.t)
        if goal:
            e._reference_command()          # keeps the goal-directed command the reward compares with
        # the policy's phase clock: the tick PolicyController.act would advance, then the rest
        ctl.advance_phase(1)
        ctl.advance_phase(e.n_control - 1)
    # every env's physics (envs/servo_batch.py), falls checked once per policy step: the episode
    # can only end here anyway, and a tilt past 57 degrees or a drop below fall height does not
    # come and go within 20 ms (the body-contact clock counts 20 ms steps of its 0.2 s)
    out = e0.servo_batch.step([e.sim for e in envs], q_des, kp, kd, n_steps)
    rows = _StateRows.of_servo(envs, out)
    start_yaw = np.array([e._start_yaw for e in envs])
    yaw_rate = ((rows.yaw - start_yaw + np.pi) % (2 * np.pi) - np.pi) / (n_steps * e0.sim.dt)
    air_time = np.where(rows.contact, 0.0, _rows([e.air_time for e in envs]) + e0.config.policy_dt)
    finite = rows.finite()
    for k, e in enumerate(envs):
        e._ticks, e._yaw_rate_mean, e._tau_mean = e.n_control, yaw_rate[k], e.sim.last_tau
        e.air_time = air_time[k]
        if not finite[k]:
            e.fault = f"t={e.sim.t:.3f} s: the simulated state became NaN"
    return rows


def finish_steps(envs: list[LocomotionEnv], actions: np.ndarray, rows: _StateRows | None = None):
    """Everything of a policy step after its physics (`advance`) for envs of one config: the mean
    velocity, the reward, the task's bookkeeping and the next observation, in numpy over the
    batch. `rows`: the new states as `advance` gathered them, if it did. Returns (obs, rewards,
    terminated, truncated, out): obs a dict of (K, dim) arrays, out the per-env info as arrays
    (`_one_info` makes one env's dict)."""
    e0 = envs[0]
    c = e0.config
    for e in envs:
        e.steps += 1
        e.push_vel *= 0.5    # the critic sees a kick for a few policy steps
    fell = np.array([e.sim.fell() is not None for e in envs])
    faults = [e.fault for e in envs]
    faulted = np.array([f is not None for f in faults])
    rows = rows or _StateRows.of(envs)
    lin, dq, rot, yaw = rows.lin, rows.dq, rows.rot, rows.yaw

    # heading-frame (vx, vy) averaged over the policy step (displacement / time) and the world yaw
    # rate averaged over its control ticks: the 20 ms samples of docs/metrics.md's velocity_rmse. (Not
    # the Euler yaw's derivative: with the trot's roll and pitch rocking it differs.)
    ticks = _rows([max(e._ticks, 1) for e in envs])
    start_yaw = _rows([e._start_yaw for e in envs])
    dyaw = (yaw - start_yaw + np.pi) % (2 * np.pi) - np.pi
    d = (rows.pos[:, :2] - _rows([e._start_xy for e in envs])) / (ticks * e0.control_dt)[:, None]
    yaw_rate = _rows([e._yaw_rate_mean for e in envs])
    # (dx, dy, yaw rate) turned to the step's mid heading: the third entry passes through
    vel = to_heading_frame(start_yaw + 0.5 * dyaw, np.concatenate([d, yaw_rate[:, None]], axis=1))

    feet = rows.feet
    feet_vel = (feet - np.array([e.prev_feet for e in envs])) / c.policy_dt
    for k, e in enumerate(envs):
        e.feet_vel, e.prev_feet = feet_vel[k], feet[k]

    if e0.biped:
        ids = e0.robot.foot_site_ids
        rots = np.array([e.sim.data.site_xmat[ids] for e in envs]).reshape(len(envs), -1, 3, 3)
        feet_yaw = np.arctan2(rots[..., 1, 0], rots[..., 0, 0]) - yaw[:, None]
        feet_yaw = (feet_yaw + np.pi) % (2 * np.pi) - np.pi
        feet_roll = np.arctan2(rots[..., 2, 1], rots[..., 2, 2])
        between = feet[:, 0] - feet[:, 1]
        feet_distance = np.abs(-np.sin(yaw) * between[:, 0] + np.cos(yaw) * between[:, 1])
        feet_distance_ref = 0.8 * abs(float(e0._nominal_foot_y[0] - e0._nominal_foot_y[1]))
    else:
        feet_yaw = feet_roll = np.zeros((len(envs), e0.nf))
        feet_distance, feet_distance_ref = np.zeros(len(envs)), 0.0
    if c.mode == "residual" and hasattr(e0.controller.reference, "scheduler"):
        swing = ~np.array([e.controller.reference.scheduler.contact() for e in envs], dtype=bool)
    elif e0._clock_swing_start is not None and e0.nf:
        # the policy's phase clock: foot i swings while (phase - swing_start_i) mod 1 < 1 - duty,
        # and no foot while the command is to stand still
        phase = _rows([e.controller.phase for e in envs])
        swing = ((phase[:, None] - e0._clock_swing_start) % 1.0) < 1.0 - e0._clock_gait.duty
        moving = np.array([np.any(e.command_vec != 0.0) for e in envs]) if c.task == "velocity" \
            else np.ones(len(envs), dtype=bool)
        swing &= moving[:, None]
    else:
        swing = np.zeros((len(envs), e0.nf), dtype=bool)
    goal_dist, goal_progress, reached = None, 0.0, np.zeros(len(envs), dtype=bool)
    if c.task == "goal":
        goal_dist = _rows([np.linalg.norm(e.goal - e.state.base_pos[:2]) for e in envs])
        goal_progress = _rows([e.goal_dist_prev for e in envs]) - goal_dist
        for k, e in enumerate(envs):
            e.goal_dist_prev = float(goal_dist[k])
        reached = goal_dist < c.goal_radius
    cmd = _rows([e.command_vec_ref if c.task == "goal" else e.command_vec for e in envs])
    info = StepInfo(
        vel=vel, cmd=cmd, lin_vel_z=lin[:, 2], ang_vel_xy=rows.ang[:, :2], gravity_xy=-rot[:, 2, :2],
        rotation=rot, height=rows.height,
        height_target=e0.spec_.nominal_base_height, tau=_rows([e._tau_mean for e in envs]),
        tau_max=e0.tau_max, dq=dq, ddq=(dq - _rows([e.prev_dq for e in envs])) / c.policy_dt,
        base_acc=(lin - _rows([e.prev_lin_vel for e in envs])) / c.policy_dt, action=actions,
        last_action=_rows([e.controller.last_action for e in envs]), q=rows.q, q_low=e0.q_low, q_high=e0.q_high,
        collisions=rows.bad, contact=rows.contact, swing_planned=swing,
        feet_vel=feet_vel, feet_yaw_err=feet_yaw, feet_roll=feet_roll, feet_distance=feet_distance,
        feet_distance_ref=feet_distance_ref, fell=fell | faulted, dt=c.policy_dt, goal_dist=goal_dist,
        goal_progress=goal_progress, goal_reached=reached, sigma=e0.tracking_sigma)
    rewards, terms = compute_reward(e0.weights, info, **e0.reward_shaping)

    terminated = fell | faulted
    truncated = np.zeros(len(envs), dtype=bool)
    for k, e in enumerate(envs):
        e.prev_dq, e.prev_lin_vel = dq[k], lin[k]
        if c.task == "goal" and reached[k]:
            e._sample_goal(e.np_random)
        elif c.task == "velocity" and c.command is None and e.steps * c.policy_dt >= e.t_resample:
            e._sample_command(e.np_random)
        truncated[k] = e.steps >= e.max_steps and not terminated[k]
        e.episode_return += float(rewards[k])
    obs = observe(envs, rows)
    # the critic holds the clean actor group, and the actor adds finite noise to it: one sum per
    # env (NaN and inf propagate through it) tells both
    bad = ~np.isfinite(obs["critic"].sum(axis=-1))
    for k in np.flatnonzero(bad):
        for v in obs.values():
            v[k] = np.nan_to_num(v[k], nan=0.0, posinf=0.0, neginf=0.0)
        terminated[k] = True
        faults[k] = faults[k] or "non-finite observation"
    return obs, np.asarray(rewards, dtype=float), terminated, truncated, \
        {"vel": vel, "command": cmd, "reward_terms": terms, "fell": fell, "fault": faults}


def observe(envs: list[LocomotionEnv], rows: _StateRows | None = None) -> dict:
    """The observation groups of envs of one config, as (K, dim) float32 arrays: the actor's
    (control/observation.py, plus noise) and the critic's (the clean actor group, privileged terms).
    `rows`: the envs' states as finish_steps gathered them (else gathered here)."""
    e0 = envs[0]
    rows = rows or _StateRows.of(envs)
    yaw, lin = rows.yaw, rows.lin
    clean = actor_features(-rows.rot[:, 2, :], rows.gyro, rows.ang, _rows([e._command_obs() for e in envs]),
                           _rows([e._phase() for e in envs]), (rows.q - e0.home)[:, e0.obs_joint_idx],
                           rows.dq[:, e0.obs_joint_idx],
                           _rows([e.controller.action for e in envs]), yaw if e0.actor_base_velocity else None, lin)
    noise = np.array([e.np_random.standard_normal(clean.shape[1]) for e in envs]).astype(np.float32)
    noisy = clean + e0._noise * noise
    priv = [rows.acc, to_heading_frame(yaw, lin), rows.height[:, None], _rows([e.push_vel for e in envs]),
            _rows([e.air_time for e in envs]), rows.contact.astype(float), _rows([e.feet_vel.ravel() for e in envs])]
    if e0.config.mode == "residual":
        refs = [e.controller.last_reference for e in envs]
        priv.append(_rows([np.zeros(e0.n) if r is None else r.q_des - e0.home for r in refs]))
        priv.append(_rows([np.zeros(e0.n) if r is None else r.tau_ff / e0.tau_max for r in refs]))
    critic = np.concatenate([clean, np.concatenate(priv, axis=-1).astype(np.float32)], axis=-1)
    return {"actor": noisy.astype(np.float32), "critic": critic}


def _one_info(out: dict, k: int) -> dict:
    """Env k's info dict from finish_steps' arrays (what LocomotionEnv.step returns)."""
    info = {"vel": out["vel"][k], "command": out["command"][k].copy(),
            "reward_terms": {name: float(v[k]) for name, v in out["reward_terms"].items()},
            "fell": bool(out["fell"][k])}
    if out["fault"][k] is not None:
        info["fault"] = out["fault"][k]
    return info
