"""The algorithm layer (rl/): TD3 and PPO on gymnasium's Pendulum-v1, checkpoints (policy and
resume state), resume after a kill, layout checks, NaN stops and the torch.export export. Tiny
networks and budgets."""
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch

from stridelab.rl import Layout, NonFiniteError, evaluate, export, load, load_exported_policy
from stridelab.rl import ppo, td3
from stridelab.rl.replay_buffer import ReplayBuffer

torch.set_num_threads(1)
PENDULUM = lambda: gym.make("Pendulum-v1")  # noqa: E731
EVAL_SEEDS = 10_000


def tiny_td3(**kw) -> td3.TD3Config:
    base = dict(envs=2, total_steps=400, batch_size=32, buffer_size=5_000, learning_starts=200,
                actor_hidden=(16, 16), critic_hidden=(16, 16), log_every=100, checkpoint_every=200,
                seed=3, device="cpu")
    base.update(kw)
    return td3.TD3Config(**base)


def random_return(episodes: int = 5) -> float:
    env, total = PENDULUM(), 0.0
    for ep in range(episodes):
        env.reset(seed=EVAL_SEEDS + ep)
        env.action_space.seed(ep)
        done = False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total += r
            done = term or trunc
    return total / episodes


def test_td3_burn_in_trains_the_critic_alone(tmp_path):
    """actor_starts: before it the critic learns (and its target follows) while the actor stays as
    initialised, so a residual's first actor steps follow a critic that has seen the base controller."""
    from stridelab.rl.checkpoint import load_resume

    def run(name, **kw):
        td3.train(gym.vector.SyncVectorEnv([PENDULUM] * 2), tiny_td3(**kw), tmp_path / name)
        return load_resume(tmp_path / name)

    start = run("start", total_steps=2)               # no update: the initial networks
    burn = run("burn", actor_starts=10**9)
    learn = run("learn")

    def same(a, b):
        return all(torch.equal(a[k], b[k]) for k in a)
    assert same(burn["actor"], start["actor"]) and same(burn["actor_target"], start["actor_target"])
    assert not same(learn["actor"], start["actor"])
    assert not same(burn["critic"], start["critic"])
    assert not same(burn["critic_target"], start["critic_target"])


def test_td3_action_l2_holds_a_residual_near_its_base_controller(tmp_path):
    """action_l2: the actor pays for leaving the zero action, so where plain TD3's gated actor
    (starting at zero) moves to large torques, the anchored one stays near zero: a residual leaves
    its base controller only as far as the critic's gain pays for."""
    def mean_abs_action(name, **kw):
        history = td3.train(gym.vector.SyncVectorEnv([PENDULUM] * 2),
                            tiny_td3(total_steps=1_500, learning_starts=200, updates_per_step=2, **kw), tmp_path / name)
        obs = torch.as_tensor(np.random.default_rng(0).uniform(-1.0, 1.0, (256, 3)), dtype=torch.float32)
        with torch.no_grad():
            return history.policy(obs).abs().mean().item()

    plain = mean_abs_action("plain")
    anchored = mean_abs_action("anchored", action_l2=2.0)
    print(f"mean |action| (Pendulum's torque range is +-2): plain {plain:.3f}, anchored {anchored:.3f}")
    assert plain > 0.1
    assert anchored < 0.3 * plain


@pytest.fixture(scope="module")
def trained_td3(tmp_path_factory):
    """TD3 on 4 Pendulum envs for 10k env steps (~15 s on one core)."""
    out = tmp_path_factory.mktemp("td3")
    cfg = td3.TD3Config(envs=4, total_steps=10_000, batch_size=128, buffer_size=50_000, learning_starts=1_000,
                        updates_per_step=2, actor_hidden=(64, 64), critic_hidden=(64, 64), lr=1e-3, gamma=0.98,
                        log_every=1_000, checkpoint_every=5_000, seed=0, device="cpu")
    envs = gym.vector.SyncVectorEnv([PENDULUM] * 4)
    history = td3.train(envs, cfg, out)
    return history, out


