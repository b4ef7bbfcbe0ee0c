"""Force tracking: stay close to the MPC's planned contact wrenches."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Objective, Task, TaskContext


@dataclass
class ForceTrackingTask(Task):
    weight: float = 1e-2

    def objective(self, ctx: TaskContext) -> Objective | None:
        planned = ctx.references.get("wrenches")    # foot -> wrench (3 or 6)
        if not ctx.force_offsets or planned is None:
            return None
        rows, rhs = [], []
        for i, off in ctx.force_offsets.items():
            w = planned[i]
            A = np.zeros((len(w), ctx.n_vars))
            A[:, off:off + len(w)] = np.eye(len(w))
            rows.append(A)
            rhs.append(w)
        return Objective(np.vstack(rows), np.concatenate(rhs), self.weight)
