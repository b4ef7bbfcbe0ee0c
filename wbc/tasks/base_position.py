"""Base position and velocity: a PD toward the reference plus the MPC's feed-forward acceleration."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stridelab.models.types import cross3

from .base import Objective, Task, TaskContext


_ZERO3 = np.zeros(3)


@dataclass
class BasePositionTask(Task):
    kp: float = 100.0
    kd: float = 20.0
    weight: float = 1.0
    axes_weight: tuple = (1.0, 1.0, 1.0)
    native = True

    def add_native(self, core, references: dict) -> None:
        core.add_position(self.kp, self.kd, self.weight, np.asarray(self.axes_weight, float),
                          references["base_position"], references["base_velocity"],
                          references.get("base_acceleration", _ZERO3))

    def objective(self, ctx: TaskContext) -> Objective:
        dyn = ctx.dyn
        ref = ctx.references
        R = dyn.R
        v_local, w_local = dyn.v[0:3], dyn.v[3:6]
        p = dyn.q[0:3]
        v_world = R @ v_local
        acc_world = self.kp * (ref["base_position"] - p) + self.kd * (ref["base_velocity"] - v_world) \
            + ref.get("base_acceleration", _ZERO3)
        if getattr(self, "_W_for", None) != self.axes_weight:   # per-axis weights, kept
            self._W_for, self._W = self.axes_weight, np.diag(np.sqrt(self.axes_weight))
        W = self._W
        # Pinocchio's free-flyer acceleration is d/dt of the body-frame velocity:
        # qdd[0:3] = R^T a_world - omega_body x v_body
        b = R.T @ acc_world - cross3(w_local, v_local)
        # weight per world axis: rotate the rows (on qdd[0:3]) to world axes first
        return Objective(W @ R, W @ (R @ b), self.weight, start=0)
