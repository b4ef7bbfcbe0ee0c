"""The nonlinear MPC (mpc/nonlinear_mpc.py, mpc/srb_model.py): its model against a rigid body
integrated by scipy, its plans against the convex MPC's where the two models coincide, its faults
handled as the convex MPC's are, and the controller trotting with it."""
from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("casadi")

from scipy.integrate import solve_ivp  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from stridelab.models import UserError  # noqa: E402
from stridelab.mpc import Contact, ConvexMPC, MPCConfig, NonlinearMPC, NonlinearMPCConfig, make_mpc  # noqa: E402
from stridelab.mpc.nonlinear_mpc import rpy_to_rotmat  # noqa: E402
from stridelab.mpc.srb_model import HorizonModel, Structure  # noqa: E402

FEET = np.array([[0.1, 0.07, 0], [0.1, -0.07, 0], [-0.1, 0.07, 0], [-0.1, -0.07, 0]])
INERTIA = np.diag([0.005, 0.012, 0.014])


def _problem(vx=0.0, z=0.15, N=10, dt=0.025):
    x0 = np.r_[0, 0, 0, 0, 0, z, 0, 0, 0, vx, 0, 0, -9.81]
    x_ref = np.tile(x0, (N, 1))
    x_ref[:, 3] = vx * (np.arange(N) + 1) * dt
    return x0, x_ref, [Contact(f) for f in FEET], x0[3:6].copy()


