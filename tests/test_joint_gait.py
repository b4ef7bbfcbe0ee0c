"""JointGaitController: the joint-space gait for one-joint legs (Ji-Dog 4).

The walking tests run the real simulator: the acceptance target (one body length, 0.6 m, in 20 s on
flat ground without falling) is asserted as is.
"""
import numpy as np
import pytest

from stridelab.control.joint_gait import JointGaitConfig, JointGaitController
from stridelab.envs.simulator import Simulator
from stridelab.models import Command, UserError, load_robot
from stridelab.studies.commands import CommandSchedule
from stridelab.studies.runner import RunOptions, run_controller

BODY_LENGTH_M = 0.6   # the acceptance target distance: one Ji-Dog 4 body length


@pytest.fixture(scope="module")
def jidog4():
    return load_robot("jidog4")


def _run(robot, command, seconds, config=None, seed=None):
    sim = Simulator(robot)
    sim.reset(perturb=0.02 if seed is not None else 0.0, seed=seed)
    start = sim.state().base_pos.copy()
    controller = JointGaitController(robot, config=config)
    result = run_controller(sim, controller, CommandSchedule.constant_command(command), RunOptions(seconds=seconds))
    return result, sim.state().base_pos - start


def test_default_gait_walks_one_body_length_in_20_s(jidog4):
    nominal = JointGaitController(jidog4).nominal_vx
    result, moved = _run(jidog4, Command(vx=nominal, gait="trot"), 20.0, seed=1)
    assert not result["fell"], result["fall_reason"]
    assert result["distance_m"] >= BODY_LENGTH_M
    assert moved[0] >= BODY_LENGTH_M          # forward progress, not a drift sideways
    assert result["mean_vx"] > 0


def test_negative_vx_walks_backward(jidog4):
    nominal = JointGaitController(jidog4).nominal_vx
    result, moved = _run(jidog4, Command(vx=-nominal, gait="trot"), 6.0)
    assert not result["fell"], result["fall_reason"]
    assert result["mean_vx"] < 0
    assert moved[0] < -0.2


@pytest.mark.parametrize("command", [Command(vx=0.0, gait="trot"), Command(vx=0.3, gait="stand")],
                         ids=["vx0", "stand"])
def test_zero_speed_or_stand_holds_home(jidog4, command):
    result, moved = _run(jidog4, command, 4.0)
    assert not result["fell"], result["fall_reason"]
    assert np.linalg.norm(moved[:2]) < 0.03


def _joint_range(robot):
    m = robot.mj_model
    rng = np.array([m.jnt_range[m.joint(n).id] for n in robot.spec.joint_names])
    return rng[:, 0], rng[:, 1]


def _targets(ctrl, commands):
    out = [ctrl.targets(command) for command in commands]
    return np.array([q for q, _ in out]), np.array([dq for _, dq in out])


@pytest.mark.parametrize("config", [JointGaitConfig(), JointGaitConfig(amplitude=1.2, waveform="sine")],
                         ids=["default", "amplitude-beyond-limits"])
def test_targets_respect_joint_limits(jidog4, config):
    lo, hi = _joint_range(jidog4)
    ctrl = JointGaitController(jidog4, config=config)
    v = ctrl.nominal_vx
    commands = ([Command(vx=v)] * 1500 + [Command(vx=-v, yaw_rate=0.1)] * 1500
                + [Command(yaw_rate=0.3)] * 500 + [Command(gait="stand")] * 500)
    qs, dqs = _targets(ctrl, commands)
    assert np.all(qs >= lo - 1e-12) and np.all(qs <= hi + 1e-12)
    at_limit = (qs <= lo + 1e-12) | (qs >= hi - 1e-12)
    assert np.all(dqs[at_limit] == 0.0)
    assert np.ptp(qs[:1500], axis=0).min() > 0.8 * (hi - lo).min()    # it does use the joint range
    np.testing.assert_allclose(qs[-1], jidog4.spec.home, atol=1e-12)    # stand ends at home


@pytest.mark.parametrize("command", [Command(vx=0.3), Command(vx=-0.2, yaw_rate=0.1), Command(yaw_rate=-0.3)],
                         ids=["forward", "back-turning", "turn-in-place"])
def test_dq_des_is_the_derivative_of_q_des(jidog4, command):
    ctrl = JointGaitController(jidog4)
    ticks_ramp = int(np.ceil(ctrl.config.ramp_s / ctrl.control_dt)) + 2
    qs, dqs = _targets(ctrl, [command] * (ticks_ramp + 1500))
    qs, dqs = qs[ticks_ramp:], dqs[ticks_ramp:]
    fd = (qs[2:] - qs[:-2]) / (2 * ctrl.control_dt)
    assert np.abs(dqs).max() > 1.0
    np.testing.assert_allclose(fd, dqs[1:-1], atol=0.02 * np.abs(dqs).max())


def test_joint_command_shape_gains_and_stats(jidog4):
    ctrl = JointGaitController(jidog4, config=JointGaitConfig(kp_scale=2.0))
    state = Simulator(jidog4).reset()
    ctrl.reset(state)
    cmd = ctrl.act(state, Command(vx=0.1))
    np.testing.assert_allclose(cmd.kp, 2.0 * jidog4.spec.kp)
    np.testing.assert_allclose(cmd.kd, jidog4.spec.kd)
    np.testing.assert_array_equal(cmd.tau_ff, np.zeros(jidog4.spec.n_joints))
    assert ctrl.stats() == {"mpc_solve_ms_median": None, "mpc_solve_ms_p99": None,
                            "wbc_solve_ms_median": None, "wbc_solve_ms_p99": None, "qp_failures": 0}


def test_multi_joint_legs_are_refused():
    with pytest.raises(UserError, match="exactly one joint per leg"):
        JointGaitController(load_robot("littledog"))


def test_bad_config_and_gait_are_user_errors(jidog4):
    with pytest.raises(UserError, match="waveform"):
        JointGaitController(jidog4, config=JointGaitConfig(waveform="square"))
    with pytest.raises(UserError, match="choose one of"):
        JointGaitController(jidog4, "bound")
    ctrl = JointGaitController(jidog4, "stand")
    with pytest.raises(UserError, match="choose one of"):
        ctrl.targets(Command(vx=0.1, gait="bound"))
