"""Gaits, swing trajectories, footholds, support polygons and the convex MPC, checked piece by piece
against hand-computable physics."""
import numpy as np
import pytest

from stridelab.models import UserError, load_spec
from stridelab.mpc import Contact, ConvexMPC, FootholdPlanner, GaitScheduler, SwingTrajectory, make_gait
from stridelab.mpc.convex_mpc import MPCConfig
from stridelab.mpc.support import inset_polygon_projection, stability_margin

ROLES = ["FL", "FR", "HL", "HR"]


def test_trot_pairs_diagonals_and_crawl_lifts_one_leg_at_a_time():
    spec = load_spec("littledog")
    trot = GaitScheduler(make_gait("trot", spec), ROLES)
    for k in range(100):
        c = trot.contact((k + 0.5) / 100)
        assert c[0] == c[3] and c[1] == c[2] and c[0] != c[1]
    crawl = GaitScheduler(make_gait("crawl", spec), ROLES)
    down = [crawl.contact((k + 0.5) / 200).sum() for k in range(200)]
    assert min(down) == 3 and max(down) == 4   # never two legs in the air


def test_gait_switch_waits_for_a_safe_phase():
    spec = load_spec("littledog")
    s = GaitScheduler(make_gait("trot", spec), ROLES, phase=0.1)
    s.request(make_gait("walk", spec))
    s.advance(0.002)
    assert s.gait.name == "trot"     # mid-swing: keep trotting
    for _ in range(200):
        s.advance(0.002)
        if s.gait.name == "walk":
            break
    assert s.gait.name == "walk"


def test_pace_reaches_its_narrow_stance_through_a_trot_lead_in():
    spec = load_spec("littledog")
    pace = make_gait("pace", spec)
    assert pace.stance_width < 1.0 and pace.lead_in.name == "trot"
    assert pace.lead_in.stance_width == pace.stance_width     # the lead-in steps to the pace's width
    # started as a pace: a whole trot period at the pace's width first
    s = GaitScheduler(pace, ROLES)
    assert s.gait.name == "trot" and s.target is pace
    t, dt = 0.0, 0.002
    while s.gait.name == "trot":
        s.advance(dt, t)
        t += dt
        assert t < 1.0
    assert s.gait is pace and t >= pace.lead_in.period - 1e-9
    # asked for while trotting at the home width: the same lead-in; asking again changes nothing
    s = GaitScheduler(make_gait("trot", spec), ROLES, phase=0.1)
    s.request(pace)
    s.request(make_gait("pace", spec))
    names, t = [], 0.0
    while s.gait is not pace and t < 2.0:
        s.advance(dt, t)
        t += dt
        if not names or names[-1] != (s.gait.name, s.gait.stance_width):
            names.append((s.gait.name, s.gait.stance_width))
    assert names == [("trot", 1.0), ("trot", pace.stance_width), ("pace", pace.stance_width)]
    # a reset starts the pace with its lead-in again
    s.restart()
    assert s.gait.name == "trot" and s.pending is pace


def test_gait_stance_width_is_checked():
    from types import SimpleNamespace
    spec = load_spec("littledog")
    bad = SimpleNamespace(kind=spec.kind, name=spec.name, gaits={"pace": {"stance_width": 0.05}})
    with pytest.raises(UserError, match="stance_width must be in"):
        make_gait("pace", bad)


def test_unknown_gait_is_a_user_error():
    with pytest.raises(UserError, match="unknown gait 'gallop'"):
        make_gait("gallop", load_spec("littledog"))


def test_swing_trajectory_ends_at_rest_and_reaches_its_apex():
    traj = SwingTrajectory(np.array([0, 0, 0.01]), np.array([0.1, 0.02, 0.01]), 0.03, 0.15)
    p0, v0, _ = traj.sample(0.0)
    p1, v1, _ = traj.sample(1.0)
    np.testing.assert_allclose(p0, [0, 0, 0.01], atol=1e-12)
    np.testing.assert_allclose(p1, [0.1, 0.02, 0.01], atol=1e-12)
    assert np.linalg.norm(v0) < 1e-9 and np.linalg.norm(v1) < 1e-9
    assert traj.sample(0.5)[0][2] == pytest.approx(0.04)
    # velocity is the derivative of position
    u, du = 0.3, 1e-6
    fd = (traj.sample(u + du)[0] - traj.sample(u - du)[0]) / (2 * du) / 0.15
    np.testing.assert_allclose(traj.sample(u)[1], fd, rtol=1e-5, atol=1e-6)


