"""Runs, metrics, command scripts and reports."""
from .commands import CommandSchedule, check_command, load_commands
from .metrics import MetricsRecorder
from .runner import RunOptions, run_controller

__all__ = ["CommandSchedule", "MetricsRecorder", "RunOptions", "check_command", "load_commands", "run_controller"]
