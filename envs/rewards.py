"""Reward terms: small named functions of one `StepInfo`, weighted by config (MuJoCo Playground style).

    total, terms = compute_reward(weights, info)      # weights: {"tracking_vx": 1.0, ...}

Each term returns an unweighted value per policy step, for one env or, with every StepInfo array
given a leading env axis, for a batch of envs (numpy over the last axes); `terms` holds
weight * value per name, so the training log can show which term drives the return. Three ready sets (`REWARD_SETS`):
- "t1_thesis": the seed thesis's table A.2 for the T1 (weights as published);
- "jidog_proposal": the Ji-Dog proposal's list (goal, progress, mass-centre height, velocity,
  stability, energy, fall, contact pattern; its k1..k6 are unpublished, chosen here);
- "velocity_tracking": LittleDog's velocity-tracking set (tracking kernels + small regularisers);
- "locomotion": the default for learning from scratch (direct mode on the quadrupeds but Ji-Dog),
  in the legged_gym manner: bounded tracking kernels whose widths come from the robot's command
  limits, feet contacts that follow the phase clock, the usual regularisers.

A set may also say how the weighted sum is shaped (`REWARD_SHAPING`): `per_second` multiplies
every weight by the policy step (so a weight is per second of control and every robot and rate
sits in the same range) and `clip_min` clips the total from below. "locomotion" clips at 0: with
no step worth less than nothing, ending an episode early never pays, so a learner cannot find the
fall that a negative step total makes the best policy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stridelab.models.types import rotmat_to_rpy

TRACKING_SIGMA = 0.25     # exp(-err^2 / sigma), as legged_gym's tracking_sigma (m/s)^2
# "locomotion": the kernels' width per axis, a share of the spec's command limit: at 0.25, LittleDog
# (max_vx 0.5 m/s) standing still under a 0.1 m/s command earns exp(-0.1^2 / 0.125^2) = 0.53 of the
# vx kernel, under 0.3 m/s 0.003; legged_gym's fixed 0.25 (m/s)^2 would pay 0.96 and 0.70
SIGMA_SHARE = 0.25


def tracking_sigma(max_vx: float, max_vy: float, max_yaw_rate: float, share: float = SIGMA_SHARE) -> np.ndarray:
    """Per-axis kernel widths (sigma in exp(-err^2 / sigma)) from a robot's command limits; an
    axis without a limit gets the vx one's."""
    limits = np.array([max_vx, max_vy or max_vx, max_yaw_rate or max_vx], dtype=float)
    return (share * limits) ** 2


@dataclass
class StepInfo:
    """What the reward terms read, filled once per policy step by the environment: the shapes
    below for one env, each with a leading env axis for a batch (scalars become arrays)."""

    vel: np.ndarray            # heading-frame (vx, vy, yaw_rate)
    cmd: np.ndarray            # commanded (vx, vy, yaw_rate)
    lin_vel_z: float
    ang_vel_xy: np.ndarray
    gravity_xy: np.ndarray     # body-frame gravity direction, x and y
    rotation: np.ndarray       # base rotation, world <- body (3 x 3)
    height: float
    height_target: float
    tau: np.ndarray
    tau_max: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    base_acc: np.ndarray       # finite-difference base linear acceleration (world)
    action: np.ndarray
    last_action: np.ndarray
    q: np.ndarray
    q_low: np.ndarray
    q_high: np.ndarray
    collisions: int            # non-foot robot geoms touching the ground
    contact: np.ndarray        # per foot
    swing_planned: np.ndarray  # per foot: the gait says "swing" (the reference's scheduler, or the
                               # policy's phase clock; never while the command is to stand still)
    feet_vel: np.ndarray       # per foot world velocity (k x 3)
    feet_yaw_err: np.ndarray   # per foot yaw relative to the base (flat feet; zeros otherwise)
    feet_roll: np.ndarray
    feet_distance: float       # lateral distance between the two feet (bipeds)
    feet_distance_ref: float
    fell: bool
    dt: float
    goal_dist: float | None = None          # goal task: distance to the goal (m)
    goal_progress: float = 0.0              # goal task: distance gained this step (m)
    goal_reached: bool = False
    sigma: np.ndarray | None = None         # per-axis tracking widths (tracking_sigma); None: TRACKING_SIGMA

    @property
    def rpy(self) -> np.ndarray:
        """Base roll, pitch, yaw: computed only for the terms that ask (one set of the three does)."""
        return rotmat_to_rpy(self.rotation)


def _sq(a: np.ndarray) -> np.ndarray:
    """a . a over the last axis (one env's vector, or each row of a batch)."""
    return np.einsum("...i,...i->...", a, a)


def survival(i: StepInfo):
    return np.where(i.fell, 0.0, 1.0)


def tracking_vx(i: StepInfo):
    return np.exp(-(i.cmd[..., 0] - i.vel[..., 0]) ** 2 / TRACKING_SIGMA)


