"""The humanoid side of the reference controller : the same MPC + QP stack,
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


def test_the_mpc_gets_each_soles_heading():
    """The MPC's CoP rows are in the sole's axes: a T1 standing turned by 1 rad hands the MPC
    sole headings of 1 rad (measured for feet down), not the world's 0."""
    robot = load_robot("t1", "retracted")
    sim = Simulator(robot)
    qpos = robot.home_qpos()
    qpos[3:7] = (np.cos(0.5), 0.0, 0.0, np.sin(0.5))          # yaw 1 rad
    state = sim.reset(qpos)
    controller = ReferenceController(robot, "stand")
    seen = []
    solve = controller.mpc.solve

    def spy(x0, x_ref, contacts, *args):
        seen.append([c.yaw for c in contacts])
        return solve(x0, x_ref, contacts, *args)
    controller.mpc.solve = spy
    controller.reset(state)
    for _ in range(30):
        sim.step(controller.act(state, Command(gait="stand")), int(round(controller.control_dt / sim.dt)))
        state = sim.state()
    assert seen
    np.testing.assert_allclose(seen[-1], [1.0, 1.0], atol=0.05)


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


# --- stepping and walking (benchmarks/controller_humanoid.py runs the full-length set) ---

def _run_t1(name, variant, gait, seconds, vx=0.0, vy=0.0, yaw_rate=0.0, push=None):
    robot = load_robot(name, variant)
    sim = Simulator(robot)
    controller = ReferenceController(robot, gait)
    lifted = np.zeros(len(robot.spec.feet), dtype=bool)
    act = controller.act

    def recording_act(state, command):        # which feet really left the ground
        lifted[:] |= ~state.foot_contact
        return act(state, command)
    controller.act = recording_act
    options = RunOptions(seconds=seconds)
    if push:
        options.push_at, options.push_vel = push
    command = Command(gait=gait, vx=vx, vy=vy, yaw_rate=yaw_rate)
    result = run_controller(sim, controller, CommandSchedule.constant_command(command), options)
    return result, lifted


def test_t1_steps_in_place():
    result, lifted = _run_t1("t1", "retracted", "step", 4.0)
    assert not result["fell"]
    assert lifted.all()                               # both feet really stepped
    assert result["qp_failures"] == 0
    assert result["distance_m"] < 0.15                # and stayed in place


def test_t1_walks_forward():
    """Shortened: 6 s at 0.3 m/s (the command ramps in from the stand at 0.15 m/s^2, so the
    6 s mean is lower than the 20 s one the benchmark checks against vx_tracking_error <= 0.25)."""
    result, lifted = _run_t1("t1", "rested", "walk", 6.0, vx=0.3)
    assert not result["fell"]
    assert lifted.all()
    assert result["distance_m"] > 0.7
    assert 0.15 < result["mean_vx"] < 0.45
    assert abs(result["mean_vy"]) < 0.05


def test_t1_manip_walks():
    result, _ = _run_t1("t1_manip", None, "walk", 5.0, vx=0.2)
    assert not result["fell"]
    assert result["mean_vx"] > 0.08


def test_t1_standing_takes_a_lateral_kick():
    result, _ = _run_t1("t1", "retracted", "stand", 4.0, push=(2.5, (0.0, 0.3)))
    assert not result["fell"]


@pytest.mark.parametrize("variant", ["retracted", "rested"])
def test_t1_walking_takes_a_lateral_kick_at_a_touch_down(variant):
    """Shortened form of the benchmark's walk_kick: 0.3 m/s to the left at 3.8 s, as the
    left foot touches down walking at 0.2 m/s. The DCM lands past the left sole and the right
    foot's step must cross it; clamped beside the left foot (no tandem step) the T1 fell at
    5.2 s in both variants, with one it steps ahead of the left sole and walks on."""
    result, _ = _run_t1("t1", variant, "walk", 6.5, vx=0.2, push=(3.8, (0.0, 0.3)))
    assert not result["fell"]
    assert result["qp_failures"] == 0
    assert result["mean_vx"] > 0.1                    # still walking forward after the kick


