"""Timed command scripts (`stridelab walk --commands FILE`): velocity, yaw rate and gait changes.

A TOML file of `[[command]]` tables, each with `t` (s) and any of `vx`, `vy`, `yaw_rate`, `gait`;
a key left out keeps its previous value:

    [[command]]
    t = 0.0
    gait = "stand"

    [[command]]
    t = 2.0
    gait = "trot"
    vx = 0.2
"""
from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from stridelab.models import Command, UserError
from stridelab.mpc import gait_names

KEYS = {"t", "vx", "vy", "yaw_rate", "gait"}


@dataclass
class CommandSchedule:
    """(time, Command) pairs in time order; `at(t)` is the command in force at time t."""

    entries: list

    def at(self, t: float) -> Command:
        current = self.entries[0][1]
        for start, command in self.entries:
            if start <= t + 1e-9:
                current = command
            else:
                break
        return current

    @property
    def constant(self) -> tuple | None:
        if len(self.entries) == 1:
            c = self.entries[0][1]
            return (c.vx, c.vy, c.yaw_rate)
        return None

    @classmethod
    def constant_command(cls, command: Command) -> "CommandSchedule":
        return cls([(0.0, command)])


def check_command(command: Command, spec, where: str = "command") -> None:
    """Refuse what the robot cannot do: unknown gaits and speeds beyond the spec's limits."""
    if command.gait is not None and command.gait not in gait_names(spec.kind):
        raise UserError(f"{where}: unknown gait '{command.gait}'; choose one of: {', '.join(gait_names(spec.kind))}")
    limits = spec.limits
    for key, value in (("max_vx", command.vx), ("max_vy", command.vy), ("max_yaw_rate", command.yaw_rate)):
        limit = limits.get(key)
        if limit is not None and abs(value) > limit + 1e-12:
            name = key[4:].replace("_", " ")
            raise UserError(f"{where}: {name} {value} is beyond {spec.name}'s limit of +-{limit} "
                            f"(spec [limits] {key}); ask for less")


def load_commands(path: str | Path, spec, default: Command) -> CommandSchedule:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"commands file '{path}' does not exist")
    try:
        if path.suffix == ".json":
            raw = {"command": json.loads(path.read_text())}
        else:
            raw = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"commands file '{path}' is malformed: {exc}") from None
    rows = raw.get("command")
    if not isinstance(rows, list) or not rows:
        raise UserError(f"commands file '{path}' needs one or more [[command]] tables with a time 't'")
    entries, current, last_t = [], default, -1.0
    for i, row in enumerate(rows):
        where = f"commands file '{path.name}', command {i + 1}"
        if not isinstance(row, dict):
            raise UserError(f"{where}: must be a table")
        unknown = set(row) - KEYS
        if unknown:
            raise UserError(f"{where}: unknown key(s) {sorted(unknown)}; valid: {sorted(KEYS)}")
        if "t" not in row or not isinstance(row["t"], (int, float)) or isinstance(row["t"], bool):
            raise UserError(f"{where}: needs a time 't' in seconds")
        if row["t"] < 0 or row["t"] <= last_t:
            raise UserError(f"{where}: times must start at >= 0 and increase (got t = {row['t']})")
        last_t = float(row["t"])
        change = {}
        for key in ("vx", "vy", "yaw_rate"):
            if key in row:
                if not isinstance(row[key], (int, float)) or isinstance(row[key], bool):
                    raise UserError(f"{where}: '{key}' must be a number")
                change[key] = float(row[key])
        if "gait" in row:
            if not isinstance(row["gait"], str):
                raise UserError(f"{where}: 'gait' must be a name")
            change["gait"] = row["gait"]
        current = replace(current, **change)
        check_command(current, spec, where)
        entries.append((last_t, current))
    if entries[0][0] > 0:
        entries.insert(0, (0.0, default))
    return CommandSchedule(entries)
