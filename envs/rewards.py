"""Reward terms: small named functions of one `StepInfo`, weighted by config (MuJoCo Playground style).

    total, terms = compute_reward(weights, info)      # weights: {"tracking_vx": 1.0, ...}

Each term returns an unweighted value per policy step; `terms` holds weight * value per name, so the
training log can show which term drives the return. Three ready sets (`REWARD_SETS`):
- "t1_thesis": the seed thesis's table A.2 for the T1 (weights as published);
- "jidog_proposal": the Ji-Dog proposal's list (goal, progress, mass-centre height, velocity,
  stability, energy, fall, contact pattern; its k1..k6 are unpublished, chosen here);
- "velocity_tracking": LittleDog's velocity-tracking set (tracking kernels + small regularisers).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TRACKING_SIGMA = 0.25     # exp(-err^2 / sigma), as legged_gym's tracking_sigma (m/s)^2


@dataclass
class StepInfo:
    """What the reward terms read, filled once per policy step by the environment."""

    vel: np.ndarray            # heading-frame (vx, vy, yaw_rate)
    cmd: np.ndarray            # commanded (vx, vy, yaw_rate)
    lin_vel_z: float
    ang_vel_xy: np.ndarray
    gravity_xy: np.ndarray     # body-frame gravity direction, x and y
    rpy: np.ndarray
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
    swing_planned: np.ndarray  # per foot: the gait phase says "swing" (a clock where no reference)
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


def survival(i: StepInfo) -> float:
    return 0.0 if i.fell else 1.0


def tracking_vx(i: StepInfo) -> float:
    return float(np.exp(-(i.cmd[0] - i.vel[0]) ** 2 / TRACKING_SIGMA))


def tracking_vy(i: StepInfo) -> float:
    return float(np.exp(-(i.cmd[1] - i.vel[1]) ** 2 / TRACKING_SIGMA))


def tracking_yaw(i: StepInfo) -> float:
    return float(np.exp(-(i.cmd[2] - i.vel[2]) ** 2 / TRACKING_SIGMA))


def tracking_error_sq(i: StepInfo) -> float:
    """Squared velocity-tracking error (the quantity velocity_rmse averages): a dense penalty,
    capped at 1 (m/s)^2 so the flailing of a fall does not swamp the critic."""
    return float(min(np.sum((i.cmd - i.vel) ** 2), 1.0))


def base_height(i: StepInfo) -> float:
    return float((i.height - i.height_target) ** 2)


def orientation(i: StepInfo) -> float:
    return float(i.gravity_xy @ i.gravity_xy)


def torque(i: StepInfo) -> float:
    return float(i.tau @ i.tau)


def torque_tiredness(i: StepInfo) -> float:
    r = i.tau / i.tau_max
    return float(r @ r)


def power(i: StepInfo) -> float:
    return float(max(i.tau @ i.dq, 0.0))


def lin_vel_z(i: StepInfo) -> float:
    return float(i.lin_vel_z ** 2)


def ang_vel_xy(i: StepInfo) -> float:
    return float(i.ang_vel_xy @ i.ang_vel_xy)


def joint_velocity(i: StepInfo) -> float:
    return float(i.dq @ i.dq)


def joint_acceleration(i: StepInfo) -> float:
    return float(i.ddq @ i.ddq)


def base_acceleration(i: StepInfo) -> float:
    return float(i.base_acc @ i.base_acc)


def action_rate(i: StepInfo) -> float:
    d = i.action - i.last_action
    return float(d @ d)


def joint_position_limit(i: StepInfo) -> float:
    return float(np.sum(i.q > i.q_high) + np.sum(i.q < i.q_low))


def collision(i: StepInfo) -> float:
    return float(i.collisions)


def feet_swing(i: StepInfo) -> float:
    """1 for each foot that is off the ground while the gait says it swings (table A.2)."""
    return float(np.mean(i.swing_planned & ~i.contact)) if len(i.contact) else 0.0


def feet_slip(i: StepInfo) -> float:
    v = i.feet_vel[i.contact]
    return float(np.sum(v * v))


def feet_yaw(i: StepInfo) -> float:
    return float(i.feet_yaw_err @ i.feet_yaw_err)


def feet_roll(i: StepInfo) -> float:
    return float(i.feet_roll @ i.feet_roll)


def feet_distance(i: StepInfo) -> float:
    return float(max(i.feet_distance_ref - i.feet_distance, 0.0))


def energy(i: StepInfo) -> float:
    return float(np.sum(np.abs(i.tau * i.dq)))


def stability(i: StepInfo, threshold: float = 0.25) -> float:
    """How far roll and pitch exceed the allowed range (rad), the proposal's stability penalty."""
    return float(max(abs(i.rpy[0]) - threshold, 0.0) + max(abs(i.rpy[1]) - threshold, 0.0))


def mass_centre(i: StepInfo) -> float:
    return float(np.exp(-abs(i.height - i.height_target)))


def velocity(i: StepInfo) -> float:
    return float(np.exp(-(abs(i.vel[0] - i.cmd[0]) + abs(i.vel[1] - i.cmd[1]))))


def fall(i: StepInfo) -> float:
    return 1.0 if i.fell else 0.0


def contact_pattern(i: StepInfo) -> float:
    """The proposal's contact penalty: all four feet up or all down, or both feet of a side up."""
    c = i.contact
    if len(c) != 4:
        return 0.0
    side_up = (not c[0] and not c[2]) or (not c[1] and not c[3])   # FL, FR, HL, HR order
    return 1.0 if (c.all() or not c.any() or side_up) else 0.0


def progress(i: StepInfo) -> float:
    return 0.0 if i.goal_dist is None else float(np.exp(-i.goal_dist))


def goal_progress(i: StepInfo) -> float:
    return float(i.goal_progress / i.dt) if i.goal_dist is not None else 0.0


def goal(i: StepInfo) -> float:
    return 1.0 if i.goal_reached else 0.0


TERMS = {f.__name__: f for f in (
    survival, tracking_vx, tracking_vy, tracking_yaw, tracking_error_sq, base_height, orientation, torque,
    torque_tiredness, power, lin_vel_z, ang_vel_xy, joint_velocity, joint_acceleration, base_acceleration,
    action_rate, joint_position_limit, collision, feet_swing, feet_slip, feet_yaw, feet_roll, feet_distance,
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
}


def compute_reward(weights: dict[str, float], info: StepInfo) -> tuple[float, dict[str, float]]:
    terms = {name: w * TERMS[name](info) for name, w in weights.items() if w != 0.0}
    return float(sum(terms.values())), terms


def check_weights(weights: dict[str, float]) -> None:
    from stridelab.models import UserError
    unknown = sorted(set(weights) - set(TERMS))
    if unknown:
        raise UserError(f"unknown reward term(s) {', '.join(unknown)}; known: {', '.join(sorted(TERMS))}")