def test_capture_point_planner_takes_a_tandem_step_when_the_dcm_crosses_the_stance_foot():
    from stridelab.mpc import CapturePointPlanner
    from stridelab.mpc.dcm import dcm_offsets
    nominal = np.array([[0.0, 0.1, -0.6], [0.0, -0.1, -0.6]])
    beside_only = CapturePointPlanner(nominal, reach=0.3, min_width=0.15)
    tandem = CapturePointPlanner(nominal, reach=0.3, min_width=0.15, tandem_length=0.25, tandem_width=0.05)
    free = CapturePointPlanner(nominal, reach=1e9, min_width=-1e9)          # no clamps at all
    omega, T, v = 4.0, 0.5, np.array([0.2, 0.0])
    a = np.exp(omega * T)
    stance = np.array([0.0, -0.1])                  # the right foot carries; the left one swings
    d_now, d_next = v * T + (0.0, 0.2), v * T - (0.0, 0.2)
    on_orbit = stance + dcm_offsets(np.array([d_next, d_now, d_next]), a)[0] * np.exp(omega * (T - 0.3))
    args = (0, 1, stance, None, omega, 0.3, T, 0.0, v)

    def plan(planner, dcm):
        return planner.plan(*args[:3], dcm, *args[4:])[:2]
    # pushed right, past the stance foot: the DCM's step would land 5 cm across its line
    pushed = on_orbit - (0.0, 0.25 / np.exp(omega * 0.3))
    assert plan(free, pushed)[1] - stance[1] == pytest.approx(-0.05)
    beside, ahead = plan(beside_only, pushed), plan(tandem, pushed)
    assert beside[1] - stance[1] == pytest.approx(0.15)                    # held at min_width
    assert ahead[0] - stance[0] >= 0.25 - 1e-9                              # clear of the stance sole
    assert 0.05 - 1e-9 <= ahead[1] - stance[1] < 0.15                       # closer than beside it
    assert np.linalg.norm(ahead - plan(free, pushed)) < np.linalg.norm(beside - plan(free, pushed))
    # a step just inside the line stays beside the foot, as without tandem steps
    nudged = on_orbit - (0.0, 0.08 / np.exp(omega * 0.3))
    np.testing.assert_allclose(plan(tandem, nudged), plan(beside_only, nudged), atol=1e-12)
    # and undisturbed steps are the same with or without
    np.testing.assert_allclose(plan(tandem, on_orbit), plan(beside_only, on_orbit), atol=1e-12)


def test_capture_point_planner_steps_on_the_periodic_orbit():
    from stridelab.mpc import CapturePointPlanner
    from stridelab.mpc.dcm import dcm_offsets
    nominal = np.array([[0.0, 0.1, -0.6], [0.0, -0.1, -0.6]])
    planner = CapturePointPlanner(nominal, reach=0.3, min_width=0.15)
    omega, T, v = 4.0, 0.5, np.array([0.2, 0.0])
    a = np.exp(omega * T)
    stance = np.array([0.0, -0.1])
    d_now, d_next = v * T + (0.0, 0.2), v * T - (0.0, 0.2)
    # the DCM where the periodic gait has it, 0.3 s before touch-down
    o_stance = dcm_offsets(np.array([d_next, d_now, d_next]), a)[0]
    dcm = stance + o_stance * np.exp(omega * (T - 0.3))
    p = planner.plan(0, 1, stance, dcm, omega, 0.3, T, 0.0, v)
    np.testing.assert_allclose(p[:2], stance + d_now, atol=1e-9)      # the nominal step
    # a DCM 1 cm further out: the foot goes e^(omega t) x 1 cm further
    p2 = planner.plan(0, 1, stance, dcm + (0.0, 0.01), omega, 0.3, T, 0.0, v)
    np.testing.assert_allclose(p2[1] - p[1], 0.01 * np.exp(omega * 0.3), rtol=1e-9)
    # never closer to the stance foot than min_width, never across it
    p3 = planner.plan(0, 1, stance, dcm - (0.0, 0.2), omega, 0.3, T, 0.0, v)
    assert p3[1] - stance[1] >= 0.15 - 1e-12


