"""The Controller interface: RobotState + Command in, JointCommand out, once per control tick."""
from __future__ import annotations

import abc

from stridelab.models import Command, JointCommand, RobotState


class ControllerFault(RuntimeError):
    """A run-time fault the controller cannot handle (e.g. a NaN in the state): the run stops."""


class Controller(abc.ABC):
    control_dt: float = 0.002

    def reset(self, state: RobotState) -> None:
        """Called once before the first tick."""

    @abc.abstractmethod
    def act(self, state: RobotState, command: Command) -> JointCommand:
        """One control tick."""

    def stats(self) -> dict:
        """Solve times and fault counts, with METRICS.md key names."""
        return {}
