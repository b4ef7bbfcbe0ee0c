"""What both algorithms share: building the vector env, the actor/critic observation convention,
the device choice and seeding.

Observation convention (asymmetric actor-critic): an environment's observation space is either
  * a flat 1-D `Box`: actor and critic both see it, or
  * a `gymnasium.spaces.Dict` with keys "actor" and "critic", each a flat 1-D `Box`: the actor
    (which is what gets deployed) sees only "actor"; the critic sees "critic" (privileged).
"""
from __future__ import annotations

import random
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, VectorEnv


class NonFiniteError(RuntimeError):
    """NaN or inf in observations, rewards or losses; the message names the env step."""


def resolve_device(device: str, torch_threads: int = 0) -> torch.device:
    """The torch device ("auto": CUDA when available, else CPU); torch_threads > 0 also sets the
    number of CPU threads torch uses (0 leaves torch's default)."""
    if torch_threads > 0:
        torch.set_num_threads(torch_threads)
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def seed_everything(seed: int) -> np.random.Generator:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    return np.random.default_rng(seed)


def make_vector_env(env: Any, num_envs: int, vectorization: str = "sync", workers: int | None = None) -> VectorEnv:
    """`env` may be a VectorEnv (used as is), a list of env factories, one env factory or a
    registered gymnasium id (each repeated `num_envs` times). vectorization: "sync" (this
    process: rl/vector.py's sync_vector_env), "async" (gymnasium's, a process per env) or "batched" (`workers` processes, default
    one per core, each stepping its share of the envs: rl/vector.py)."""
    if isinstance(env, VectorEnv):
        return env
    if isinstance(env, str):
        env_id = env
        env = lambda: gym.make(env_id)  # noqa: E731
    fns: Sequence[Callable[[], gym.Env]] = env if isinstance(env, (list, tuple)) else [env] * num_envs
    if vectorization == "async":
        return gym.vector.AsyncVectorEnv(list(fns))
    if vectorization == "sync":
        from .vector import sync_vector_env
        return sync_vector_env(list(fns))
    if vectorization == "batched":
        from .vector import BatchedVectorEnv
        return BatchedVectorEnv(list(fns), workers=workers)
    raise ValueError(f"vectorization must be 'sync', 'async' or 'batched', got {vectorization!r}")


def _flat_box(space: gym.Space, what: str) -> gym.spaces.Box:
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"{what} must be a flat 1-D gymnasium Box, got {space}")
    return space


def obs_spaces(space: gym.Space) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(actor space, critic space) of a single env's observation space."""
    if isinstance(space, gym.spaces.Dict):
        missing = {"actor", "critic"} - set(space.spaces)
        if missing:
            raise ValueError(f"a Dict observation space needs keys 'actor' and 'critic'; missing {sorted(missing)}")
        return _flat_box(space["actor"], "observation 'actor'"), _flat_box(space["critic"], "observation 'critic'")
    box = _flat_box(space, "the observation space")
    return box, box


def split_obs(obs: Any) -> tuple[np.ndarray, np.ndarray]:
    """(actor obs, critic obs) of a (batched) observation, following the convention above."""
    if isinstance(obs, dict):
        return np.asarray(obs["actor"], dtype=np.float32), np.asarray(obs["critic"], dtype=np.float32)
    obs = np.asarray(obs, dtype=np.float32)
    return obs, obs


def autoreset_mode(envs: VectorEnv) -> AutoresetMode:
    mode = envs.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
    mode = AutoresetMode(mode) if isinstance(mode, str) else mode
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(f"vector env autoreset mode {mode} is not supported; use NEXT_STEP or SAME_STEP")
    return mode


def final_obs(obs: Any, infos: dict, done: np.ndarray, mode: AutoresetMode) -> tuple[np.ndarray, np.ndarray]:
    """The true last observation of each env's transition (differs from `obs` only in SAME_STEP mode,
    where `obs` already holds the reset observation of finished envs)."""
    actor, critic = split_obs(obs)
    if mode == AutoresetMode.SAME_STEP and done.any():
        actor, critic = actor.copy(), critic.copy()
        for i in np.flatnonzero(done):
            a, c = split_obs(infos["final_obs"][i])
            actor[i], critic[i] = a, c
    return actor, critic


def check_finite(step: int, **arrays: Any) -> None:
    for name, value in arrays.items():
        v = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
        if not np.all(np.isfinite(v)):
            raise NonFiniteError(f"non-finite {name} at env step {step}; training stopped, the last good "
                                 f"checkpoint is kept")


def rng_state(rng: np.random.Generator) -> dict:
    state = {"python": random.getstate(), "numpy_global": np.random.get_state(),
             "numpy": rng.bit_generator.state, "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng_state(rng: np.random.Generator, state: dict) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy_global"])
    rng.bit_generator.state = state["numpy"]
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


class History(dict):
    """What `train` returns: lists "steps", "return" (mean of the last finished training episodes),
    "wall_s" and one list per logged loss; `.policy` is the deployable actor (normaliser + actor)
    and `.checkpoint` the last checkpoint path (None without out_dir)."""

    policy: torch.nn.Module | None = None
    checkpoint: str | None = None
    start_step: int = 0
    final_step: int = 0

    def append(self, **scalars: float) -> None:
        for k, v in scalars.items():
            self.setdefault(k, []).append(v)


@torch.no_grad()
def evaluate(policy: Callable, env_fn: Callable[[], gym.Env], episodes: int = 5, seed: int = 10_000) -> float:
    """Mean undiscounted return of a deterministic policy (obs tensor -> action tensor) on the actor
    observation, over `episodes` episodes seeded seed, seed+1, ..."""
    env = env_fn()
    device = torch.device("cpu")
    if isinstance(policy, torch.nn.Module):
        tensors = list(policy.parameters()) + list(policy.buffers())
        device = tensors[0].device if tensors else device
    total = 0.0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            a_obs, _ = split_obs(obs)
            action = policy(torch.as_tensor(a_obs, device=device).unsqueeze(0)).squeeze(0).cpu().numpy()
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
    env.close()
    return total / episodes
