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
        self._zero = np.zeros(self.nv)
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))
        # rows of each foot in the stacked Jacobian J_all: 6 for a flat sole, 3 for a point foot
        sizes = [6 if flat else 3 for flat in self.flat]
        starts = np.cumsum([0] + sizes)
        self.foot_rows = [np.arange(starts[i], starts[i + 1]) for i in range(len(sizes))]

    def update(self, state: RobotState) -> None:
        self.q, self.v = self.robot.state_to_pin(state)
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, self.q, self.v)
        pin.forwardKinematics(m, d, self.q, self.v, self._zero)   # accelerations with qdd = 0
        pin.updateFramePlacements(m, d)
        self.M = np.where(self._upper, d.M, d.M.T)  # Pinocchio fills the upper triangle only
        self.h = d.nle.copy()
        self.R = d.oMi[1].rotation.copy()          # base rotation (world <- body); Pinocchio gives views
        self.J, self.Jdot_v, foot_pos, self.foot_rot = [], [], [], []
        for fid, flat in zip(self.foot_frames, self.flat):
            J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            oMf = d.oMf[fid]
            if flat:
                self.J.append(J)
                self.Jdot_v.append(acc.vector.copy())
            else:
                self.J.append(J[:3])
                self.Jdot_v.append(acc.linear.copy())
            foot_pos.append(oMf.translation)      # copied by np.array below
            # a sole's rotation (its CoP rows, its swing attitude); a point foot has none
            self.foot_rot.append(oMf.rotation.copy() if flat else None)
        # all feet's rows stacked (foot_rows says whose rows are whose): the QP takes the stance
        # feet's rows in one slice instead of one small product per foot
        self.J_all = np.concatenate(self.J)
        self.Jdot_v_all = np.concatenate(self.Jdot_v)
        self.foot_pos = np.array(foot_pos)
        self.com = d.com[0].copy()
        self.vcom = d.vcom[0].copy()                # computeAllTerms fills both

    def foot_velocity(self, i: int) -> np.ndarray:
        return self.J[i][:3] @ self.v

    def centroidal_inertia(self) -> np.ndarray:
        """Rotational inertia about the CoM, world axes, at the current posture."""
        pin.ccrba(self.model, self.data, self.q, self.v)
        return self.data.Ig.inertia.copy()
