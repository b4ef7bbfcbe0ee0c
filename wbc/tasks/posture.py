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

    def objective(self, ctx: TaskContext) -> Objective:
        dyn = ctx.dyn
        n = dyn.nv - 6
        q_ref = ctx.references["posture"]
        qdd_des = self.kp * (q_ref - dyn.q[7:]) - self.kd * dyn.v[6:]
        if getattr(self, "_w", None) is None or self._w.shape[0] != n:   # built once
            self._w = np.ones(n) if self.joint_weights is None else np.sqrt(self.joint_weights)
        return Objective(self._w, qdd_des * self._w, self.weight, start=6)   # diagonal rows
