"""The quadruped reference controller, tested against the simulator: shortened forms of the
acceptance runs (benchmarks/controller_quadruped.py runs the full lengths), then its faults."""
import numpy as np
import pytest

from stridelab.control import ControllerFault, ReferenceController, make_reference_controller
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.studies import CommandSchedule, RunOptions, run_controller
from stridelab.studies.commands import load_commands

from quadruped_fixture import write_longdog


def walk(robot_name, gait, seconds, vx=0.0, yaw_rate=0.0, push=None, robot=None):
    robot = robot or load_robot(robot_name)
    sim = Simulator(robot)
    controller = make_reference_controller(robot, gait)
    schedule = CommandSchedule.constant_command(Command(vx=vx, yaw_rate=yaw_rate, gait=gait))
    options = RunOptions(seconds=seconds)
    if push:
        options.push_at, options.push_vel = push
    return run_controller(sim, controller, schedule, options), controller


def test_littledog_trots_at_0_3_and_tracks_within_20_percent():
    result, _ = walk("littledog", "trot", 6.0, vx=0.3)
    assert not result["fell"]
    assert result["vx_tracking_error"] <= 0.20
    assert result["qp_failures"] <= 5
    for key in ("distance_m", "mean_vx", "mean_vy", "mean_yaw_rate", "velocity_rmse", "min_stability_margin_m",
                "mpc_solve_ms_median", "mpc_solve_ms_p99", "wbc_solve_ms_median", "wbc_solve_ms_p99",
                "real_time_factor", "qp_failures"):
        assert key in result


def test_littledog_turns_at_the_commanded_yaw_rate():
    result, _ = walk("littledog", "trot", 6.0, vx=0.2, yaw_rate=0.5)
    assert not result["fell"]
    assert abs(result["mean_yaw_rate"] - 0.5) <= 0.25 * 0.5


def test_littledog_crawls_statically():
    result, controller = walk("littledog", "crawl", 10.0, vx=0.08)
    assert not result["fell"]
    assert result["vx_tracking_error"] <= 0.25
    assert result["min_stability_margin_leg_up_m"] > 0.0   # the CoM stays inside the triangle


def test_littledog_crawl_margin_meets_the_5_mm_target():
    """From the home pose, as the benchmark runs it. The margin was set by single-tick contact
    losses of a lightly loaded stance foot that the QP had put on its friction cone's edge; with
    the stance feet's tangential forces costed in static gaits and the 1.2 s crawl period, 30 s
    from home and 7 perturbed starts keep 9.16 to 9.19 mm (littledog.toml, README)."""
    result, _ = walk("littledog", "crawl", 10.0, vx=0.08)
    assert result["min_stability_margin_leg_up_m"] >= 0.005


def test_littledog_walk_gait_does_not_fall():
    result, _ = walk("littledog", "walk", 6.0, vx=0.15)
    assert not result["fell"]


def test_littledog_paces_on_its_narrow_stance():
    """The pace stands on same-side pairs: it steps to its narrow stance with a trot first, then
    holds its roll and its line (at the home stance it rolled over within 0.2 s)."""
    result, controller = walk("littledog", "pace", 6.0, vx=0.15)
    assert not result["fell"]
    assert [name for _, name in controller.scheduler.switches] == ["pace"]   # after the trot lead-in
    assert abs(result["mean_vx"] - 0.15) <= 0.25 * 0.15
    assert abs(result["mean_vy"]) <= 0.05


def test_littledog_survives_a_lateral_kick_while_trotting():
    result, _ = walk("littledog", "trot", 6.0, vx=0.2, push=(3.0, (0.0, 0.3)))
    assert not result["fell"]


def test_scripted_stand_crawl_trot_turn_stand(tmp_path):
    script = tmp_path / "script.toml"
    script.write_text("""
[[command]]
t = 0.0
gait = "stand"
[[command]]
t = 1.0
gait = "crawl"
vx = 0.08
[[command]]
t = 6.0
gait = "trot"
vx = 0.2
[[command]]
t = 9.0
yaw_rate = 0.5
[[command]]
t = 12.0
gait = "stand"
vx = 0.0
yaw_rate = 0.0
""")
    robot = load_robot("littledog")
    schedule = load_commands(script, robot.spec, Command(gait="stand"))
    sim = Simulator(robot)
    controller = ReferenceController(robot, "stand")
    result = run_controller(sim, controller, schedule, RunOptions(seconds=14.0))
    assert not result["fell"]
    assert [name for _, name in controller.scheduler.switches] == ["crawl", "trot", "stand"]
    assert result["distance_m"] > 0.5


def test_jidog8_trots_at_its_nominal_speed():
    result, _ = walk("jidog8", "trot", 6.0, vx=0.3)
    assert not result["fell"]
    assert result["vx_tracking_error"] <= 0.25