def tracking_vy(i: StepInfo):
    return np.exp(-(i.cmd[..., 1] - i.vel[..., 1]) ** 2 / TRACKING_SIGMA)


def tracking_yaw(i: StepInfo):
    return np.exp(-(i.cmd[..., 2] - i.vel[..., 2]) ** 2 / TRACKING_SIGMA)


def _sigma(i: StepInfo) -> np.ndarray:
    return np.full(3, TRACKING_SIGMA) if i.sigma is None else np.asarray(i.sigma)


def tracking_lin_vel(i: StepInfo):
    """exp(-(ex^2 / sx + ey^2 / sy)): one kernel over vx and vy, each axis at its own width, so a
    policy that stands still under a forward command earns nothing for the vy it does not make."""
    s, e = _sigma(i), i.cmd[..., :2] - i.vel[..., :2]
    return np.exp(-(e[..., 0] ** 2 / s[0] + e[..., 1] ** 2 / s[1]))


def tracking_ang_vel(i: StepInfo):
    return np.exp(-(i.cmd[..., 2] - i.vel[..., 2]) ** 2 / _sigma(i)[2])


def tracking_error_sq(i: StepInfo):
    """Squared velocity-tracking error (the quantity velocity_rmse averages): a dense penalty,
    capped at 1 (m/s)^2 so the flailing of a fall does not swamp the critic."""
    return np.minimum(_sq(i.cmd - i.vel), 1.0)


def base_height(i: StepInfo):
    return (np.asarray(i.height) - i.height_target) ** 2


def orientation(i: StepInfo):
    return _sq(i.gravity_xy)


def torque(i: StepInfo):
    return _sq(i.tau)


def torque_tiredness(i: StepInfo):
    return _sq(i.tau / i.tau_max)


def power(i: StepInfo):
    return np.maximum(np.einsum("...i,...i->...", i.tau, i.dq), 0.0)


def lin_vel_z(i: StepInfo):
    return np.asarray(i.lin_vel_z) ** 2


def ang_vel_xy(i: StepInfo):
    return _sq(i.ang_vel_xy)


def joint_velocity(i: StepInfo):
    return _sq(i.dq)


def joint_acceleration(i: StepInfo):
    return _sq(i.ddq)


def base_acceleration(i: StepInfo):
    return _sq(i.base_acc)


def action_rate(i: StepInfo):
    return _sq(i.action - i.last_action)


def joint_position_limit(i: StepInfo):
    return (np.sum(i.q > i.q_high, axis=-1) + np.sum(i.q < i.q_low, axis=-1)).astype(float)


def collision(i: StepInfo):
    return np.asarray(i.collisions, dtype=float)


def feet_swing(i: StepInfo):
    """1 for each foot that is off the ground while the gait says it swings (table A.2)."""
    if i.contact.shape[-1] == 0:
        return np.zeros(i.contact.shape[:-1])
    return np.mean(i.swing_planned & ~i.contact, axis=-1)


def feet_phase(i: StepInfo):
    """Share of the feet whose contact is what the gait clock says (down in stance, up in swing);
    under a stand-still command every foot is planned down."""
    if i.contact.shape[-1] == 0:
        return np.zeros(i.contact.shape[:-1])
    return np.mean(i.swing_planned != i.contact, axis=-1)


def feet_slip(i: StepInfo):
    v = i.feet_vel * i.contact[..., None]         # the feet on the ground
    return np.sum(v * v, axis=(-2, -1))


def feet_yaw(i: StepInfo):
    return _sq(i.feet_yaw_err)


def feet_roll(i: StepInfo):
    return _sq(i.feet_roll)


def feet_distance(i: StepInfo):
    return np.maximum(i.feet_distance_ref - np.asarray(i.feet_distance), 0.0)


def energy(i: StepInfo):
    return np.sum(np.abs(i.tau * i.dq), axis=-1)


def stability(i: StepInfo, threshold: float = 0.25):
    """How far roll and pitch exceed the allowed range (rad), the proposal's stability penalty."""
    return np.maximum(np.abs(i.rpy[..., 0]) - threshold, 0.0) + np.maximum(np.abs(i.rpy[..., 1]) - threshold, 0.0)


def mass_centre(i: StepInfo):
    return np.exp(-np.abs(np.asarray(i.height) - i.height_target))


def velocity(i: StepInfo):
    return np.exp(-(np.abs(i.vel[..., 0] - i.cmd[..., 0]) + np.abs(i.vel[..., 1] - i.cmd[..., 1])))


def fall(i: StepInfo):
    return np.where(i.fell, 1.0, 0.0)


