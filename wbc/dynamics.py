"""Pinocchio dynamics terms the whole-body QP needs, refreshed once per control tick."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from stridelab.models import Robot, RobotState


class RobotDynamics:
    """M, h, foot Jacobians and their drift terms at the current state (Pinocchio frames).

    Foot quantities are in LOCAL_WORLD_ALIGNED axes: linear rows are the world velocity of the
    foot site; for flat feet the angular rows are the sole's world angular velocity.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.nv = self.model.nv
        self.flat = [f.type == "flat" for f in robot.spec.feet]
        self.foot_frames = robot.foot_frame_ids
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))
        # rows of each foot in the stacked Jacobian J_all: 6 for a flat sole, 3 for a point foot
        sizes = [6 if flat else 3 for flat in self.flat]
        starts = np.cumsum([0] + sizes)
        self.foot_rows = [np.arange(starts[i], starts[i + 1]) for i in range(len(sizes))]
        self._slices = [slice(starts[i], starts[i + 1]) for i in range(len(sizes))]
        self._feet = list(zip(self.foot_frames, self.flat, self._slices))

    def update(self, state: RobotState) -> None:
        self.q, self.v = self.robot.state_to_pin(state)
        m, d = self.model, self.data
        # computeAllTerms' RNEA pass leaves data.a at qdd = 0, what the feet's drift terms need
        # (the same numbers as forwardKinematics(q, v, 0), checked to the bit; a test holds it)
        pin.computeAllTerms(m, d, self.q, self.v)
        pin.updateFramePlacements(m, d)
        self.M = np.where(self._upper, d.M, d.M.T)  # Pinocchio fills the upper triangle only
        self.h = d.nle.copy()
        self.R = d.oMi[1].rotation.copy()          # base rotation (world <- body); Pinocchio gives views
        # all feet's rows stacked (foot_rows says whose rows are whose): the QP takes the stance
        # feet's rows in one slice instead of one small product per foot. Fresh arrays every tick:
        # callers may keep last tick's.
        n = self._slices[-1].stop
        self.J_all, self.Jdot_v_all = np.empty((n, self.nv)), np.empty(n)
        self.foot_pos, self.foot_rot = np.empty((len(self._feet), 3)), []
        for i, (fid, flat, rows) in enumerate(self._feet):
            k = rows.stop - rows.start
            self.J_all[rows] = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:k]
            self.Jdot_v_all[rows] = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector[:k]
            oMf = d.oMf[fid]
            self.foot_pos[i] = oMf.translation
            # a sole's rotation (its CoP rows, its swing attitude); a point foot has none
            self.foot_rot.append(oMf.rotation.copy() if flat else None)
        self.com = d.com[0].copy()
        self.vcom = d.vcom[0].copy()                # computeAllTerms fills both

    @property
    def J(self) -> list[np.ndarray]:
        """Each foot's rows of J_all (views)."""
        return [self.J_all[rows] for rows in self._slices]

    @property
    def Jdot_v(self) -> list[np.ndarray]:
        return [self.Jdot_v_all[rows] for rows in self._slices]

    def foot_velocity(self, i: int) -> np.ndarray:
        return self.J[i][:3] @ self.v

    def centroidal_inertia(self) -> np.ndarray:
        """Rotational inertia about the CoM, world axes, at the current posture."""
        pin.ccrba(self.model, self.data, self.q, self.v)
        return self.data.Ig.inertia.copy()


class NativeRobotDynamics(RobotDynamics):
    """The same terms (Pinocchio's Python bindings), handed each tick to the compiled core
    (native.py, wbc_core.cpp), in which the whole-body QP builds and solves its matrices (`core`)."""

    def __init__(self, robot: Robot, module):
        super().__init__(robot)
        self.core = module.WBCCore(self.nv, self.flat)
        self._foot_rot_rows = np.zeros((len(self.flat), 9))     # zeros for point feet

    def update(self, state: RobotState) -> None:
        super().update(state)
        for i, rot in enumerate(self.foot_rot):
            if rot is not None:
                self._foot_rot_rows[i] = rot.ravel()
        self.core.set_terms(self.q, self.v, self.M, self.h, self.R, self.J_all, self.Jdot_v_all, self.foot_pos,
                            self._foot_rot_rows)


BACKENDS = ("auto", "native", "python")


def make_robot_dynamics(robot: Robot, backend: str = "auto") -> RobotDynamics:
    """`native`: the compiled core (an error if it cannot be had); `python`: the Python path;
    `auto`: native where it can be built, else Python (native.py logs why, once)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown WBC backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend != "python":
        from . import native
        module = native.load()
        why = native.why_unavailable()
        if module is not None:
            return NativeRobotDynamics(robot, module)
        if backend == "native":
            raise RuntimeError(f"the native whole-body QP core is not available: {why}")
    return RobotDynamics(robot)