def test_capture_point_planner_keeps_a_step_within_max_step_of_its_lift_off():
    """After a tandem step the trailing foot starts a sole length behind: the DCM's landing
    place is then further than a swing can go (the T1's foot dragged and both knees locked)."""
    from stridelab.mpc import CapturePointPlanner
    from stridelab.mpc.dcm import dcm_offsets
    nominal = np.array([[0.0, 0.1, -0.6], [0.0, -0.1, -0.6]])
    free = CapturePointPlanner(nominal, reach=0.3, min_width=0.15)
    limited = CapturePointPlanner(nominal, reach=0.3, min_width=0.15, max_step=0.3)
    omega, T, v = 4.0, 0.5, np.array([0.2, 0.0])
    a = np.exp(omega * T)
    stance = np.array([0.0, -0.1])
    d_now, d_next = v * T + (0.0, 0.2), v * T - (0.0, 0.2)
    dcm = stance + dcm_offsets(np.array([d_next, d_now, d_next]), a)[0] * np.exp(omega * (T - 0.3))
    args = (0, 1, stance, dcm, omega, 0.3, T, 0.0, v)
    behind = np.array([-0.25, 0.0])                   # the left foot lifted 25 cm behind
    far = free.plan(*args, liftoff=behind)[:2]
    assert np.linalg.norm(far - behind) > 0.3          # what the DCM asks for
    near = limited.plan(*args, liftoff=behind)[:2]
    assert np.linalg.norm(near - behind) == pytest.approx(0.3)
    # on the line from the lift-off place to the DCM's landing place
    u = (near - behind) / np.linalg.norm(near - behind)
    np.testing.assert_allclose(u, (far - behind) / np.linalg.norm(far - behind), atol=1e-12)
    # an ordinary step (lift-off where the gait left the foot) is not touched
    ordinary = stance + d_now - 2 * v * T
    np.testing.assert_allclose(limited.plan(*args, liftoff=ordinary), free.plan(*args, liftoff=ordinary), atol=1e-12)
    np.testing.assert_allclose(limited.plan(*args), free.plan(*args), atol=1e-12)   # no lift-off: no limit


def test_lipm_reference_follows_the_dcm():
    from stridelab.mpc.dcm import lipm_reference
    omega, T, W = 4.0, 0.5, 0.2
    steps = np.array([[0.0, W], [0.0, -W], [0.0, W], [0.0, -W]])
    times = np.linspace(0.0, 0.9, 10)
    c, v, xi = lipm_reference(np.zeros(2), np.array([0.0, W / 2]), 0.0, T, steps, omega, times)
    np.testing.assert_allclose(v, omega * (xi - c), atol=1e-12)        # c' = omega (xi - c)
    a = np.exp(omega * T)
    np.testing.assert_allclose(xi[0], (0.0, W / 2 - W / (1 + a)), atol=1e-12)   # W/(1+a) inward
    # from the middle of the feet, the CoM first moves toward the support foot
    assert c[2, 1] > 0.01


