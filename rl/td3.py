"""TD3 in the FastTD3 manner: many parallel environments, clipped double Q, delayed actor updates,
target policy smoothing, per-environment exploration noise, an actor that starts near zero,
LayerNorm critics, n-step returns, an update-to-data ratio of its own (`updates_per_env_step`),
and optionally FastTD3's distributional critic (C51 heads over a fixed return support; `distributional`).

Read top to bottom: config -> setup (envs, networks, optimisers, buffer, optional resume) -> the loop
(act, step, store, update, log, checkpoint). Works on any gymnasium vector env whose observation is a
flat Box or a Dict with "actor" / "critic" keys (rl/common.py).
"""
from __future__ import annotations

import copy
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import torch.nn.functional as F

from . import checkpoint as ckpt
from gymnasium.vector import AutoresetMode

from .common import (History, autoreset_mode, check_finite, final_obs, make_vector_env, obs_spaces,
                     resolve_device, restore_rng_state, rng_state, seed_everything, split_obs)
from .networks import Actor, DeployedPolicy, DistributionalTwinQ, TwinQ
from .normalizer import IdentityNormalizer, RunningNormalizer
from .replay_buffer import NStepCollector, ReplayBuffer


@dataclass
class TD3Config:
    envs: int = 4                      # parallel envs when train() is given an env factory or id
    vectorization: str = "sync"        # "sync" | "async" | "batched" (rl/vector.py: `workers` processes,
    workers: int | None = None         # each stepping its share of the envs; None: one per core)
    total_steps: int = 100_000         # env steps, all envs together
    batch_size: int = 256
    buffer_size: int = 1_000_000
    gamma: float = 0.99
    tau: float = 0.005                 # target network Polyak rate
    lr: float = 3e-4                   # actor and critic
    policy_noise: float = 0.2          # target smoothing noise, in units of half the action range
    noise_clip: float = 0.5
    policy_delay: int = 2              # critic updates per actor update
    actor_starts: int = 0              # env steps of critic-only updates before the actor learns: the
                                       # burn-in of residual policy learning (Silver et al. 2018), so a
                                       # residual's first actor steps follow a critic that has seen the
                                       # base controller, not one fitted to a handful of transitions
    action_l2: float = 0.0             # > 0: the actor's loss is -Q / mean|Q| + action_l2 * mean(a^2), a in
                                       # units of half the action range (TD3+BC's normalised form, Fujimoto
                                       # & Gu 2021, with the zero action as the behaviour): a residual moves
                                       # off its base controller only as far as the critic's gain pays for;
                                       # 0: plain TD3 (-Q)
    noise_min: float = 0.001           # per-env exploration std sampled in [noise_min, noise_max]
    noise_max: float = 0.4             # (FastTD3), in units of half the action range
    learning_starts: int = 1_000       # env steps of uniform random actions before learning
    updates_per_step: int = 1          # gradient updates per vector-env step (when updates_per_env_step is None)
    updates_per_env_step: float | None = None   # the update-to-data ratio: updates per env step of all
                                       # envs together (2.0 with 32 envs: 64 updates a vector step)
    n_step: int = 3                    # n-step returns (FastTD3: 3); 1: one-step TD
    critic_layer_norm: bool = True     # LayerNorm after each hidden layer of the critics
    actor_hidden: tuple[int, ...] = (256, 256)
    actor_output_gate: bool = True     # the actor's output scale starts at 0 (rl/networks.py Actor): a
                                       # residual starts as its base controller; False for a policy
                                       # learning from scratch, whose actions should explore at once
    critic_hidden: tuple[int, ...] = (256, 256)
    distributional: bool = False       # FastTD3's critic: C51 distributions over returns, not scalars
    num_atoms: int = 101               # atoms of the distributional critic's support
    v_min: float = -250.0              # the support's ends: the discounted return (up to
    v_max: float = 250.0               # reward / (1 - gamma), bootstrapped through truncations) must
                                       # fit in [v_min, v_max]; scale the rewards (or move these) so it
                                       # does. Returns beyond are clipped to the end atoms.
    normalize_obs: bool = True
    seed: int = 0
    device: str = "auto"               # "auto": CUDA when available, else CPU
    torch_threads: int = 1             # CPU threads for the networks (0: torch's default). One leaves
                                       # the other cores to the env workers: two threads on a shared
                                       # 2-core machine made one update 20x slower (10 -> 200 ms)
    log_every: int = 1_000             # env steps between CSV rows
    checkpoint_every: int = 10_000     # env steps between checkpoints (and one at the end)
    save_buffer: bool = True           # put the replay buffer in resume.pt (exact resume)
    obs_names: dict[str, list[str]] | None = None   # optional {"actor": [...], "critic": [...], "action": [...]}
    metadata: dict[str, Any] = field(default_factory=dict)  # recorded in the layout, e.g. {"robot": ...}


