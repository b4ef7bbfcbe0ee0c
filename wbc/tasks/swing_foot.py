"""Swing feet: track each swinging foot's trajectory with a PD in world axes."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Objective, Task, TaskContext


@dataclass
class SwingFootTask(Task):
    kp: float = 400.0
    kd: float = 40.0
    weight: float = 100.0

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
            A = np.zeros((3, ctx.n_vars))
            A[:, : dyn.nv] = J
            rows.append(A)
            rhs.append(a_des - dyn.Jdot_v[i][:3])
        return Objective(np.vstack(rows), np.concatenate(rhs), self.weight)
