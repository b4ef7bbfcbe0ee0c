"""`stridelab train | eval | export` end to end with tiny budgets, and their faults."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
import torch

from stridelab import cli
from stridelab.cli import main
from stridelab.envs import make
from stridelab.rl import checkpoint as ckpt
from stridelab.rl.export import load_exported_policy
from stridelab.studies import training
from stridelab.studies.training import train_policy

TINY = """
[env]
episode_s = 0.5
[td3]
actor_hidden = [32, 32]
critic_hidden = [32, 32]
batch_size = 32
learning_starts = 64
actor_starts = 0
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


def test_train_eval_export_littledog_direct(tmp_path, tiny, capsys, monkeypatch):
    out = tmp_path / "run"
    monkeypatch.setattr(cli, "PROGRESS_EVERY_S", 0.0)   # a progress line at every step, not every 5 s
    assert main(["train", "--robot", "littledog", "--mode", "direct", "--algo", "td3", "--steps", "200",
                 "--envs", "1", "--config", tiny, "--out", str(out)]) == 0
    assert (out / "checkpoint.pt").is_file() and (out / "resume.pt").is_file() and (out / "scalars.csv").is_file()
    assert any((out / "tensorboard").iterdir())
    printed = capsys.readouterr()
    summary = json.loads(printed.out)                    # stdout: the summary alone, parseable
    assert summary["env_steps"] == 200 and summary["checkpoint"] == str(out / "checkpoint.pt")
    # stderr (not a terminal here): where it writes, then progress lines with steps, rate, return, ETA
    lines = printed.err.strip().splitlines()
    assert lines[0].startswith(f"stridelab train: writing to {out}/")
    progress = [line for line in lines if line.startswith("train littledog direct td3: ")]
    assert len(progress) >= 10 and "200/200 steps (100%)" in progress[-1], printed.err
    assert all(" steps/s, mean return " in line and ", ETA " in line for line in progress)
    assert any("mean return -" not in line for line in progress)   # a return once an episode ended
    main(["eval", "--checkpoint", str(out), "--episodes", "2", "--seconds", "2.5", "--json", str(tmp_path / "e.json")])
    result = json.loads((tmp_path / "e.json").read_text())
    assert WALK_KEYS <= set(result) and len(result["episodes"]) == 2
    assert [e["seed"] for e in result["episodes"]] == [100_000, 100_001]   # held out from training
    assert {"exit_code", "exit_reason"} <= set(result)
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        assert main(["export", "--checkpoint", str(out / "checkpoint.pt"), "--out", str(tmp_path / "p.pt2")]) == 0
    assert "torch.export" in capsys.readouterr().out
    policy = load_exported_policy(tmp_path / "p.pt2")
    env = make("littledog", "direct")
    obs, _ = env.reset(seed=0)
    x = torch.as_tensor(obs["actor"]).unsqueeze(0)
    action = policy(x).squeeze(0).numpy()
    assert action.shape == (12,) and np.all(np.abs(action) <= 1.0)
    with torch.no_grad():   # the same actions as the checkpoint
        np.testing.assert_allclose(action, training.policy_from_checkpoint(out)(x).squeeze(0).numpy(), atol=1e-6)
    layout = policy.layout
    assert layout["metadata"]["robot"] == "littledog" and list(layout["actor_obs_names"]) == env.obs_names["actor"]
    # without --out the export goes next to the checkpoint
    assert main(["export", "--checkpoint", str(out)]) == 0 and (out / "policy.pt2").is_file()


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
    saved = ckpt.load(out / "resume.pt")["global_step"]     # what the resume reads
    assert saved >= 160
    history = train_policy("littledog", "direct", "td3", steps=saved + 80, envs=1,
                           config={"env": {"episode_s": 0.5}, "td3": {"actor_hidden": (32, 32),
                                   "critic_hidden": (32, 32), "batch_size": 32, "learning_starts": 64,
                                   "log_every": 40, "checkpoint_every": 80}},
                           out=out, resume=True, vectorization="sync")
    assert history.final_step == saved + 80          # continued from the checkpoint, not from 0
    assert history["steps"][0] > saved


def _one_line(err: str) -> str:
    assert err.startswith("stridelab: error: ") and "\n" not in err.strip() and "Traceback" not in err, err
    return err


