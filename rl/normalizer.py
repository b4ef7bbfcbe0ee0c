"""Running mean / standard deviation observation normaliser.

A torch module whose statistics are buffers, so it is saved in a state dict and exported with the
actor (rl/export.py) without any training code. `update(x)` folds a batch into the statistics
(parallel Welford); `forward(x)` normalises and clips.
"""
import torch
from torch import nn


class RunningNormalizer(nn.Module):
    def __init__(self, shape: tuple[int, ...] | int, eps: float = 1e-8, clip: float = 10.0):
        super().__init__()
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        self.register_buffer("mean", torch.zeros(shape))
        self.register_buffer("var", torch.ones(shape))
        self.register_buffer("count", torch.tensor(1e-4))
        self.eps = eps
        self.clip = clip

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, *self.mean.shape).to(self.mean)
        if x.shape[0] == 0:
            return
        batch_mean = x.mean(0)
        batch_var = x.var(0, unbiased=False)
        n = torch.tensor(float(x.shape[0]), device=self.mean.device)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * n / total
        m2 = self.var * self.count + batch_var * n + delta.pow(2) * self.count * n / total
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = (x - self.mean) / torch.sqrt(self.var + self.eps)
        return torch.clamp(z, -self.clip, self.clip)


class IdentityNormalizer(RunningNormalizer):
    """Same interface, never changes the input (config `normalize_obs=False`)."""

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        pass

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x