def categorical_projection(probs: torch.Tensor, rewards: torch.Tensor, discounts: torch.Tensor,
                           support: torch.Tensor) -> torch.Tensor:
    """C51's projection (Bellemare et al. 2017, Algorithm 1): the distribution `probs` (batch, atoms)
    over `support` (atoms,), moved to rewards + discounts * support, put back onto `support`. Each
    moved atom's mass is split linearly between the two atoms around it; mass beyond either end of
    the support lands on that end atom. Rows of the result sum to the rows of `probs`."""
    n = support.numel()
    delta = (support[-1] - support[0]) / (n - 1)
    z = rewards.unsqueeze(-1) + discounts.unsqueeze(-1) * support
    pos = ((z - support[0]) / delta).clamp(0, n - 1)     # fractional atom index
    lower = pos.floor().clamp(max=n - 2)                 # so that lower + 1 is an atom, also at the top
    frac = pos - lower                                   # share of the mass that goes to lower + 1
    out = torch.zeros_like(probs)
    out.scatter_add_(-1, lower.long(), probs * (1 - frac))
    out.scatter_add_(-1, lower.long() + 1, probs * frac)
    return out


def clipped_distributional_target(logits1: torch.Tensor, logits2: torch.Tensor, rewards: torch.Tensor,
                                  discounts: torch.Tensor, support: torch.Tensor) -> torch.Tensor:
    """Clipped double Q in distributional form (FastTD3): per sample, the next-state distribution of
    the target head whose expected value is smaller, projected onto the support."""
    p1, p2 = logits1.softmax(-1), logits2.softmax(-1)
    first = (p1 @ support <= p2 @ support).unsqueeze(-1)
    return categorical_projection(torch.where(first, p1, p2), rewards, discounts, support)


def _critic_kind(config: dict) -> tuple:
    c = {**asdict(TD3Config()), **config}   # checkpoints from before `distributional` have no such keys
    return ("distributional", c["num_atoms"], c["v_min"], c["v_max"]) if c["distributional"] else ("scalar",)


def _critic_layer_norm(config: dict) -> bool:
    return bool(config.get("critic_layer_norm", False))   # checkpoints from before it have none


