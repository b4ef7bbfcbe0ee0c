"""reference_integral against the simulator: under the residual benchmark's payload (torso 60%
heavier, CoM 20 mm forward and 8 mm left, friction 0.5) it tracks the commanded 0.25 m/s and
removes the reference's sideways drift; without a payload it walks as well as the reference; its
integral is clamped and restarts on a gait change and on reset."""
import numpy as np
import pytest

from stridelab.control import make_reference_controller
from stridelab.control.integral import IntegralReferenceController
from stridelab.envs import EnvConfig, Simulator
from stridelab.models import Command, UserError, load_robot
from stridelab.studies.training import evaluate

PAYLOAD = {"base_mass_scale": 1.6, "com_offset": [0.02, 0.008, 0.0], "friction": 0.5}
VX = 0.25


def walk(base: str, perturbation: dict) -> dict:
    config = EnvConfig(robot="littledog", mode="residual", gait="trot", command=(VX, 0.0, 0.0), episode_s=8.0,
                       perturbation=perturbation, base_controller=base)
    return evaluate(config, None, episodes=1)


@pytest.fixture(scope="module")
def payload():
    return {base: walk(base, PAYLOAD) for base in ("reference", "reference_integral")}


def test_under_a_payload_the_integral_tracks_the_command_and_stops_the_drift(payload):
    ref, integral = payload["reference"], payload["reference_integral"]
    assert ref["fall_rate"] == integral["fall_rate"] == 0.0
    assert ref["mean_vx"] > 1.2 * VX and abs(ref["mean_vy"]) > 0.06       # the bias to remove
    assert integral["mean_vx"] == pytest.approx(VX, rel=0.04)
    assert abs(integral["mean_vy"]) < 0.15 * abs(ref["mean_vy"])
    assert integral["velocity_rmse"] < 0.8 * ref["velocity_rmse"]


def test_without_a_payload_it_walks_as_well_as_the_reference():
    ref, integral = walk("reference", {}), walk("reference_integral", {})
    assert integral["fall_rate"] == 0.0
    assert integral["mean_vx"] == pytest.approx(VX, rel=0.03)
    assert abs(integral["mean_vy"]) < 0.01
    assert integral["velocity_rmse"] <= 1.05 * ref["velocity_rmse"]
    # the per-axis RMSEs split velocity_rmse: their squares add up to its square
    axes = [integral[k] for k in ("vx_rmse", "vy_rmse", "yaw_rate_rmse")]
    assert sum(x * x for x in axes) == pytest.approx(integral["velocity_rmse"] ** 2, rel=1e-9)
    assert integral["yaw_rate_rmse"] > integral["vx_rmse"]      # the trot's yaw wobble dominates


def test_the_integral_is_clamped_and_restarts_on_a_gait_change_and_reset():
    robot = load_robot("littledog")
    ctrl = make_reference_controller(robot, "trot", kind="reference_integral")
    assert isinstance(ctrl, IntegralReferenceController)
    state = Simulator(robot).state()       # a robot that never moves: the error stays at the command
    ctrl.reset(state)
    for _ in range(1500):                  # 3 s at ki 2 / s would integrate 1.5 m/s unclamped
        ctrl.act(state, Command(vx=0.4, gait="trot"))
    assert ctrl.v_integral[0] == pytest.approx(ctrl.i_max[0])
    assert 0 < ctrl.i_max[0] < 0.4
    ctrl.act(state, Command(vx=0.4, gait="walk"))
    assert np.all(ctrl.v_integral == 0.0)
    ctrl.act(state, Command(vx=0.4, gait="walk"))
    assert ctrl.v_integral[0] > 0.0
    ctrl.reset(state)
    assert np.all(ctrl.v_integral == 0.0)


def test_a_robot_without_the_mpc_stack_refuses_the_integral_with_the_fix():
    with pytest.raises(UserError, match="use the controller 'reference'"):
        make_reference_controller(load_robot("jidog4"), "trot", kind="reference_integral")
    with pytest.raises(UserError, match="reference_integral"):
        make_reference_controller(load_robot("littledog"), "trot", kind="integral")


def test_on_a_biped_the_integral_goes_into_the_footsteps_not_the_command():
    """The T1's reference already integrates its velocity error into its steps; reference_integral
    widens that integral's bound and adds none of its own: the command stays the user's, and the
    walk goes faster than the reference's, without falling."""
    from stridelab.control.reference import ReferenceConfig
    from stridelab.studies import CommandSchedule, RunOptions, run_controller
    robot = load_robot("t1", "retracted")
    results = {}
    for kind in ("reference", "reference_integral"):
        ctrl = make_reference_controller(robot, "walk", kind=kind)
        results[kind] = run_controller(Simulator(robot), ctrl, CommandSchedule.constant_command(
            Command(vx=0.3, gait="walk")), RunOptions(seconds=12.0))
        if kind == "reference_integral":
            assert ctrl.config.biped_velocity_int_max == ctrl.integral_config.biped_int_max
            assert not ctrl.v_integral.any()
    assert ReferenceConfig().biped_velocity_int_max < 0.25
    assert not results["reference"]["fell"] and not results["reference_integral"]["fell"]
    assert results["reference_integral"]["mean_vx"] > results["reference"]["mean_vx"] + 0.005
