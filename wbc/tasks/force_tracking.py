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
        # the wrench blocks are contiguous after qdd: one identity block over all of them
        first = min(ctx.force_offsets.values())
        b = np.zeros(ctx.n_vars - first)
        for i, off in ctx.force_offsets.items():
            w = planned[i]
            b[off - first:off - first + len(w)] = w
        return Objective(np.eye(len(b)), b, self.weight, start=first)