def test_a_quadruped_written_in_the_test_trots_10_s(tmp_path):
    robot = load_robot(str(write_longdog(tmp_path)))
    result, _ = walk(None, "trot", 10.0, vx=0.3, robot=robot)
    assert not result["fell"]
    assert result["vx_tracking_error"] <= 0.25


# --- faults ----------------------------------------------------------------------------------------
def test_failed_mpc_solves_keep_the_last_plan_then_stand(monkeypatch, caplog):
    from stridelab.mpc.convex_mpc import ConvexMPC
    robot = load_robot("littledog")
    calls = {"n": 0}
    real = ConvexMPC._solve_qp              # the MPC's QP call (whichever solver)

    def flaky(*args, **kwargs):
        calls["n"] += 1
        return None if calls["n"] > 3 else real(*args, **kwargs)   # from the 4th solve on: failure

    monkeypatch.setattr(ConvexMPC, "_solve_qp", flaky)
    result, controller = walk(None, "trot", 2.0, vx=0.2, robot=robot)
    assert not result["fell"]
    assert controller.mpc_failures > 5 and result["qp_failures"] >= controller.mpc_failures
    assert controller.scheduler.gait.name == "stand"                  # the documented fallback
    assert sum("keeping the last good force plan" in r.message for r in caplog.records) == 1  # logged once
    assert sum("switching to stand" in r.message for r in caplog.records) == 1


def test_failed_wbc_solves_fall_back_without_crashing(monkeypatch, caplog):
    from stridelab.wbc.whole_body_qp import WBCResult, WholeBodyQP
    real = WholeBodyQP._solve
    state = {"tick": 0}

    def failing(self, stance, references, torque_limits):
        state["tick"] += 1
        if 200 <= state["tick"] < 240:     # 40 ticks of solver failure (both attempts)
            n = self.dynamics.nv
            return WBCResult(np.zeros(n), {}, np.zeros(n - 6), False, 0.0, "injected failure")
        return real(self, stance, references, torque_limits)

    monkeypatch.setattr(WholeBodyQP, "_solve", failing)
    result, controller = walk("littledog", "stand", 2.0)
    assert not result["fell"]
    assert controller.wbc_failures >= 20
    assert sum("whole-body QP failed" in r.message for r in caplog.records) == 1


def test_a_warm_solve_that_fails_is_retried_cold_and_not_counted(monkeypatch):
    """proxsuite's kept (warm) solver reported feasible WBC QPs as primal infeasible; the WBC's
    proxqp path then solves once more from a cold start. Here every warm solve is made to fail:
    the run must go on with no QP failure counted, every tick rescued by the cold solve."""
    import proxsuite
    from stridelab.wbc.whole_body_qp import WholeBodyQP

    class WarmAlwaysFails:
        def __init__(self, real):
            self.real = real

        def update(self, *problem):
            self.real.update(*problem)

        def solve(self):
            self.real.solve()
            self.real.results.info.status = proxsuite.proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE

        @property
        def results(self):
            return self.real.results

    real_run = WholeBodyQP._run_proxqp

    def sabotaged(self, key, dims, problem):
        kept = self._solvers.get(key)
        if kept is not None and not isinstance(kept, WarmAlwaysFails):
            self._solvers[key] = WarmAlwaysFails(kept)
        return real_run(self, key, dims, problem)

    monkeypatch.setattr(WholeBodyQP, "_run_proxqp", sabotaged)
    from stridelab.control.reference import ReferenceConfig
    from stridelab.wbc import WBCConfig
    robot = load_robot("littledog")
    controller = ReferenceController(robot, "trot", ReferenceConfig(wbc=WBCConfig(solver="proxqp")))
    schedule = CommandSchedule.constant_command(Command(vx=0.2, gait="trot"))
    result = run_controller(Simulator(robot), controller, schedule, RunOptions(seconds=1.0))
    assert not result["fell"]
    assert controller.wbc_failures == 0 and result["qp_failures"] == 0
    assert controller.wbc.cold_retries >= 400          # about every one of the 500 ticks


def test_nan_state_stops_the_run_with_a_clear_message():
    robot = load_robot("littledog")
    sim = Simulator(robot)
    controller = ReferenceController(robot, "trot")
    state = sim.state()
    controller.reset(state)
    state.q[3] = np.nan
    with pytest.raises(ControllerFault, match="NaN"):
        controller.act(state, Command(vx=0.1, gait="trot"))


