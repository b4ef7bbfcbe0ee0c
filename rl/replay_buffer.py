"""A circular replay buffer of tensors on the training device. Stores raw (unnormalised) actor and
critic observations; the normaliser is applied when a batch is used, with the current statistics."""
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


class ReplayBuffer:
    FIELDS = Batch._fields

    def __init__(self, capacity: int, actor_obs_dim: int, critic_obs_dim: int, act_dim: int,
                 device: torch.device | str = "cpu"):
        self.capacity = int(capacity)
        self.device = torch.device(device)
        dims = {"actor_obs": actor_obs_dim, "critic_obs": critic_obs_dim, "actions": act_dim,
                "rewards": None, "next_actor_obs": actor_obs_dim, "next_critic_obs": critic_obs_dim,
                "terminated": None}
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
        for k, v in state["data"].items():
            self.data[k][: self.size] = v[: self.size].to(self.device)
