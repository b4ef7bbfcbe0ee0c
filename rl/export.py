"""TorchScript export of a trained actor together with its observation normaliser.

    export("runs/x/checkpoint.pt", "policy.pt")
    policy = torch.jit.load("policy.pt")          # no stridelab needed
    action = policy(obs)                            # obs: (batch, actor_obs_dim) float32, raw

The file also carries the layout as a JSON string (`policy.layout_json`) and the algorithm name.
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import torch

from . import checkpoint as ckpt
from .networks import Actor, DeployedPolicy, GaussianActor
from .normalizer import IdentityNormalizer, RunningNormalizer


def policy_from_checkpoint(checkpoint_path: str | Path) -> DeployedPolicy:
    """The deterministic deployable policy (normaliser + actor) of a td3 or ppo checkpoint, on CPU."""
    s = ckpt.load(checkpoint_path, map_location="cpu")
    kwargs = dict(s["actor_kwargs"])
    actor = (Actor if s["algo"] == "td3" else GaussianActor)(**kwargs)
    actor.load_state_dict(s["actor"])
    norm_cls = RunningNormalizer if s["config"].get("normalize_obs", True) else IdentityNormalizer
    norm = norm_cls(kwargs["obs_dim"])
    norm.load_state_dict(s["actor_normalizer"])
    return DeployedPolicy(norm, actor).eval()


class _Exported(torch.nn.Module):
    def __init__(self, policy: DeployedPolicy, layout: dict, algo: str):
        super().__init__()
        self.policy = policy
        self.layout_json: str = json.dumps(layout)
        self.algo: str = algo

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.policy(obs)


def export(checkpoint_path: str | Path, out_path: str | Path) -> Path:
    s = ckpt.load(checkpoint_path, map_location="cpu")
    module = _Exported(policy_from_checkpoint(checkpoint_path), s["layout"], s["algo"]).eval()
    with warnings.catch_warnings():  # torch >= 2.10 marks torch.jit deprecated; TorchScript still loads anywhere
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(module)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.name}.tmp")
    scripted.save(str(tmp))
    tmp.replace(out_path)
    return out_path
