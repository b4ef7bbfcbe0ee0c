"""The whole-body QP's joint-limit rows: joint accelerations bounded so that no joint is driven past
its position limit within the horizon, in the Python path and the compiled core alike."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from stridelab.control.reference import ReferenceConfig, ReferenceController
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.wbc import make_robot_dynamics, native
from stridelab.wbc.tasks import PostureTask
from stridelab.wbc.whole_body_qp import WBCConfig, WholeBodyQP


def _standing_qp(robot, backend, horizon, joint=None, q=None):
    sim = Simulator(robot)
    if joint is not None:
        sim.data.qpos[robot.mj_qpos_adr[joint]] = q
        mujoco.mj_forward(sim.model, sim.data)
    dyn = make_robot_dynamics(robot, backend)
    dyn.update(sim.state())
    qp = WholeBodyQP(dyn, [PostureTask(kp=400.0, kd=40.0, weight=1.0)], np.asarray(robot.spec.effort),
                     robot.mass, WBCConfig(joint_limit_horizon=horizon))
    return sim, dyn, qp


def test_holding_the_bound_over_the_horizon_lands_exactly_on_the_limit():
    robot = load_robot("littledog")
    _, dyn, qp = _standing_qp(robot, "python", 0.04)
    lo, hi = qp.joint_accel_bounds()
    T, q, dq = 0.04, dyn.q[7:], dyn.v[6:]
    np.testing.assert_allclose(q + dq * T + 0.5 * hi * T * T, qp._q_hi, atol=1e-12)
    np.testing.assert_allclose(q + dq * T + 0.5 * lo * T * T, qp._q_lo, atol=1e-12)
    # moving toward a limit 1 cm away at 1 rad/s asks for deceleration
    dyn.q[7], dyn.v[6] = qp._q_hi[0] - 0.01, 1.0
    assert qp.joint_accel_bounds()[1][0] == pytest.approx(2 * (0.01 - 0.04) / T ** 2)


@pytest.mark.parametrize("backend", ["python", "native"])
def test_a_posture_beyond_a_knees_stop_gets_the_bounded_acceleration_not_the_asked_one(backend):
    """The T1 standing with its left knee 2 cm from its lower stop (0) and the posture reference
    0.5 rad past it: without the rows the QP accelerates the knee through the stop; with them the
    knee's acceleration is exactly the bound."""
    if backend == "native" and native.load() is None:
        pytest.skip(native.why_unavailable())
    robot = load_robot("t1")
    knee = robot.spec.joint_names.index("L_knee")
    answers = {}
    for horizon in (None, 0.04):
        sim, dyn, qp = _standing_qp(robot, backend, horizon, knee, 0.02)
        q_ref = dyn.q[7:].copy()
        q_ref[knee] = -0.5
        result = qp.solve(np.array([True, True]), {"posture": q_ref, "planned_wrenches": {}})
        assert result.ok, result.status
        answers[horizon] = result.qdd[6 + knee]
        if horizon is not None:
            lo, _ = qp.joint_accel_bounds()
            assert result.qdd[6 + knee] == pytest.approx(lo[knee], abs=1e-6)
    assert answers[None] < answers[0.04] - 10.0     # the bound binds: the asked acceleration is beyond it


def test_a_quadruped_trot_is_unchanged_by_rows_that_never_bind():
    """The rows add no answer where no joint comes near its stop: LittleDog's trot, to the bit."""
    final = []
    for horizon in (0.04, None):
        robot = load_robot("littledog")
        sim = Simulator(robot)
        config = ReferenceConfig()
        config.wbc.joint_limit_horizon = horizon
        controller = ReferenceController(robot, "trot", config=config)
        controller.reset(sim.state())
        for _ in range(1000):
            sim.step(controller.act(sim.state(), Command(vx=0.3, gait="trot")))
        final.append(sim.data.qpos.copy())
    np.testing.assert_array_equal(final[0], final[1])


def test_a_free_joint_has_no_bound_and_the_others_keep_theirs():
    """`joint_limit_free`: the named joints' rows bound nothing (INF both ways), every other
    joint's bounds are the ones without the exemption."""
    from stridelab.wbc.contacts import INF
    robot = load_robot("t1")
    ankle = robot.spec.joint_names.index("L_ankle_pitch")
    _, dyn, qp = _standing_qp(robot, "python", 0.04)
    free = WholeBodyQP(dyn, [PostureTask(kp=400.0, kd=40.0, weight=1.0)], np.asarray(robot.spec.effort),
                       robot.mass, WBCConfig(joint_limit_horizon=0.04, joint_limit_free=(ankle,)))
    (lo, hi), (flo, fhi) = qp.joint_accel_bounds(), free.joint_accel_bounds()
    assert flo[ankle] == -INF and fhi[ankle] == INF and np.isfinite(hi[ankle])
    others = np.arange(len(lo)) != ankle
    np.testing.assert_array_equal(flo[others], lo[others])
    np.testing.assert_array_equal(fhi[others], hi[others])


def test_a_kicked_t1_keeps_its_knees_off_their_stops_and_rests_its_ankles_on_theirs():
    """The T1 walking 0.3 m/s, kicked sideways at 0.5 m/s in the gait phase where, without knee
    rows, the stance knee straightened 0.18 rad past its stop as the robot went down: with the
    biped's rows (every joint but the ankle pitch) no knee passes its stop by more than 0.01 rad,
    while an ankle pitch still rests on its stop (the posture the rows leave it)."""
    from stridelab.control import make_reference_controller
    from stridelab.studies import CommandSchedule, RunOptions, run_controller
    robot = load_robot("t1", "retracted")
    controller = make_reference_controller(robot, "walk")
    assert controller.wbc.config.joint_limit_free == tuple(
        j for j, n in enumerate(robot.spec.joint_names) if "ankle_pitch" in n)
    sim = Simulator(robot)
    knees = [robot.mj_qpos_adr[robot.spec.joint_names.index(n)] for n in ("L_knee", "R_knee")]
    ankles = [robot.mj_qpos_adr[robot.spec.joint_names.index(n)] for n in ("L_ankle_pitch", "R_ankle_pitch")]
    lowest = {"knee": np.inf, "ankle": np.inf}

    def watch(sim, state, command, compute_s):
        lowest["knee"] = min(lowest["knee"], float(sim.data.qpos[knees].min()))
        lowest["ankle"] = min(lowest["ankle"], float(sim.data.qpos[ankles].min()))

    run_controller(sim, controller, CommandSchedule.constant_command(Command(vx=0.3, gait="walk")),
                   RunOptions(seconds=7.0, push_at=5.15, push_vel=(0.0, 0.5), on_tick=watch))
    knee_stop = sim.model.jnt_range[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "L_knee"), 0]
    ankle_stop = sim.model.jnt_range[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "L_ankle_pitch"), 0]
    assert lowest["knee"] >= knee_stop - 0.01
    assert lowest["ankle"] < ankle_stop + 0.005          # on (or at) the ankle pitch's stop