def test_td3_learns_pendulum(trained_td3):
    history, out = trained_td3
    learned = evaluate(history.policy, PENDULUM, episodes=5, seed=EVAL_SEEDS)
    baseline = random_return()
    print(f"TD3 Pendulum: random {baseline:.0f}, learned {learned:.0f}, training returns {history['return']}")
    # Pendulum returns: about -1200..-1500 for random torques (the pole never swings up); a policy that
    # swings up and balances from most starts earns -150..-400. -700 means it swings up most episodes.
    assert baseline < -1000
    assert learned > -700 and learned > baseline + 400
    assert history["steps"][-1] == 10_000 and history.final_step == 10_000
    rows = (out / "scalars.csv").read_text().splitlines()
    assert rows[0].startswith("step,wall_s,return") and len(rows) == 1 + len(history["steps"])


SUPPORT = torch.linspace(-10.0, 10.0, 5)   # atoms at -10, -5, 0, 5, 10


def project(probs, reward, discount):
    probs = torch.tensor([probs], dtype=torch.float64)
    return td3.categorical_projection(probs, torch.tensor([reward], dtype=torch.float64),
                                      torch.tensor([discount], dtype=torch.float64), SUPPORT.double())[0]


@pytest.mark.parametrize("probs, reward, discount, expected", [
    ([0, 0, 1, 0, 0], 2.0, 0.9, [0, 0, 0.6, 0.4, 0]),            # 0 -> 2: between atoms 0 and 5, linearly
    ([0, 0, 1, 0, 0], 5.0, 0.9, [0, 0, 0, 1, 0]),                # lands on an atom: all of it there
    ([0, 0, 1, 0, 0], 10.0, 0.9, [0, 0, 0, 0, 1]),               # on the top atom itself
    ([0, 0, 0, 0, 1], 3.0, 0.9, [0, 0, 0, 0, 1]),                # 12 > v_max: the top atom
    ([1, 0, 0, 0, 0], -3.0, 0.9, [1, 0, 0, 0, 0]),               # -12 < v_min: the bottom atom
    ([0.5, 0, 0, 0, 0.5], 1.0, 0.5, [0, 0.4, 0.1, 0.4, 0.1]),    # -10 -> -4 and 10 -> 6: each split 0.8/0.2
    ([0.1, 0.2, 0.3, 0.4, 0], -2.0, 0.0, [0, 0.4, 0.6, 0, 0]),   # terminal: only the reward counts
])
def test_categorical_projection_is_exact(probs, reward, discount, expected):
    out = project(probs, reward, discount)
    assert torch.allclose(out, torch.tensor(expected, dtype=torch.float64), atol=1e-12), out
    assert out.sum().item() == pytest.approx(1.0, abs=1e-12)


def test_categorical_projection_keeps_mass_and_mean_in_batches():
    torch.manual_seed(0)
    z = SUPPORT.double()
    probs = torch.randn(256, 5, dtype=torch.float64).softmax(-1)
    rewards, discounts = torch.rand(256, dtype=torch.float64) * 8 - 4, torch.rand(256, dtype=torch.float64)
    out = td3.categorical_projection(probs, rewards, discounts, z)
    assert torch.all(out >= 0) and torch.allclose(out.sum(-1), torch.ones(256, dtype=torch.float64))
    # where no moved atom leaves the support, the linear split keeps the mean exactly
    inside = rewards.abs() + discounts * 10 <= 10
    assert 30 < inside.sum() < 226
    assert torch.allclose((out @ z)[inside], (rewards + discounts * (probs @ z))[inside])


def test_distributional_target_takes_the_head_with_the_smaller_mean():
    low = torch.log(torch.tensor([[0.7, 0.3, 1e-9, 1e-9, 1e-9], [1e-9, 1e-9, 1e-9, 0.3, 0.7]]))
    high = low.flip(-1)   # mirror images: mean -8.5 vs +8.5 for row 0, the other way for row 1
    rewards, discounts = torch.zeros(2), torch.ones(2)
    out = td3.clipped_distributional_target(low, high, rewards, discounts, SUPPORT)
    assert torch.allclose(out, torch.stack([low[0].softmax(-1), high[1].softmax(-1)]), atol=1e-6)


