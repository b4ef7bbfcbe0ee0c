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


def test_sole_limits_respect_the_motors():
    """The CoP limits the MPC and QP use can be held by the leg motors with all the weight on one
    foot: toe x weight <= the ankle-pitch effort (20 N m on the T1)."""
    robot = load_robot("t1")
    controller = ReferenceController(robot, "stand")
    limits = controller.wbc.config.contact
    weight = robot.mass * 9.81
    ankle = robot.spec.effort[robot.spec.joint_names.index("L_ankle_pitch")]
    assert limits.toe * weight <= ankle + 1e-9 and limits.heel * weight <= ankle + 1e-9
    assert limits.toe < 0.9 * robot.spec.feet[0].size[0] / 2        # tighter than the sole itself
    assert controller.mpc.config.contact is limits                   # plan and execution agree


def test_biped_shifts_its_weight_before_the_first_lift():
    """Before the first lift the DCM (capture point, c + c'/omega) has moved toward the foot that
    stays down: the LIPM's weight shift, which the CoM itself completes during the single support."""
    robot = load_robot("t1")
    sim = Simulator(robot)
    controller = ReferenceController(robot, "step")
    state = sim.state()
    controller.reset(state)
    y0 = sim.com()[1]
    while controller.scheduler.contact().all():
        sim.step(controller.act(state, Command(gait="step")))
        state = sim.state()
    lifting = int(np.nonzero(~controller.scheduler.contact())[0][0])
    stance_y = sim.data.site_xpos[robot.foot_site_ids[1 - lifting]][1]
    dyn = controller.dyn
    omega = np.sqrt(9.81 / dyn.com[2])
    dcm_y = dyn.com[1] + dyn.vcom[1] / omega
    assert (dcm_y - y0) * np.sign(stance_y - y0) > 0.02
    assert (sim.com()[1] - y0) * np.sign(stance_y - y0) > 0.0