def test_lipm_reference_integrates_the_com_as_the_pendulum_moves():
    """The closed-form sum in lipm_reference against c' = omega (xi - c) stepped finely (Euler,
    0.01 ms steps, xi from the same DCM plan): they agree to 0.02 mm over a
    0.6 s horizon that crosses two touch-downs (measured 4e-6 m)."""
    from stridelab.mpc.dcm import dcm_offsets, lipm_reference
    omega, T = 4.2, 0.35
    steps = np.array([[0.1, 0.2], [0.12, -0.2], [0.1, 0.2], [0.12, -0.2]])
    support, elapsed, com = np.array([0.0, 0.1]), 0.1, np.array([0.02, 0.03])
    times = (np.arange(10) + 1) * 0.06
    c_ref, v_ref, xi_ref = lipm_reference(com, support, elapsed, T, steps, omega, times)
    a = np.exp(omega * T)
    offsets = dcm_offsets(steps, a)
    feet = support + np.vstack([np.zeros(2), np.cumsum(steps[1:-1], axis=0)])

    def xi(t):
        k = min(int((elapsed + t) // T), len(offsets) - 1)
        return feet[k] + offsets[k] * np.exp(omega * (elapsed + t - k * T))
    h, c, t, out = 1e-5, com.copy(), 0.0, []
    for target in times:
        while t < target - h / 2:
            c = c + h * omega * (xi(t) - c)
            t += h
        out.append(c.copy())
    np.testing.assert_allclose(c_ref, out, atol=2e-5)
    np.testing.assert_allclose(xi_ref, [xi(t) for t in times], atol=1e-12)
    np.testing.assert_allclose(v_ref, omega * (xi_ref - c_ref), atol=1e-12)
    now = lipm_reference(com, support, elapsed, T, steps, omega, np.zeros(1))
    np.testing.assert_allclose(now[0][0], com)
    np.testing.assert_allclose(now[2][0], xi(0.0), atol=1e-12)


def test_early_touch_down_starts_the_stance():
    from stridelab.mpc import GaitScheduler, make_gait
    robot = load_robot("t1")
    scheduler = GaitScheduler(make_gait("walk", robot.spec), ["L", "R"])
    scheduler.phase = 0.2 * (1 - scheduler.gait.duty)     # left foot 20 % into its swing
    assert not scheduler.contact()[0]
    scheduler.touch_down(0)
    assert scheduler.contact()[0] and scheduler.stance_progress()[0] < 1e-6


def test_the_per_tick_dcm_velocity_is_the_horizon_references_first_sample():
    """DcmStepping.velocity_now (floats, every tick of a biped walk) against its reference at
    time 0 (the vectorised horizon form the MPC uses), along a turning walk."""
    robot = load_robot("t1", "retracted")
    sim = Simulator(robot)
    controller = ReferenceController(robot, "walk")
    state = sim.state()
    controller.reset(state)
    command = Command(vx=0.3, yaw_rate=0.2, gait="walk")
    n_sub = int(round(controller.control_dt / sim.dt))
    compared = 0
    for _ in range(1500):
        sim.step(controller.act(state, command), n_sub)
        state = sim.state()
        if controller.dcm_walk:
            stepping, args = controller.stepping, (controller.dyn, controller.scheduler, controller.yaw_des,
                                                   controller._ground_height())
            _, v_ref = stepping.reference(command, np.zeros(1), *args)
            np.testing.assert_allclose(stepping.velocity_now(command, *args), v_ref[0], atol=1e-12)
            compared += 1
    assert compared > 500 and sim.fell() is None


def test_a_gaits_trunk_pitch_is_taken_while_walking_and_given_back_on_a_stand(monkeypatch):
    """A spec's [gaits.walk] trunk_pitch: the MPC's pitch reference and the QP's base attitude
    reach it at `trunk_pitch_rate`, the trunk follows it in the simulator, and a stand returns them
    to the home pose's pitch."""
    import pinocchio as pin
    robot = load_robot("t1", "retracted")
    # load_robot's robots are shared: the spec's gait table is restored after the test
    monkeypatch.setitem(robot.spec.gaits, "walk", dict(robot.spec.gaits["walk"], trunk_pitch=0.3))
    sim = Simulator(robot)
    controller = ReferenceController(robot, "walk")
    home_pitch = float(controller.home_roll_pitch[1])
    controller.reset(sim.state())
    n_sub = int(round(controller.control_dt / sim.dt))
    pitches = []
    for k in range(2000):                               # 4 s: the settle, then walking
        gait = "walk" if k < 1500 else "stand"
        sim.step(controller.act(sim.state(), Command(vx=0.1, gait=gait)), n_sub)
        pitches.append(controller.home_roll_pitch[1])
        if k == 1400:
            assert controller.home_roll_pitch[1] == pytest.approx(0.3)
            assert sim.state().rpy[1] == pytest.approx(0.3, abs=0.06)
            np.testing.assert_allclose(controller.R_home_tilt,
                                       pin.rpy.rpyToMatrix(controller.home_roll_pitch[0], 0.3, 0.0))
    rate = np.max(np.abs(np.diff(pitches))) / controller.control_dt
    assert rate <= controller.config.trunk_pitch_rate + 1e-9
    assert sim.fell() is None
    assert controller.home_roll_pitch[1] == pytest.approx(home_pitch)     # 1 s of stand: back home


@pytest.mark.parametrize("catch", [True, False])
def test_a_sideways_push_in_double_support_is_caught_by_holding_the_lift(catch):
    """Walking at 0.3 m/s, a 0.3 m/s kick to the left lands in double support before the right
    foot's lift, carrying the DCM past the left foot: that step could only cross over. Holding
    the lift until the DCM is back inside catches it; without the hold the T1 falls."""
    from dataclasses import replace
    from stridelab.control.reference import ReferenceConfig
    robot = load_robot("t1", "retracted")
    config = ReferenceConfig() if catch else replace(ReferenceConfig(), biped_catch_max_hold_s=None)
    controller = ReferenceController(robot, "walk", config=config)
    options = RunOptions(seconds=7.5)
    options.push_at, options.push_vel = 5.0, (0.0, 0.3)
    result = run_controller(Simulator(robot), controller, CommandSchedule.constant_command(
        Command(vx=0.3, gait="walk")), options)
    if catch:
        assert not result["fell"] and controller.catch_holds > 0
    else:
        assert result["fell"] and controller.catch_holds == 0
