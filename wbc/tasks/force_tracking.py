"""Force tracking: stay close to the MPC's planned contact wrenches."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Objective, Task, TaskContext


@dataclass
class ForceTrackingTask(Task):
    weight: float = 1e-2
    # > 0: each foot's tangential force (x, y) costs `weight + tangential_weight` and is pulled
    # toward its load share (planned normal force over their sum) of the plan's total tangential
    # force, scaled by 1 / sqrt(1 + tangential_weight / weight): at the static gaits' weights
    # (1e-2, 2) that is 7% of the share, so nearly toward zero. Used when the base position task
    # leads (static gaits): there the QP had put a lightly loaded stance foot on the edge of its
    # friction cone ([0.32, -0.32, 0.81] N), the foot crept up 30 um and lost contact for a tick,
    # and the crawl's support triangle went with it. Measured alternatives (README): exactly
    # toward zero, the stand -> crawl script fell from home; toward the full share, the crawl fell.
    tangential_weight: float = 0.0

    native = True

    def __post_init__(self):
        self._ones: dict[int, np.ndarray] = {}

    def add_native(self, core, references: dict) -> None:
        planned = references.get("wrenches")
        if planned is not None:
            core.add_force(self.weight, self.tangential_weight, planned)

    def objective(self, ctx: TaskContext) -> Objective | None:
        planned = ctx.references.get("wrenches")    # foot -> wrench (3 or 6): a dict, or an array's rows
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
        if self.tangential_weight <= 0:
            return Objective(ones, b, self.weight, start=first)   # identity rows, as a diagonal
        diagonal = ones.copy()
        offsets = np.array(list(ctx.force_offsets.values())) - first
        tangential = np.concatenate((offsets, offsets + 1))
        diagonal[tangential] = np.sqrt(1.0 + self.tangential_weight / self.weight)
        fz = np.maximum(b[offsets + 2], 0.0)
        share = fz / max(fz.sum(), 1e-9)
        b[offsets], b[offsets + 1] = share * b[offsets].sum(), share * b[offsets + 1].sum()
        return Objective(diagonal, b, self.weight, start=first)