def test_footholds_follow_raibert_and_clamp_to_reach():
    nominal = np.array([[0.1, 0.07, -0.14]])
    planner = FootholdPlanner(nominal, 0.14, reach=0.05, k_velocity=0.03)
    still = planner.plan(np.zeros(3), 0.0, np.zeros(3), np.zeros(3), 0.0, np.zeros(1), 0.15)
    np.testing.assert_allclose(still[0], [0.1, 0.07, 0.0])
    moving = planner.plan(np.zeros(3), 0.0, np.array([0.3, 0, 0]), np.array([0.3, 0, 0]), 0.0, np.zeros(1), 0.2)
    assert moving[0][0] == pytest.approx(0.1 + 0.3 * 0.2 / 2)
    fast = planner.plan(np.zeros(3), 0.0, np.array([3.0, 0, 0]), np.array([3.0, 0, 0]), 0.0, np.zeros(1), 0.2)
    assert np.hypot(fast[0][0] - 0.1, fast[0][1] - 0.07) == pytest.approx(0.05)
    # a gait's stance width scales the lateral offset; a pace corrects its lateral velocity error
    # with the capture point's sqrt(z / g) (a sideways inverted pendulum over its support line)
    narrow = planner.plan(np.zeros(3), 0.0, np.zeros(3), np.zeros(3), 0.0, np.zeros(1), 0.15, width_share=0.6)
    np.testing.assert_allclose(narrow[0], [0.1, 0.6 * 0.07, 0.0])
    drift = np.array([0.0, 0.1, 0.0])
    raibert = planner.plan(np.zeros(3), 0.0, drift, np.zeros(3), 0.0, np.zeros(1), 0.15)
    capture = planner.plan(np.zeros(3), 0.0, drift, np.zeros(3), 0.0, np.zeros(1), 0.15, capture_lateral=True)
    assert raibert[0][1] == pytest.approx(0.07 + 0.1 * 0.15 / 2 + 0.03 * 0.1)
    assert capture[0][1] == pytest.approx(0.07 + 0.1 * 0.15 / 2 + np.sqrt(0.14 / 9.81) * 0.1)


def test_stability_margin_and_inset_projection():
    square = np.array([[0.1, 0.1], [0.1, -0.1], [-0.1, -0.1], [-0.1, 0.1]])
    assert stability_margin([0, 0], square) == pytest.approx(0.1)
    assert stability_margin([0.15, 0], square) == pytest.approx(-0.05)
    tri = square[:3]
    p = inset_polygon_projection([-0.09, 0.09], tri, 0.02)
    assert stability_margin(p, tri) == pytest.approx(0.02, abs=1e-9)


FEET = np.array([[0.1, 0.07, 0], [0.1, -0.07, 0], [-0.1, 0.07, 0], [-0.1, -0.07, 0]])


def _stand_problem(mass=3.0, z=0.15):
    x0 = np.r_[0, 0, 0, 0, 0, z, 0, 0, 0, 0, 0, 0, -9.81]
    return x0, np.tile(x0, (10, 1)), np.array([0, 0, z]), np.diag([0.005, 0.012, 0.014])


@pytest.mark.parametrize("solver", ["daqp", "proxqp", "osqp"])
def test_mpc_holds_the_weight_and_balances_moments(solver):
    import warnings
    mpc = ConvexMPC(3.0)
    mpc.config.solver = solver
    x0, xref, com, inertia = _stand_problem()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = mpc.solve(x0, xref, [Contact(f) for f in FEET], np.ones((10, 4), bool), com, inertia)
    assert sol.ok
    assert sol.forces.sum(axis=0)[2] == pytest.approx(3.0 * 9.81, rel=1e-3)
    moment = sum(np.cross(f - com, F) for f, F in zip(FEET, sol.forces))
    np.testing.assert_allclose(moment, 0, atol=1e-3)