def test_distributional_td3_learns_pendulum():
    """As trained_td3 with the distributional critic. Pendulum's rewards lie in [-16.3, 0], so the
    discounted return (bootstrapped through truncation) lies in [-16.3 / (1 - 0.98), 0] = [-813, 0]:
    the support is [-850, 0] (the same as scaling rewards by 250 / 850 for the default support)."""
    cfg = td3.TD3Config(envs=4, total_steps=10_000, batch_size=128, buffer_size=50_000, learning_starts=1_000,
                        updates_per_step=2, actor_hidden=(64, 64), critic_hidden=(64, 64), lr=1e-3, gamma=0.98,
                        log_every=1_000, checkpoint_every=10_000, seed=0, device="cpu",
                        distributional=True, num_atoms=101, v_min=-850.0, v_max=0.0)
    history = td3.train(gym.vector.SyncVectorEnv([PENDULUM] * 4), cfg)
    learned = evaluate(history.policy, PENDULUM, episodes=5, seed=EVAL_SEEDS)
    baseline = random_return()
    print(f"distributional TD3 Pendulum: random {baseline:.0f}, learned {learned:.0f}, "
          f"training returns {history['return']}")
    assert baseline < -1000
    assert learned > -700 and learned > baseline + 400   # the bar plain TD3 clears (see above)
    assert np.all(np.isfinite(history["critic_loss"]))


