"""Swing feet: track each swinging foot's trajectory with a PD in world axes.

Only the directions the leg itself can move the foot in are tracked: the task rows are projected
onto the range of the leg's own Jacobian columns. A leg without an abduction joint (Ji-Dog 8)
cannot move its foot sideways; asking for it anyway makes the QP roll and yaw the whole base
to place the foot, at the expense of the base tasks.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .base import Objective, Task, TaskContext


@dataclass
class SwingFootTask(Task):
    kp: float = 400.0
    kd: float = 40.0
    weight: float = 100.0
    leg_dofs: list = field(default_factory=list)   # per foot: velocity indices of its leg joints
    # flat soles: also hold the sole level and heading with the body (flat touch-down)
    orientation_kp: float = 300.0
    orientation_kd: float = 35.0
    native = True

    def add_native(self, core, references: dict) -> None:
        targets = references.get("swing")
        if not targets:
            return
        if getattr(self, "_dofs_in", None) is not core:     # the leg columns, handed over once
            core.set_leg_dofs([[int(k) for k in dofs] for dofs in self.leg_dofs])
            self._dofs_in = core
        core.add_swing(self.kp, self.kd, self.weight, self.orientation_kp, self.orientation_kd, targets,
                       references.get("sole_rotation"))

    def objective(self, ctx: TaskContext) -> Objective | None:
        targets = ctx.references.get("swing", {})   # foot -> (p, v, a) in world
        if not targets:
            return None
        dyn = ctx.dyn
        rows, rhs = [], []
        for i, (p_ref, v_ref, a_ref) in targets.items():
            J = dyn.J[i][:3]
            p = dyn.foot_pos[i]
            v = J @ dyn.v
            a_des = a_ref + self.kp * (p_ref - p) + self.kd * (v_ref - v)
            A = J                                   # on qdd (columns 0..nv)
            b = a_des - dyn.Jdot_v[i][:3]
            if self.leg_dofs and len(self.leg_dofs[i]) < 3:
                U, sing, _ = np.linalg.svd(J[:, self.leg_dofs[i]], full_matrices=False)
                U = U[:, sing > 1e-6 * max(sing.max(), 1e-12)]
                if U.shape[1] < 3:          # project onto what the leg can do
                    A, b = U.T @ A, U.T @ b
            rows.append(A)
            rhs.append(b)
            if dyn.flat[i] and "sole_rotation" in ctx.references:
                Ja = dyn.J[i][3:6]
                R = dyn.foot_rot[i]
                err = pin.log3(ctx.references["sole_rotation"] @ R.T)    # world-frame error
                alpha = self.orientation_kp * err - self.orientation_kd * (Ja @ dyn.v)
                rows.append(Ja)
                rhs.append(alpha - dyn.Jdot_v[i][3:6])
        return Objective(np.vstack(rows), np.concatenate(rhs), self.weight)
