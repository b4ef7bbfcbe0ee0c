"""The humanoid side of the reference controller (issue 4, in progress): the same MPC + QP stack,
with 6-D sole wrenches and CoP limits from the spec, holds every T1 configuration upright."""
import numpy as np
import pytest

from stridelab.control import ReferenceController
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.studies import CommandSchedule, RunOptions, run_controller


@pytest.mark.parametrize("name, variant", [("t1", "retracted"), ("t1", "rested"), ("t1_manip", None)])
def test_t1_stands_on_the_mpc_and_whole_body_qp(name, variant):
    robot = load_robot(name, variant)
    sim = Simulator(robot)
    controller = ReferenceController(robot, "stand")
    heights = []
    options = RunOptions(seconds=3.0)
    result = run_controller(sim, controller, CommandSchedule.constant_command(Command(gait="stand")), options)
    heights = np.array(options.trace["height"])
    assert not result["fell"]
    assert np.all(np.abs(heights - robot.spec.nominal_base_height) < 0.02)   # trunk within 2 cm
    assert result["qp_failures"] == 0
    # the support polygon here is the two soles: the CoP stays well inside it
    assert result["min_stability_margin_m"] > 0.03


def test_upper_body_holds_the_variants_arm_pose():
    robot = load_robot("t1", "rested")
    sim = Simulator(robot)
    controller = ReferenceController(robot, "stand")
    run_controller(sim, controller, CommandSchedule.constant_command(Command(gait="stand")), RunOptions(seconds=1.0))
    arms = [i for i, n in enumerate(robot.spec.joint_names) if "shoulder" in n or "elbow" in n]
    np.testing.assert_allclose(sim.state().q[arms], robot.spec.home[arms], atol=0.05)
