"""Learned controllers behind the deploy runner: a policy export with its layout (rl/export.py's
format), loaded by control.policy.load_policy_controller and checked against the robot before
anything moves, and residual / direct policies that run behind the estimator."""
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from stridelab.control.observation import actor_names  # noqa: E402
from stridelab.models import UserError  # noqa: E402
from stridelab.sdk.bridge import Bridge  # noqa: E402
from stridelab.sdk.channels import make_channel_factory  # noqa: E402
from stridelab.sdk.deploy import CONFIG_DIR, DeployRunner, load_deploy_config  # noqa: E402


class ConstantPolicy(torch.nn.Module):
    """obs -> a constant action, carrying a layout like an exported policy."""

    def __init__(self, dim: int, value: float, layout: dict):
        super().__init__()
        self.dim = dim
        self.value = value
        self.layout_json = json.dumps(layout)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.full((obs.shape[0], self.dim), self.value)


def write_policy(path, robot="littledog", mode="residual", kind="torques", n=12, names=None, value=0.0):
    dim = n if kind != "reference" else 4
    joint_names = [f"{leg}_{j}" for leg in ("FL", "FR", "HL", "HR") for j in ("hip_roll", "hip_pitch", "knee")]
    names = names or actor_names(joint_names[:n], dim)
    layout = {"actor_obs_shape": [len(names)], "critic_obs_shape": [1], "action_shape": [dim],
              "actor_obs_names": names, "metadata": {"robot": robot, "variant": None, "policy_dt": 0.02,
                                                     "control_dt": 0.002, "gait": "trot",
                                                     "action": {"mode": mode, "kind": kind}}}
    torch.jit.script(ConstantPolicy(dim, value, layout)).save(str(path))
    return path


def config_with(tmp_path, name, policy_path):
    import yaml
    raw = yaml.safe_load((CONFIG_DIR / "littledog.yaml").read_text())
    raw["controller"] = {"name": name, "policy_path": str(policy_path), "control_dt": 0.002, "filter_targets": False}
    raw["command"] = {"vx": 0.3}
    return load_deploy_config(raw)


def test_residual_policy_runs_on_the_reference(tmp_path):
    config = config_with(tmp_path, "residual", write_policy(tmp_path / "zero.pt"))
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, hold_until_command=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 1.5:
            runner.tick()
            bridge.tick()
    finally:
        runner.close()
        bridge.close()
    assert runner.safety_trips == []
    assert bridge.sim.fell() is None
    assert bridge.ground_truth()["distance_m"] > 0.2          # a zero residual: the reference trot
    assert runner.controller.inner.clock.tick > 0              # the policy was evaluated


def test_direct_policy_holds_its_action(tmp_path):
    """A direct position policy with action 0 commands the home pose with the spec's gains."""
    config = config_with(tmp_path, "policy", write_policy(tmp_path / "home.pt", mode="direct", kind="position"))
    factory = make_channel_factory("inprocess")
    bridge = Bridge(config.robot, factory, hold_until_command=True)
    runner = DeployRunner(config, factory, clock=lambda: bridge.sim.t)
    try:
        bridge.publish_initial()
        while bridge.sim.t < config.prepare_duration_s + 0.5:
            runner.tick()
            bridge.tick()
    finally:
        runner.close()
        bridge.close()
    assert runner.safety_trips == [] and bridge.sim.fell() is None
    cmd = runner._ctrl_cmd
    np.testing.assert_allclose(cmd.q_des, config.robot.spec.home, atol=1e-6)
    np.testing.assert_allclose(cmd.kp, config.robot.spec.kp)


@pytest.mark.parametrize("kwargs, message", [
    (dict(robot="jidog8"), "does not match this robot: robot: policy 'jidog8', config 'littledog'"),
    (dict(mode="direct", kind="position"), "is a direct policy; use controller.name: policy"),
    (dict(n=8), "actor observation: policy has 35 entries, this robot gives 47"),
    (dict(names=actor_names([f"j{i}" for i in range(12)], 12)), "first difference: 'q_j0'"),
])
def test_policy_layout_mismatch_is_refused(tmp_path, kwargs, message):
    config = config_with(tmp_path, "residual", write_policy(tmp_path / "p.pt", **kwargs))
    with pytest.raises(UserError, match=message):
        DeployRunner(config, make_channel_factory("inprocess"))


def test_not_a_torchscript_file_is_one_line_exit_2(tmp_path, capsys):
    import yaml
    from stridelab.cli import main
    bogus = tmp_path / "policy.pt"
    bogus.write_bytes(b"\x00not torchscript")
    raw = yaml.safe_load((CONFIG_DIR / "littledog.yaml").read_text())
    raw["controller"] = {"name": "policy", "policy_path": str(bogus)}
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    assert main(["deploy", "--config", str(cfg), "--transport", "inprocess", "--seconds", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a policy exported by `stridelab export`" in err[0], err
    np.testing.assert_equal(bogus.exists(), True)
