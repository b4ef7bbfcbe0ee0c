"""TD3 and PPO in PyTorch; knows nothing about robots.

    from stridelab.rl import td3, ppo, export
    history = td3.train(lambda: gymnasium.make("Pendulum-v1"), td3.TD3Config(total_steps=10_000), "runs/p")
    export("runs/p/checkpoint.pt", "policy.pt2")     # runs/p also holds resume.pt, scalars.csv

Observations: a flat Box (actor and critic see the same) or a Dict with "actor" and "critic" keys
(asymmetric actor-critic); see rl/common.py. Only torch, numpy and gymnasium are imported here.
"""
from .checkpoint import Layout, load, save
from .common import NonFiniteError, evaluate
from .export import export, load_exported_policy, policy_from_checkpoint
from .ppo import PPOConfig
from .td3 import TD3Config

__all__ = ["Layout", "load", "save", "NonFiniteError", "evaluate", "export", "load_exported_policy",
           "policy_from_checkpoint", "PPOConfig", "TD3Config"]
