"""Checkpoints, observation/action layouts and scalar logs.

* A training folder holds two files. `checkpoint.pt` is the policy: actor, observation normaliser,
  config, layout and step counters, a few hundred kB, all that eval and export read. `resume.pt` is
  the whole training state (the policy's entries too, plus critic, target networks, optimisers, the
  replay buffer's filled rows and the RNG states), which is what `resume` reads. `save_run` writes
  resume.pt first, then checkpoint.pt; as resume.pt is complete on its own, a kill between the two
  writes never pairs states of different steps. A single-file checkpoint.pt of earlier runs (policy
  and training state in one) still loads for eval, export and resume.
* `save(path, state)` writes atomically: a temp file in the same folder, fsync, then `os.replace`, so a
  kill at any moment leaves either the previous checkpoint or the new one, never a torn file.
* `Layout` records what the networks were built for (actor/critic observation shapes, action shape and
  bounds, optional names and metadata such as the robot). `load(path, expected_layout)` refuses a
  checkpoint whose layout differs, with a ValueError naming each difference.
* `ScalarLogger` writes a CSV of the logged scalars and, if the `tensorboard` package is importable,
  TensorBoard event files of the same scalars.
"""
from __future__ import annotations

import csv
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_NAME = "checkpoint.pt"
RESUME_NAME = "resume.pt"


@dataclass
class Layout:
    actor_obs_shape: tuple[int, ...]
    critic_obs_shape: tuple[int, ...]
    action_shape: tuple[int, ...]
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    actor_obs_names: tuple[str, ...] | None = None
    critic_obs_names: tuple[str, ...] | None = None
    action_names: tuple[str, ...] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)  # e.g. {"robot": "littledog", "mode": "residual"}

    @classmethod
    def from_spaces(cls, actor_space, critic_space, action_space, names: dict | None = None,
                    metadata: dict | None = None) -> "Layout":
        names = names or {}
        tup = lambda x: None if x is None else tuple(x)  # noqa: E731
        return cls(tuple(actor_space.shape), tuple(critic_space.shape), tuple(action_space.shape),
                   tuple(float(v) for v in action_space.low.reshape(-1)),
                   tuple(float(v) for v in action_space.high.reshape(-1)),
                   tup(names.get("actor")), tup(names.get("critic")), tup(names.get("action")),
                   dict(metadata or {}))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Layout":
        d = dict(d)
        for k in ("actor_obs_shape", "critic_obs_shape", "action_shape", "action_low", "action_high",
                  "actor_obs_names", "critic_obs_names", "action_names"):
            if d.get(k) is not None:
                d[k] = tuple(d[k])
        return cls(**d)

    def differences(self, other: "Layout") -> list[str]:
        """Human-readable differences (self = checkpoint, other = expected). Names and metadata are
        compared only where both sides give them."""
        out = []
        for k, mine in asdict(self).items():
            theirs = getattr(other, k)
            if k == "metadata":
                for key in sorted(set(mine) & set(theirs)):
                    if mine[key] != theirs[key]:
                        out.append(f"metadata[{key!r}]: checkpoint {mine[key]!r} vs expected {theirs[key]!r}")
                continue
            if k.endswith("_names") and (mine is None or theirs is None):
                continue
            if k in ("action_low", "action_high"):
                if len(mine) == len(theirs) and all(abs(a - b) <= 1e-6 * max(1.0, abs(b)) for a, b in zip(mine, theirs)):
                    continue
            if tuple(mine) != tuple(theirs):
                out.append(f"{k}: checkpoint {tuple(mine)} vs expected {tuple(theirs)}")
        return out


def save(path: str | os.PathLike, state: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    for stale in path.parent.glob(f".{path.name}.*.tmp"):  # left by a save that was killed mid-write
        try:
            stale.unlink()
        except OSError:
            pass


def save_run(out_dir: str | os.PathLike, policy: dict, training: dict) -> Path:
    """Write out_dir/resume.pt (policy and training state together), then out_dir/checkpoint.pt
    (the policy alone). Returns the checkpoint's path."""
    out_dir = Path(out_dir)
    save(out_dir / RESUME_NAME, {**policy, **training})
    save(out_dir / CHECKPOINT_NAME, policy)
    return out_dir / CHECKPOINT_NAME


def has_training_state(state: dict) -> bool:
    """True for resume.pt and for single-file checkpoints of earlier runs; False for a policy checkpoint."""
    return "critic" in state


def load_resume(out_dir: str | os.PathLike, expected_layout: Layout | None = None,
                map_location: str | torch.device = "cpu") -> dict | None:
    """The training state of the run in out_dir: resume.pt, else a single-file checkpoint.pt of an
    earlier run; None when the folder holds no checkpoint. A folder with a policy checkpoint but no
    resume.pt is refused with a ValueError that says so."""
    out_dir = Path(out_dir)
    if (out_dir / RESUME_NAME).is_file():
        return load(out_dir / RESUME_NAME, expected_layout, map_location)
    if not (out_dir / CHECKPOINT_NAME).is_file():
        return None
    state = load(out_dir / CHECKPOINT_NAME, expected_layout, map_location)
    if not has_training_state(state):
        raise ValueError(f"{out_dir} has a policy checkpoint ({CHECKPOINT_NAME}) but no {RESUME_NAME} (critic, "
                         f"optimisers, replay buffer), so its training cannot be resumed; train into a new folder")
    return state


def load(path: str | os.PathLike, expected_layout: Layout | None = None,
         map_location: str | torch.device = "cpu", mmap: bool = False) -> dict:
    """`mmap=True` maps the tensors instead of reading them (for reading a few entries of a large
    single-file checkpoint, e.g. the actor, without the memory for all of it)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    # our own file: RNG states and config dicts need the full unpickler
    state = torch.load(path, map_location=map_location, weights_only=False, mmap=mmap)
    if expected_layout is not None:
        diffs = Layout.from_dict(state["layout"]).differences(expected_layout)
        if diffs:
            raise ValueError(f"checkpoint {path} was made for a different observation/action layout: "
                             + "; ".join(diffs))
    return state


class ScalarLogger:
    """CSV (always) + TensorBoard (when installed) of the same scalars. Appends on resume."""

    def __init__(self, out_dir: str | os.PathLike | None, columns: list[str]):
        self.columns = ["step", "wall_s"] + [c for c in columns if c not in ("step", "wall_s")]
        self.file = None
        self.tb = None
        if out_dir is None:
            return
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / "scalars.csv"
        new = not path.exists() or path.stat().st_size == 0
        self.file = open(path, "a", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=self.columns, extrasaction="ignore")
        if new:
            self.writer.writeheader()
        try:
            from torch.utils.tensorboard import SummaryWriter
            self.tb = SummaryWriter(str(out_dir / "tensorboard"))
        except ImportError:
            self.tb = None

    def log(self, step: int, wall_s: float, **scalars: float) -> None:
        if self.file is None:
            return
        self.writer.writerow({"step": step, "wall_s": f"{wall_s:.3f}", **scalars})
        self.file.flush()
        if self.tb is not None:
            for k, v in scalars.items():
                self.tb.add_scalar(k, v, step)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
        if self.tb is not None:
            self.tb.close()