def contact_pattern(i: StepInfo):
    """The proposal's contact penalty: all four feet up or all down, or both feet of a side up."""
    c = i.contact
    if c.shape[-1] != 4:
        return np.zeros(c.shape[:-1])
    up = ~c
    side_up = (up[..., 0] & up[..., 2]) | (up[..., 1] & up[..., 3])   # FL, FR, HL, HR order
    return np.where(c.all(axis=-1) | up.all(axis=-1) | side_up, 1.0, 0.0)


def progress(i: StepInfo):
    return 0.0 if i.goal_dist is None else np.exp(-np.asarray(i.goal_dist))


def goal_progress(i: StepInfo):
    return np.asarray(i.goal_progress) / i.dt if i.goal_dist is not None else 0.0


def goal(i: StepInfo):
    return np.where(i.goal_reached, 1.0, 0.0)


TERMS = {f.__name__: f for f in (
    survival, tracking_vx, tracking_vy, tracking_yaw, tracking_lin_vel, tracking_ang_vel, tracking_error_sq, base_height, orientation, torque,
    torque_tiredness, power, lin_vel_z, ang_vel_xy, joint_velocity, joint_acceleration, base_acceleration,
    action_rate, joint_position_limit, collision, feet_swing, feet_phase, feet_slip, feet_yaw, feet_roll, feet_distance,
    energy, stability, mass_centre, velocity, fall, contact_pattern, progress, goal_progress, goal)}

REWARD_SETS = {
    "t1_thesis": {   # seed thesis, table A.2
        "survival": 0.25, "tracking_vx": 1.0, "tracking_vy": 1.0, "tracking_yaw": 2.0, "base_height": -20.0,
        "orientation": -5.0, "torque": -1e-4, "torque_tiredness": -0.5e-2, "power": -1e-4, "lin_vel_z": -2.0,
        "ang_vel_xy": -0.2, "joint_velocity": -1e-4, "joint_acceleration": -1e-7, "base_acceleration": -1e-4,
        "action_rate": -0.5, "joint_position_limit": -1.0, "collision": -10.0, "feet_swing": 3.0,
        "feet_slip": -0.1, "feet_yaw": -0.1, "feet_roll": -1.0, "feet_distance": -10.0,
    },
    "jidog_proposal": {   # Ji-Dog proposal 4.3; k1..k6 unpublished: chosen so each term is O(1)
        "goal": 100.0, "progress": 1.0, "goal_progress": 2.0, "mass_centre": 0.5, "velocity": 1.0,
        "stability": -2.0, "energy": -1e-3, "fall": -50.0, "contact_pattern": -0.2,
    },
    "velocity_tracking": {   # LittleDog: tracking kernels plus the regularisers a real robot needs
        "survival": 0.25, "tracking_vx": 1.0, "tracking_vy": 1.0, "tracking_yaw": 1.0,
        "tracking_error_sq": -2.0, "orientation": -2.0, "lin_vel_z": -1.0, "ang_vel_xy": -0.05,
        "torque_tiredness": -0.01, "action_rate": -0.05, "collision": -1.0, "fall": -10.0,
    },
    "locomotion": {   # per second of control (REWARD_SHAPING); legged_gym's scales where it has them
        "tracking_lin_vel": 1.0, "tracking_ang_vel": 0.5, "feet_phase": 0.5,
        "lin_vel_z": -2.0, "ang_vel_xy": -0.01, "orientation": -1.0, "base_height": -20.0,
        "torque_tiredness": -0.02, "action_rate": -0.01, "collision": -1.0,
    },
}

# how a set's weighted sum is shaped (compute_reward's per_second and clip_min); sets not named: none
REWARD_SHAPING = {"locomotion": {"per_second": True, "clip_min": 0.0}}


def compute_reward(weights: dict[str, float], info: StepInfo, per_second: bool = False,
                   clip_min: float | None = None) -> tuple:
    """(total, {name: weight * term}), one value per env (envs/locomotion_env.py's finish_steps
    fills every field with a leading env axis; without one, 0-d arrays for a single env).
    per_second: each weight is per second, multiplied by the step `info.dt`; clip_min: the total
    is clipped from below (the terms are logged unclipped)."""
    scale = float(info.dt) if per_second else 1.0
    terms = {name: (w * scale) * TERMS[name](info) for name, w in weights.items() if w != 0.0}
    shape = np.shape(info.vel)[:-1]
    # a term that does not depend on the env (no goal in a velocity task) is a scalar: one per env
    terms = {name: v if np.shape(v) == shape else np.full(shape, v, dtype=float) for name, v in terms.items()}
    total = sum(terms.values()) if terms else np.zeros(shape)
    if clip_min is not None:
        total = np.maximum(total, clip_min)
    return total, terms


def check_weights(weights: dict[str, float]) -> None:
    from stridelab.models import UserError
    unknown = sorted(set(weights) - set(TERMS))
    if unknown:
        raise UserError(f"unknown reward term(s) {', '.join(unknown)}; known: {', '.join(sorted(TERMS))}")
