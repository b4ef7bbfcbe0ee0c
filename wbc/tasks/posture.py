"""Posture: joints toward a reference posture (the spec's home, or the variant's arm pose)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Objective, Task, TaskContext


@dataclass
class PostureTask(Task):
    kp: float = 50.0
    kd: float = 10.0
    weight: float = 1e-3
    joint_weights: np.ndarray | None = None   # per joint, e.g. heavier on waist/arms of a humanoid
    native = True

    def _row_weights(self, n: int) -> np.ndarray:
        if getattr(self, "_w", None) is None or self._w.shape[0] != n:   # built once
            self._w = np.ones(n) if self.joint_weights is None else np.sqrt(self.joint_weights)
        return self._w

    def objective(self, ctx: TaskContext) -> Objective:
        dyn = ctx.dyn
        q_ref = ctx.references["posture"]
        qdd_des = self.kp * (q_ref - dyn.q[7:]) - self.kd * dyn.v[6:]
        w = self._row_weights(dyn.nv - 6)
        return Objective(w, qdd_des * w, self.weight, start=6)   # diagonal rows

    def add_native(self, core, references: dict) -> None:
        core.add_posture(self.kp, self.kd, self.weight, self._row_weights(core.nv - 6), references["posture"])
