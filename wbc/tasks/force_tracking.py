"""Force tracking: stay close to the MPC's planned contact wrenches."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Objective, Task, TaskContext


@dataclass
class ForceTrackingTask(Task):
    weight: float = 1e-2

    def __post_init__(self):
        self._ones: dict[int, np.ndarray] = {}

    def objective(self, ctx: TaskContext) -> Objective | None:
        planned = ctx.references.get("wrenches")    # foot -> wrench (3 or 6)
        if not ctx.force_offsets or planned is None:
            return None
        # the wrench blocks are contiguous after qdd: one identity block over all of them
        first = ctx.dyn.nv                          # wrench blocks start right after qdd
        b = np.zeros(ctx.n_vars - first)
        for i, off in ctx.force_offsets.items():
            w = planned[i]
            b[off - first:off - first + len(w)] = w
        ones = self._ones.get(len(b))
        if ones is None:
            ones = self._ones[len(b)] = np.ones(len(b))
        return Objective(ones, b, self.weight, start=first)       # identity rows, as a diagonal
