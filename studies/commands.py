"""Timed command scripts: the schedules live in stridelab.control.commands (the deploy runner in sdk/
reads them too, and sdk/ may not import studies/); re-exported here for `stridelab walk` and studies."""
from stridelab.control.commands import KEYS, CommandSchedule, check_command, load_commands

__all__ = ["KEYS", "CommandSchedule", "check_command", "load_commands"]