def _trot(N=10):
    s = np.zeros((N, 4), bool)
    s[:N // 2, [0, 3]] = s[N // 2:, [1, 2]] = True
    return s


@pytest.mark.parametrize("schedule", ["stand", "trot in place"])
def test_the_two_mpcs_plan_the_same_forces_where_their_models_coincide(schedule):
    """Standing, and trotting in place: the body does not turn and the CoM stays over its start,
    so the convex model's fixed lever arms and yaw are exact and both plans are one (to 1e-6 N)."""
    x0, x_ref, feet, com = _problem()
    sched = np.ones((10, 4), bool) if schedule == "stand" else _trot()
    a = ConvexMPC(3.0).solve(x0, x_ref, feet, sched, com, INERTIA)
    b = NonlinearMPC(3.0).solve(x0, x_ref, feet, sched, com, INERTIA)
    assert a.ok and b.ok
    np.testing.assert_allclose(b.force_plan, a.force_plan, atol=1e-6)
    np.testing.assert_allclose(b.predicted, a.predicted, atol=1e-6)
    assert b.forces[:, 2].sum() == pytest.approx(3.0 * 9.81, rel=1e-6)


def test_on_a_straight_trot_the_plans_differ_by_the_lever_arms_only():
    """Trotting at 0.3 m/s the CoM moves 7.5 cm over the 0.25 s horizon: the nonlinear MPC's lever
    arms follow it, so it loads the front stance foot more than the hind one; the convex MPC's
    are held at the start and it loads them equally (measured: 17.3 N front, 13.4 N hind). The
    applied forces stay within 10% of the weight of each other, and one real-time iteration is
    within 3% of the weight of the plan iterated to convergence. (Both on the convex MPC's weights:
    the nonlinear MPC's default raises the roll and pitch weights.)"""
    x0, x_ref, feet, com = _problem(vx=0.3)
    sched = _trot()
    weight = 3.0 * 9.81
    a = ConvexMPC(3.0).solve(x0, x_ref, feet, sched, com, INERTIA)
    same = NonlinearMPCConfig(min_roll_pitch_weight=0.0)
    b = NonlinearMPC(3.0, nonlinear=same).solve(x0, x_ref, feet, sched, com, INERTIA)
    assert a.ok and b.ok
    assert np.abs(b.forces - a.forces).max() <= 0.10 * weight
    assert a.forces[0, 2] == pytest.approx(a.forces[3, 2], abs=1e-6)
    assert b.forces[0, 2] > b.forces[3, 2] + 0.1 * weight           # front (FL) over hind (HR)
    iterated = NonlinearMPC(3.0, nonlinear=NonlinearMPCConfig(iterations=4, min_roll_pitch_weight=0.0)).solve(
        x0, x_ref, feet, sched, com, INERTIA)
    assert np.abs(iterated.forces - b.forces).max() <= 0.03 * weight


def _rigid_body_reference(structure, z0, U, sched, feet, I_body, mass, dt, g=9.81):
    """The same body by scipy's adaptive Runge-Kutta (rtol 1e-11) on a unit-quaternion state."""
    flat = structure.flat

    def rhs(t, x, k):
        p, v, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
        R = Rotation.from_quat(q).as_matrix()
        force, torque, o = np.zeros(3), np.zeros(3), 0
        for i in range(len(flat)):
            if sched[k, i]:
                f = U[k, o:o + 3]
                force += f
                torque += np.cross(feet[k, i] - p, f)
                if flat[i]:
                    torque += U[k, o + 3:o + 6]
            o += 6 if flat[i] else 3
        dw = np.linalg.solve(I_body, R.T @ torque - np.cross(w, I_body @ w))
        wx, wy, wz = w
        omega = np.array([[0, wz, -wy, wx], [-wz, 0, wx, wy], [wy, -wx, 0, wz], [-wx, -wy, -wz, 0]])
        return np.r_[v, force / mass - [0, 0, g], 0.5 * omega @ q, dw]

    R0 = z0[6:15].reshape(3, 3).T
    x = np.r_[z0[0:6], Rotation.from_matrix(R0).as_quat(), z0[15:18]]
    out = []
    for k in range(structure.horizon):
        x = solve_ivp(rhs, (0.0, dt), x, args=(k,), rtol=1e-11, atol=1e-12).y[:, -1]
        out.append(x.copy())
    return np.array(out)


def test_the_model_integrates_the_full_rotation_dynamics():
    """A tumbling body (3 rad/s about a tilted axis, roll 0.3 and pitch -0.4 rad, a full inertia
    with products) under forces at four feet that move from step to step, one a flat sole with a
    moment, on a random contact schedule, integrated by scipy over the 0.25 s horizon. Given
    scipy's states as its guess, the model's step from each (two Runge-Kutta 4 substeps) lands on
    scipy's next state to 1e-7 m, 1e-5 (rotation matrix entries) and 1e-4 rad/s; its cost
    outputs are the guess's; its input and state Jacobians match finite differences."""
    rng = np.random.default_rng(3)
    N, dt, mass = 10, 0.025, 3.0
    flat = (False, False, False, True)
    s = Structure(N, flat, 2)
    I_body = np.array([[0.02, 0.001, 0.0], [0.001, 0.05, 0.002], [0.0, 0.002, 0.06]])
    feet = np.c_[rng.normal(0.0, 0.15, (4, 2)), np.zeros(4)] + rng.normal(0.0, 0.05, (N, 4, 3))
    sched = rng.random((N, 4)) > 0.3
    U = rng.normal(0.0, 2.0, (N, s.nu_step))
    U[:, [2, 5, 8, 11]] += 8.0
    R0 = rpy_to_rotmat(np.array([0.3, -0.4, 1.0]))
    z0 = np.r_[0.0, 0.0, 0.2, 0.3, -0.2, 0.1, R0.T.reshape(-1), 1.0, -1.5, 2.4]
    ref = _rigid_body_reference(s, z0, U, sched, feet, I_body, mass, dt)
    R_ref = Rotation.from_quat(ref[:, 6:10]).as_matrix()
    guess = np.r_[[z0], np.c_[ref[:, 0:6], R_ref.transpose(0, 2, 1).reshape(N, 9), ref[:, 10:13]]]
    refs = rpy_to_rotmat(rng.normal(0.0, 0.2, (N, 3))).transpose(0, 2, 1)
    args = (sched.astype(float), feet, I_body.T, np.linalg.inv(I_body).T, np.array([mass, dt, 9.81]), refs)
    model = HorizonModel(s, "casadi")
    F, A, B, Y, C = model(guess, U, *args)
    R = F[:, 6:15].reshape(N, 3, 3).transpose(0, 2, 1)
    assert np.abs(F[:, 0:6] - ref[:, 0:6]).max() < 1e-7
    assert np.abs(R - R_ref).max() < 1e-5
    assert np.abs(F[:, 15:18] - ref[:, 10:13]).max() < 1e-4
    np.testing.assert_allclose(Y[:, 3:6], guess[1:, 0:3])                        # the cost outputs
    np.testing.assert_allclose(Y[:, 9:12], guess[1:, 3:6])
    np.testing.assert_allclose(Y[:, 6:9], np.einsum("kij,kj->ki", R_ref, ref[:, 10:13]), atol=1e-12)
    k, eps = 4, 1e-6
    j = next(j for j in range(s.nu_step) if sched[k, min(j // 3, 3)])
    U2 = U.copy()
    U2[k, j] += eps
    np.testing.assert_allclose((model(guess, U2, *args)[0][k] - F[k]) / eps, B[k][:, j], atol=1e-5)
    g2 = guess.copy()
    g2[k, 16] += eps                                       # the body's pitch rate
    np.testing.assert_allclose((model(g2, U, *args)[0][k] - F[k]) / eps, A[k][:, 16], atol=1e-5)


@pytest.mark.skipif(os.environ.get("STRIDELAB_NATIVE") == "0", reason="STRIDELAB_NATIVE=0: no compiled model")
def test_the_compiled_model_is_casadis_own():
    """The C the controller's LittleDog MPC compiles (four point feet) computes what CasADi's
    own evaluation of the same function does."""
    rng = np.random.default_rng(5)
    s = Structure(10, (False,) * 4, 1)
    compiled, own = HorizonModel(s, "compiled"), HorizonModel(s, "casadi")
    assert compiled.compiled and not own.compiled
    R0 = rpy_to_rotmat(np.array([0.1, 0.2, -0.5]))
    z = np.r_[0.0, 0.0, 0.2, 0.3, 0.0, 0.0, R0.T.reshape(-1), 0.5, -0.2, 1.0]
    args = (z + rng.normal(0.0, 0.01, (11, 18)), rng.normal(3.0, 2.0, (10, 12)),
            (rng.random((10, 4)) > 0.5).astype(float), FEET + rng.normal(0.0, 0.02, (10, 4, 3)),
            INERTIA.T, np.linalg.inv(INERTIA).T,
            np.array([3.0, 0.025, 9.81]), rpy_to_rotmat(rng.normal(0.0, 0.3, (10, 3))).transpose(0, 2, 1))
    for x, y in zip(compiled(*args), own(*args)):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9)


def test_a_foot_pushes_from_its_next_foothold_after_it_lands_again():
    """feet_per_step: a foot down now is at `position` until it lands again, then at
    `next_position`; a foot in the air now lands at `position` and moves on only at its second
    landing; a contact without a next position stays put."""
    from stridelab.mpc.nonlinear_mpc import feet_per_step
    down = np.array([[1, 0, 1], [0, 0, 1], [1, 1, 0], [1, 0, 1], [0, 1, 1]], dtype=bool)
    contacts = [Contact(np.zeros(3), next_position=np.ones(3)), Contact(np.zeros(3), next_position=np.ones(3)),
                Contact(np.zeros(3))]
    x = feet_per_step(contacts, down)[:, :, 0]
    np.testing.assert_array_equal(x, [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_a_body_walking_on_over_feet_that_step_with_it_is_not_braked():
    """A trotting body at 0.3 m/s exactly on its reference: with every foot held at its old place
    (the lever arms lengthen behind the moving CoM), the nonlinear MPC brakes it; told where
    each foot lands again (a stride on), it brakes it less than half as hard."""
    N, dt = 10, 0.025
    x0, x_ref, _, com = _problem(vx=0.3)
    x_ref[:, 3] = x0[3] + 0.3 * (np.arange(N) + 1) * dt
    sched = np.array([[True, False, False, True] if (k // 3) % 2 == 0 else [False, True, True, False]
                      for k in range(N)])
    stride = np.array([0.3 * 0.3, 0.0, 0.0])

    def braking(contacts):
        mpc = NonlinearMPC(3.0)
        for _ in range(3):                 # settle the shifted guess
            sol = mpc.solve(x0, x_ref, contacts, sched, com, INERTIA)
        return -sol.forces[:, 0].sum()

    held = braking([Contact(f) for f in FEET])
    stepping = braking([Contact(f, next_position=f + stride) for f in FEET])
    assert held > 0.5                     # newtons, against a 29 N weight
    assert stepping < 0.5 * held


def test_a_failed_solve_falls_back_as_the_convex_mpcs_does():
    """No QP solution, a non-finite state, or a singular inertia: as ConvexMPC, no forces, ok
    False, counted; the warm start is the plan before the failure."""
    x0, x_ref, feet, com = _problem(vx=0.2)
    sched = _trot()
    mpc = NonlinearMPC(3.0)
    first = mpc.solve(x0, x_ref, feet, sched, com, INERTIA)
    warm = mpc._warm
    real = mpc._solve_qp
    mpc._solve_qp = lambda *qp: None
    sol = mpc.solve(x0, x_ref, feet, sched, com, INERTIA)
    assert first.ok and not sol.ok and mpc.failures == 1 and not sol.forces.any()
    assert mpc._warm is warm                                   # the last good plan is kept
    mpc._solve_qp = real
    bad = x0.copy()
    bad[5] = np.nan
    sol = mpc.solve(bad, x_ref, feet, sched, com, INERTIA)
    assert not sol.ok and mpc.failures == 2 and mpc._warm is warm
    with pytest.raises(ValueError, match="singular inertia"):   # ConvexMPC raises the same
        mpc.solve(x0, x_ref, feet, sched, com, np.zeros((3, 3)))
    flight = mpc.solve(x0, x_ref, feet, np.zeros_like(sched), com, INERTIA)
    assert flight.ok and flight.status == "flight" and not flight.forces.any()
    mpc.reset()                                                # a new run starts from nothing
    assert mpc._warm is None and mpc._guess is None


def test_the_mpc_is_chosen_by_name():
    assert type(make_mpc("convex", 3.0, MPCConfig())) is ConvexMPC
    assert type(make_mpc("nonlinear", 3.0, MPCConfig())) is NonlinearMPC
    with pytest.raises(UserError, match="unknown MPC 'acados'; choose one of convex, nonlinear"):
        make_mpc("acados", 3.0, MPCConfig())


def _walk(seconds, monkeypatch=None, flaky=False):
    from stridelab.control import make_reference_controller
    from stridelab.envs import Simulator
    from stridelab.models import Command, load_robot
    from stridelab.studies import CommandSchedule, RunOptions, run_controller
    robot = load_robot("littledog")
    controller = make_reference_controller(robot, "trot", mpc="nonlinear")
    assert isinstance(controller.mpc, NonlinearMPC)
    if flaky:
        calls = {"n": 0}
        real = ConvexMPC._solve_qp          # the QP call both MPCs make

        def failing(*args, **kwargs):
            calls["n"] += 1
            return None if calls["n"] > 3 else real(*args, **kwargs)
        monkeypatch.setattr(ConvexMPC, "_solve_qp", failing)
    command = Command(vx=0.3 if not flaky else 0.2, gait="trot")
    result = run_controller(Simulator(robot), controller, CommandSchedule.constant_command(command),
                            RunOptions(seconds=seconds))
    return result, controller


def test_the_controller_trots_littledog_with_the_nonlinear_mpc():
    result, controller = _walk(4.0)
    assert not result["fell"] and result["qp_failures"] == 0
    assert result["mean_vx"] > 0.2


def test_the_controller_keeps_the_last_plan_then_stands_when_the_nonlinear_mpc_fails(monkeypatch, caplog):
    result, controller = _walk(2.0, monkeypatch, flaky=True)
    assert not result["fell"]
    assert controller.mpc_failures > 5 and result["qp_failures"] >= controller.mpc_failures
    assert controller.scheduler.gait.name == "stand"                  # the convex MPC's fallback
    assert sum("keeping the last good force plan" in r.message for r in caplog.records) == 1


def test_a_study_names_the_mpc_of_a_reference_controller(tmp_path):
    from stridelab.studies.study import load_study, plan_cells
    text = """[study]
name = "mpcs"
seeds = [0]
seconds = 4.0
[[controllers]]
name = "convex"
kind = "reference"
[[controllers]]
name = "nonlinear"
kind = "reference"
mpc = "{mpc}"
[[scenarios]]
name = "nominal"
kind = "tracking"
robot = "littledog"
command = [0.3, 0.0, 0.0]
"""
    path = tmp_path / "study.toml"
    path.write_text(text.format(mpc="nonlinear"))
    cells = plan_cells(load_study(path))
    assert [c["controller"].get("mpc") for c in cells] == [None, "nonlinear"]    # convex: the cell as before
    path.write_text(text.format(mpc="acados"))
    with pytest.raises(UserError, match="mpc must be one of convex, nonlinear"):
        load_study(path)


def test_walk_says_in_one_line_what_to_do_about_a_bad_mpc_or_a_missing_casadi(monkeypatch, capsys):
    import sys

    from stridelab.cli import main
    assert main(["walk", "--robot", "littledog", "--mpc", "acados", "--seconds", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["stridelab: error: unknown MPC 'acados'; choose one of convex, nonlinear"]
    monkeypatch.setitem(sys.modules, "casadi", None)          # import casadi raises ImportError
    assert main(["walk", "--robot", "littledog", "--mpc", "nonlinear", "--seconds", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs CasADi" in err[0] and "pip install casadi" in err[0]
