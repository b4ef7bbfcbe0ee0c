"""Messages of the deploy interface, shaped like the Booster SDK's, and their conversions.

    LowCmd   {cmd_type: 'SERIAL' | 'PARALLEL', motor_cmd: [MotorCmd{mode, q, dq, tau, kp, kd, weight}]}
    LowState {imu_state: ImuState{rpy, gyro, acc},
              motor_state_serial:   [MotorState{mode, q, dq, ddq, tau_est, temperature, lost}],
              motor_state_parallel: [MotorState ...]}

Both carry a `stamp` (seconds, the sender's clock) so a receiver can tell how old the data is.

The controller side speaks `JointCommand` / `RobotState` (stridelab.models); the functions here turn
one into the other:

    low_cmd_from_joint_command(cmd)        JointCommand -> LowCmd    (lossless both ways)
    joint_command_from_low_cmd(low)        LowCmd -> JointCommand
    low_state_from_robot_state(state)      RobotState -> LowState    (what a robot reports)
    robot_state_from_low_state(low, tmpl)  LowState -> RobotState    (what a controller reads)

A robot reports no base position and no base linear velocity, and gives its orientation as roll,
pitch, yaw only; `robot_state_from_low_state` therefore rebuilds the quaternion from rpy and takes
base position, base linear velocity and foot contacts from a template state (an estimator's output)
or returns zeros for them.

For transport every message packs into one flat float64 array (`to_array`) and back (`from_array`).
Layouts (n = motor count, 7 numbers per motor in field order):

    LowCmd   [stamp, cmd_type (0 serial, 1 parallel), n, n x (mode, q, dq, tau, kp, kd, weight)]
    LowState [stamp, n_serial, n_parallel, rpy(3), gyro(3), acc(3),
              n_serial x (mode, q, dq, ddq, tau_est, temperature, lost), n_parallel x (...)]

The Booster motor modes and robot modes are integers on the wire; joint order is the robot spec's.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stridelab.models import JointCommand, RobotState, UserError, rotmat_to_rpy
from stridelab.models.types import quat_to_rotmat

CMD_TYPES = ("SERIAL", "PARALLEL")
MOTOR_FIELDS = 7  # numbers per motor in the packed arrays

# Robot modes of the Booster SDK (the deploy runner switches between them).
MODE_DAMPING, MODE_PREPARE, MODE_WALKING, MODE_CUSTOM = 0, 1, 2, 3


@dataclass
class MotorCmd:
    """One joint's command: targets, feed-forward torque and gains (the joint law's inputs)."""

    mode: int = 0
    q: float = 0.0
    dq: float = 0.0
    tau: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    weight: float = 1.0


@dataclass
class LowCmd:
    """A command for every motor, in the robot's joint order."""

    cmd_type: str = "SERIAL"
    motor_cmd: list[MotorCmd] = field(default_factory=list)
    stamp: float = 0.0

    def __post_init__(self) -> None:
        if self.cmd_type not in CMD_TYPES:
            raise UserError(f"LowCmd.cmd_type is {self.cmd_type!r}; expected one of {', '.join(CMD_TYPES)}")

    def to_array(self) -> np.ndarray:
        n = len(self.motor_cmd)
        out = np.empty(3 + MOTOR_FIELDS * n)
        out[0] = self.stamp
        out[1] = CMD_TYPES.index(self.cmd_type)
        out[2] = n
        out[3:] = [v for m in self.motor_cmd for v in (m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.weight)]
        return out

    @classmethod
    def from_array(cls, data) -> "LowCmd":
        a = np.asarray(data, dtype=float).reshape(-1)
        if a.size < 3:
            raise UserError(f"a packed LowCmd needs at least 3 numbers (stamp, cmd_type, count); given {a.size}")
        n = int(a[2])
        if a.size != 3 + MOTOR_FIELDS * n:
            raise UserError(f"a packed LowCmd for {n} motors has {3 + MOTOR_FIELDS * n} numbers; given {a.size}")
        kind = int(a[1])
        if kind not in (0, 1):
            raise UserError(f"a packed LowCmd has cmd_type code {a[1]!r}; expected 0 (SERIAL) or 1 (PARALLEL)")
        rows = a[3:].reshape(n, MOTOR_FIELDS).tolist()
        motors = [MotorCmd(int(r[0]), r[1], r[2], r[3], r[4], r[5], r[6]) for r in rows]
        return cls(CMD_TYPES[kind], motors, float(a[0]))