def test_exported_td3_actor_matches_in_memory_without_deprecation_warnings(trained_td3, tmp_path):
    history, out = trained_td3
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # TorchScript export raised DeprecationWarning here
        path = export(out / "checkpoint.pt", tmp_path / "policy.pt2")
        exported = load_exported_policy(path)
    obs = torch.randn(64, 3) * torch.tensor([1.0, 1.0, 4.0])
    with torch.no_grad():
        assert torch.allclose(exported(obs), history.policy(obs), atol=1e-6)
        assert torch.allclose(exported(obs[:1]), history.policy(obs[:1]), atol=1e-6)   # any batch size
    assert '"action_shape": [1]' in exported.layout_json and exported.algo == "td3"
    # the exported file is standalone: a fresh interpreter without stridelab on the path loads it
    code = (f"import torch; m = torch.export.load({str(path)!r}).module(); "
            f"print(m(torch.zeros(1, 3)).shape, m(torch.zeros(5, 3)).shape)")
    res = subprocess.run([sys.executable, "-I", "-W", "error::DeprecationWarning", "-c", code],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0 and "torch.Size([1, 1]) torch.Size([5, 1])" in res.stdout, res.stderr
    with pytest.raises(ValueError, match="must end in .pt2"):
        export(out / "checkpoint.pt", tmp_path / "policy.pt")


class _TorchScriptExport(torch.nn.Module):
    """What earlier versions of rl/export.py scripted and saved."""

    def __init__(self, policy, layout: dict, algo: str):
        super().__init__()
        self.policy = policy
        self.layout_json: str = json.dumps(layout)
        self.algo: str = algo

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.policy(obs)


def test_torchscript_exports_of_earlier_versions_still_load(trained_td3, tmp_path):
    history, out = trained_td3
    from stridelab.rl.export import policy_from_checkpoint
    state = load(out / "checkpoint.pt")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.script(_TorchScriptExport(policy_from_checkpoint(out), state["layout"], "td3")).save(
            str(tmp_path / "old.pt"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        old = load_exported_policy(tmp_path / "old.pt")
    obs = torch.randn(16, 3)
    with torch.no_grad():
        assert torch.allclose(old(obs), history.policy(obs), atol=1e-6)
    assert old.algo == "td3" and old.layout["action_shape"] == [1]
    (tmp_path / "junk.pt2").write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="neither a .pt2 export nor a TorchScript export"):
        load_exported_policy(tmp_path / "junk.pt2")


def test_ppo_runs_end_to_end_with_finite_losses(tmp_path):
    cfg = ppo.PPOConfig(envs=4, total_steps=4096, rollout_steps=128, update_epochs=4, seed=1, device="cpu",
                        checkpoint_every=4)
    history = ppo.train([PENDULUM] * 4, cfg, tmp_path)
    assert history["steps"][-1] == 4096
    for key in ("policy_loss", "value_loss", "entropy", "approx_kl"):
        assert len(history[key]) == 8 and np.all(np.isfinite(history[key])), key
    assert np.isfinite(history["return"][-1])
    state = load(tmp_path / "checkpoint.pt")
    assert state["algo"] == "ppo" and state["global_step"] == 4096
    assert load(tmp_path / "resume.pt")["rollouts"] == 8
    exported = load_exported_policy(export(tmp_path / "checkpoint.pt", tmp_path / "ppo.pt2"))
    obs = torch.randn(16, 3)
    with torch.no_grad():
        assert torch.allclose(exported(obs), history.policy(obs), atol=1e-6)
        assert torch.all(exported(obs * 100).abs() <= 2.0)


class DictPendulum(gym.ObservationWrapper):
    """Asymmetric observations: the actor sees (cos, sin) only, the critic also the angular velocity."""

    def __init__(self, env):
        super().__init__(env)
        box = env.observation_space
        self.observation_space = gym.spaces.Dict({
            "actor": gym.spaces.Box(box.low[:2], box.high[:2], dtype=np.float32),
            "critic": box})

    def observation(self, obs):
        return {"actor": obs[:2].astype(np.float32), "critic": obs.astype(np.float32)}


@pytest.mark.parametrize("algo", ["td3", "ppo"])
def test_asymmetric_dict_observations(algo, tmp_path):
    make = lambda: DictPendulum(PENDULUM())  # noqa: E731
    if algo == "td3":
        history = td3.train([make] * 2, tiny_td3(), tmp_path)
    else:
        history = ppo.train([make] * 2, ppo.PPOConfig(envs=2, total_steps=512, rollout_steps=128, seed=0,
                                                      device="cpu"), tmp_path)
    layout = Layout.from_dict(load(tmp_path / "checkpoint.pt")["layout"])
    assert layout.actor_obs_shape == (2,) and layout.critic_obs_shape == (3,)
    exported = load_exported_policy(export(tmp_path / "checkpoint.pt", tmp_path / "p.pt2"))
    obs = torch.randn(8, 2)
    with torch.no_grad():
        assert torch.allclose(exported(obs), history.policy(obs), atol=1e-6)


def _params(state: dict) -> dict:
    return {f"{net}.{k}": v for net in ("actor", "critic", "actor_target", "critic_target", "actor_normalizer")
            for k, v in state[net].items()}


@pytest.mark.parametrize("critic", [{}, dict(distributional=True, num_atoms=21, v_min=-850.0, v_max=0.0)],
                         ids=["scalar", "distributional"])
def test_checkpoint_save_load_resume(critic, tmp_path):
    first = tmp_path / "a"
    td3.train([PENDULUM] * 2, tiny_td3(total_steps=400, **critic), first)
    policy = load(first / "checkpoint.pt")       # the policy alone: what eval and export read
    assert policy["global_step"] == 400 and not {"critic", "buffer", "actor_opt"} & set(policy)
    saved = load(first / "resume.pt")            # the whole training state: what resume reads
    assert saved["global_step"] == 400 and saved["buffer"]["size"] == 400  # 2 x 200 steps: one episode each
    assert all(torch.equal(saved["actor"][k], v) for k, v in policy["actor"].items())
    # resuming with nothing left to do restores the networks exactly
    same = td3.train([PENDULUM] * 2, tiny_td3(total_steps=400, **critic), first, resume=True)
    assert same.start_step == 400 and same.final_step == 400
    for k, v in saved["actor"].items():
        assert torch.equal(same.policy.actor.state_dict()[k], v), k
    for k, v in saved["actor_normalizer"].items():
        assert torch.equal(same.policy.normalizer.state_dict()[k], v), k
    # the export only concerns the actor, whichever the critic
    exported = load_exported_policy(export(first / "checkpoint.pt", tmp_path / "p.pt2"))
    obs = torch.randn(8, 3)
    with torch.no_grad():
        assert torch.allclose(exported(obs), same.policy(obs), atol=1e-6)

    # resuming continues the step counter, and two resumes from one checkpoint reach the same state
    second = tmp_path / "b"
    shutil.copytree(first, second)
    runs = [td3.train([PENDULUM] * 2, tiny_td3(total_steps=800, **critic), d, resume=True) for d in (first, second)]
    assert all(r.start_step == 400 and r["steps"][0] == 500 and r.final_step == 800 for r in runs)
    a, b = load(first / "resume.pt"), load(second / "resume.pt")
    assert a["global_step"] == 800 and a["updates"] > saved["updates"]
    pa, pb = _params(a), _params(b)
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert any(not torch.equal(pa[f"actor.{k}"], v) for k, v in saved["actor"].items())  # it trained on
    assert a["critic_opt"]["state"][0]["step"] > saved["critic_opt"]["state"][0]["step"]
    steps = [int(line.split(",")[0]) for line in (first / "scalars.csv").read_text().splitlines()[1:]]
    assert steps == sorted(steps) and steps[-1] == 800


KILLED_SCRIPT = """
import gymnasium as gym, torch
from stridelab.rl import td3
torch.set_num_threads(1)
cfg = td3.TD3Config(envs=2, total_steps=10**7, batch_size=32, buffer_size=5000, learning_starts=200,
                    actor_hidden=(16, 16), critic_hidden=(16, 16), log_every=20, checkpoint_every=200,
                    seed=5, device="cpu")
td3.train([lambda: gym.make("Pendulum-v1")] * 2, cfg, {out!r})
"""


def test_killed_training_resumes_from_last_checkpoint(tmp_path):
    script = tmp_path / "train.py"
    script.write_text(textwrap.dedent(KILLED_SCRIPT.format(out=str(tmp_path / "run"))))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    csv_path = tmp_path / "run" / "scalars.csv"
    deadline = time.time() + 40
    try:
        while time.time() < deadline:
            lines = csv_path.read_text().splitlines() if csv_path.exists() else []
            if len(lines) > 1 and int(lines[-1].split(",")[0]) >= 1_130:  # mid-way between checkpoints
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.05)
        else:
            pytest.fail("the training subprocess made no progress")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    progress = int(csv_path.read_text().splitlines()[-1].split(",")[0])
    state = load(tmp_path / "run" / "checkpoint.pt")   # intact despite the kill
    lost = progress - state["global_step"]
    assert 0 <= lost <= 200, (progress, state["global_step"])
    resumed = td3.train([PENDULUM] * 2, td3.TD3Config(**{**state["config"], "total_steps": state["global_step"] + 200}),
                        tmp_path / "run", resume=True)
    assert resumed.start_step == state["global_step"]
    assert resumed.final_step == state["global_step"] + 200


def test_mismatching_layout_is_refused(tmp_path):
    td3.train([PENDULUM] * 2, tiny_td3(total_steps=200, metadata={"robot": "pendulum"}), tmp_path)
    car = lambda: gym.make("MountainCarContinuous-v0")  # noqa: E731  obs (2,), action (1,) in [-1, 1]
    with pytest.raises(ValueError, match=r"actor_obs_shape: checkpoint \(3,\) vs expected \(2,\)") as err:
        td3.train([car] * 2, tiny_td3(total_steps=400), tmp_path, resume=True)
    assert "action_high" in str(err.value)
    expected = Layout.from_dict({**load(tmp_path / "checkpoint.pt")["layout"], "metadata": {"robot": "littledog"}})
    with pytest.raises(ValueError, match="metadata\\['robot'\\]: checkpoint 'pendulum' vs expected 'littledog'"):
        load(tmp_path / "checkpoint.pt", expected_layout=expected)
    with pytest.raises(ValueError, match=r"has a \('scalar',\) critic but the config asks for \('distributional'"):
        td3.train([PENDULUM] * 2, tiny_td3(total_steps=400, distributional=True), tmp_path, resume=True)
    with pytest.raises(ValueError, match="td3 checkpoint, not ppo"):
        ppo.train([PENDULUM] * 2, ppo.PPOConfig(envs=2, total_steps=512, device="cpu"), tmp_path, resume=True)


class NaNAfter(gym.Wrapper):
    """Returns a NaN observation at its `at`-th step."""

    def __init__(self, env, at):
        super().__init__(env)
        self.at, self.count = at, 0

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self.count += 1
        if self.count == self.at:
            obs = np.full_like(obs, np.nan)
        return obs, r, term, trunc, info


@pytest.mark.parametrize("algo", ["td3", "ppo"])
def test_nan_in_observations_stops_training_naming_the_step(algo, tmp_path):
    fns = [lambda: NaNAfter(PENDULUM(), 150), PENDULUM]
    if algo == "td3":
        run = lambda: td3.train(fns, tiny_td3(total_steps=1_000, checkpoint_every=100), tmp_path)  # noqa: E731
    else:
        run = lambda: ppo.train(fns, ppo.PPOConfig(envs=2, total_steps=1_000, rollout_steps=32, checkpoint_every=1,
                                                   device="cpu"), tmp_path)  # noqa: E731
    with pytest.raises(NonFiniteError, match="non-finite observations at env step 300"):
        run()
    good = load(tmp_path / "checkpoint.pt")       # the last good checkpoint is kept
    assert 0 < good["global_step"] < 300
    assert all(torch.isfinite(v).all() for v in good["actor"].values())


def _saved_bytes(state: dict) -> int:
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.tell()


def test_replay_buffer_saves_its_filled_rows_only():
    """The saved size follows the filled rows, not the capacity (a slice of the storage is a view,
    and torch.save writes the whole storage behind a view)."""
    def filled(capacity: int, rows: int) -> ReplayBuffer:
        b = ReplayBuffer(capacity, 3, 4, 1)
        z = lambda d: np.ones((rows, d), np.float32) if d else np.ones(rows, np.float32)  # noqa: E731
        b.add(actor_obs=z(3), critic_obs=z(4), actions=z(1), rewards=z(0), next_actor_obs=z(3),
              next_critic_obs=z(4), terminated=z(0))
        return b
    small, large = _saved_bytes(filled(1_000, 100).state_dict()), _saved_bytes(filled(1_000_000, 100).state_dict())
    assert large < small + 1_000 and small < 30_000, (small, large)    # 1M rows x 17 floats would be 68 MB
    assert _saved_bytes(filled(1_000_000, 1_000).state_dict()) > small + 800 * 17 * 4   # grows with the rows
    restored = ReplayBuffer(1_000, 3, 4, 1)
    restored.load_state_dict(filled(1_000_000, 100).state_dict())
    assert restored.size == 100 and torch.all(restored.data["critic_obs"][:100] == 1)
    assert torch.all(restored.data["critic_obs"][100:] == 0)


def test_single_file_checkpoints_of_earlier_runs_still_export_and_resume(tmp_path):
    td3.train([PENDULUM] * 2, tiny_td3(total_steps=400), tmp_path)
    full = load(tmp_path / "resume.pt")
    torch.save(full, tmp_path / "checkpoint.pt")           # one file with everything, as earlier runs wrote
    (tmp_path / "resume.pt").unlink()
    exported = load_exported_policy(export(tmp_path, tmp_path / "p.pt2"))
    resumed = td3.train([PENDULUM] * 2, tiny_td3(total_steps=600), tmp_path, resume=True)
    assert resumed.start_step == 400 and resumed.final_step == 600
    with torch.no_grad():
        obs = torch.randn(4, 3)
        assert not torch.equal(exported(obs), resumed.policy(obs))   # it trained on from the old file
    assert "critic" not in load(tmp_path / "checkpoint.pt") and load(tmp_path / "resume.pt")["global_step"] == 600
    # a policy checkpoint without its resume state is refused, with the reason
    (tmp_path / "resume.pt").unlink()
    with pytest.raises(ValueError, match="no resume.pt .* cannot be resumed"):
        td3.train([PENDULUM] * 2, tiny_td3(total_steps=800), tmp_path, resume=True)
