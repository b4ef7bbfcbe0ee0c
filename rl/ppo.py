"""PPO as rsl_rl runs it: clipped surrogate objective, generalised advantage estimation, a clipped
value loss on normalised value targets, an entropy bonus, running observation normalisation,
several epochs of minibatches over short rollouts, and a learning rate adapted after every
minibatch to keep the policy's KL divergence near a target (`schedule = "adaptive"`).

Read top to bottom: config -> setup (envs, actor-critic, optimiser, optional resume) -> the loop
(collect a rollout, GAE, optimise, log, checkpoint). Asymmetric: the actor sees the "actor"
observation, the value function the "critic" one (rl/common.py). Truncated episodes are bootstrapped
with the value of their last observation; the reset steps of gymnasium's NEXT_STEP autoreset are
left out of the loss.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from . import checkpoint as ckpt
from .common import (History, autoreset_mode, check_finite, final_obs, make_vector_env, obs_spaces,
                     resolve_device, restore_rng_state, rng_state, seed_everything, split_obs)
from .networks import DeployedPolicy, GaussianActorCritic
from .normalizer import IdentityNormalizer, RunningNormalizer


@dataclass
class PPOConfig:
    envs: int = 4                      # parallel envs when train() is given an env factory or id
    vectorization: str = "sync"        # "sync" | "async" | "batched" (rl/vector.py: `workers` processes,
    workers: int | None = None         # each stepping its share of the envs; None: one per core)
    total_steps: int = 1_000_000       # env steps, all envs together
    rollout_steps: int = 24            # steps per env per rollout (rsl_rl: 24)
    gamma: float = 0.99
    gae_lambda: float = 0.95
    lr: float = 1e-3                   # the start of the adaptive schedule, or the fixed rate
    schedule: str = "adaptive"         # "adaptive": lr / 1.5 when KL > 2 desired_kl, x 1.5 when < desired_kl / 2
    desired_kl: float = 0.01
    lr_min: float = 1e-6
    lr_max: float = 1e-2
    update_epochs: int = 5
    minibatches: int = 4
    clip_coef: float = 0.2             # the policy ratio's clip
    value_clip: float | None = 0.2     # the value's clip around its rollout value, in normalised
                                       # units (None: unclipped)
    vf_coef: float = 1.0
    ent_coef: float = 0.005
    max_grad_norm: float = 1.0
    normalize_advantages: bool = True
    normalize_obs: bool = True
    normalize_values: bool = True      # the critic learns returns scaled by their running mean / std
    hidden: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"            # "elu" | "tanh" | "relu"
    # log std in units of half the action range. 0.3: a direct LittleDog position policy then
    # explores +-0.12 rad (1.2 N m at kp 10, 40% of its 3 N m motors) and stands through most
    # 10 s episodes of such noise; at 0.5 it falls within 0.6-5 s, at 1.0 within 0.3-1 s
    init_log_std: float = math.log(0.3)
    init_checkpoint: str | None = None # a PPO checkpoint.pt whose actor, critic and normalisers a fresh
                                       # run starts from (the same observation and action shapes)
    seed: int = 0
    device: str = "auto"               # "auto": CUDA when available, else CPU
    torch_threads: int = 1             # CPU threads for the networks (0: torch's default). One leaves
                                       # the other cores to the env workers: two threads on a shared
                                       # 2-core machine made one update 20x slower (10 -> 200 ms)
    log_every: int = 1                 # rollouts between CSV rows
    checkpoint_every: int = 10         # rollouts between checkpoints (and one at the end)
    obs_names: dict[str, list[str]] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)


def train(env: Any, config: PPOConfig, out_dir: str | Path | None = None,
          callback: Callable[[int, dict], bool | None] | None = None, resume: bool = False,
          progress: Callable[[int], None] | None = None) -> History:
    """Train PPO; arguments and checkpoint files as rl.td3.train."""
    cfg = config
    device = resolve_device(cfg.device, cfg.torch_threads)
    rng = seed_everything(cfg.seed)
    envs = make_vector_env(env, cfg.envs, cfg.vectorization, cfg.workers)
    n_envs, T = envs.num_envs, cfg.rollout_steps
    mode = autoreset_mode(envs)
    actor_space, critic_space = obs_spaces(envs.single_observation_space)
    act_space = envs.single_action_space
    act_dim = int(np.prod(act_space.shape))
    da, dc = actor_space.shape[0], critic_space.shape[0]
    layout = ckpt.Layout.from_spaces(actor_space, critic_space, act_space, cfg.obs_names, cfg.metadata)

    if cfg.schedule not in ("adaptive", "fixed"):
        raise ValueError(f"schedule must be 'adaptive' or 'fixed', got {cfg.schedule!r}")
    actor_kwargs = dict(obs_dim=da, act_dim=act_dim, low=act_space.low.tolist(), high=act_space.high.tolist(),
                        hidden=tuple(cfg.hidden), init_log_std=cfg.init_log_std, activation=cfg.activation)
    ac = GaussianActorCritic(da, dc, act_dim, act_space.low.tolist(), act_space.high.tolist(),
                             tuple(cfg.hidden), cfg.init_log_std, activation=cfg.activation).to(device)
    Norm = RunningNormalizer if cfg.normalize_obs else IdentityNormalizer
    actor_norm, critic_norm = Norm(da).to(device), Norm(dc).to(device)
    # value targets: the critic outputs (return - mean) / std of the returns seen so far
    value_norm = (RunningNormalizer(1, clip=1e6) if cfg.normalize_values else IdentityNormalizer(1)).to(device)
    opt = torch.optim.Adam(ac.parameters(), lr=cfg.lr, eps=1e-5)
    lr = cfg.lr

    def value_scale() -> tuple[torch.Tensor, torch.Tensor]:
        if not cfg.normalize_values:
            return torch.zeros((), device=device), torch.ones((), device=device)
        return value_norm.mean[0], torch.sqrt(value_norm.var[0] + value_norm.eps)

    def value(c_obs_normalised: torch.Tensor) -> torch.Tensor:
        mean, std = value_scale()
        return ac.critic(c_obs_normalised) * std + mean

    global_step, n_rollouts, wall_before = 0, 0, 0.0
    recent_returns: list[float] = []
    recent_lengths: list[int] = []
    run_dir = Path(out_dir) if out_dir is not None else None
    s = ckpt.load_resume(run_dir, expected_layout=layout, map_location=device) if resume and run_dir else None
    resumed = s is not None
    if s is not None:
        if s.get("algo") != "ppo":
            raise ValueError(f"{run_dir} holds a {s.get('algo')} checkpoint, not ppo")
        ac.actor.load_state_dict(s["actor"])
        ac.critic.load_state_dict(s["critic"])
        actor_norm.load_state_dict(s["actor_normalizer"])
        critic_norm.load_state_dict(s["critic_normalizer"])
        opt.load_state_dict(s["opt"])
        if "value_normalizer" in s:
            value_norm.load_state_dict(s["value_normalizer"])
        lr = float(s.get("lr", cfg.lr))
        for group in opt.param_groups:
            group["lr"] = lr
        global_step, n_rollouts, wall_before = s["global_step"], s["rollouts"], s["wall_s"]
        recent_returns = list(s["recent_returns"])
        recent_lengths = list(s.get("recent_lengths", []))
        restore_rng_state(rng, s["rng"])
        del s

    if not resumed and cfg.init_checkpoint:
        init = ckpt.load(cfg.init_checkpoint, map_location=device)
        if init.get("algo") != "ppo":
            raise ValueError(f"init_checkpoint {cfg.init_checkpoint} holds a {init.get('algo')} policy, not ppo")
        try:
            ac.actor.load_state_dict(init["actor"])
            actor_norm.load_state_dict(init["actor_normalizer"])
            if "critic" in init:
                ac.critic.load_state_dict(init["critic"])
                critic_norm.load_state_dict(init["critic_normalizer"])
        except RuntimeError as exc:
            raise ValueError(f"init_checkpoint {cfg.init_checkpoint} does not fit this env's shapes: {exc}") from None
        del init

    def save_checkpoint(wall_s: float) -> None:
        if run_dir is None:
            return
        policy = {"algo": "ppo", "config": asdict(cfg), "layout": layout.to_dict(), "actor_kwargs": actor_kwargs,
                  "global_step": global_step, "wall_s": wall_s,
                  "actor": ac.actor.state_dict(), "actor_normalizer": actor_norm.state_dict()}
        ckpt.save_run(run_dir, policy, {
            "rollouts": n_rollouts, "critic": ac.critic.state_dict(), "critic_normalizer": critic_norm.state_dict(),
            "opt": opt.state_dict(), "value_normalizer": value_norm.state_dict(), "lr": lr,
            "recent_returns": recent_returns[-20:], "recent_lengths": recent_lengths[-20:], "rng": rng_state(rng)})

    # rollout storage (normalised observations, as the networks saw them)
    buf_a = torch.zeros((T, n_envs, da), device=device)
    buf_c = torch.zeros((T, n_envs, dc), device=device)
    buf_act = torch.zeros((T, n_envs, act_dim), device=device)
    buf_mu = torch.zeros((T, n_envs, act_dim), device=device)
    buf_logp = torch.zeros((T, n_envs), device=device)
    buf_val = torch.zeros((T, n_envs), device=device)
    buf_rew = torch.zeros((T, n_envs), device=device)
    buf_done = torch.zeros((T, n_envs), device=device)
    buf_valid = torch.zeros((T, n_envs), dtype=torch.bool, device=device)

    history = History()
    history.start_step = global_step
    history.policy = DeployedPolicy(actor_norm, ac.actor)
    obs, _ = envs.reset(seed=cfg.seed + global_step)
    check_finite(global_step, observations=np.concatenate(split_obs(obs), -1))
    episode_return = np.zeros(n_envs)
    episode_length = np.zeros(n_envs, dtype=int)
    autoresetting = np.zeros(n_envs, dtype=bool)
    t0 = time.perf_counter()
    logger = ckpt.ScalarLogger(out_dir, ["return", "episode_length", "policy_loss", "value_loss", "entropy",
                                         "approx_kl", "lr", "action_std", "collect_s", "update_s"])
    try:
        while global_step < cfg.total_steps:
            # 1. collect a rollout
            t_collect = time.perf_counter()
            for t in range(T):
                a_obs, c_obs = (torch.as_tensor(x, device=device) for x in split_obs(obs))
                valid = ~autoresetting
                actor_norm.update(a_obs[torch.as_tensor(valid, device=device)])
                critic_norm.update(c_obs[torch.as_tensor(valid, device=device)])
                with torch.no_grad():
                    na, nc = actor_norm(a_obs), critic_norm(c_obs)
                    dist = ac.actor.distribution(na)
                    action = dist.sample()
                    buf_logp[t] = dist.log_prob(action).sum(-1)
                    buf_mu[t] = dist.mean
                    buf_val[t] = value(nc)
                buf_a[t], buf_c[t], buf_act[t] = na, nc, action
                env_action = np.clip(action.cpu().numpy(), act_space.low, act_space.high)
                next_obs, rewards, terminated, truncated, infos = envs.step(
                    env_action.reshape((n_envs,) + act_space.shape))
                global_step += n_envs
                check_finite(global_step, observations=np.concatenate(split_obs(next_obs), -1), rewards=rewards)
                done = terminated | truncated
                if progress is not None:
                    progress(global_step)
                rewards = rewards.astype(np.float32)
                episode_return[valid] += rewards[valid]
                episode_length[valid] += 1
                cut = truncated & ~terminated & valid
                if cut.any():   # bootstrap a time limit with the value of the last observation
                    _, last_c = final_obs(next_obs, infos, done, mode)
                    with torch.no_grad():
                        v_last = value(critic_norm(torch.as_tensor(last_c, device=device))).cpu().numpy()
                    rewards = rewards + cfg.gamma * v_last * cut
                buf_rew[t] = torch.as_tensor(rewards, device=device)
                buf_done[t] = torch.as_tensor(done, dtype=torch.float32, device=device)
                buf_valid[t] = torch.as_tensor(valid, device=device)
                for i in np.flatnonzero(done & valid):
                    recent_returns = (recent_returns + [float(episode_return[i])])[-20:]
                    recent_lengths = (recent_lengths + [int(episode_length[i])])[-20:]
                    episode_return[i], episode_length[i] = 0.0, 0
                autoresetting = done.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(n_envs, dtype=bool)
                obs = next_obs

            # 2. generalised advantage estimation
            t_update = time.perf_counter()
            with torch.no_grad():
                next_value = value(critic_norm(torch.as_tensor(split_obs(obs)[1], device=device)))
                adv = torch.zeros_like(buf_rew)
                last_gae = torch.zeros(n_envs, device=device)
                for t in reversed(range(T)):
                    not_done = 1.0 - buf_done[t]
                    v_next = next_value if t == T - 1 else buf_val[t + 1]
                    delta = buf_rew[t] + cfg.gamma * v_next * not_done - buf_val[t]
                    last_gae = delta + cfg.gamma * cfg.gae_lambda * not_done * last_gae
                    adv[t] = last_gae
                returns = adv + buf_val

            # 3. optimise: epochs of shuffled minibatches over the valid steps
            keep = buf_valid.reshape(-1)
            b_a, b_c = buf_a.reshape(-1, da)[keep], buf_c.reshape(-1, dc)[keep]
            b_act, b_logp = buf_act.reshape(-1, act_dim)[keep], buf_logp.reshape(-1)[keep]
            b_mu = buf_mu.reshape(-1, act_dim)[keep]
            b_adv, b_ret, b_val = adv.reshape(-1)[keep], returns.reshape(-1)[keep], buf_val.reshape(-1)[keep]
            value_norm.update(b_ret)
            with torch.no_grad():   # targets and rollout values in the critic's (normalised) units
                v_mean, v_std = value_scale()
                b_ret_n, b_val_n = (b_ret - v_mean) / v_std, (b_val - v_mean) / v_std
                old_std = ac.actor.log_std.exp() * ac.actor.action_scale
            n = b_a.shape[0]
            mb = max(1, n // cfg.minibatches)
            stats: dict[str, list[float]] = {"policy_loss": [], "value_loss": [], "entropy": [], "approx_kl": []}
            for _ in range(cfg.update_epochs):
                perm = torch.randperm(n, device=device)
                for start in range(0, n, mb):
                    idx = perm[start:start + mb]
                    dist = ac.actor.distribution(b_a[idx])
                    logp = dist.log_prob(b_act[idx]).sum(-1)
                    entropy = dist.entropy().sum(-1).mean()
                    log_ratio = logp - b_logp[idx]
                    ratio = log_ratio.exp()
                    with torch.no_grad():   # KL(old || new) of the two Gaussians, per sample
                        new_std = dist.stddev
                        kl = (torch.log(new_std / old_std) + (old_std ** 2 + (b_mu[idx] - dist.mean) ** 2)
                              / (2 * new_std ** 2) - 0.5).sum(-1).mean().item()
                    if cfg.schedule == "adaptive":
                        if kl > 2.0 * cfg.desired_kl:
                            lr = max(cfg.lr_min, lr / 1.5)
                        elif 0.0 < kl < 0.5 * cfg.desired_kl:
                            lr = min(cfg.lr_max, lr * 1.5)
                        for group in opt.param_groups:
                            group["lr"] = lr
                    a = b_adv[idx]
                    if cfg.normalize_advantages and len(idx) > 1:
                        a = (a - a.mean()) / (a.std() + 1e-8)
                    policy_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)).mean()
                    v = ac.critic(b_c[idx])
                    value_loss = (v - b_ret_n[idx]).pow(2)
                    if cfg.value_clip is not None:   # the value's own clip, apart from the policy's
                        v_clipped = b_val_n[idx] + (v - b_val_n[idx]).clamp(-cfg.value_clip, cfg.value_clip)
                        value_loss = torch.max(value_loss, (v_clipped - b_ret_n[idx]).pow(2))
                    value_loss = value_loss.mean()
                    loss = policy_loss - cfg.ent_coef * entropy + cfg.vf_coef * value_loss
                    check_finite(global_step, policy_loss=policy_loss, value_loss=value_loss)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(ac.parameters(), cfg.max_grad_norm)
                    opt.step()
                    stats["approx_kl"].append(kl)
                    stats["policy_loss"].append(policy_loss.item())
                    stats["value_loss"].append(value_loss.item())
                    stats["entropy"].append(entropy.item())
            n_rollouts += 1
            t_done = time.perf_counter()

            # 4. log and checkpoint
            wall_s = wall_before + time.perf_counter() - t0
            scalars = {k: float(np.mean(v)) for k, v in stats.items()}
            scalars["return"] = float(np.mean(recent_returns[-10:])) if recent_returns else float("nan")
            scalars["episode_length"] = float(np.mean(recent_lengths[-10:])) if recent_lengths else float("nan")
            scalars["lr"] = lr
            scalars["action_std"] = float(ac.actor.log_std.detach().exp().mean())
            scalars["collect_s"], scalars["update_s"] = t_update - t_collect, t_done - t_update
            stop = False
            finished = global_step >= cfg.total_steps
            if n_rollouts % cfg.log_every == 0 or finished:
                history.append(steps=global_step, wall_s=wall_s, **scalars)
                logger.log(global_step, wall_s, **scalars)
                if callback is not None:
                    stop = bool(callback(global_step, scalars))
            if n_rollouts % cfg.checkpoint_every == 0 or finished or stop:
                save_checkpoint(wall_s)
            if stop:
                break
    finally:
        logger.close()
        envs.close()
    history.final_step = global_step
    history.checkpoint = str(run_dir / ckpt.CHECKPOINT_NAME) if run_dir is not None else None
    return history