def test_mpc_respects_friction_and_swing_feet_carry_nothing():
    mpc = ConvexMPC(3.0)
    x0, xref, com, inertia = _stand_problem()
    xref[:, 9] = 1.0                      # ask for a hard forward acceleration
    schedule = np.zeros((10, 4), bool)
    schedule[:, [0, 3]] = True
    sol = mpc.solve(x0, xref, [Contact(f) for f in FEET], schedule, com, inertia)
    assert sol.ok
    assert np.all(sol.forces[[1, 2]] == 0)
    for f in sol.forces[[0, 3]]:
        assert abs(f[0]) <= 0.4 * f[2] + 1e-6 and abs(f[1]) <= 0.4 * f[2] + 1e-6
    assert sol.forces[:, 0].sum() > 0       # pushes forward


def test_mpc_reports_an_infeasible_problem_instead_of_raising():
    mpc = ConvexMPC(3.0)
    mpc.fz_max = -1.0                      # no admissible normal force
    x0, xref, com, inertia = _stand_problem()
    sol = mpc.solve(x0, xref, [Contact(f) for f in FEET], np.ones((10, 4), bool), com, inertia)
    assert not sol.ok and mpc.failures == 1


def test_flat_foot_wrench_keeps_the_centre_of_pressure_on_the_sole():
    mpc = ConvexMPC(30.0)
    feet = [Contact(np.array([0.0, 0.1, 0.0]), flat=True), Contact(np.array([0.0, -0.1, 0.0]), flat=True)]
    x0 = np.r_[0, 0, 0, 0.03, 0, 0.6, 0, 0, 0, 0, 0, 0, -9.81]    # CoM 3 cm ahead of the ankles
    sol = mpc.solve(x0, np.tile(x0, (10, 1)), feet, np.ones((10, 2), bool), x0[3:6], np.diag([1.0, 1.0, 0.3]))
    assert sol.ok
    c = mpc.config.contact
    for f, m in zip(sol.forces, sol.moments):
        cop_x = -m[1] / f[2]
        assert -c.heel - 1e-6 <= cop_x <= c.toe + 1e-6
        assert abs(m[0]) <= c.half_width * f[2] + 1e-6


def test_a_soles_centre_of_pressure_box_turns_with_its_heading():
    """One sole under a CoM 8 cm to its left (world +y): along the sole's width the CoP can go
    only 3 cm, along its length 10 cm. Heading +x, the plan stops at the width; turned by 90
    degrees, the same lateral shift lies along the sole's length and the plan goes past 3 cm
    (measured: 0.030 and 0.041 m)."""
    c = ConvexMPC(30.0).config.contact
    x0 = np.r_[0, 0, 0, 0.0, 0.08, 0.6, 0, 0, 0, 0, 0, 0, -9.81]
    cop_y = {}
    for yaw in (0.0, np.pi / 2):
        mpc = ConvexMPC(30.0)
        sole = [Contact(np.zeros(3), flat=True, yaw=yaw)]
        sol = mpc.solve(x0, np.tile(x0, (10, 1)), sole, np.ones((10, 1), bool), x0[3:6], np.diag([1.0, 1.0, 0.3]))
        assert sol.ok
        f, m = sol.forces[0], sol.moments[0]
        cop = np.array([-m[1], m[0]]) / f[2]                  # world x, y of the CoP
        along = np.array([np.cos(yaw), np.sin(yaw)]) @ cop     # in the sole's own axes
        across = np.array([-np.sin(yaw), np.cos(yaw)]) @ cop
        assert -c.heel - 1e-6 <= along <= c.toe + 1e-6 and abs(across) <= c.half_width + 1e-6
        cop_y[yaw] = cop[1]
    assert cop_y[0.0] == pytest.approx(c.half_width, abs=1e-4)     # held at the sole's edge
    assert cop_y[np.pi / 2] > c.half_width + 0.01                  # the box turned with the sole


