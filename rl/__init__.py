"""TD3 and PPO in PyTorch; knows nothing about robots (issue 5)."""
