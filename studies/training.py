"""Training and evaluation of residual and pure-RL policies (the engine behind `stridelab train`,
`stridelab eval` and benchmarks/residual_learning.py).

    history = train_policy("littledog", "residual", "td3", steps=50_000, out="runs/ld")
    result = evaluate(EnvConfig(robot="littledog", mode="residual"), policy, episodes=20)

A train config file (TOML) has an [env] table (envs/locomotion_env.py EnvConfig fields) and a
[td3] or [ppo] table (rl/td3.py TD3Config, rl/ppo.py PPOConfig fields); the command line's --steps,
--envs and --seed win over the file. The checkpoint records the env config, so `evaluate` and the
deploy path rebuild exactly the environment a policy was trained in. A training folder holds
checkpoint.pt (the policy: what eval and export read) and resume.pt (the training state: what a
resume reads); see rl/checkpoint.py.

Evaluation measures with the same MetricsRecorder as `stridelab walk` (docs/metrics.md), fed every
control tick from the environment's tick hook; episodes use held-out seeds (from 100000; training
seeds are small integers).
"""
from __future__ import annotations

import math
import time
from dataclasses import fields
from pathlib import Path
from typing import Callable

import numpy as np

from stridelab.envs import EnvConfig, LocomotionEnv
from stridelab.models import UserError, read_toml
from stridelab.rl import ppo, td3
from stridelab.rl.checkpoint import CHECKPOINT_NAME, RESUME_NAME

from .metrics import MetricsRecorder

ALGOS = {"td3": (td3.TD3Config, td3.train), "ppo": (ppo.PPOConfig, ppo.train)}
# TD3's defaults for a joint-level residual (torques or joint targets added to the reference's), the
# settings that train LittleDog's (benchmarks/residual_learning.py, residual_td3_joint): exploration
# within a tenth of the action range, 10k env steps of critic-only burn-in, the anchored actor loss.
# With TD3's plain defaults such a residual's episodes collapse once the actor learns (docs/rl.md).
# A config file's [td3] table overrides each of them.
JOINT_RESIDUAL_TD3 = {"noise_max": 0.1, "actor_starts": 10_000, "action_l2": 0.4}
EVAL_SEED = 100_000


def load_train_config(path: str | Path | None) -> dict:
    if path is None:
        return {}
    raw = read_toml(path, "config file")
    unknown = sorted(set(raw) - {"env", "td3", "ppo"})
    if unknown:
        raise UserError(f"config file '{path}': unknown table(s) {', '.join(unknown)}; use [env], [td3], [ppo]")
    return raw


VECTORIZATIONS = ("sync", "async", "batched")


