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


_JOINT_CODES = {"JointModelFreeFlyer": 0, "JointModelRX": 1, "JointModelRY": 2, "JointModelRZ": 3,
                "JointModelRevoluteUnaligned": 4}


class NativeUnsupported(ValueError):
    """The robot has a joint type the compiled core does not build (it knows the free flyer and
    revolute joints, about a frame axis or any other)."""


def native_model_arrays(model: pin.Model, foot_frames, flat) -> tuple:
    """The Pinocchio model as the arrays wbc_core.cpp rebuilds it from, joint by joint."""
    types, parents, placements, inertias, axes = [], [], [], [], []
    for j in range(1, model.njoints):
        name = model.joints[j].shortname()
        if name not in _JOINT_CODES:
            raise NativeUnsupported(f"joint {model.names[j]!r} is a {name}")
        types.append(_JOINT_CODES[name])
        parents.append(int(model.parents[j]))
        X = model.jointPlacements[j]
        placements.append(np.r_[X.rotation.ravel(), X.translation])
        inertia = model.inertias[j]
        inertias.append(np.r_[inertia.mass, inertia.lever, inertia.inertia.ravel()])
        axes.append(model.joints[j].extract().axis if name == "JointModelRevoluteUnaligned" else np.zeros(3))
    feet = [model.frames[f] for f in foot_frames]
    foot_placements = np.array([np.r_[f.placement.rotation.ravel(), f.placement.translation] for f in feet])
    return (types, parents, np.array(placements), np.array(inertias), np.array(axes), np.asarray(model.armature, float),
            np.asarray(model.gravity.linear, float), [int(f.parentJoint) for f in feet], foot_placements,
            list(flat))


class NativeRobotDynamics(RobotDynamics):
    """The same terms, computed by the compiled core (native.py, wbc_core.cpp). The whole-body QP
    builds its matrices in that core too (`core`); M, h and the Jacobians are fetched only when
    Python asks for them (the Python QP path, the J^T f fallback)."""

    def __init__(self, robot: Robot, module):
        super().__init__(robot)
        self.core = module.WBCCore(*native_model_arrays(self.model, self.foot_frames, self.flat))

    def update(self, state: RobotState) -> None:
        self.q, self.v = self.robot.state_to_pin(state)
        self.R, self.foot_pos, rot, self.com, self.vcom = self.core.update(self.q, self.v)
        self.foot_rot = [rot[i].reshape(3, 3) if flat else None for i, flat in enumerate(self.flat)]

    # fetched from the core on each read (a copy): M, h, the stacked Jacobian and drift terms
    M = property(lambda self: self.core.M())
    h = property(lambda self: self.core.h())
    J_all = property(lambda self: self.core.J_all())
    Jdot_v_all = property(lambda self: self.core.Jdot_v_all())

    @property
    def J(self) -> list[np.ndarray]:
        J_all = self.J_all
        return [J_all[rows] for rows in self.foot_rows]

    @property
    def Jdot_v(self) -> list[np.ndarray]:
        Jdot_v_all = self.Jdot_v_all
        return [Jdot_v_all[rows] for rows in self.foot_rows]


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
            try:
                return NativeRobotDynamics(robot, module)
            except NativeUnsupported as exc:
                why = str(exc)
        if backend == "native":
            raise RuntimeError(f"the native whole-body QP core is not available: {why}")
    return RobotDynamics(robot)
