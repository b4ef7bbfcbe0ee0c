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

    def after_command(self) -> None:
        """Work put off until this tick's command has gone out; a real-time runner calls it
        after publishing (sdk/deploy.py), and the next `act` does it first where none did. The
        reference controller solves a deferred MPC here (`ReferenceConfig.defer_mpc`)."""

    def stats(self) -> dict:
        """Solve times and fault counts, with docs/metrics.md key names."""
        return {}