def _algo_config(algo: str, table: dict, **fixed):
    if algo not in ALGOS:
        raise UserError(f"unknown algorithm '{algo}'; use one of {', '.join(ALGOS)}")
    cls = ALGOS[algo][0]
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(table) - known)
    if unknown:
        raise UserError(f"[{algo}] has unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    values.update({k: v for k, v in fixed.items() if v is not None})
    if values.get("vectorization", "sync") not in VECTORIZATIONS:
        raise UserError(f"[{algo}] vectorization = {values['vectorization']!r}: use one of {', '.join(VECTORIZATIONS)}")
    for key in ("action_l2", "actor_starts"):      # TD3's residual settings: 0 turns each off
        v = values.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0):
            raise UserError(f"[{algo}] {key} = {v!r}: give a number >= 0 (0 turns it off)")
    workers = values.get("workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise UserError(f"[{algo}] workers = {workers!r}: give a whole number of worker processes >= 1")
    return cls(**values)


def env_config(robot: str, mode: str, table: dict | None = None, variant: str | None = None) -> EnvConfig:
    d = dict(table or {})
    d.update({"robot": robot, "mode": mode})
    if variant is not None:
        d["variant"] = variant
    return EnvConfig.from_dict(d)


def train_policy(robot: str, mode: str, algo: str, steps: int, envs: int = 2, config: dict | None = None,
                 out: str | Path | None = None, resume: bool = False, budget_s: float | None = None,
                 seed: int | None = None, variant: str | None = None, vectorization: str | None = None,
                 on_log: Callable[[int, dict, float], None] | None = None,
                 on_progress: Callable[[int], None] | None = None):
    """Train; stops at `steps` env steps or after `budget_s` seconds of training, whichever first.
    `on_log(step, scalars, wall_s)` is called at each log row, `on_progress(step)` after every
    vector-env step. Returns rl's History (steps, return, wall_s, losses; .checkpoint)."""
    config = config or {}
    ecfg = env_config(robot, mode, config.get("env"), variant)
    probe = LocomotionEnv(ecfg)           # names and metadata for the checkpoint's layout
    names, metadata = probe.obs_names, probe.layout_metadata()
    joint_residual = mode == "residual" and probe.action_config.kind != "reference"
    probe.close()
    if out is not None:                   # after the checks above: a mistake leaves no empty folder
        try:
            Path(out).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create the output folder '{out}': {exc.strerror}; choose a writable --out") from None
    # batched: one worker per core (rl/vector.py); a config's own [algo] vectorization is kept
    vec = vectorization or config.get(algo, {}).get("vectorization") or ("batched" if envs > 1 else "sync")
    table = config.get(algo, {})
    if algo == "td3" and joint_residual:
        table = {**JOINT_RESIDUAL_TD3, **table}
    cfg = _algo_config(algo, table, total_steps=steps, envs=envs, seed=seed, vectorization=vec)
    cfg.obs_names, cfg.metadata = names, metadata
    t0 = time.perf_counter()

    def callback(step: int, scalars: dict) -> bool:
        wall = time.perf_counter() - t0
        if on_log is not None:
            on_log(step, scalars, wall)
        return budget_s is not None and wall >= budget_s

    factories = [lambda: LocomotionEnv(ecfg) for _ in range(envs)]
    if resume and out is not None:
        _check_resume(Path(out), metadata, algo)
    try:
        return ALGOS[algo][1](factories, cfg, out_dir=out, callback=callback, resume=resume, progress=on_progress)
    except ValueError as exc:
        if any(word in str(exc) for word in ("layout", "checkpoint", "resume")):
            raise UserError(str(exc)) from None
        raise


def _check_resume(out: Path, metadata: dict, algo: str) -> None:
    """A resume refuses a folder whose training state is missing, or a checkpoint of another robot
    or mode, with the differences named. Reads the small policy checkpoint where there is one."""
    from stridelab.rl import checkpoint as ckpt
    path = out / CHECKPOINT_NAME
    if not path.is_file():
        path = out / RESUME_NAME
        if not path.is_file():
            return                   # nothing to resume: a fresh run
    for p in (path, out / RESUME_NAME):   # mapped, not read: cheap also for a large resume.pt
        if not p.is_file():
            continue
        try:
            loaded = ckpt.load(p, mmap=True)
        except Exception as exc:         # a torn or foreign file
            raise UserError(f"cannot resume from {p}: it is not a stridelab checkpoint ({exc.__class__.__name__}); "
                            f"use a new --out folder") from None
        if p == path:
            s = loaded
    if not (out / RESUME_NAME).is_file() and not ckpt.has_training_state(s):
        raise UserError(f"cannot resume from {out}: it has {CHECKPOINT_NAME} (the policy) but no {RESUME_NAME} "
                        f"(critic, optimisers, replay buffer); train into a new --out folder")
    if s.get("algo") != algo:
        raise UserError(f"cannot resume from {out}: it is a {s.get('algo')} run, not {algo}; resume with --algo "
                        f"{s.get('algo')} or use a new --out folder")
    old = s["layout"].get("metadata", {})
    diffs = [f"{k}: checkpoint {old.get(k)!r}, now {metadata.get(k)!r}"
             for k in ("robot", "variant", "gait") if old.get(k) != metadata.get(k)]
    if old.get("action", {}).get("mode") != metadata["action"]["mode"]:
        diffs.append(f"mode: checkpoint {old.get('action', {}).get('mode')!r}, now {metadata['action']['mode']!r}")
    if diffs:
        raise UserError(f"cannot resume from {path}: it was trained for another setup ({'; '.join(diffs)}); "
                        f"use a new --out folder")


# --- evaluation ---------------------------------------------------------------------------------
def checkpoint_env_config(checkpoint: str | Path) -> tuple[EnvConfig, dict]:
    from stridelab.rl import checkpoint as ckpt
    from stridelab.rl.export import is_pt2
    path = checkpoint_file(checkpoint)
    if is_pt2(path):
        raise UserError(f"'{checkpoint}' is an exported policy (.pt2); give the checkpoint.pt it was exported from, "
                        f"or its training folder")
    try:
        s = ckpt.load(path, mmap=True)   # mapped: a large single-file checkpoint costs no memory
    except Exception as exc:  # a torn or foreign file
        raise UserError(f"'{checkpoint}' is not a stridelab checkpoint ({exc.__class__.__name__}); "
                        f"give the checkpoint.pt that `stridelab train` wrote") from None
    meta = s.get("layout", {}).get("metadata", {})
    if "env" not in meta:
        raise UserError(f"'{checkpoint}' has no environment record; it was not written by `stridelab train`")
    return EnvConfig.from_dict(meta["env"]), s


def checkpoint_file(checkpoint: str | Path) -> Path:
    """The checkpoint.pt that `checkpoint` (the file or its training folder) names; a UserError that
    says what to give instead when there is none."""
    path = Path(checkpoint)
    if path.is_dir():
        if (path / CHECKPOINT_NAME).is_file():
            return path / CHECKPOINT_NAME
        runs = sorted(p.parent.name for p in path.glob(f"*/{CHECKPOINT_NAME}"))
        if runs:
            shown = ", ".join(str(path / r) for r in runs[:3]) + (", ..." if len(runs) > 3 else "")
            raise UserError(f"'{checkpoint}' holds no {CHECKPOINT_NAME} but its subfolders do; give one of them "
                            f"({shown})")
        raise UserError(f"no checkpoint at '{checkpoint}': the folder holds no {CHECKPOINT_NAME}; give the --out "
                        f"folder of a `stridelab train` run or its checkpoint.pt")
    if not path.is_file():
        raise UserError(f"no checkpoint at '{checkpoint}'; give a checkpoint.pt file or its training folder")
    return path


def policy_from_checkpoint(checkpoint: str | Path):
    from stridelab.rl.export import policy_from_checkpoint as load
    return load(checkpoint_file(checkpoint))


def evaluate(config: EnvConfig, policy=None, episodes: int = 20, seed: int = EVAL_SEED,
             video: str | None = None, on_episode: Callable[[int], None] | None = None) -> dict:
    """Run `episodes` episodes (seeds seed, seed+1, ...) with `policy` (actor obs tensor -> action
    tensor; None: zero action, i.e. the bare reference in residual mode) and measure them.

    Returns the `stridelab walk` keys averaged over episodes (fell: any episode fell), plus
    return_mean, fall_rate and one summary per episode under "episodes"."""
    import torch

    env = LocomotionEnv(config, render_mode="rgb_array" if video else None)
    sim = env.sim
    biped = env.biped
    writer = None
    if video:
        from stridelab.envs.render import VideoWriter
        writer = VideoWriter(video, fps=25)
    per_episode = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        rec = MetricsRecorder(env.nf, env.state.base_pos[:2].copy())
        last = {"cmd": None}

        def on_tick(e, command, rec=rec, last=last):
            key = (command.vx, command.vy, command.yaw_rate)
            if last["cmd"] is not None and key != last["cmd"]:
                rec.command_changed(sim.t, False, True)
            last["cmd"] = key
            rec.record(sim.t, e.state, command, sim.com()[:2], sim.support_points(),
                       sim.center_of_pressure() if biped else None)

        env.tick_callback = on_tick
        constant = tuple(config.command) if (config.command is not None and config.task == "velocity") else None
        ret, done, info = 0.0, False, {}
        frame_every, next_frame = 1.0 / 25, 0.0
        while not done:
            if policy is None:
                action = np.zeros(env.act_dim, dtype=np.float32)
            else:
                with torch.no_grad():
                    action = policy(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).numpy()
            obs, r, term, trunc, info = env.step(action)
            ret += r
            done = term or trunc
            if writer is not None and ep == 0 and sim.t >= next_frame:
                writer.add(env.render())
                next_frame += frame_every
        summary = {"seed": seed + ep, "fell": bool(sim.fell() is not None), "fall_reason": sim.fell(),
                   "fault": info.get("fault"), "return": float(ret), "seconds": round(sim.t, 3)}
        summary.update(rec.summary(constant))
        summary.update(env.controller.stats())
        per_episode.append(summary)
        if on_episode is not None:
            on_episode(ep)
    if writer is not None:
        writer.close()
    env.close()
    return aggregate(per_episode)


def aggregate(per_episode: list[dict]) -> dict:
    out: dict = {}
    keys = []
    for e in per_episode:     # numbers (or None where an episode had nothing to score), in order
        keys += [k for k, v in e.items() if k not in keys and (v is None or (isinstance(v, (int, float))
                                                                           and not isinstance(v, bool)))]
    for k in keys:
        if k == "seed":
            continue
        vals = [e[k] for e in per_episode if isinstance(e.get(k), (int, float)) and math.isfinite(e[k])]
        out[k] = float(np.mean(vals)) if vals else None
    out["fell"] = any(e["fell"] for e in per_episode)
    out["fall_rate"] = float(np.mean([e["fell"] for e in per_episode]))
    out["return_mean"] = float(np.mean([e["return"] for e in per_episode]))
    out["episodes"] = per_episode
    return out
