"""A circular replay buffer of tensors on the training device. Stores raw (unnormalised) actor and
critic observations; the normaliser is applied when a batch is used, with the current statistics.
`NStepCollector` turns each env's stream of one-step transitions into n-step ones before they are
stored: the reward is the discounted sum of up to n rewards and `steps` says how many, so the
target discounts its bootstrap by gamma ** steps."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Batch(NamedTuple):
    actor_obs: torch.Tensor
    critic_obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_actor_obs: torch.Tensor
    next_critic_obs: torch.Tensor
    terminated: torch.Tensor
    steps: torch.Tensor            # env steps between obs and next obs (the n of an n-step return)


class ReplayBuffer:
    FIELDS = Batch._fields

    def __init__(self, capacity: int, actor_obs_dim: int, critic_obs_dim: int, act_dim: int,
                 device: torch.device | str = "cpu"):
        self.capacity = int(capacity)
        self.device = torch.device(device)
        dims = {"actor_obs": actor_obs_dim, "critic_obs": critic_obs_dim, "actions": act_dim,
                "rewards": None, "next_actor_obs": actor_obs_dim, "next_critic_obs": critic_obs_dim,
                "terminated": None, "steps": None}
        self.data = {k: torch.zeros((self.capacity,) if d is None else (self.capacity, d), device=self.device)
                     for k, d in dims.items()}
        self.pos = 0
        self.size = 0

    def add(self, **arrays: np.ndarray) -> None:
        n = len(arrays["rewards"])
        if n == 0:
            return
        idx = (self.pos + np.arange(n)) % self.capacity
        idx_t = torch.as_tensor(idx, device=self.device)
        arrays.setdefault("steps", np.ones(n, dtype=np.float32))
        for k in self.FIELDS:
            self.data[k][idx_t] = torch.as_tensor(np.asarray(arrays[k], dtype=np.float32), device=self.device)
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample(self, batch_size: int) -> Batch:
        idx = torch.randint(0, self.size, (batch_size,)).to(self.device)  # CPU RNG: saved in checkpoints
        return Batch(*(self.data[k][idx] for k in self.FIELDS))

    def state_dict(self) -> dict:
        """The filled rows only, as copies on the CPU: a slice would be a view, and torch.save writes
        the whole storage behind a view, i.e. every row of the capacity."""
        return {"pos": self.pos, "size": self.size,
                "data": {k: v[: self.size].to("cpu", copy=True) for k, v in self.data.items()}}

    def load_state_dict(self, state: dict) -> None:
        size = int(state["size"])
        if size > self.capacity:
            raise ValueError(f"the saved replay buffer holds {size} transitions but buffer_size is "
                             f"{self.capacity}; resume with buffer_size >= {size}")
        self.pos, self.size = int(state["pos"]) % self.capacity, size
        self.data["steps"][: self.size] = 1.0       # buffers saved before n-step returns hold one-step ones
        for k, v in state["data"].items():
            self.data[k][: self.size] = v[: self.size].to(self.device)


class NStepCollector:
    """Per env, the last n - 1 one-step transitions not yet stored. `add` takes one vector step
    (rows of the envs whose step is real: `valid`) and returns the n-step transitions it completes,
    as ReplayBuffer.add's arrays: a transition leaves once n rewards are summed, or, when its
    episode ends, with the rewards up to the end (terminated: no bootstrap; truncated: bootstrapped
    from the last observation). n = 1 passes the step through."""

    def __init__(self, n: int, gamma: float, n_envs: int):
        if n < 1:
            raise ValueError(f"n_step must be >= 1, got {n}")
        self.n, self.gamma = int(n), float(gamma)
        self.pending: list[list[tuple]] = [[] for _ in range(n_envs)]

    def add(self, actor_obs, critic_obs, actions, rewards, next_actor_obs, next_critic_obs, terminated,
            done, valid) -> dict:
        if self.n == 1:
            return {"actor_obs": actor_obs[valid], "critic_obs": critic_obs[valid], "actions": actions[valid],
                    "rewards": rewards[valid], "next_actor_obs": next_actor_obs[valid],
                    "next_critic_obs": next_critic_obs[valid], "terminated": terminated[valid].astype(np.float32)}
        out: dict[str, list] = {k: [] for k in ReplayBuffer.FIELDS}

        def emit(i: int, first: tuple, rest: list, term: float) -> None:
            ret = sum(self.gamma ** k * float(p[3]) for k, p in enumerate(rest))
            for key, v in zip(("actor_obs", "critic_obs", "actions"), first[:3]):
                out[key].append(v)
            out["rewards"].append(ret)
            out["next_actor_obs"].append(next_actor_obs[i])
            out["next_critic_obs"].append(next_critic_obs[i])
            out["terminated"].append(term)
            out["steps"].append(float(len(rest)))

        for i in np.flatnonzero(valid):
            queue = self.pending[i]
            queue.append((actor_obs[i].copy(), critic_obs[i].copy(), actions[i].copy(), float(rewards[i])))
            if done[i]:
                for j in range(len(queue)):
                    emit(i, queue[j], queue[j:], float(terminated[i]))
                queue.clear()
            elif len(queue) == self.n:
                emit(i, queue[0], queue, 0.0)
                queue.pop(0)
        return {k: np.asarray(v, dtype=np.float32) for k, v in out.items()}

    def state_dict(self) -> dict:
        return {"n": self.n, "pending": [list(q) for q in self.pending]}

    def load_state_dict(self, state: dict) -> None:
        if int(state["n"]) == self.n and len(state["pending"]) == len(self.pending):
            self.pending = [list(q) for q in state["pending"]]