def train(env: Any, config: TD3Config, out_dir: str | Path | None = None,
          callback: Callable[[int, dict], bool | None] | None = None, resume: bool = False,
          progress: Callable[[int], None] | None = None) -> History:
    """Train TD3. `env`: a gymnasium VectorEnv, a list of env factories, one factory or an env id.
    `callback(step, scalars)` is called at each log row; returning True stops training.
    `progress(step)` is called after every vector-env step (for progress displays).
    `resume=True` continues from out_dir/resume.pt when it exists (its layout must match; a
    single-file checkpoint.pt of an earlier run works too). Checkpoints go to out_dir/checkpoint.pt
    (the policy) and out_dir/resume.pt (the training state): rl/checkpoint.py."""
    cfg = config
    device = resolve_device(cfg.device, cfg.torch_threads)
    rng = seed_everything(cfg.seed)
    envs = make_vector_env(env, cfg.envs, cfg.vectorization, cfg.workers)
    n_envs = envs.num_envs
    mode = autoreset_mode(envs)
    actor_space, critic_space = obs_spaces(envs.single_observation_space)
    act_space = envs.single_action_space
    act_dim = int(np.prod(act_space.shape))
    layout = ckpt.Layout.from_spaces(actor_space, critic_space, act_space, cfg.obs_names, cfg.metadata)
    low = torch.as_tensor(act_space.low, dtype=torch.float32, device=device)
    high = torch.as_tensor(act_space.high, dtype=torch.float32, device=device)
    scale = (high - low) / 2

    # networks, targets, optimisers, buffer
    actor_kwargs = dict(obs_dim=actor_space.shape[0], act_dim=act_dim, low=act_space.low.tolist(),
                        high=act_space.high.tolist(), hidden=tuple(cfg.actor_hidden),
                        output_gate=cfg.actor_output_gate)
    actor = Actor(**actor_kwargs).to(device)
    if cfg.distributional:
        critic = DistributionalTwinQ(critic_space.shape[0], act_dim, tuple(cfg.critic_hidden), cfg.num_atoms,
                                     cfg.v_min, cfg.v_max, layer_norm=cfg.critic_layer_norm).to(device)
    else:
        critic = TwinQ(critic_space.shape[0], act_dim, tuple(cfg.critic_hidden),
                       layer_norm=cfg.critic_layer_norm).to(device)
    actor_target, critic_target = copy.deepcopy(actor), copy.deepcopy(critic)
    Norm = RunningNormalizer if cfg.normalize_obs else IdentityNormalizer
    actor_norm = Norm(actor_space.shape[0]).to(device)
    critic_norm = Norm(critic_space.shape[0]).to(device)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=cfg.lr)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=cfg.lr)
    buffer = ReplayBuffer(cfg.buffer_size, actor_space.shape[0], critic_space.shape[0], act_dim, device)
    sigma = rng.uniform(cfg.noise_min, cfg.noise_max, n_envs)
    nstep = NStepCollector(cfg.n_step, cfg.gamma, n_envs)
    update_credit = 0.0            # updates owed under updates_per_env_step, carried between steps

    global_step, n_updates, wall_before = 0, 0, 0.0
    recent_returns: list[float] = []
    run_dir = Path(out_dir) if out_dir is not None else None
    s = ckpt.load_resume(run_dir, expected_layout=layout, map_location=device) if resume and run_dir else None
    if s is not None:
        if s.get("algo") != "td3":
            raise ValueError(f"{run_dir} holds a {s.get('algo')} checkpoint, not td3")
        if _critic_kind(s["config"]) != _critic_kind(asdict(cfg)):   # resume builds from `config`
            raise ValueError(f"{run_dir}'s checkpoint has a {_critic_kind(s['config'])} critic but the config asks "
                             f"for {_critic_kind(asdict(cfg))}; resume with the checkpoint's distributional, "
                             f"num_atoms, v_min and v_max")
        if _critic_layer_norm(s["config"]) != cfg.critic_layer_norm:
            old = _critic_layer_norm(s["config"])
            raise ValueError(f"{run_dir}'s checkpoint has critics {'with' if old else 'without'} LayerNorm but the "
                             f"config asks for {'them' if cfg.critic_layer_norm else 'none'}; resume with "
                             f"critic_layer_norm = {str(old).lower()}")
        for module, key in ((actor, "actor"), (critic, "critic"), (actor_target, "actor_target"),
                            (critic_target, "critic_target"), (actor_norm, "actor_normalizer"),
                            (critic_norm, "critic_normalizer"), (actor_opt, "actor_opt"), (critic_opt, "critic_opt")):
            module.load_state_dict(s[key])
        if s.get("buffer") is not None:
            buffer.load_state_dict(s["buffer"])
        if s.get("nstep") is not None:
            nstep.load_state_dict(s["nstep"])
        update_credit = float(s.get("update_credit", 0.0))
        global_step, n_updates, wall_before = s["global_step"], s["updates"], s["wall_s"]
        recent_returns, sigma = list(s["recent_returns"]), np.asarray(s["noise_sigma"])
        restore_rng_state(rng, s["rng"])
        del s

    def save_checkpoint(wall_s: float) -> None:
        if run_dir is None:
            return
        policy = {"algo": "td3", "config": asdict(cfg), "layout": layout.to_dict(), "actor_kwargs": actor_kwargs,
                  "global_step": global_step, "wall_s": wall_s,
                  "actor": actor.state_dict(), "actor_normalizer": actor_norm.state_dict()}
        ckpt.save_run(run_dir, policy, {
            "updates": n_updates, "critic": critic.state_dict(),
            "actor_target": actor_target.state_dict(), "critic_target": critic_target.state_dict(),
            "critic_normalizer": critic_norm.state_dict(),
            "actor_opt": actor_opt.state_dict(), "critic_opt": critic_opt.state_dict(),
            "buffer": buffer.state_dict() if cfg.save_buffer else None,
            "nstep": nstep.state_dict() if cfg.save_buffer else None, "update_credit": update_credit,
            "recent_returns": recent_returns[-20:], "noise_sigma": sigma.tolist(), "rng": rng_state(rng)})

    def update() -> dict:
        nonlocal n_updates
        b = buffer.sample(cfg.batch_size)
        with torch.no_grad():
            next_action = actor_target(actor_norm(b.next_actor_obs))
            noise = (torch.randn_like(next_action) * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
            next_action = torch.max(torch.min(next_action + noise * scale, high), low)
            discounts = cfg.gamma ** b.steps * (1.0 - b.terminated)
            q1_t, q2_t = critic_target(critic_norm(b.next_critic_obs), next_action)
            if cfg.distributional:   # a target distribution over the support
                target = clipped_distributional_target(q1_t, q2_t, b.rewards, discounts, critic_target.support)
            else:
                target = b.rewards + discounts * torch.min(q1_t, q2_t)
            c_obs = critic_norm(b.critic_obs)
            a_obs = actor_norm(b.actor_obs)
        q1, q2 = critic(c_obs, b.actions)   # logits for the distributional critic
        if cfg.distributional:   # cross-entropy of each head against the projected target distribution
            critic_loss = F.cross_entropy(q1, target) + F.cross_entropy(q2, target)
        else:
            critic_loss = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        check_finite(global_step, critic_loss=critic_loss)
        critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        critic_opt.step()
        n_updates += 1
        out = {"critic_loss": critic_loss.item()}
        if n_updates % cfg.policy_delay == 0:
            if global_step >= cfg.actor_starts:
                # the actor climbs head 1's Q (its expected value when distributional), as in TD3: the
                # flag changes the critic only, and the clipped target already keeps both heads pessimistic
                q = critic.q_values if cfg.distributional else critic
                action = actor(a_obs)
                q_pi = q(c_obs, action)[0]
                if cfg.action_l2 > 0.0:
                    actor_loss = (-q_pi.mean() / q_pi.abs().mean().detach().clamp_min(1e-6)
                                  + cfg.action_l2 * ((action / scale) ** 2).mean())
                else:
                    actor_loss = -q_pi.mean()
                check_finite(global_step, actor_loss=actor_loss)
                actor_opt.zero_grad(set_to_none=True)
                actor_loss.backward()
                actor_opt.step()
                out["actor_loss"] = actor_loss.item()
            with torch.no_grad():
                for net, target_net in ((actor, actor_target), (critic, critic_target)):
                    for p, p_t in zip(net.parameters(), target_net.parameters()):
                        p_t.lerp_(p, cfg.tau)
        return out

    history = History()
    history.start_step = global_step
    history.policy = DeployedPolicy(actor_norm, actor)
    obs, _ = envs.reset(seed=cfg.seed + global_step)
    check_finite(global_step, observations=np.concatenate(split_obs(obs), -1))
    episode_return = np.zeros(n_envs)
    episode_length = np.zeros(n_envs, dtype=int)
    recent_lengths: list[int] = []
    autoresetting = np.zeros(n_envs, dtype=bool)   # NEXT_STEP: this step only resets these envs
    losses: dict[str, float] = {}
    t0 = time.perf_counter()
    last_log, last_ckpt = global_step, global_step

    logger = ckpt.ScalarLogger(out_dir, ["return", "episode_length", "critic_loss", "actor_loss"])
    try:
        while global_step < cfg.total_steps:
            a_obs, c_obs = split_obs(obs)
            # act: uniform random at first, then the actor plus per-env Gaussian noise
            if global_step < cfg.learning_starts:
                actions = rng.uniform(act_space.low, act_space.high, (n_envs, act_dim)).astype(np.float32)
            else:
                with torch.no_grad():
                    a = actor(actor_norm(torch.as_tensor(a_obs, device=device)))
                    eps = torch.as_tensor(rng.standard_normal((n_envs, act_dim)) * sigma[:, None],
                                          dtype=torch.float32, device=device)
                    actions = torch.max(torch.min(a + eps * scale, high), low).cpu().numpy()
            next_obs, rewards, terminated, truncated, infos = envs.step(actions.reshape((n_envs,) + act_space.shape))
            global_step += n_envs
            check_finite(global_step, observations=np.concatenate(split_obs(next_obs), -1), rewards=rewards)
            done = terminated | truncated
            if progress is not None:
                progress(global_step)

            # store the real transitions (not the NEXT_STEP reset steps)
            valid = ~autoresetting
            real_next_a, real_next_c = final_obs(next_obs, infos, done, mode)
            buffer.add(**nstep.add(a_obs, c_obs, actions, rewards, real_next_a, real_next_c, terminated, done, valid))
            actor_norm.update(torch.as_tensor(a_obs[valid], device=device))
            critic_norm.update(torch.as_tensor(c_obs[valid], device=device))
            episode_return[valid] += rewards[valid]
            episode_length[valid] += 1
            for i in np.flatnonzero(done & valid):
                recent_returns = (recent_returns + [float(episode_return[i])])[-20:]
                recent_lengths = (recent_lengths + [int(episode_length[i])])[-20:]
                episode_return[i], episode_length[i] = 0.0, 0
                sigma[i] = rng.uniform(cfg.noise_min, cfg.noise_max)
            autoresetting = done.copy() if mode == AutoresetMode.NEXT_STEP else np.zeros(n_envs, dtype=bool)
            obs = next_obs

            if global_step >= cfg.learning_starts and buffer.size >= cfg.batch_size:
                if cfg.updates_per_env_step is None:
                    n_now = cfg.updates_per_step
                else:
                    update_credit += cfg.updates_per_env_step * int(valid.sum())
                    n_now = int(update_credit)
                    update_credit -= n_now
                for _ in range(n_now):
                    losses.update(update())

            wall_s = wall_before + time.perf_counter() - t0
            stop = False
            if global_step - last_log >= cfg.log_every or global_step >= cfg.total_steps:
                last_log = global_step
                ret = float(np.mean(recent_returns[-10:])) if recent_returns else float("nan")
                length = float(np.mean(recent_lengths[-10:])) if recent_lengths else float("nan")
                row = {"return": ret, "episode_length": length, **losses}
                history.append(steps=global_step, wall_s=wall_s, **row)
                logger.log(global_step, wall_s, **row)
                if callback is not None:
                    stop = bool(callback(global_step, row))
            if global_step - last_ckpt >= cfg.checkpoint_every or global_step >= cfg.total_steps or stop:
                last_ckpt = global_step
                save_checkpoint(wall_s)
            if stop:
                break
    finally:
        logger.close()
        envs.close()
    history.final_step = global_step
    history.updates, history.critic = n_updates, critic
    history.checkpoint = str(run_dir / ckpt.CHECKPOINT_NAME) if run_dir is not None else None
    actor.eval()
    return history
