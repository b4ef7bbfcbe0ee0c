"""Many environments per worker process: gymnasium's vector API over `workers` processes, each
stepping its share of the envs as a SyncVectorEnv (or the env's own batched class: `sync_vector_env`).

gymnasium's AsyncVectorEnv gives every env its own process, so every env step pays a round trip
through a pipe (measured here: two async workers stepped the LittleDog direct env at 1226 steps/s,
slower than one process alone at 1732). With M envs per worker, one round trip carries M steps,
and the cores stay busy with physics instead of messages. Results are the same as a
SyncVectorEnv over the same factories (same seeds, same actions, same observations, same
autoreset), which the tests check.

    envs = BatchedVectorEnv([lambda: make("littledog", "direct")] * 16, workers=2)

The calling process steps the first share itself (`caller_steps`, the default): of `workers`
processes stepping envs, one is the caller and the others are forked children. A step then sends
to and waits on one process fewer. On this 2-core machine (a virtual one) each wake-up of a
process on the other core cost 30-100 us, and the caller, sleeping in its wait, was woken too.

Workers are forked (Linux, the default here), so the factories need not be picklable.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import traceback
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space


def sync_vector_env(env_fns: Sequence[Callable[[], gym.Env]]) -> VectorEnv:
    """The envs of `env_fns` stepped in this process: a SyncVectorEnv, or the env's own vector
    class where it names one (`vector_env_class`: a class that steps many of it at once with the
    same results, e.g. envs/vector_env.py's)."""
    envs = [fn() for fn in env_fns]
    cls = getattr(envs[0], "vector_env_class", SyncVectorEnv) if envs else SyncVectorEnv
    return cls([lambda e=e: e for e in envs])


def _worker(conn, fns, core: int | None = None) -> None:
    if core is not None:
        os.sched_setaffinity(0, {core})
    try:
        envs = sync_vector_env(list(fns))
        conn.send(("ok", (envs.single_observation_space, envs.single_action_space, dict(envs.metadata))))
    except Exception:  # noqa: BLE001  (reported to the parent, which raises it)
        conn.send(("error", traceback.format_exc()))
        conn.close()
        return
    try:
        while True:
            cmd, data = conn.recv()
            if cmd == "step":
                conn.send(("ok", envs.step(data)))
            elif cmd == "reset":
                seeds, options = data
                conn.send(("ok", envs.reset(seed=seeds, options=options)))
            elif cmd == "close":
                envs.close()
                conn.send(("ok", None))
                return
            else:
                conn.send(("error", f"unknown command {cmd!r}"))
    except (EOFError, KeyboardInterrupt):
        return
    except Exception:  # noqa: BLE001
        conn.send(("error", traceback.format_exc()))


def _concat(parts: list) -> Any:
    """Concatenate batched observations (arrays or dicts of arrays) along the env axis."""
    first = parts[0]
    if isinstance(first, dict):
        return {k: _concat([p[k] for p in parts]) for k in first}
    return np.concatenate(parts, axis=0)


def _merge_infos(infos: list[dict], sizes: list[int]) -> dict:
    """SyncVectorEnv infos (key -> per-env array, '_key' -> mask) of several workers as one: a
    key one worker lacks is filled with zeros and a False mask for its envs."""
    keys: dict = {}
    for info in infos:
        keys.update(dict.fromkeys(info))
    merged = {}
    for key in keys:
        if all(key in info for info in infos):      # the common case: every worker has the key
            values = [info[key] for info in infos]
            merged[key] = (_merge_infos(values, sizes) if isinstance(values[0], dict)
                           else np.concatenate(values, axis=0))
            continue
        example = next(info[key] for info in infos if key in info)
        parts = []
        for info, n in zip(infos, sizes):
            if key in info:
                parts.append(info[key])
            elif isinstance(example, dict):
                parts.append(None)
            else:
                example = np.asarray(example)
                parts.append(np.zeros((n,) + example.shape[1:], dtype=example.dtype))
        if isinstance(example, dict):
            merged[key] = _merge_infos([p if p is not None else {} for p in parts], sizes)
        else:
            merged[key] = np.concatenate([np.asarray(p) for p in parts], axis=0)
    return merged


class BatchedVectorEnv(VectorEnv):
    """`len(env_fns)` envs over `workers` processes (default: one per CPU core, at most one per
    env), each a SyncVectorEnv (or the envs' batched class) over a contiguous share of the
    factories. With `caller_steps` the calling process steps the first share and `workers - 1`
    children the rest; without it, `workers` children step them all. Children are pinned to a
    core of their own where there are as many cores as workers (`pin_workers=False`: not); the
    caller is not pinned (its torch threads use every core), so it takes the core left free."""

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]], workers: int | None = None,
                 context: str | None = None, pin_workers: bool = True, caller_steps: bool = True):
        fns = list(env_fns)
        if not fns:
            raise ValueError("BatchedVectorEnv needs at least one env factory")
        workers = int(workers) if workers is not None else (os.cpu_count() or 1)
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        workers = min(workers, len(fns))
        bounds = np.linspace(0, len(fns), workers + 1).round().astype(int)
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self._sizes = [s.stop - s.start for s in self._slices]
        ctx = mp.get_context(context or ("fork" if "fork" in mp.get_all_start_methods() else None))
        self._conns, self._procs = [], []
        # Each child pinned to a core of its own where there are enough: on this 2-core machine,
        # in seven interleaved pairs of runs (LittleDog residual and direct envs), 2 pinned
        # workers stepped 1-27% more than 2 the scheduler moves around, in all seven. The
        # children take the last cores, leaving the first to the caller's share.
        cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        pin = pin_workers and len(cores) >= len(self._slices)
        self._local = None
        self._child_slices = self._slices[1:] if caller_steps else self._slices
        for w, s in enumerate(self._child_slices):
            parent, child = ctx.Pipe()
            core = cores[len(cores) - len(self._child_slices) + w] if pin else None
            proc = ctx.Process(target=_worker, args=(child, fns[s], core), daemon=True)
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        self.closed = False
        if caller_steps:
            try:
                self._local = sync_vector_env(fns[self._slices[0]])
            except Exception:
                self.close(terminate=True)
                raise
        spaces = self._gather()
        if self._local is not None:
            spaces.insert(0, (self._local.single_observation_space, self._local.single_action_space,
                              dict(self._local.metadata)))
        obs_space, act_space, metadata = spaces[0]
        self.num_envs = len(fns)
        self.single_observation_space = obs_space
        self.single_action_space = act_space
        self.observation_space = batch_space(obs_space, self.num_envs)
        self.action_space = batch_space(act_space, self.num_envs)
        self.metadata = metadata
        self.render_mode = None
        self._np_random = None

    def _gather(self) -> list:
        out = []
        errors = []
        for conn in self._conns:
            status, payload = conn.recv()
            if status == "error":
                errors.append(payload)
            out.append(payload)
        if errors:
            self.close(terminate=True)
            raise RuntimeError("a BatchedVectorEnv worker failed:\n" + errors[0])
        return out

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]   # as SyncVectorEnv does
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        for conn, s in zip(self._conns, self._child_slices):
            conn.send(("reset", (seeds[s], options)))
        local = [self._local.reset(seed=seeds[self._slices[0]], options=options)] if self._local is not None else []
        parts = local + self._gather()
        return _concat([p[0] for p in parts]), _merge_infos([p[1] for p in parts], self._sizes)

    def step(self, actions):
        actions = np.asarray(actions)
        for conn, s in zip(self._conns, self._child_slices):
            conn.send(("step", actions[s]))
        # the caller's share while the children step theirs
        local = [self._local.step(actions[self._slices[0]])] if self._local is not None else []
        parts = local + self._gather()
        obs = _concat([p[0] for p in parts])
        rewards, terminated, truncated = (np.concatenate([p[k] for p in parts]) for k in (1, 2, 3))
        return obs, rewards, terminated, truncated, _merge_infos([p[4] for p in parts], self._sizes)

    def close(self, terminate: bool = False, **kwargs) -> None:
        if getattr(self, "closed", True):
            return
        self.closed = True
        if self._local is not None:
            self._local.close()
        for conn, proc in zip(self._conns, self._procs):
            if not terminate and proc.is_alive():
                try:
                    conn.send(("close", None))
                    if conn.poll(10):
                        conn.recv()
                except (BrokenPipeError, EOFError, OSError):
                    pass
            conn.close()
        for proc in self._procs:
            proc.join(timeout=5 if not terminate else 0.5)
            if proc.is_alive():
                proc.terminate()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001  (interpreter shutdown)
            pass
