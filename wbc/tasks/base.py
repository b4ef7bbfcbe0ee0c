"""The task interface: a task gives weighted least-squares rows on the QP variables."""
from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class Objective(NamedTuple):   # a tuple: several are made every tick, a frozen dataclass costs 3x
    """weight * || A x[start:start + A.shape[1]] - b ||^2

    `start` lets a task that touches a few variables (the base's 3 linear accelerations, one
    foot's force) give only those columns instead of a full-width matrix of zeros. A 1-D `A` is
    the diagonal of a diagonal A (posture, force tracking): the QP adds it without a product."""

    A: np.ndarray
    b: np.ndarray
    weight: float
    start: int = 0


@dataclass
class TaskContext:
    """What tasks read: the dynamics terms, the variable layout and the references."""

    dyn: object                     # RobotDynamics, updated this tick
    n_vars: int
    force_offsets: dict             # foot index -> column of its wrench in x (stance feet only)
    references: dict                # task-specific references, filled by the controller


class Task(abc.ABC):
    weight: float = 1.0
    # True where the task has a twin in the compiled core (wbc_core.cpp) and `add_native`
    # hands it this tick's numbers; a QP with any task without one builds in Python
    native = False

    def add_native(self, core, references: dict) -> None:
        """Add this tick's rows in the compiled core (the same rows as `objective`)."""
        raise NotImplementedError

    @abc.abstractmethod
    def objective(self, ctx: TaskContext) -> Objective | None:
        """Rows for this tick, or None when the task has nothing to do (e.g. no swing foot)."""
