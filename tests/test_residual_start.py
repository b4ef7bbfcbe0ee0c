"""Residual policies start as the reference: an untrained actor (TD3's or PPO's) outputs exactly
zero, so its ResidualController gives the reference's JointCommand tick by tick and the robot
walks the same; and a short default residual training does not knock the robot over."""
import json

import numpy as np
import pytest
import torch

from stridelab.cli import main
from stridelab.control import make_reference_controller
from stridelab.control.policy import ActionConfig, ResidualController
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.rl.networks import Actor, DeployedPolicy, GaussianActor
from stridelab.rl.normalizer import RunningNormalizer
from stridelab.studies.training import checkpoint_env_config, evaluate

SECONDS = 1.5
COMMAND = Command(vx=0.2, gait="trot")


def untrained_policy(algo: str, obs_dim: int, act_dim: int) -> DeployedPolicy:
    torch.manual_seed(3)
    norm = RunningNormalizer(obs_dim)
    norm.update(torch.randn(64, obs_dim) * 3 + 1)        # a normaliser that is not the identity
    ones = [1.0] * act_dim
    if algo == "td3":
        actor = Actor(obs_dim, act_dim, [-x for x in ones], ones, hidden=(32, 32))
    else:
        actor = GaussianActor(obs_dim, act_dim, [-x for x in ones], ones, hidden=(32, 32), init_log_std=-1.0)
    return DeployedPolicy(norm, actor).eval()


def run(controller, robot) -> tuple[list, np.ndarray]:
    sim = Simulator(robot)
    state = sim.state()
    controller.reset(state)
    commands = []
    for _ in range(int(round(SECONDS / controller.control_dt))):
        cmd = controller.act(state, COMMAND)
        controller.after_command()
        commands.append(cmd)
        sim.step(cmd, int(round(controller.control_dt / sim.dt)))
        state = sim.state()
    return commands, state.base_pos.copy()


@pytest.fixture(scope="module")
def robot():
    return load_robot("littledog")


@pytest.fixture(scope="module")
def bare(robot):
    return run(make_reference_controller(robot, "trot"), robot)


@pytest.mark.parametrize("algo", ["td3", "ppo"])
@pytest.mark.parametrize("kind", ["torques", "joint_targets", "reference"])
def test_an_untrained_residual_gives_the_references_joint_command(robot, bare, algo, kind):
    from stridelab.control.observation import actor_names
    action = ActionConfig(mode="residual", kind=kind).resolved()
    act_dim = action.dim(len(robot.spec.joint_names))
    obs_dim = len(actor_names(list(robot.spec.joint_names), act_dim, True))
    policy = untrained_policy(algo, obs_dim, act_dim)
    residual = ResidualController(make_reference_controller(robot, "trot"), action, policy=policy,
                                  base_velocity=True)
    commands, end = run(residual, robot)
    ref_commands, ref_end = bare
    assert len(commands) == len(ref_commands)
    for tick, (a, b) in enumerate(zip(commands, ref_commands)):
        for field in ("q_des", "dq_des", "tau_ff", "kp", "kd"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-9,
                                       err_msg=f"tick {tick}, {field}")
    assert ref_end[0] > 0.15                          # the reference walks (0.2 m/s for 1.5 s) ...
    assert end[0] == pytest.approx(ref_end[0], abs=1e-9)   # ... and the residual the same distance
    assert np.all(residual.action == 0.0)


PLAIN_TD3 = "[td3]\nactor_starts = 0\naction_l2 = 0.0\nnoise_max = 0.4\n"


@pytest.mark.slow
@pytest.mark.parametrize("recipe", ["default", "plain"])
def test_the_default_residual_trained_2000_steps_does_not_fall(recipe, tmp_path, capsys):
    """default: the joint-level residual's TD3 defaults (studies/training.py JOINT_RESIDUAL_TD3).
    plain: TD3's own defaults, whose first 1000 steps act at random and whose actor then climbs a
    critic that knows little: without the actor's output gate (rl/networks.py) this residual
    saturates and falls in 0.3 s."""
    out = tmp_path / "run"
    config = []
    if recipe == "plain":
        (tmp_path / "plain.toml").write_text(PLAIN_TD3)
        config = ["--config", str(tmp_path / "plain.toml")]
    assert main(["train", "--robot", "littledog", "--mode", "residual", "--algo", "td3", "--steps", "2000",
                 "--out", str(out)] + config) == 0
    capsys.readouterr()
    result = tmp_path / "eval.json"
    code = main(["eval", "--checkpoint", str(out), "--episodes", "2", "--json", str(result)])
    ev = json.loads(result.read_text())
    assert code == 0, ev.get("exit_reason")
    assert ev["fall_rate"] == 0.0
    # and it tracks the episodes' commands about as well as the bare reference on the same seeds
    bare = evaluate(checkpoint_env_config(out)[0], None, episodes=2)
    assert ev["velocity_rmse"] <= 1.25 * bare["velocity_rmse"]