def test_eval_of_a_missing_checkpoint_is_a_clear_error(tmp_path, capsys):
    assert main(["eval", "--checkpoint", str(tmp_path / "nothing.pt")]) == 2
    assert "no checkpoint at" in _one_line(capsys.readouterr().err)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["export", "--checkpoint", str(bad), "--out", str(tmp_path / "p.pt2")]) == 2
    assert "not a stridelab checkpoint" in _one_line(capsys.readouterr().err)
    # a folder without a checkpoint, and one whose subfolders hold runs
    assert main(["eval", "--checkpoint", str(tmp_path)]) == 2
    assert "the folder holds no checkpoint.pt; give the --out folder" in _one_line(capsys.readouterr().err)
    (tmp_path / "runs" / "a").mkdir(parents=True)
    (tmp_path / "runs" / "a" / "checkpoint.pt").write_bytes(b"x")
    assert main(["export", "--checkpoint", str(tmp_path / "runs")]) == 2
    assert f"give one of them ({tmp_path / 'runs' / 'a'})" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("table,message", [
    ("learning_rate = 1", "[td3] has unknown key(s) learning_rate"),
    ("workers = 0", "[td3] workers = 0: give a whole number of worker processes >= 1"),
    ('workers = "two"', "[td3] workers = 'two'"),
    ('vectorization = "fast"', "[td3] vectorization = 'fast': use one of sync, async, batched"),
    ("action_l2 = -1", "[td3] action_l2 = -1: give a number >= 0 (0 turns it off)"),
    ('actor_starts = "soon"', "[td3] actor_starts = 'soon': give a number >= 0"),
])
def test_a_bad_train_config_is_a_clear_error(tmp_path, capsys, table, message):
    path = tmp_path / "c.toml"
    path.write_text(f"[td3]\n{table}\n")
    assert main(["train", "--robot", "littledog", "--mode", "direct", "--algo", "td3", "--steps", "10",
                 "--config", str(path)]) == 2
    assert message in capsys.readouterr().err


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory):
    """One tiny LittleDog residual TD3 run, shared by the tests below (each copies what it changes)."""
    base = tmp_path_factory.mktemp("residual")
    (base / "tiny.toml").write_text(TINY)
    out = base / "run"
    assert main(["train", "--robot", "littledog", "--mode", "residual", "--algo", "td3", "--steps", "40",
                 "--envs", "1", "--config", str(base / "tiny.toml"), "--out", str(out)]) == 0
    return out


def test_policy_checkpoint_is_small_and_resume_state_separate(residual_run, tmp_path, tiny, capsys):
    policy, full = ckpt.load(residual_run / "checkpoint.pt"), ckpt.load(residual_run / "resume.pt")
    assert {"actor", "actor_normalizer", "config", "layout", "actor_kwargs"} <= set(policy)
    assert not {"critic", "actor_opt", "critic_opt", "buffer", "rng"} & set(policy)
    assert {"critic", "actor_opt", "critic_opt", "buffer", "rng"} <= set(full)
    # the default TD3 buffer holds 1M rows; the file holds the (up to) 40 that were filled
    assert full["config"]["buffer_size"] == 1_000_000 and 30 <= full["buffer"]["size"] <= 40
    # a joint-level residual takes the residual recipe's TD3 defaults; the file's [td3] wins over them
    assert full["config"]["action_l2"] == 0.4 and full["config"]["noise_max"] == 0.1
    assert full["config"]["actor_starts"] == 0
    assert (residual_run / "resume.pt").stat().st_size < 2_000_000
    assert (residual_run / "checkpoint.pt").stat().st_size < 1_000_000
    # training into a folder that holds a run needs --resume; a resume needs resume.pt
    run = tmp_path / "run"
    shutil.copytree(residual_run, run)
    args = ["train", "--robot", "littledog", "--mode", "residual", "--algo", "td3", "--steps", "80", "--envs", "1",
            "--config", tiny, "--out", str(run)]
    capsys.readouterr()
    assert main(args) == 2
    assert "already holds a training run (checkpoint.pt, resume.pt); add --resume" in _one_line(capsys.readouterr().err)
    ppo = [a if a != "td3" else "ppo" for a in args]
    assert main(ppo + ["--resume"]) == 2
    assert "it is a td3 run, not ppo; resume with --algo td3" in _one_line(capsys.readouterr().err)
    (run / "resume.pt").write_bytes(b"torn")
    assert main(args + ["--resume"]) == 2
    assert f"cannot resume from {run / 'resume.pt'}: it is not a stridelab checkpoint" in \
        _one_line(capsys.readouterr().err)
    (run / "resume.pt").unlink()
    assert main(args + ["--resume"]) == 2
    assert "has checkpoint.pt (the policy) but no resume.pt" in _one_line(capsys.readouterr().err)
    # an export given where a checkpoint belongs
    assert main(["export", "--checkpoint", str(run), "--out", str(run / "p.pt2")]) == 0
    capsys.readouterr()
    assert main(["eval", "--checkpoint", str(run / "p.pt2")]) == 2
    assert "is an exported policy (.pt2); give the checkpoint.pt" in _one_line(capsys.readouterr().err)


