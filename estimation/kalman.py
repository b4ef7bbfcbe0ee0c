"""Linear Kalman filter for the base position and velocity: IMU + leg kinematics (MIT Cheetah style).

A robot's LowState reports joint angles and rates and an IMU (roll, pitch, yaw, gyro, accelerometer)
but no base position, base linear velocity or foot contacts. This filter estimates them:

    state x = [p (3), v (3), p_foot_1 (3), ..., p_foot_n (3)]          all in the world frame
    predict:  p += v dt + a dt^2 / 2,  v += a dt,  feet stay,          a = R acc_imu + g
    measure, per foot i (r_i = R r_body_i, the foot relative to the base from leg kinematics):
              p - p_foot_i        = -r_i                             (3 rows)
              v                   = -(R (omega x r_body_i + J_i dq)) + w_foot_i x (0, 0, rho_i)
                                    (3 rows: a planted foot does not move; a round foot of radius
                                    rho_i rolls, so its centre moves with the foot's rotation)
              p_foot_i,z          = the ground's height under the foot (+ its radius): flat at
                                    `ground_height`, or the terrain's height at the foot's
                                    estimated place when the filter is given one (`ground`)

The accelerometer reads specific force in the IMU frame (MuJoCo's <accelerometer> at the base's
"imu" site, axes of the base body: at rest it reads +9.81 along body z), so the world acceleration
is R acc + (0, 0, -9.81). R is rebuilt from the IMU's roll, pitch and yaw: the filter leaves the
orientation to the IMU, as Cheetah's does.

Which feet are planted comes from outside (the controller's planned stance, see
`stridelab.control.estimated`): `contact` says stance or swing and `trust` in [0, 1] how sure that
is (lowered near touchdown and lift-off). A foot with trust 0 gets its process noise and its three
measurements' noise raised by `suspect_factor`, so it floats with the body instead of anchoring it;
the velocity and height measurements of a low-trust foot are also blended toward the prediction
(Cheetah's choice), so a mis-timed contact disturbs little.

Noise values are Cheetah's (LinearKFPositionVelocityEstimator), per second of process where they
scale with dt. Yaw is the IMU's (drifts on a real robot; the simulator's is true).

    kf = LegKinematicsKF(robot)
    kf.reset(state)                       # feet on the ground at the start
    kf.update(state, contact, trust)      # once per control tick; returns the estimate
    kf.position, kf.velocity, kf.feet
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from stridelab.models import Robot, RobotState

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass
class KalmanConfig:
    """Noise levels of the filter (Cheetah's defaults) and the height of the ground."""

    process_noise_position: float = 0.02     # scales Q on p (times dt / 20)
    process_noise_velocity: float = 0.02     # scales Q on v (times 9.81 dt / 20)
    process_noise_foot: float = 0.002        # scales Q on the foot positions (times dt)
    sensor_noise_foot_position: float = 0.001  # R of p - p_foot
    sensor_noise_foot_velocity: float = 0.1    # R of the leg-odometry velocity
    sensor_noise_foot_height: float = 0.001    # R of the foot height
    suspect_factor: float = 100.0            # noise multiplier of a foot with trust 0
    ground_height: float = 0.0               # flat ground at this height (world z)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b_i for one 3-vector a and each row of b (np.cross costs ~60 us a call at this size)."""
    return np.stack((a[1] * b[:, 2] - a[2] * b[:, 1], a[2] * b[:, 0] - a[0] * b[:, 2],
                     a[0] * b[:, 1] - a[1] * b[:, 0]), axis=1)


class LegKinematics:
    """Foot positions and velocities relative to the base, in the base frame, from joint angles
    and rates (Pinocchio, the robot's MJCF; the base pinned at the origin)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.frames = list(robot.foot_frame_ids)
        self._q = pin.neutral(self.model)     # base at the origin, identity orientation
        # Pinocchio's joint order is the spec's (load_robot checks it); joints start after the free joint
        self._dofs = 6 + np.arange(robot.spec.n_joints)

    def compute(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per foot (n_feet x 3 each, base frame, from dq alone with the base still): position,
        linear velocity and angular velocity of the foot frame."""
        m, d = self.model, self.data
        self._q[7:] = q
        pin.computeJointJacobians(m, d, self._q)
        pin.updateFramePlacements(m, d)
        pos = np.empty((len(self.frames), 3))
        vel = np.empty((len(self.frames), 3))
        ang = np.empty((len(self.frames), 3))
        for i, fid in enumerate(self.frames):
            pos[i] = d.oMf[fid].translation
            J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:, self._dofs]
            vel[i] = J[:3] @ dq
            ang[i] = J[3:] @ dq
        return pos, vel, ang


