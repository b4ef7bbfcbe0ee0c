"""JointGaitController: a phase-based joint-space gait for robots with one joint per leg.

A leg with a single fore-aft joint cannot place its foot in 2-D: it can only swing the foot along
an arc, so neither footholds nor ground forces can be steered the way the MPC + WBC stack does.
What it can do is oscillate, and this controller makes the oscillation walk. Each leg follows

    q_i(t) = home_i + s_i a_i A_i(t) w(phase + offset_i)

- w(u) is the stroke waveform, -1 (foot forward) -> +1 (foot back) -> -1 over one cycle. The
  default `skewed_cosine` spends `stroke_share` of the cycle on the backward stroke (a half cosine)
  and the rest on a faster return (another half cosine): smooth, zero velocity at both ends, and
  its time derivative is analytic, so dq_des is exact. `sine` is the plain baseline sine.
- s_i = +-1 makes w = +1 mean "foot behind the hip" for that joint: found from the home pose by
  moving the joint and watching the foot, so no joint axis is assumed.
- a_i is the amplitude: `amplitude_share` of the joint's room from home to its nearer MJCF limit
  (or `amplitude` rad), and the target is clipped to the MJCF limits in any case.
- offset_i: the named gait's phase offsets by foot role (trot: FL+HR and FR+HL half a cycle
  apart), plus `trailing_lead`: the legs at the back in the direction of travel run that share of
  a cycle ahead of the front legs (hind legs when walking forward, front legs when walking back).
- A_i in [-1, 1] is the leg's signed drive, rate limited (full swing in `ramp_s`): its sign is the
  walking direction of that leg's side, so vx < 0 plays the strokes backwards.

How it moves (a symmetric sine does not: by symmetry both pairs stay the same height and every
forward push is undone by an equal backward one): a leg at angle theta holds the hip L cos(theta)
high, so the pair nearer vertical carries the body and the more tilted pair is unloaded. The
backward stroke is the slow part of the cycle and passes through vertical while the other pair,
returning fast, is mostly at large angles: the returning feet slide forward nearly unloaded while
the loaded feet grip and carry the body forward. The trailing lead staggers each diagonal, so
the body rocks in pitch and the load moves to the pushing feet for most of the cycle as well.

Command mapping (u = vx / nominal vx, w = yaw_rate / nominal yaw rate, both clipped to +-1):
    frequency = frequency_hz * max(|u|, |w|)     (strides keep their length; speed ~ frequency)
    |u| >= |w|: both sides walk in the direction of u; the side on the inside of the turn gets
                drive 1 - yaw_gain |w| / |u| (a mild bias: a small cut steers, a large one stalls)
    |w| >  |u|: turning in place: the sides walk in opposite directions, vx is not followed
vx = 0 and yaw_rate = 0, or gait "stand", ramps every drive to 0: the home pose is held.
vy and body_height cannot be followed by such legs and are ignored.

Nothing here names a robot: joints, limits, gains, foot roles and the nominal speeds come from the
robot's MJCF and spec. Robots whose feet have more than one joint are refused (UserError).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from stridelab.models import Command, JointCommand, Robot, RobotState, UserError
from stridelab.mpc import foot_roles, make_gait

from .base import Controller, ControllerFault

WAVEFORMS = ("skewed_cosine", "sine")
# Gaits whose phase offsets this controller uses (the rest of mpc.gait's table is refused: with the
# trailing lead tuned for the diagonal pairs, pace and bound phases were measured to walk backwards).
SUPPORTED_GAITS = {"quadruped": ("trot", "stand"), "biped": ("walk", "step", "stand")}


@dataclass
class JointGaitConfig:
    control_dt: float = 0.002
    gait: str = "trot"                 # phase offsets by role from this gait (SUPPORTED_GAITS)
    frequency_hz: float = 1.5          # cycle rate at the nominal speed
    waveform: str = "skewed_cosine"    # or "sine" (the plain symmetric baseline)
    stroke_share: float = 0.65         # skewed_cosine: share of the cycle spent on the backward stroke
    amplitude_share: float = 0.95      # of the room from home to the nearer joint limit
    amplitude: float | None = None     # rad; overrides amplitude_share (still clipped to the limits)
    trailing_lead: float = 0.15        # cycles by which the trailing legs run ahead of the leading ones
    nominal_vx: float | None = None    # m/s for full drive; None: the gait's nominal_vx, else limits.max_vx
    nominal_yaw_rate: float | None = None  # rad/s for full turn drive; None: limits.max_yaw_rate
    yaw_gain: float = 0.2              # inner-side drive cut per unit of normalised yaw rate (walking)
    ramp_s: float = 0.5                # time for a drive to go from 0 to full
    kp_scale: float = 1.0              # on the spec's joint gains
    kd_scale: float = 1.0


def skewed_cosine(u: float, stroke_share: float) -> tuple[float, float]:
    """w(u) and dw/du: -1 -> +1 over [0, d) (half cosine), +1 -> -1 over [d, 1)."""
    u = u % 1.0
    d = stroke_share
    if u < d:
        x = np.pi * u / d
        return -np.cos(x), np.pi / d * np.sin(x)
    x = np.pi * (u - d) / (1.0 - d)
    return np.cos(x), -np.pi / (1.0 - d) * np.sin(x)


def sine(u: float) -> tuple[float, float]:
    x = 2.0 * np.pi * (u % 1.0)
    return np.sin(x), 2.0 * np.pi * np.cos(x)


class JointGaitController(Controller):
    def __init__(self, robot: Robot, gait: str | None = None, config: JointGaitConfig | None = None):
        """`gait` (as in ReferenceController) overrides `config.gait` when given."""
        self.robot = robot
        self.spec = spec = robot.spec
        cfg = config or JointGaitConfig()
        if gait is not None:
            cfg = replace(cfg, gait=gait)
        self.config = cfg
        self._check_config()
        self.control_dt = cfg.control_dt
        m = robot.mj_model
        names = spec.joint_names
        self.leg_joint = np.zeros(len(spec.feet), dtype=int)
        for i, foot in enumerate(spec.feet):
            if len(foot.joints) != 1:
                raise UserError(
                    f"robot '{spec.name}': foot '{foot.name}' has {len(foot.joints)} joints "
                    f"({', '.join(foot.joints)}); the joint gait needs exactly one joint per leg; "
                    "use the reference controller for this robot")
            self.leg_joint[i] = names.index(foot.joints[0])
        if sorted(self.leg_joint.tolist()) != list(range(spec.n_joints)):
            raise UserError(f"robot '{spec.name}': every joint must belong to exactly one foot for the joint gait")

        self.home = spec.home.copy()
        self.kp = spec.kp * cfg.kp_scale
        self.kd = spec.kd * cfg.kd_scale

        # joint limits from the MJCF (unlimited joints: no clipping)
        self.q_lo = np.full(spec.n_joints, -np.inf)
        self.q_hi = np.full(spec.n_joints, np.inf)
        for j, name in enumerate(names):
            jid = m.joint(name).id
            if m.jnt_limited[jid]:
                self.q_lo[j], self.q_hi[j] = m.jnt_range[jid]
        if np.any(self.home < self.q_lo) or np.any(self.home > self.q_hi):
            raise UserError(f"robot '{spec.name}': the home pose lies outside the MJCF joint limits")

        # amplitude per joint
        if cfg.amplitude is not None:
            self.amp = np.full(spec.n_joints, float(cfg.amplitude))
        else:
            room = np.minimum(self.q_hi - self.home, self.home - self.q_lo)
            if not np.all(np.isfinite(room)):
                raise UserError(f"robot '{spec.name}' has unlimited joints: give JointGaitConfig.amplitude (rad)")
            self.amp = cfg.amplitude_share * room

        # feet at home in the base frame -> roles, and the sign that moves each foot backward
        feet_home, dx_dq = self._home_feet_and_stroke_direction()
        self.roles = foot_roles(spec, feet_home)
        reach = np.abs(dx_dq)
        if np.any(reach < 1e-3):
            bad = [spec.feet[i].name for i in np.nonzero(reach < 1e-3)[0]]
            raise UserError(f"robot '{spec.name}': the joints of feet {bad} do not swing the foot fore-aft; "
                            "the joint gait needs fore-aft leg joints")
        self.stroke_sign = np.zeros(spec.n_joints)
        self.stroke_sign[self.leg_joint] = -np.sign(dx_dq)   # w = +1 puts the foot behind the hip
        self.is_left = np.array([feet_home[i, 1] > 0 for i in range(len(spec.feet))])
        # front / hind only means something for quadrupeds (a biped gets no trailing lead)
        self.is_hind = np.array([spec.kind == "quadruped" and feet_home[i, 0] < 0 for i in range(len(spec.feet))])
        self.has_lead = spec.kind == "quadruped"

        self.nominal_vx = self._nominal_vx()
        self.nominal_yaw_rate = cfg.nominal_yaw_rate or float(spec.limits.get("max_yaw_rate") or 0.0)
        self._gait_name = None
        self._base_offset = np.zeros(len(spec.feet))
        self._set_gait(cfg.gait)
        self.reset(None)

    # --- setup ---------------------------------------------------------------------------------
    def _check_config(self) -> None:
        cfg = self.config
        if cfg.waveform not in WAVEFORMS:
            raise UserError(f"joint gait: unknown waveform '{cfg.waveform}'; choose one of: {', '.join(WAVEFORMS)}")
        if not (0.05 <= cfg.stroke_share <= 0.95):
            raise UserError(f"joint gait: stroke_share {cfg.stroke_share} must be in [0.05, 0.95]")
        if cfg.frequency_hz <= 0 or cfg.ramp_s <= 0 or cfg.control_dt <= 0:
            raise UserError("joint gait: frequency_hz, ramp_s and control_dt must be > 0")
        if cfg.amplitude is None and not (0 < cfg.amplitude_share <= 1):
            raise UserError(f"joint gait: amplitude_share {cfg.amplitude_share} must be in (0, 1]")
        if cfg.amplitude is not None and cfg.amplitude <= 0:
            raise UserError(f"joint gait: amplitude {cfg.amplitude} rad must be > 0")
        if cfg.kp_scale < 0 or cfg.kd_scale < 0:
            raise UserError("joint gait: kp_scale and kd_scale must be >= 0")

    def _home_feet_and_stroke_direction(self) -> tuple[np.ndarray, np.ndarray]:
        """Feet in the base frame at home, and d(foot x in the base frame)/d(its joint) there."""
        robot = self.robot
        m = robot.mj_model
        d = mujoco.MjData(m)
        base = robot.base_body_id

        def feet(qpos):
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            R = d.xmat[base].reshape(3, 3)
            return (d.site_xpos[robot.foot_site_ids] - d.xpos[base]) @ R

        home = robot.home_qpos()
        p0 = feet(home)
        eps = 1e-4
        dx = np.zeros(len(self.spec.feet))
        for i, j in enumerate(self.leg_joint):
            qp, qm = home.copy(), home.copy()
            qp[robot.mj_qpos_adr[j]] += eps
            qm[robot.mj_qpos_adr[j]] -= eps
            dx[i] = (feet(qp)[i, 0] - feet(qm)[i, 0]) / (2 * eps)
        return p0, dx

    def _nominal_vx(self) -> float:
        cfg, spec = self.config, self.spec
        if cfg.nominal_vx is not None:
            if cfg.nominal_vx <= 0:
                raise UserError(f"joint gait: nominal_vx {cfg.nominal_vx} must be > 0")
            return float(cfg.nominal_vx)
        gait_vx = make_gait(cfg.gait, spec).nominal_vx if cfg.gait in SUPPORTED_GAITS[spec.kind] else 0.0
        value = gait_vx if gait_vx > 0 else float(spec.limits.get("max_vx") or 0.0)
        if value <= 0:
            raise UserError(f"robot '{spec.name}': no nominal speed for the joint gait; set "
                            f"[gaits.{cfg.gait}] nominal_vx or [limits] max_vx in its spec, "
                            "or JointGaitConfig.nominal_vx")
        return value

    def _set_gait(self, name: str) -> None:
        if name == self._gait_name:
            return
        supported = SUPPORTED_GAITS[self.spec.kind]
        if name not in supported:
            raise UserError(f"the joint gait cannot walk gait '{name}'; choose one of: {', '.join(supported)}")
        gait = make_gait(name, self.spec)
        self._gait_name = name
        self._standing = gait.duty >= 1.0
        if not self._standing:
            self._base_offset = np.array([gait.swing_start[r] for r in self.roles])

    # --- Controller interface ------------------------------------------------------------------
    def reset(self, state: RobotState | None) -> None:
        self.phase = 0.0
        self.drive = np.zeros(len(self.spec.feet))    # A_i, signed, per foot
        self.frequency = 0.0
        self.ticks = 0

    def targets(self, command: Command) -> tuple[np.ndarray, np.ndarray]:
        """Advance one control tick and return (q_des, dq_des) for `command`."""
        cfg = self.config
        dt = self.control_dt
        if command.gait is not None:
            self._set_gait(command.gait)
        u = float(np.clip(command.vx / self.nominal_vx, -1.0, 1.0))
        w = float(np.clip(command.yaw_rate / self.nominal_yaw_rate, -1.0, 1.0)) if self.nominal_yaw_rate > 0 else 0.0
        activity = max(abs(u), abs(w))
        if self._standing or activity < 1e-6:
            target = np.zeros(len(self.spec.feet))
            freq = 0.0
        else:
            if abs(w) > abs(u):
                # turning dominates: the sides walk in opposite directions (turn in place)
                left, right = -np.sign(w), np.sign(w)
            else:
                # walking dominates: full drive outside the turn, less inside
                inner = 1.0 - cfg.yaw_gain * abs(w) / abs(u)
                left = np.sign(u) * (inner if u * w > 0 else 1.0)
                right = np.sign(u) * (inner if u * w < 0 else 1.0)
            target = np.where(self.is_left, left, right)
            freq = cfg.frequency_hz * activity
        step = dt / cfg.ramp_s
        new_drive = self.drive + np.clip(target - self.drive, -step, step)
        drive_rate = (new_drive - self.drive) / dt
        self.drive = new_drive
        if np.all(self.drive == 0.0):
            freq = 0.0
        self.frequency = freq
        self.phase = (self.phase + freq * dt) % 1.0
        self.ticks += 1

        q_des = self.home.copy()
        dq_des = np.zeros(self.spec.n_joints)
        for i, j in enumerate(self.leg_joint):
            a_i = self.drive[i]
            if a_i == 0.0 and drive_rate[i] == 0.0:
                continue
            trailing = self.has_lead and (self.is_hind[i] if a_i >= 0 else not self.is_hind[i])
            u_i = self.phase + self._base_offset[i] + (cfg.trailing_lead if trailing else 0.0)
            if cfg.waveform == "sine":
                wv, dwv = sine(u_i)
            else:
                wv, dwv = skewed_cosine(u_i, cfg.stroke_share)
            k = self.stroke_sign[j] * self.amp[j]
            q_des[j] += k * a_i * wv
            dq_des[j] = k * (drive_rate[i] * wv + a_i * dwv * freq)
        clipped = (q_des < self.q_lo) | (q_des > self.q_hi)
        q_des = np.clip(q_des, self.q_lo, self.q_hi)
        dq_des[clipped] = 0.0
        return q_des, dq_des

    def act(self, state: RobotState, command: Command) -> JointCommand:
        if not state.is_finite():
            raise ControllerFault(f"t={state.t:.3f} s: the robot state contains NaN or inf; stopping")
        q_des, dq_des = self.targets(command)
        return JointCommand(q_des, dq_des, np.zeros(self.spec.n_joints), self.kp.copy(), self.kd.copy())

    def stats(self) -> dict:
        return {"mpc_solve_ms_median": None, "mpc_solve_ms_p99": None,
                "wbc_solve_ms_median": None, "wbc_solve_ms_p99": None, "qp_failures": 0}