def test_resume_reads_the_split_files_and_eval_reads_only_the_policy(residual_run, tmp_path, tiny, capsys):
    run = tmp_path / "run"
    shutil.copytree(residual_run, run)
    before, filled = ckpt.load(run / "checkpoint.pt"), ckpt.load(run / "resume.pt")["buffer"]["size"]
    assert main(["train", "--robot", "littledog", "--mode", "residual", "--algo", "td3", "--steps", "80",
                 "--envs", "1", "--config", tiny, "--out", str(run), "--resume"]) == 0
    printed = capsys.readouterr()
    assert f"resuming the run in {run}/" in printed.err and json.loads(printed.out)["env_steps"] == 80
    after = ckpt.load(run / "resume.pt")
    assert after["global_step"] == 80 and after["buffer"]["size"] >= filled + 30   # the saved rows + the new ones
    assert ckpt.load(run / "checkpoint.pt")["global_step"] == 80
    assert any(not torch.equal(after["actor"][k], v) for k, v in before["actor"].items())
    # eval and export need only checkpoint.pt
    (run / "resume.pt").unlink()
    assert main(["eval", "--checkpoint", str(run), "--episodes", "1", "--seconds", "0.3"]) in (0, 1)
    assert main(["export", "--checkpoint", str(run), "--out", str(tmp_path / "p.pt2")]) == 0
    capsys.readouterr()
    assert main(["export", "--checkpoint", str(run), "--out", str(tmp_path / "p.pt")]) == 2
    assert "must end in .pt2" in _one_line(capsys.readouterr().err)


def test_single_file_checkpoints_of_earlier_runs_still_evaluate_and_export(residual_run, tmp_path, capsys):
    run = tmp_path / "old"
    run.mkdir()
    torch.save(ckpt.load(residual_run / "resume.pt"), run / "checkpoint.pt")   # everything in one file
    assert main(["eval", "--checkpoint", str(run), "--episodes", "1", "--seconds", "0.3"]) in (0, 1)
    assert main(["export", "--checkpoint", str(run / "checkpoint.pt"), "--out", str(tmp_path / "p.pt2")]) == 0
    x = torch.randn(3, ckpt.load(run / "checkpoint.pt")["actor_kwargs"]["obs_dim"])
    with torch.no_grad():
        assert torch.allclose(load_exported_policy(tmp_path / "p.pt2")(x), training.policy_from_checkpoint(run)(x),
                              atol=1e-6)


def _episode(fell: bool, seconds: float, **metrics) -> dict:
    base = {"seed": 0, "fell": fell, "fall_reason": "base tilt 60 deg above 57 deg" if fell else None,
            "fault": None, "return": 1.0, "seconds": seconds, "distance_m": 0.1, "mean_vx": None}
    return {**base, **metrics}


def test_eval_says_why_it_exits_non_zero(residual_run, tmp_path, capsys, monkeypatch):
    def fake(episodes):
        monkeypatch.setattr(training, "evaluate", lambda *a, **k: training.aggregate(episodes))
    fake([_episode(True, 1.34), _episode(True, 0.8)])
    assert main(["eval", "--checkpoint", str(residual_run), "--episodes", "2", "--json", str(tmp_path / "e.json")]) == 1
    printed = capsys.readouterr()
    why = ("all 2 episodes fell (first at 0.8 s: base tilt 60 deg above 57 deg); the walk metrics are null: "
           "they need an episode that stays up past the first 2 s")
    assert printed.err.strip() == f"stridelab eval: exit code 1: {why}"
    shown = json.loads(printed.out)
    assert shown["exit_code"] == 1 and shown["exit_reason"] == why and shown["mean_vx"] is None
    assert json.loads((tmp_path / "e.json").read_text())["exit_reason"] == why
    fake([_episode(False, 3.0, mean_vx=0.2), _episode(True, 2.5, mean_vx=0.1)])
    assert main(["eval", "--checkpoint", str(residual_run), "--episodes", "2"]) == 1
    assert capsys.readouterr().err.strip() == ("stridelab eval: exit code 1: 1 of 2 episodes fell (first at 2.5 s: "
                                               "base tilt 60 deg above 57 deg); exit code 1 marks a policy that falls")
    fake([_episode(False, 3.0, mean_vx=0.2)])
    assert main(["eval", "--checkpoint", str(residual_run), "--episodes", "1"]) == 0
    printed = capsys.readouterr()
    assert printed.err == "" and json.loads(printed.out)["exit_reason"] is None


def test_an_exported_policy_acts_the_same_in_deploy_as_in_training(residual_run, tmp_path):
    """load_policy_controller (what sdk/deploy.py runs) builds the same actor observation from a
    RobotState as the training env, so the exported policy takes the same action."""
    from stridelab.control.policy import load_policy_controller
    from stridelab.models import Command, load_robot
    assert main(["export", "--checkpoint", str(residual_run), "--out", str(tmp_path / "p.pt2")]) == 0
    robot = load_robot("littledog")
    controller = load_policy_controller(tmp_path / "p.pt2", robot)
    env = make("littledog", "residual", obs_noise={}, command=(0.2, 0.0, 0.0))
    obs, _ = env.reset(seed=0)
    policy = load_exported_policy(tmp_path / "p.pt2")
    expected = policy(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).numpy()
    controller.reset(env.state)
    controller.act(env.state, Command(vx=0.2, gait="trot"))      # the first tick evaluates the policy
    np.testing.assert_allclose(controller.action, np.clip(expected, -1, 1), atol=1e-6)