@dataclass
class ImuState:
    """Roll, pitch, yaw (rad, Z-Y-X), body angular velocity (rad/s) and specific force (m/s^2)."""

    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acc: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        for name in ("rpy", "gyro", "acc"):
            value = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if value.shape != (3,):
                raise UserError(f"ImuState.{name} needs 3 numbers; given {value.size}")
            setattr(self, name, value)


@dataclass
class MotorState:
    """One motor's report. `lost` counts lost packets; `ddq` and `temperature` are 0 in simulation."""

    mode: int = 0
    q: float = 0.0
    dq: float = 0.0
    ddq: float = 0.0
    tau_est: float = 0.0
    temperature: float = 0.0
    lost: int = 0


@dataclass
class LowState:
    """What the robot reports every tick. Our simulator and robot specs are serial chains: their
    joints are in `motor_state_serial` (spec order); `motor_state_parallel` (the motors behind a
    parallel mechanism such as the T1's ankles, on the real robot) is empty unless a sender fills it."""

    imu_state: ImuState = field(default_factory=ImuState)
    motor_state_serial: list[MotorState] = field(default_factory=list)
    motor_state_parallel: list[MotorState] = field(default_factory=list)
    stamp: float = 0.0

    def to_array(self) -> np.ndarray:
        ns, npar = len(self.motor_state_serial), len(self.motor_state_parallel)
        out = np.empty(12 + MOTOR_FIELDS * (ns + npar))
        out[0], out[1], out[2] = self.stamp, ns, npar
        out[3:6] = self.imu_state.rpy
        out[6:9] = self.imu_state.gyro
        out[9:12] = self.imu_state.acc
        out[12:] = [v for m in (*self.motor_state_serial, *self.motor_state_parallel)
                    for v in (m.mode, m.q, m.dq, m.ddq, m.tau_est, m.temperature, m.lost)]
        return out

    @classmethod
    def from_array(cls, data) -> "LowState":
        a = np.asarray(data, dtype=float).reshape(-1)
        if a.size < 12:
            raise UserError(f"a packed LowState needs at least 12 numbers (stamp, counts, imu); given {a.size}")
        ns, npar = int(a[1]), int(a[2])
        expected = 12 + MOTOR_FIELDS * (ns + npar)
        if a.size != expected:
            raise UserError(f"a packed LowState for {ns} serial + {npar} parallel motors has {expected} "
                            f"numbers; given {a.size}")
        rows = a[12:].reshape(ns + npar, MOTOR_FIELDS).tolist()
        motors = [MotorState(int(r[0]), r[1], r[2], r[3], r[4], r[5], int(r[6])) for r in rows]
        imu = ImuState(a[3:6].copy(), a[6:9].copy(), a[9:12].copy())
        return cls(imu, motors[:ns], motors[ns:], float(a[0]))

    def q(self) -> np.ndarray:
        """Serial joint positions as an array (spec order)."""
        return np.array([m.q for m in self.motor_state_serial])


# --------------------------------------------------------------------------------------------
# conversions


def _expected_joints(robot) -> tuple[int, str] | None:
    """(joint count, label) of a Robot or RobotSpec, or None when no robot is given."""
    if robot is None:
        return None
    spec = getattr(robot, "spec", robot)
    return spec.n_joints, spec.label


def check_motor_count(given: int, robot, what: str) -> None:
    """UserError naming the expected and given counts when a message does not fit the robot."""
    expected = _expected_joints(robot)
    if expected is not None and given != expected[0]:
        raise UserError(f"{what} has {given} motors but {expected[1]} has {expected[0]} joints "
                        f"(expected {expected[0]}, given {given}); send one entry per joint in the spec's order")


def low_cmd_from_joint_command(cmd: JointCommand, robot=None, stamp: float = 0.0, mode: int = 0,
                               weight: float = 1.0) -> LowCmd:
    """A SERIAL LowCmd carrying the JointCommand's targets, feed-forward torques and gains exactly.
    With `robot` (a Robot or RobotSpec) the joint count is checked."""
    check_motor_count(cmd.n, robot, "the JointCommand")
    rows = zip(cmd.q_des.tolist(), cmd.dq_des.tolist(), cmd.tau_ff.tolist(), cmd.kp.tolist(), cmd.kd.tolist())
    motors = [MotorCmd(mode, q, dq, tau, kp, kd, weight) for q, dq, tau, kp, kd in rows]
    return LowCmd("SERIAL", motors, float(stamp))


