"""Short learning checks on the robots themselves (each well under a minute on 2 idle cores): PPO
learns to stay up on LittleDog in direct mode; TD3's update-to-data ratio and n-step returns do what
their settings say."""
import numpy as np
import pytest
import torch

from stridelab.envs import make
from stridelab.rl import ppo, td3
from stridelab.rl.replay_buffer import NStepCollector

torch.set_num_threads(1)


def noise_episode_length(std: float, episodes: int = 8) -> float:
    """Mean episode length of zero-mean Gaussian joint-target noise: what PPO's untrained policy does."""
    env, lengths, rng = make("littledog", "direct"), [], np.random.default_rng(0)
    for ep in range(episodes):
        env.reset(seed=1000 + ep)
        for t in range(env.max_steps):
            _, _, term, trunc, _ = env.step(np.clip(std * rng.standard_normal(12), -1, 1))
            if term or trunc:
                break
        lengths.append(t + 1)
    return float(np.mean(lengths))


def test_ppo_learns_to_stay_up_under_noise_that_tips_the_robot_over():
    """PPO starting with exploration std 0.5 (LittleDog tips over within 0.6-5 s of such noise)
    learns to stay up under the default reward: after 46k env steps (about 30 s on 2 idle cores)
    its training episodes last well beyond the untrained policy's."""
    untrained = noise_episode_length(0.5)
    cfg = ppo.PPOConfig(envs=64, total_steps=64 * 24 * 30, hidden=(128, 128), init_log_std=float(np.log(0.5)),
                        seed=0, device="cpu", log_every=1, checkpoint_every=10_000)
    history = ppo.train([lambda: make("littledog", "direct")] * 64, cfg)
    lengths = [x for x in history["episode_length"] if x == x]
    print(f"untrained policy {untrained:.0f} steps; PPO episode lengths {lengths[0]:.0f} -> {lengths[-1]:.0f} "
          f"after {history['steps'][-1]} steps")
    assert untrained < 200
    assert np.mean(lengths[-3:]) > 2 * untrained


def test_td3_update_to_data_ratio_counts_updates_per_env_step():
    import gymnasium as gym
    cfg = td3.TD3Config(envs=4, total_steps=400, batch_size=32, buffer_size=2_000, learning_starts=100,
                        updates_per_env_step=1.5, actor_hidden=(16,), critic_hidden=(16,), log_every=400,
                        checkpoint_every=10_000, seed=0, device="cpu")
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * 4)
    history = td3.train(envs, cfg)
    # 1.5 updates for each env step from the vector step that reaches learning_starts (env step
    # 100, 4 envs a step) to the last (400): 304 env steps
    assert history.updates == 456
    critic_layers = [type(m).__name__ for m in history.critic.modules()]
    assert "LayerNorm" in critic_layers


def test_n_step_returns_sum_discounted_rewards_and_stop_at_episode_ends():
    c = NStepCollector(3, 0.5, 1)
    z = np.zeros((1, 2), dtype=np.float32)
    out = []
    rewards, ends = [1.0, 2.0, 4.0, 8.0, 16.0], [False, False, False, False, True]
    for k, (r, end) in enumerate(zip(rewards, ends)):
        o = z + k
        b = c.add(o, o, z, np.array([r]), o + 1, o + 1, np.array([end]), np.array([end]), np.array([True]))
        out += [(float(b["actor_obs"][i, 0]), float(b["rewards"][i]), float(b["steps"][i]),
                 float(b["next_actor_obs"][i, 0]), float(b["terminated"][i])) for i in range(len(b["rewards"]))]
    # (first obs, n-step reward, n, next obs, terminated): three full windows, then the tail at the end
    assert out == [(0.0, 1 + 1 + 1, 3.0, 3.0, 0.0), (1.0, 2 + 2 + 2, 3.0, 4.0, 0.0),
                   (2.0, 4 + 4 + 4, 3.0, 5.0, 1.0), (3.0, 8 + 8, 2.0, 5.0, 1.0), (4.0, 16.0, 1.0, 5.0, 1.0)]
    assert c.pending == [[]]
