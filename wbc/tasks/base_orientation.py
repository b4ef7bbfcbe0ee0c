"""Base orientation: a PD on SO(3) toward the reference attitude, as a base angular acceleration."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .base import Objective, Task, TaskContext


_EYE3 = np.eye(3)
_ZERO3 = np.zeros(3)
_ONES3 = np.ones(3)                 # the diagonal of I: the QP adds a diagonal without a product


@dataclass
class BaseOrientationTask(Task):
    kp: float = 150.0
    kd: float = 20.0
    weight: float = 1.0
    native = True

    def add_native(self, core, references: dict) -> None:
        core.add_orientation(self.kp, self.kd, self.weight, references["base_rotation"],
                             references.get("base_omega", _ZERO3), references.get("base_alpha"),
                             references.get("support_axis"))

    def objective(self, ctx: TaskContext) -> Objective:
        dyn = ctx.dyn
        ref = ctx.references
        R = dyn.R
        omega_world = R @ dyn.v[3:6]
        error = pin.log3(ref["base_rotation"] @ R.T)        # world-frame rotation error
        alpha_world = self.kp * error + self.kd * (ref.get("base_omega", _ZERO3) - omega_world)
        if "base_alpha" in ref:
            alpha_world += ref["base_alpha"]
        # qdd[3:6] is the body-frame angular acceleration
        axis = ref.get("support_axis")
        if axis is None:
            return Objective(_ONES3, R.T @ alpha_world, self.weight, start=3)
        # Two point feet whose forces cannot hold the rotation about the line through them (the
        # controller sets `support_axis` then; ReferenceController._unheld_support_axis says
        # when): that rotation is not asked for. Rows in world axes: P R qdd_ang = P alpha.
        P = _EYE3 - np.outer(axis, axis)
        return Objective(P @ R, P @ alpha_world, self.weight, start=3)