def pack_low_cmd(cmd: JointCommand, robot=None, stamp: float = 0.0, mode: int = 0, weight: float = 1.0) -> np.ndarray:
    """low_cmd_from_joint_command(...).to_array(), without the per-motor objects."""
    check_motor_count(cmd.n, robot, "the JointCommand")
    n = cmd.n
    out = np.empty(3 + MOTOR_FIELDS * n)
    out[0], out[1], out[2] = float(stamp), 0.0, n          # cmd_type 0: SERIAL
    rows = out[3:].reshape(n, MOTOR_FIELDS)
    rows[:, 0], rows[:, 6] = int(mode), weight
    rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5] = cmd.q_des, cmd.dq_des, cmd.tau_ff, cmd.kp, cmd.kd
    return out


def joint_command_from_low_cmd(low: LowCmd, robot=None) -> JointCommand:
    """The JointCommand of a SERIAL LowCmd (mode and weight are not part of a JointCommand).
    With `robot` the motor count is checked against the spec."""
    if low.cmd_type != "SERIAL":
        raise UserError("a PARALLEL LowCmd addresses the motors of parallel mechanisms, which the "
                        "robot specs here do not model; send cmd_type='SERIAL' in the spec's joint order")
    check_motor_count(len(low.motor_cmd), robot, "the LowCmd")
    m = low.motor_cmd
    return JointCommand(np.array([x.q for x in m]), np.array([x.dq for x in m]), np.array([x.tau for x in m]),
                        np.array([x.kp for x in m]), np.array([x.kd for x in m]))


def low_state_from_robot_state(state: RobotState, robot=None, mode: int = 0) -> LowState:
    """What a robot would report for this state: rpy from the base quaternion, the IMU's gyro and
    accelerometer, and per joint q, dq and tau_est (state.tau, zeros where the state has none)."""
    n = len(state.q)
    check_motor_count(n, robot, "the RobotState")
    tau = np.asarray(state.tau, dtype=float)
    if tau.size != n:
        tau = np.zeros(n)
    imu = ImuState(rotmat_to_rpy(quat_to_rotmat(state.base_quat)), np.array(state.imu_gyro, dtype=float),
                   np.array(state.imu_acc, dtype=float))
    motors = [MotorState(mode, q, dq, 0.0, t, 0.0, 0)
              for q, dq, t in zip(np.asarray(state.q).tolist(), np.asarray(state.dq).tolist(), tau.tolist())]
    return LowState(imu, motors, [], float(state.t))


def rpy_to_quat(rpy) -> np.ndarray:
    """Quaternion (w, x, y, z, w >= 0) of Z-Y-X roll, pitch, yaw: the inverse of rotmat_to_rpy."""
    r, p, y = (0.5 * float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    q = np.array([cr * cp * cy + sr * sp * sy,
                  sr * cp * cy - cr * sp * sy,
                  cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy])
    return q if q[0] >= 0 else -q


def robot_state_from_low_state(low: LowState, template: RobotState | None = None, robot=None) -> RobotState:
    """The RobotState a controller gets from a robot's LowState.

    From the message: t (its stamp), base_quat (rebuilt from rpy), base_ang_vel and imu_gyro (the
    gyro, body frame), imu_acc, q, dq, tau (tau_est) of the serial motors.
    Not in the message: base_pos, base_lin_vel, foot_contact and foot_force. They are copied from
    `template` (e.g. an estimator's last state) when given, else base_pos and base_lin_vel are zeros
    and the foot arrays empty: a controller that needs them must estimate them.
    """
    motors = low.motor_state_serial
    check_motor_count(len(motors), robot, "the LowState")
    imu = low.imu_state
    gyro = np.array(imu.gyro, dtype=float)
    if template is None:
        base_pos, base_lin_vel = np.zeros(3), np.zeros(3)
        foot_contact, foot_force = np.zeros(0, dtype=bool), np.zeros(0)
    else:
        base_pos, base_lin_vel = np.array(template.base_pos, dtype=float), np.array(template.base_lin_vel, dtype=float)
        foot_contact, foot_force = np.array(template.foot_contact), np.array(template.foot_force)
    return RobotState(
        t=float(low.stamp), base_pos=base_pos, base_quat=rpy_to_quat(imu.rpy), base_lin_vel=base_lin_vel,
        base_ang_vel=gyro, q=np.array([m.q for m in motors]), dq=np.array([m.dq for m in motors]),
        imu_gyro=gyro.copy(), imu_acc=np.array(imu.acc, dtype=float), foot_contact=foot_contact,
        foot_force=foot_force, tau=np.array([m.tau_est for m in motors]),
    )
