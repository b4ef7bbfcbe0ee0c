"""The vocabulary every layer speaks: RobotState in, Command from the user, JointCommand out.

JointCommand has exactly the shape of a robot SDK's LowCmd (per joint q, dq, tau, kp, kd), and
`JointCommand.torque` is the one implementation of the joint law that the simulator, the bridge
and every test apply:

    tau = tau_ff + kp (q_des - q) + kd (dq_des - dq), clipped to the effort limit.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass
class JointCommand:
    """Per-joint targets and gains, in the robot spec's joint order (SI units)."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.q_des)
        for name in ("q_des", "dq_des", "tau_ff", "kp", "kd"):
            value = getattr(self, name)
            if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,):
                continue                      # already what it must be (every controller tick)
            value = np.asarray(value, dtype=float).reshape(-1)
            if value.shape != (n,):
                raise ValueError(f"JointCommand.{name} has {value.size} entries, expected {n}")
            setattr(self, name, value)

    @property
    def n(self) -> int:
        return len(self.q_des)

    @classmethod
    def zeros(cls, n: int) -> "JointCommand":
        z = np.zeros(n)
        return cls(z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    @classmethod
    def hold(cls, q_des, kp, kd, tau_ff=None) -> "JointCommand":
        """PD hold of a posture (zero target velocity)."""
        q_des = np.asarray(q_des, dtype=float)
        n = len(q_des)
        tau = np.zeros(n) if tau_ff is None else tau_ff
        return cls(q_des, np.zeros(n), tau, np.broadcast_to(kp, (n,)), np.broadcast_to(kd, (n,)))

    @classmethod
    def damping(cls, n: int, kd) -> "JointCommand":
        """Pure joint damping: what a robot's Damping mode does."""
        return cls(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.broadcast_to(kd, (n,)))

    def torque(self, q: np.ndarray, dq: np.ndarray, effort_limit: np.ndarray) -> np.ndarray:
        """The joint law, clipped to +-effort_limit."""
        tau = self.tau_ff + self.kp * (self.q_des - q) + self.kd * (self.dq_des - dq)
        return np.minimum(np.maximum(tau, -effort_limit), effort_limit)   # np.clip, without its overhead

    def is_finite(self) -> bool:
        # a sum is finite only if every term is (NaN and inf propagate; finite values this large
        # do not occur in a joint command): one pass per array, no temporaries
        return math.isfinite(float(self.q_des.sum() + self.dq_des.sum() + self.tau_ff.sum() + self.kp.sum()
                                   + self.kd.sum()))


@dataclass
class Command:
    """What the user asks the robot to do: a planar velocity in the heading frame and a gait."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    gait: str | None = None
    body_height: float | None = None


def cross3(a, b) -> np.ndarray:
    """a x b for 3-vectors; numpy's np.cross costs ~60 us per call in its generic axis handling,
    which matters at 500 Hz."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def quat_to_rotmat(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).tolist()   # Python floats: 4x faster here
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_rows_to_rotmat(quats_wxyz: np.ndarray) -> np.ndarray:
    """quat_to_rotmat of each row of a (K, 4) array, as a (K, 3, 3) array: the same arithmetic
    element by element, so the same bits."""
    w, x, y, z = np.asarray(quats_wxyz, dtype=float).T
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                     2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                     2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1).reshape(-1, 3, 3)


def rotmat_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (Z-Y-X intrinsic, as IMUs and the Booster SDK report them), of one
    rotation (3 x 3) or a stack of them (... x 3 x 3)."""
    R = np.asarray(R)
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


class _computed_once:
    """functools.cached_property without its lock (Python 3.11's takes one on every first read;
    a state's rotation and yaw are first read every control tick, and a state belongs to one
    thread): computed on the first read, then read from the instance's dict."""

    def __init__(self, func):
        self.func, self.name, self.__doc__ = func, func.__name__, func.__doc__

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        value = instance.__dict__[self.name] = self.func(instance)
        return value

    def known(self, instance, value) -> None:
        """Give `instance` the value already (what the function would compute: a caller that
        computed it for many states at once)."""
        instance.__dict__[self.name] = value


def quat_yaw(w: float, x: float, y: float, z: float) -> float:
    """rotmat_to_rpy's yaw, atan2(R[1, 0], R[0, 0]), from a quaternion's (w, x, y, z) floats."""
    return math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


@dataclass
class RobotState:
    """A snapshot of the robot, in the frames the simulator and an SDK report.

    base_quat is w, x, y, z; base_lin_vel is in the world frame; base_ang_vel (the gyro's
    quantity) is in the body frame. q and dq are in the spec's joint order.
    """

    t: float
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    imu_gyro: np.ndarray = field(default_factory=lambda: np.zeros(3))
    imu_acc: np.ndarray = field(default_factory=lambda: np.zeros(3))
    foot_contact: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    foot_force: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @_computed_once
    def rotation(self) -> np.ndarray:
        """Base rotation (world <- body). Computed once per state: treat states as read-only."""
        return quat_to_rotmat(self.base_quat)

    @_computed_once
    def rpy(self) -> np.ndarray:
        return rotmat_to_rpy(self.rotation)

    @_computed_once
    def yaw(self) -> float:
        # from the quaternion's floats: asked every tick, and the rotation matrix and rpy round
        # trip cost 25 us
        return quat_yaw(*self.base_quat.tolist())

    @property
    def tilt(self) -> float:
        """Angle between the body z axis and the world z axis (rad)."""
        return float(np.arccos(np.clip(self.rotation[2, 2], -1.0, 1.0)))

    @property
    def gravity_body(self) -> np.ndarray:
        """Unit gravity direction in the body frame (what an IMU-based observation uses)."""
        return self.rotation.T @ np.array([0.0, 0.0, -1.0])

    def heading_velocity(self) -> np.ndarray:
        """(vx, vy, yaw_rate) in the heading frame: yaw-only rotation of the world velocity."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        vx = c * self.base_lin_vel[0] + s * self.base_lin_vel[1]
        vy = -s * self.base_lin_vel[0] + c * self.base_lin_vel[1]
        yaw_rate = float((self.rotation @ self.base_ang_vel)[2])
        return np.array([vx, vy, yaw_rate])

    def is_finite(self) -> bool:
        # a sum is finite only if every term is (NaN and inf propagate)
        # (in Python floats: a third of the time of six numpy sums)
        return math.isfinite(sum(self.base_pos.tolist() + self.base_quat.tolist() + self.base_lin_vel.tolist()
                                 + self.base_ang_vel.tolist() + self.q.tolist() + self.dq.tolist()))


# Solve times are kept for the last this many solves: the medians and p99s of docs/metrics.md over a
# run of up to 131 s of 500 Hz ticks, in bounded memory for a training run's millions of ticks
# (a list per controller grew by ~50 MB an hour per env).
SOLVE_TIME_WINDOW = 65_536


def solve_time_log() -> deque:
    """A log of solve times (ms) holding the last SOLVE_TIME_WINDOW of them."""
    return deque(maxlen=SOLVE_TIME_WINDOW)