def test_rotation_about_two_feet_is_asked_for_only_where_friction_can_hold_it():
    """Two point feet hold the rotation about their line only by leaning their forces toward the
    CoM (lateral / vertical = d / h), which the friction pyramid allows while d <= mu h."""
    robot = load_robot("littledog")
    controller = ReferenceController(robot, "pace")
    controller.reset(Simulator(robot).state())
    dyn, mu = controller.dyn, controller.config.mu
    left, diagonal = [0, 2], [0, 3]          # FL + HL (a pace pair), FL + HR (a trot pair)
    h = dyn.com[2] - dyn.foot_pos[0, 2]
    d_home = dyn.foot_pos[0, 1] - dyn.com[1]
    assert d_home > mu * h                               # LittleDog at home: 0.54 h
    axis = controller._unheld_support_axis(left)
    np.testing.assert_allclose(np.abs(axis), [1, 0, 0], atol=0.02)   # the roll is left free
    assert controller._unheld_support_axis(diagonal) is None          # the CoM is on the diagonal
    dyn.foot_pos[left, 1] = dyn.com[1] + 0.9 * mu * h                # the pace's narrow stance
    assert controller._unheld_support_axis(left) is None


def test_a_deferred_mpc_makes_the_same_plan_from_the_same_state_one_tick_later():
    """ReferenceConfig.defer_mpc: the due tick runs on the last plan; after_command (or, where no
    runner calls it, the next act) solves from that tick's state, to the same plan bit for bit."""
    from stridelab.control.reference import ReferenceConfig
    robot = load_robot("littledog")
    sim = Simulator(robot)
    inline = ReferenceController(robot, "trot")
    deferred = ReferenceController(robot, "trot", config=ReferenceConfig(defer_mpc=True))
    lazy = ReferenceController(robot, "trot", config=ReferenceConfig(defer_mpc=True))
    state = sim.state()
    for c in (inline, deferred, lazy):
        c.reset(state)
    command = Command(vx=0.3, gait="trot")
    every = inline.config.mpc_every
    compared = 0
    for tick in range(4 * every + 1):
        solves = len(deferred.mpc_times)
        plan_before = deferred.force_plan.copy()
        cmd = inline.act(state, command)
        deferred.act(state, command)
        lazy.act(state, command)
        if tick % every == 0:
            assert len(deferred.mpc_times) == solves               # not solved inside the tick
            assert np.array_equal(deferred.force_plan, plan_before)
            deferred.after_command()
            assert np.array_equal(deferred.force_plan, inline.force_plan)
            compared += 1
        elif tick % every == 1 and tick > 1:
            # the lazy controller's runner never called after_command: this act solved it first
            assert np.array_equal(lazy.force_plan, inline.force_plan)
        assert deferred.plan_age == inline.plan_age      # plans aged alike from the state solved on
        sim.step(cmd, 2)
        state = sim.state()
    assert compared == 5


def test_solve_time_logs_stay_bounded_over_a_long_run(monkeypatch):
    """A training run ticks a controller millions of times: its solve-time logs keep the last
    SOLVE_TIME_WINDOW entries (window shrunk here), and the stats come from them."""
    import stridelab.models.types as types
    monkeypatch.setattr(types, "SOLVE_TIME_WINDOW", 50)
    robot = load_robot("littledog")
    sim = Simulator(robot)
    controller = ReferenceController(robot, "trot")
    controller.reset(sim.state())
    for _ in range(300):
        sim.step(controller.act(sim.state(), Command(vx=0.2, gait="trot")), 2)
    for log in (controller.wbc_times, controller.wbc.solve_times):
        assert len(log) == 50
    assert len(controller.mpc_times) == len(controller.mpc.solve_times) == 300 // controller.config.mpc_every
    assert controller.stats()["wbc_solve_ms_median"] > 0


@pytest.mark.parametrize("reach", [0.6, None])
def test_a_crawl_started_from_a_stand_keeps_its_stance_knees_inside_their_limits(reach):
    """Stand 2 s, then crawl: the first shifts keep every staying foot within reach of its hip.
    Without that bound the body ran 7.8 cm ahead of the front-left foot before it stepped, and
    its knee straightened and flipped through to its far stop (and past it)."""
    from stridelab.control.reference import ReferenceConfig
    robot = load_robot("littledog")
    schedule = CommandSchedule([(0.0, Command(gait="stand")), (2.0, Command(vx=0.08, gait="crawl"))])
    config = ReferenceConfig(crawl_reach_share=reach)
    config.wbc.joint_limit_horizon = None       # what the bound alone does, the QP's rows aside
    result = run_controller(Simulator(robot), ReferenceController(robot, "stand", config=config), schedule,
                            RunOptions(seconds=4.5))
    if reach is None:
        assert result["joint_limit_excess_max_rad"] > 0.1 and result["joint_limit_excess_joint"] == "FL_knee"
    else:
        assert not result["fell"] and result["joint_limit_excess_max_rad"] < 0.005
