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

Faults: a ControllerFault or a NaN state ends the episode (terminated, info["fault"]); a fall
(METRICS.md) ends it with info["fell"] = True.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import gymnasium as gym
import numpy as np

from stridelab.control import ControllerFault, make_reference_controller
from stridelab.control.observation import actor_names, actor_observation, controller_phase
from stridelab.control.policy import ActionConfig, PolicyController, ResidualController
from stridelab.models import Command, JointCommand, UserError, load_robot

from .randomization import DomainRandomization, Perturbation, restore_nominal
from .rewards import REWARD_SETS, StepInfo, check_weights, compute_reward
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
    task: str = "velocity"
    gait: str | None = None                 # None: trot (quadrupeds), walk (bipeds)
    policy_dt: float = 0.02
    control_dt: float = 0.002               # direct mode; residual uses the reference's own rate
    physics_dt: float | None = None         # None: the robot's MJCF step
    episode_s: float = 10.0
    command: tuple[float, float, float] | None = None   # fixed (vx, vy, yaw_rate); None: resampled
    vx_range: tuple[float, float] | None = None         # None: +-the spec's limit (quadrupeds: its nominal)
    vy_range: tuple[float, float] | None = None
    yaw_rate_range: tuple[float, float] | None = None
    resample_s: float = 4.0
    still_share: float = 0.1                # share of resampled commands that are "stand still"
    goal_distance: float = 2.0
    goal_radius: float = 0.15
    terrain: str = "flat"
    perturbation: dict = field(default_factory=dict)     # envs/randomization.py Perturbation fields
    randomization: dict = field(default_factory=dict)    # DomainRandomization fields or {"preset": "thesis"}
    obs_noise: dict = field(default_factory=lambda: {"gravity": 0.02, "gyro": 0.05, "q": 0.01, "dq": 0.2,
                                                     "base_vel": 0.05})   # std per actor group
    init_joint_noise: float = 0.0
    actor_base_velocity: bool | None = None  # None: quadrupeds yes (motion capture / the Ji-Dog state), bipeds no
    reward_set: str | None = None           # None: t1_thesis (T1), jidog_proposal (Ji-Dog), velocity_tracking
    reward_weights: dict = field(default_factory=dict)   # overrides on top of the set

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
        self.sim = Simulator(self.robot, terrain=c.terrain, dt=c.physics_dt)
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
        action = ActionConfig(mode=c.mode, kind=c.action_kind, scale=c.action_scale)
        if c.action_reference_scales is not None:
            action.reference_scales = tuple(c.action_reference_scales)
        self.action_config = action.resolved()

        if c.mode == "residual":
            reference = make_reference_controller(self.robot, self.gait_name, terrain=self.sim.terrain)
            self.controller = ResidualController(reference, self.action_config)
        else:
            from stridelab.mpc import make_gait
            self.controller = PolicyController(self.robot, self.action_config, control_dt=c.control_dt,
                                               phase_period=make_gait(self.gait_name, spec).period)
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
        self.home = np.asarray(spec.home, dtype=float)
        self.q_low, self.q_high = self._joint_ranges()
        self.tau_max = np.asarray(spec.effort, dtype=float)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.act_dim,), dtype=np.float32)
        self.actor_base_velocity = (not self.biped) if c.actor_base_velocity is None else bool(c.actor_base_velocity)
        names = self.obs_names = {"actor": actor_names(spec.joint_names, self.act_dim, self.actor_base_velocity),
                                  "critic": [], "action": self._action_names()}
        names["critic"] = names["actor"] + self._privileged_names()
        self.observation_space = gym.spaces.Dict({
            "actor": gym.spaces.Box(-np.inf, np.inf, (len(names["actor"]),), dtype=np.float32),
            "critic": gym.spaces.Box(-np.inf, np.inf, (len(names["critic"]),), dtype=np.float32),
        })
        self._noise = self._noise_vector()
        self._renderer = None
        self._nominal_foot_y = self._feet_pos()[:, 1].copy()
        # a direct position policy holds one PD command per policy step: MuJoCo runs the law itself
        self.fast_physics = c.mode == "direct" and self.action_config.kind == "position"
        # called every control tick as f(env, command): how studies/ measure METRICS.md numbers
        self.tick_callback = None

    # --- config helpers ----------------------------------------------------------------------
    def _default_reward_set(self) -> str:
        if self.biped:
            return "t1_thesis"
        if self.spec_.name.startswith("jidog"):
            return "jidog_proposal"
        return "velocity_tracking"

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
        n = self.n
        slices = {"gravity": slice(0, 3), "gyro": slice(3, 6), "q": slice(11, 11 + n), "dq": slice(11 + n, 11 + 2 * n),
                  "base_vel": slice(len(noise) - 3, len(noise))}
        for k, v in cfg.items():
            if k == "base_vel" and not self.actor_base_velocity:
                continue            # this robot's actor has no base velocity to make noisy
            if k not in slices:
                raise UserError(f"obs_noise key {k!r} unknown; use {', '.join(slices)}")
            noise[slices[k]] = v
        return noise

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
        return self._observe(), {"command": self.command_vec.copy()}

    def step(self, action):
        c, sim = self.config, self.sim
        a = np.clip(np.asarray(action, dtype=float).reshape(self.act_dim), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise ValueError("the action contains NaN or inf")
        self.controller.set_action(a)
        start_xy, start_yaw = self.state.base_pos[:2].copy(), self.state.yaw
        tau_sum = np.zeros(self.n)
        contact_any = np.zeros(self.nf, dtype=bool)
        ticks = 0
        yaw_rate_sum = 0.0
        if self.fast_physics and self.tick_callback is None:
            # direct position policy: one held PD command, the law inside MuJoCo (Simulator.step_servo)
            self._maybe_push(sim.t)
            jc = self.controller.act(self.state, self._reference_command())
            ctl = self.controller          # act() advanced the phase clock by one tick; the step is n
            ctl.phase = (ctl.phase + (self.n_control - 1) * self.control_dt / ctl.phase_period) % 1.0
            kp, kd = jc.kp * self.dr_sample.kp_scale, jc.kd * self.dr_sample.kd_scale
            # falls checked once per policy step: the episode can only end here anyway, and a
            # tilt past 57 degrees or a drop below fall height does not come and go within 20 ms
            # (the body-contact clock counts 20 ms steps of its 0.2 s)
            n_steps = self.n_sub * self.n_control
            sim.step_servo(jc.q_des, kp, kd, n_steps, check_every=n_steps)
            self.state = state = sim.state()
            ticks = self.n_control
            yaw_rate_sum = ticks * float((state.rotation @ state.base_ang_vel)[2])
            tau_sum = sim.last_tau * ticks
            contact_any = state.foot_contact.copy()
            self.air_time = np.where(state.foot_contact, 0.0, self.air_time + c.policy_dt)
            if not state.is_finite():
                self.fault = f"t={sim.t:.3f} s: the simulated state became NaN"
        else:
            goal = c.task == "goal"           # a velocity task's command is held for the policy step
            command = None if goal else self._reference_command()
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
                contact_any |= state.foot_contact
                self.air_time = np.where(state.foot_contact, 0.0, self.air_time + self.control_dt)
                if self.tick_callback is not None:
                    self.tick_callback(self, command)
                if sim.fell() is not None:
                    break
        vel = self._mean_velocity(start_xy, start_yaw, max(ticks, 1) * self.control_dt, yaw_rate_sum / max(ticks, 1))
        self.steps += 1
        self.push_vel *= 0.5    # the critic sees a kick for a few policy steps
        state = self.state
        fell = sim.fell() is not None
        faulted = self.fault is not None
        feet = self._feet_pos()
        self.feet_vel = (feet - self.prev_feet) / c.policy_dt
        self.prev_feet = feet
        info = self._step_info(a, vel, tau_sum / max(ticks, 1), fell or faulted, contact_any)
        reward, terms = compute_reward(self.weights, info)
        self.prev_dq = state.dq.copy()
        self.prev_lin_vel = state.base_lin_vel.copy()
        if c.task == "goal" and info.goal_reached:
            self._sample_goal(self.np_random)
        elif c.task == "velocity" and c.command is None and self.steps * c.policy_dt >= self.t_resample:
            self._sample_command(self.np_random)
        terminated = bool(fell or faulted)
        truncated = bool(self.steps >= self.max_steps and not terminated)
        self.episode_return += reward
        out = {"vel": vel, "command": info.cmd.copy(), "reward_terms": terms, "fell": fell}
        if faulted:
            out["fault"] = self.fault
        obs = self._observe()
        # the critic holds the clean actor group, and the actor adds finite noise to it: one sum
        # (NaN and inf propagate through it) tells both
        if not math.isfinite(float(obs["critic"].sum())):
            obs = {k: np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0) for k, v in obs.items()}
            terminated = True
            out.setdefault("fault", "non-finite observation")
        return obs, float(reward), terminated, truncated, out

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

    def _mean_velocity(self, start_xy, start_yaw, duration: float, yaw_rate: float) -> np.ndarray:
        """Heading-frame (vx, vy) averaged over the policy step (displacement / time) and the world
        yaw rate averaged over its control ticks: the 20 ms samples of METRICS.md's velocity_rmse.
        (Not the Euler yaw's derivative: with the trot's roll and pitch rocking it differs.)"""
        state = self.state
        dyaw = (state.yaw - start_yaw + np.pi) % (2 * np.pi) - np.pi
        mid = start_yaw + 0.5 * dyaw
        d = (state.base_pos[:2] - start_xy) / duration
        c, s = np.cos(mid), np.sin(mid)
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], yaw_rate])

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

    def _observe(self) -> dict:
        state = self.state
        clean = actor_observation(state, self.home, self._command_obs(), self._phase(), self.controller.action,
                                  self.actor_base_velocity)
        noisy = clean + self._noise * self.np_random.standard_normal(len(clean)).astype(np.float32)
        c, s = np.cos(state.yaw), np.sin(state.yaw)
        v = state.base_lin_vel
        priv = [state.imu_acc, (c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]), (self.sim.base_height(),),
                self.push_vel, self.air_time, state.foot_contact.astype(float), self.feet_vel.ravel()]
        if self.config.mode == "residual":
            ref = self.controller.last_reference
            if ref is None:
                priv += [np.zeros(self.n), np.zeros(self.n)]
            else:
                priv += [ref.q_des - self.home, ref.tau_ff / self.tau_max]
        critic = np.concatenate([clean, np.concatenate([np.ravel(p) for p in priv]).astype(np.float32)])
        return {"actor": noisy.astype(np.float32), "critic": critic.astype(np.float32)}

    def _step_info(self, a, vel, tau_mean, fell, contact_any) -> StepInfo:
        state, c, sim = self.state, self.config, self.sim
        gb = state.gravity_body
        ddq = (state.dq - self.prev_dq) / c.policy_dt
        base_acc = (state.base_lin_vel - self.prev_lin_vel) / c.policy_dt
        ids = self.robot.foot_site_ids
        if self.biped:
            rots = sim.data.site_xmat[ids].reshape(-1, 3, 3)
            feet_yaw = np.arctan2(rots[:, 1, 0], rots[:, 0, 0]) - state.yaw
            feet_yaw = (feet_yaw + np.pi) % (2 * np.pi) - np.pi
            feet_roll = np.arctan2(rots[:, 2, 1], rots[:, 2, 2])
            d = self.prev_feet[0] - self.prev_feet[1]
            cy, sy = np.cos(state.yaw), np.sin(state.yaw)
            feet_distance = abs(-sy * d[0] + cy * d[1])
            feet_distance_ref = 0.8 * abs(float(self._nominal_foot_y[0] - self._nominal_foot_y[1]))
        else:
            feet_yaw = feet_roll = np.zeros(self.nf)
            feet_distance = feet_distance_ref = 0.0
        if c.mode == "residual":
            swing = ~self.controller.reference.scheduler.contact() if hasattr(self.controller.reference, "scheduler") \
                else np.zeros(self.nf, dtype=bool)
        else:
            swing = np.zeros(self.nf, dtype=bool)
        goal_dist, goal_progress, reached = None, 0.0, False
        if c.task == "goal":
            goal_dist = float(np.linalg.norm(self.goal - state.base_pos[:2]))
            goal_progress = self.goal_dist_prev - goal_dist
            self.goal_dist_prev = goal_dist
            reached = goal_dist < c.goal_radius
        cmd = self.command_vec_ref if c.task == "goal" else self.command_vec
        return StepInfo(
            vel=vel, cmd=np.asarray(cmd, dtype=float), lin_vel_z=float(state.base_lin_vel[2]),
            ang_vel_xy=state.base_ang_vel[:2], gravity_xy=gb[:2], rpy=state.rpy, height=sim.base_height(),
            height_target=self.spec_.nominal_base_height, tau=tau_mean, tau_max=self.tau_max, dq=state.dq,
            ddq=ddq, base_acc=base_acc, action=a, last_action=self.controller.last_action, q=state.q,
            q_low=self.q_low, q_high=self.q_high, collisions=sim.bad_contact_count(),
            contact=state.foot_contact, swing_planned=swing, feet_vel=self.feet_vel, feet_yaw_err=feet_yaw,
            feet_roll=feet_roll, feet_distance=feet_distance, feet_distance_ref=feet_distance_ref, fell=fell,
            dt=c.policy_dt, goal_dist=goal_dist, goal_progress=goal_progress, goal_reached=reached)