class LegKinematicsKF:
    """The linear Kalman filter of the module docstring, for any robot with feet in its spec."""

    max_step_s = 0.05

    def __init__(self, robot: Robot, dt: float = 0.002, config: KalmanConfig | None = None, ground=None):
        self.robot = robot
        # ground(x, y) -> z: the terrain under the footholds (None: flat at config.ground_height)
        self.ground = ground
        self.dt = float(dt)
        self.config = config or KalmanConfig()
        self.kin = LegKinematics(robot)
        self.n_feet = len(robot.spec.feet)
        self.n = 6 + 3 * self.n_feet
        nf = self.n_feet
        # height of each foot frame above the ground when planted: a point foot's centre sits one
        # radius up, a flat sole's frame is on the sole
        self.foot_height = np.array([f.radius if f.type == "point" else 0.0 for f in robot.spec.feet])

        self._model_dt = None
        self._set_dt(self.dt)
        self._last_t: float | None = None
        m = 7 * nf                       # 3 position + 3 velocity + 1 height rows per foot
        self.m = m
        C = np.zeros((m, self.n))
        for i in range(nf):
            C[3 * i:3 * i + 3, 0:3] = np.eye(3)
            C[3 * i:3 * i + 3, 6 + 3 * i:9 + 3 * i] = -np.eye(3)
            C[3 * nf + 3 * i:3 * nf + 3 * i + 3, 3:6] = np.eye(3)
            C[6 * nf + i, 6 + 3 * i + 2] = 1.0
        self.C = C
        cfg = self.config
        r0 = np.zeros(m)
        r0[:3 * nf] = cfg.sensor_noise_foot_position
        r0[3 * nf:6 * nf] = cfg.sensor_noise_foot_velocity
        r0[6 * nf:] = cfg.sensor_noise_foot_height
        self.R0 = r0
        self.x = np.zeros(self.n)
        self.P = np.eye(self.n)
        self.last_acc_world = np.zeros(3)

    def _set_dt(self, dt: float) -> None:
        """Process model and noise for a step of dt seconds (rebuilt only when dt changes)."""
        if dt == self._model_dt:
            return
        self._model_dt = dt
        cfg = self.config
        self.A = np.eye(self.n)
        self.A[0:3, 3:6] = dt * np.eye(3)
        self.B = np.zeros((self.n, 3))
        self.B[0:3] = 0.5 * dt * dt * np.eye(3)
        self.B[3:6] = dt * np.eye(3)
        q0 = np.zeros(self.n)
        q0[0:3] = dt / 20.0 * cfg.process_noise_position
        q0[3:6] = dt * 9.81 / 20.0 * cfg.process_noise_velocity
        q0[6:] = dt * cfg.process_noise_foot
        self.Q0 = q0

    # --- public -------------------------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        return self.x[0:3].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[3:6].copy()

    @property
    def feet(self) -> np.ndarray:
        return self.x[6:].reshape(self.n_feet, 3).copy()

    def reset(self, state: RobotState, xy: tuple[float, float] = (0.0, 0.0)) -> None:
        """Start at rest with every foot on the ground; the base's x, y is `xy` (a robot does not
        know where it is: the start defines the origin), its height from the kinematics."""
        R = state.rotation
        r_body, _, _ = self.kin.compute(state.q, state.dq)
        r = r_body @ R.T
        if self.ground is None:
            ground = self.config.ground_height + self.foot_height
        else:      # each foot on the terrain under it (the base's x, y from `xy`, the feet's from the legs)
            ground = np.array([self.ground(xy[0] + r[i, 0], xy[1] + r[i, 1]) for i in range(len(r))]) + self.foot_height
        z = float(np.mean(ground - r[:, 2]))
        p = np.array([xy[0], xy[1], z])
        self.x = np.zeros(self.n)
        self.x[0:3] = p
        self.x[6:] = (p + r).reshape(-1)
        self.P = np.eye(self.n) * 1e-4
        self.P[0:2, 0:2] = np.eye(2) * 1e-6
        self._last_t = float(state.t)

    def estimate(self, state: RobotState, contact=None) -> RobotState:
        """`state` with the current estimate filled in (no filter step)."""
        contact = np.ones(self.n_feet, dtype=bool) if contact is None else np.asarray(contact, dtype=bool)
        return replace(state, base_pos=self.x[0:3].copy(), base_lin_vel=self.x[3:6].copy(),
                       foot_contact=contact.copy(), foot_force=np.zeros(0))

    def update(self, state: RobotState, contact, trust=None) -> RobotState:
        """One predict + correct step with this tick's IMU and joints; `contact` (bool per foot)
        and `trust` (0..1 per foot, default 1 for stance) say which feet anchor the estimate.
        Returns `state` with base_pos, base_lin_vel and foot_contact replaced by the estimate.

        The step is the time between this state's stamp and the last one (a loop that misses
        LowStates still integrates the IMU over the right interval; steps are capped at
        `max_step_s`); a state with the same stamp as the last changes nothing."""
        cfg = self.config
        t = float(state.t)
        if self._last_t is not None:
            step = t - self._last_t
            if step <= 0.0:
                return self.estimate(state, contact)
            self._set_dt(round(min(step, self.max_step_s), 9))
        self._last_t = t
        nf = self.n_feet
        contact = np.asarray(contact, dtype=bool)
        trust = np.where(contact, 1.0, 0.0) if trust is None else np.clip(np.asarray(trust, dtype=float), 0, 1)
        trust = np.where(contact, trust, 0.0)
        R = state.rotation
        acc_world = R @ np.asarray(state.imu_acc, dtype=float) + GRAVITY
        self.last_acc_world = acc_world
        # predict
        x = self.A @ self.x + self.B @ acc_world
        suspect = 1.0 + (1.0 - trust) * cfg.suspect_factor
        qd = self.Q0.copy()
        qd[6:] *= np.repeat(suspect, 3)
        P = self.A @ self.P @ self.A.T + np.diag(qd)
        # measurements from the legs
        r_body, v_body, w_body = self.kin.compute(state.q, state.dq)
        omega = np.asarray(state.base_ang_vel, dtype=float)
        r = r_body @ R.T
        v_rel = (_cross_rows(omega, r_body) + v_body) @ R.T   # each foot frame's velocity relative to the base, world
        # a round foot rolls: its contact point stays, its centre moves by w_foot x (0, 0, radius)
        w_foot = (omega[None, :] + w_body) @ R.T
        rho = self.foot_height
        v_roll = np.stack((w_foot[:, 1] * rho, -w_foot[:, 0] * rho, np.zeros(nf)), axis=1)
        v_pred = x[3:6]
        y = np.empty(self.m)
        y[:3 * nf] = (-r).reshape(-1)
        leg_v = v_roll - v_rel
        y[3 * nf:6 * nf] = ((1.0 - trust)[:, None] * v_pred[None, :] + trust[:, None] * leg_v).reshape(-1)
        pz = x[2] + r[:, 2]
        if self.ground is None:
            floor = cfg.ground_height
        else:      # the terrain's height at each foot's estimated place
            floor = np.array([self.ground(x[6 + 3 * i], x[7 + 3 * i]) for i in range(nf)])
        y[6 * nf:] = (1.0 - trust) * pz + trust * (floor + self.foot_height)
        rd = self.R0.copy()
        rd[:3 * nf] *= np.repeat(suspect, 3)
        rd[3 * nf:6 * nf] *= np.repeat(suspect, 3)
        rd[6 * nf:] *= suspect
        C = self.C
        S = C @ P @ C.T + np.diag(rd)
        K = np.linalg.solve(S, C @ P).T           # P C^T S^-1 (S, P symmetric)
        x = x + K @ (y - C @ x)
        P = (np.eye(self.n) - K @ C) @ P
        self.P = 0.5 * (P + P.T)
        self.x = x
        return self.estimate(state, contact)
