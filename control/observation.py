"""The actor observation of a learned policy, built from what a robot reports (a RobotState).

It lives here, not in envs/, because both sides need the same numbers: the training environment
(envs/locomotion_env.py) and the deploy path (control/policy.py inside sdk/deploy.py). Anything
only a simulator knows (base linear velocity, height, push force, ...) belongs to the privileged
critic group, which envs/ builds.

Groups, in order (names from `actor_names`):
    gravity (3)     unit gravity direction in the body frame (IMU attitude)
    gyro (3)        body angular velocity (rad/s)
    command (3)     vx, vy, yaw_rate (velocity task) or goal dx, dy in the heading frame and
                    distance (goal task)
    phase (2)       cos, sin of the gait phase (the reference's scheduler, or a clock)
    q (n)           joint positions minus the home pose (rad), of the joints the policy drives
    dq (n)          joint velocities (rad/s), the same joints
    last_action (m) the previous action, in [-1, 1]
    base_vel (3)    optional (`base_velocity=True`): base linear velocity in the heading frame, for
                    robots that measure it (LittleDog's motion capture; the Ji-Dog proposal's state
                    has the CoM velocity); off for the T1, which has no estimator for it
"""
from __future__ import annotations

import numpy as np

from stridelab.models import RobotState


def actor_names(joint_names: list[str], action_dim: int, base_velocity: bool = False) -> list[str]:
    names = ["gravity_x", "gravity_y", "gravity_z", "gyro_x", "gyro_y", "gyro_z",
             "cmd_0", "cmd_1", "cmd_2", "phase_cos", "phase_sin"]
    names += [f"q_{j}" for j in joint_names] + [f"dq_{j}" for j in joint_names]
    names += [f"last_action_{i}" for i in range(action_dim)]
    if base_velocity:
        names += ["base_vx", "base_vy", "base_vz"]
    return names


def actor_observation(state: RobotState, home_q: np.ndarray, command_vec: np.ndarray, phase: float,
                      last_action: np.ndarray, base_velocity: bool = False, joints=None) -> np.ndarray:
    """Float32 vector in the order of `actor_names`; `joints`: the indices of the observed joints
    (None: all)."""
    q_rel, dq = state.q - home_q, state.dq
    if joints is not None:
        q_rel, dq = q_rel[joints], dq[joints]
    return actor_features(state.gravity_body, state.imu_gyro, state.base_ang_vel, command_vec, phase,
                          q_rel, dq, last_action, state.yaw if base_velocity else None, state.base_lin_vel)


def actor_features(gravity_body, imu_gyro, base_ang_vel, command_vec, phase, q_rel, dq, last_action,
                   yaw=None, base_lin_vel=None) -> np.ndarray:
    """`actor_observation` from its parts: one robot's vectors, or a batch's (a leading env axis
    on every argument, `phase` and `yaw` then 1-D): float32, in the order of `actor_names`.
    The gyro where the IMU reports one, else the base's angular velocity; the heading-frame base
    velocity only where `yaw` is given."""
    has_gyro = np.any(imu_gyro, axis=-1, keepdims=True)
    two_pi_phase = 2.0 * np.pi * np.asarray(phase)
    parts = [gravity_body, np.where(has_gyro, imu_gyro, base_ang_vel), command_vec,
             np.stack([np.cos(two_pi_phase), np.sin(two_pi_phase)], axis=-1), q_rel, dq, last_action]
    if yaw is not None:
        parts.append(to_heading_frame(yaw, base_lin_vel))
    return np.concatenate(parts, axis=-1).astype(np.float32)


def to_heading_frame(yaw, v) -> np.ndarray:
    """A world vector (..., 3) in the heading frame: x and y turned by -yaw, z as it is."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)


def controller_phase(controller) -> float | None:
    """The gait phase in [0, 1) of a reference controller (MPC scheduler or joint gait), else None."""
    scheduler = getattr(controller, "scheduler", None)
    if scheduler is not None:
        return float(scheduler.phase)
    phase = getattr(controller, "phase", None)
    return None if phase is None else float(phase)
