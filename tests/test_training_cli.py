"""`stridelab train | eval | export` end to end with tiny budgets (issue 5), and their faults."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from stridelab.cli import main
from stridelab.envs import make
from stridelab.rl import checkpoint as ckpt
from stridelab.studies.training import train_policy

TINY = """
[env]
episode_s = 0.5
[td3]
actor_hidden = [32, 32]
critic_hidden = [32, 32]
batch_size = 32
learning_starts = 64
log_every = 40
checkpoint_every = 80
[ppo]
hidden = [16, 16]
rollout_steps = 16
update_epochs = 2
"""


@pytest.fixture()
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return str(path)


WALK_KEYS = {"fell", "distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "velocity_rmse",
             "min_stability_margin_m", "qp_failures", "return_mean", "fall_rate"}


def test_train_eval_export_littledog_direct(tmp_path, tiny, capsys):
    out = tmp_path / "run"
    assert main(["train", "--robot", "littledog", "--mode", "direct", "--algo", "td3", "--steps", "200",
                 "--envs", "1", "--config", tiny, "--out", str(out)]) == 0
    assert (out / "checkpoint.pt").is_file() and (out / "scalars.csv").is_file()
    assert any((out / "tensorboard").iterdir())
    capsys.readouterr()
    main(["eval", "--checkpoint", str(out), "--episodes", "2", "--seconds", "2.5", "--json", str(tmp_path / "e.json")])
    result = json.loads((tmp_path / "e.json").read_text())
    assert WALK_KEYS <= set(result) and len(result["episodes"]) == 2
    assert [e["seed"] for e in result["episodes"]] == [100_000, 100_001]   # held out from training
    assert main(["export", "--checkpoint", str(out / "checkpoint.pt"), "--out", str(tmp_path / "p.pt")]) == 0
    policy = torch.jit.load(str(tmp_path / "p.pt"))
    env = make("littledog", "direct")
    obs, _ = env.reset(seed=0)
    action = policy(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).detach().numpy()
    assert action.shape == (12,) and np.all(np.abs(action) <= 1.0)
    layout = json.loads(policy.layout_json)
    assert layout["metadata"]["robot"] == "littledog" and list(layout["actor_obs_names"]) == env.obs_names["actor"]


@pytest.mark.parametrize("mode,algo", [("residual", "td3"), ("direct", "ppo")])
def test_t1_trains_end_to_end_with_a_tiny_budget(tmp_path, mode, algo):
    config = {"env": {"episode_s": 0.2},
              "td3": {"actor_hidden": (16, 16), "critic_hidden": (16, 16), "batch_size": 8, "learning_starts": 8,
                      "log_every": 10, "checkpoint_every": 20},
              "ppo": {"hidden": (16, 16), "rollout_steps": 10, "update_epochs": 1, "minibatches": 1}}
    history = train_policy("t1", mode, algo, steps=20, envs=1, config=config, out=tmp_path, vectorization="sync")
    assert history.final_step >= 20 and (tmp_path / "checkpoint.pt").is_file()
    s = ckpt.load(tmp_path / "checkpoint.pt")
    assert s["layout"]["metadata"]["robot"] == "t1" and s["layout"]["metadata"]["action"]["mode"] == mode


def test_resume_refuses_a_checkpoint_of_another_robot(tmp_path, tiny, capsys):
    out = str(tmp_path / "run")
    assert main(["train", "--robot", "littledog", "--mode", "direct", "--algo", "td3", "--steps", "80",
                 "--envs", "1", "--config", tiny, "--out", out]) == 0
    capsys.readouterr()
    code = main(["train", "--robot", "jidog8", "--mode", "direct", "--algo", "td3", "--steps", "80",
                 "--envs", "1", "--config", tiny, "--out", out, "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and "robot: checkpoint 'littledog', now 'jidog8'" in err and "\n" not in err.strip()


def test_a_killed_training_resumes_from_its_last_checkpoint(tmp_path, tiny):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "stridelab.cli", "train", "--robot", "littledog", "--mode", "direct",
           "--algo", "td3", "--steps", "100000", "--envs", "1", "--config", tiny, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if (out / "checkpoint.pt").exists() and ckpt.load(out / "checkpoint.pt")["global_step"] >= 160:
                break
            time.sleep(0.5)
        os.kill(proc.pid, signal.SIGKILL)       # no chance to clean up
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    saved = ckpt.load(out / "checkpoint.pt")["global_step"]
    assert saved >= 160
    history = train_policy("littledog", "direct", "td3", steps=saved + 80, envs=1,
                           config={"env": {"episode_s": 0.5}, "td3": {"actor_hidden": (32, 32),
                                   "critic_hidden": (32, 32), "batch_size": 32, "learning_starts": 64,
                                   "log_every": 40, "checkpoint_every": 80}},
                           out=out, resume=True, vectorization="sync")
    assert history.final_step == saved + 80          # continued from the checkpoint, not from 0
    assert history["steps"][0] > saved


def test_eval_of_a_missing_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert main(["eval", "--checkpoint", str(tmp_path / "nothing.pt")]) == 2
    assert "no checkpoint at" in capsys.readouterr().err
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["export", "--checkpoint", str(bad), "--out", str(tmp_path / "p.pt")]) == 2
    assert "not a stridelab checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("table,message", [
    ("learning_rate = 1", "[td3] has unknown key(s) learning_rate"),
    ("workers = 0", "[td3] workers = 0: give a whole number of worker processes >= 1"),
    ('workers = "two"', "[td3] workers = 'two'"),
    ('vectorization = "fast"', "[td3] vectorization = 'fast': use one of sync, async, batched"),
])
def test_a_bad_train_config_is_a_clear_error(tmp_path, capsys, table, message):
    path = tmp_path / "c.toml"
    path.write_text(f"[td3]\n{table}\n")
    assert main(["train", "--robot", "littledog", "--mode", "direct", "--algo", "td3", "--steps", "10",
                 "--config", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_an_exported_policy_acts_the_same_in_deploy_as_in_training(tmp_path, tiny):
    """load_policy_controller (what sdk/deploy.py runs) builds the same actor observation from a
    RobotState as the training env, so the exported policy takes the same action."""
    from stridelab.control.policy import load_policy_controller
    from stridelab.models import Command, load_robot
    out = tmp_path / "run"
    assert main(["train", "--robot", "littledog", "--mode", "residual", "--algo", "td3", "--steps", "40",
                 "--envs", "1", "--config", tiny, "--out", str(out)]) == 0
    assert main(["export", "--checkpoint", str(out), "--out", str(tmp_path / "p.pt")]) == 0
    robot = load_robot("littledog")
    controller = load_policy_controller(tmp_path / "p.pt", robot)
    env = make("littledog", "residual", obs_noise={}, command=(0.2, 0.0, 0.0))
    obs, _ = env.reset(seed=0)
    policy = torch.jit.load(str(tmp_path / "p.pt"))
    expected = policy(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).detach().numpy()
    controller.reset(env.state)
    controller.act(env.state, Command(vx=0.2, gait="trot"))      # the first tick evaluates the policy
    np.testing.assert_allclose(controller.action, np.clip(expected, -1, 1), atol=1e-6)