def test_mpc_pattern_cache_is_not_changed_by_solves():
    """The MPC keeps its constraint rows per contact pattern: solving other patterns in between
    must leave them as built, and a kept MPC must plan what a fresh one plans. (The numpy path's
    cache: the compiled core builds its rows at every solve.)"""
    x0, xref, com, inertia = _stand_problem()
    xref[:, 9] = 0.3
    trot = np.zeros((10, 4), bool)
    trot[:5, [0, 3]] = trot[5:, [1, 2]] = True
    stand = np.ones((10, 4), bool)
    feet = [Contact(f) for f in FEET]
    kept = ConvexMPC(3.0, MPCConfig(backend="python"))
    kept.solve(x0, xref, feet, trot, com, inertia)
    layout = next(iter(kept._layouts.values()))
    G0, lb0, ub0 = layout.G.copy(), layout.lb.copy(), layout.ub.copy()
    for _ in range(3):
        kept.solve(x0, xref, feet, stand, com, inertia)
        again = kept.solve(x0, xref, feet, trot, com, inertia)
    np.testing.assert_array_equal(layout.G, G0)
    np.testing.assert_array_equal(layout.lb, lb0)
    np.testing.assert_array_equal(layout.ub, ub0)
    fresh = ConvexMPC(3.0).solve(x0, xref, feet, trot, com, inertia)
    np.testing.assert_allclose(again.force_plan, fresh.force_plan, atol=1e-6)


def test_mpc_follows_a_swap_of_its_contact_limits():
    """A biped's controller swaps the MPC's contact limits (double- and single-support boxes) on
    the same contact pattern: the kept rows must be those of the limits in force."""
    from stridelab.models.contact import ContactLimits
    mpc = ConvexMPC(3.0)
    x0, xref, com, inertia = _stand_problem()
    xref[:, 9] = 1.0                      # a hard forward acceleration: friction binds
    feet = [Contact(f) for f in FEET]
    for mu in (0.4, 0.2, 0.4):
        mpc.config.contact = ContactLimits(mu=mu)
        sol = mpc.solve(x0, xref, feet, np.ones((10, 4), bool), com, inertia)
        assert sol.ok
        ratio = np.abs(sol.forces[:, 0]) / sol.forces[:, 2]
        assert ratio.max() == pytest.approx(mu, abs=1e-6)


def test_force_tracking_costs_tangential_forces_when_asked():
    """Static gaits: each stance foot's tangential force gets weight w + tw and is pulled to
    share / sqrt(1 + tw / w) of the plan's total tangential force (share: its planned load over the
    total); normal forces are tracked as before."""
    from types import SimpleNamespace

    from stridelab.wbc.tasks import ForceTrackingTask, TaskContext
    planned = {0: np.array([1.0, 0.0, 30.0]), 1: np.array([1.0, 2.0, 10.0])}
    ctx = TaskContext(dyn=SimpleNamespace(nv=6), n_vars=12, force_offsets={0: 6, 1: 9},
                      references={"wrenches": planned})
    plain = ForceTrackingTask(weight=0.01).objective(ctx)
    np.testing.assert_allclose(plain.b, np.r_[planned[0], planned[1]])
    task = ForceTrackingTask(weight=0.01, tangential_weight=2.0)
    obj = task.objective(ctx)
    cost = obj.weight * obj.A ** 2                 # per-variable weight of the diagonal rows
    target = obj.b / obj.A                         # each variable's minimiser
    np.testing.assert_allclose(cost[[0, 1, 3, 4]], 2.01)
    np.testing.assert_allclose(cost[[2, 5]], 0.01)
    np.testing.assert_allclose(target[[2, 5]], [30.0, 10.0])
    scale = np.sqrt(1 + 2.0 / 0.01)
    np.testing.assert_allclose(target[[0, 1]], 0.75 * np.array([2.0, 2.0]) / scale)
    np.testing.assert_allclose(target[[3, 4]], 0.25 * np.array([2.0, 2.0]) / scale)
