"""The compiled WBC core (wbc/wbc_core.cpp) against the Python reference code it mirrors.

Dynamics terms are compared with Pinocchio's Python bindings on random states; the QP's matrices
and solutions with the Python task code on ticks captured from closed-loop runs that reach every
branch: flat soles (T1), legs without abduction (Ji-Dog 8's projected swing rows), a two-foot
support axis (pace) and the tangential force rows (crawl).
"""
from __future__ import annotations

import copy
import logging
import os
import sys

import mujoco
import numpy as np
import pytest

from stridelab.control.reference import ReferenceConfig, ReferenceController
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.wbc import NativeRobotDynamics, RobotDynamics, make_robot_dynamics, native
from stridelab.wbc.active_set import solve_active_set

pytestmark = pytest.mark.skipif(os.environ.get("STRIDELAB_NATIVE") == "0",
                                reason="STRIDELAB_NATIVE=0: the native core is switched off")


def test_the_native_core_builds_on_this_machine():
    assert native.load() is not None, native.why_unavailable()


def _random_state(robot, seed):
    sim = Simulator(robot)
    rng = np.random.default_rng(seed)
    d = sim.data
    d.qpos[2] += 0.1
    d.qpos[3:7] += rng.normal(0, 0.2, 4)
    d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
    d.qpos[7:] += rng.normal(0, 0.2, robot.nv - 6)
    d.qvel[:] = rng.normal(0, 0.7, robot.nv)
    mujoco.mj_forward(sim.model, d)
    return sim.state()


def test_the_cores_rotation_log_equals_pinocchios_from_zero_to_pi():
    """The orientation rows' error (wbc_core.cpp's log3) against pin.log3: small angles (its
    series), ordinary ones, and angles within 1e-3 of pi (its symmetric-part branch)."""
    import pinocchio as pin
    log3 = native.load().log3
    rng = np.random.default_rng(0)
    for angle in [0.0, 1e-9, 1e-5, 3e-4, 0.1, 1.0, 2.5, np.pi - 2e-3, np.pi - 5e-4, np.pi - 1e-6, np.pi]:
        for _ in range(5):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R = pin.exp3(angle * axis)
            ours, theirs = log3(R), pin.log3(R)
            if angle > np.pi - 1e-3:     # at pi, w and -w are the same rotation
                assert np.allclose(pin.exp3(ours), R, atol=1e-9) and abs(np.linalg.norm(ours) - angle) < 1e-6
            else:
                assert np.allclose(ours, theirs, atol=1e-12), (angle, ours, theirs)


def test_terms_that_do_not_fit_the_core_are_refused():
    robot = load_robot("littledog")
    dyn = make_robot_dynamics(robot, "native")
    state = Simulator(robot).state()
    dyn.update(state)
    with pytest.raises(ValueError, match="sizes do not match"):
        dyn.core.set_terms(dyn.q, dyn.v, dyn.M[:-1, :-1], dyn.h, dyn.R, dyn.J_all, dyn.Jdot_v_all, dyn.foot_pos,
                           np.zeros((4, 9)))


def _captured_ticks(name, gait, vx, ticks, biped_joint_limits=False):
    """Closed-loop ticks of the Python path: state, stance, references, task weights, limits."""
    robot = load_robot(name)
    sim = Simulator(robot)
    config = ReferenceConfig()
    config.wbc.backend = "python"
    config.biped_joint_limit_rows = biped_joint_limits
    config.biped_joint_limit_free = ()          # rows at the ankles too: they reach their stops
    controller = ReferenceController(robot, gait, config=config)
    assert type(controller.dyn) is RobotDynamics
    controller.reset(sim.state())
    captured = []
    solve = controller.wbc._solve

    def spy(stance, references, torque_limits):
        captured.append((sim.state(), stance.copy(), copy.deepcopy(references), torque_limits,
                         [(t.weight, getattr(t, "tangential_weight", None)) for t in controller.tasks],
                         controller.wbc.config.contact))
        return solve(stance, references, torque_limits)

    controller.wbc._solve = spy
    command = Command(vx=vx, gait=gait)
    for _ in range(ticks):
        sim.step(controller.act(sim.state(), command))
    del controller.wbc._solve
    return robot, controller, captured


@pytest.mark.parametrize("name, gait, vx, branch", [
    ("littledog", "crawl", 0.08, "tangential"),
    ("littledog", "pace", 0.15, "support_axis"),
    ("jidog8", "trot", 0.3, "projected"),
    ("t1", "walk", 0.3, "flat"),
    ("t1", "walk", 0.3, "joint_limits"),       # its ankles reach their stops within a second
])
def test_native_qp_matrices_and_solutions_equal_the_python_ones(name, gait, vx, branch):
    robot, controller, captured = _captured_ticks(name, gait, vx, 700, biped_joint_limits=branch == "joint_limits")
    wbc = controller.wbc
    python_dyn, native_dyn = wbc.dynamics, make_robot_dynamics(robot, "native")
    run_qp = wbc._run_qp
    problems = {}

    def grab(key, dims, H, g, C, lo, up, sense, solver=None):
        problems["last"] = [np.array(a) for a in (H, g, C, lo, up, sense)]
        return run_qp(key, dims, H, g, C, lo, up, sense, solver)

    wbc._run_qp = grab
    reached = compared = cold_fallbacks = 0
    solver = wbc.config.solver
    for state, stance, references, torque_limits, weights, contact in captured[::5]:
        for task, (weight, tangential) in zip(controller.tasks, weights):
            task.weight = weight
            if tangential is not None:
                task.tangential_weight = tangential
        wbc.config.contact = contact
        results, matrices = [], []
        wbc.config.solver = "daqp"               # both paths hand their matrices to _run_qp
        for dyn in (python_dyn, native_dyn):
            wbc.dynamics = dyn
            dyn.update(state)
            wbc.reset()                          # both solves start cold
            results.append(wbc._solve(stance, references, torque_limits))
            matrices.append(problems["last"])
        # the active-set solver, compiled (inside the core) and in Python, against DAQP
        wbc.config.solver = "active_set"
        wbc.reset()
        in_core = wbc._solve(stance, references, torque_limits)
        x, _ = solve_active_set(*matrices[0][:5], matrices[0][5] == 5, np.zeros(len(matrices[0][3]), int))
        if x is None and branch == "joint_limits":
            # from a cold start the active set can hold dependent rows (an ankle's limit row with
            # its sole's rows): no certified answer, the tick goes to DAQP, counted (1 in 140 here;
            # warm-started in the closed loop, none)
            cold_fallbacks += 1
            continue
        assert in_core.ok == results[0].ok == (x is not None)
        if in_core.ok:
            assert np.allclose(in_core.qdd, results[0].qdd, atol=1e-5)
            assert np.allclose(in_core.tau, results[0].tau, atol=1e-5)
            assert np.allclose(x[:robot.nv], results[0].qdd, atol=1e-5)
        for a, b in zip(*matrices):
            assert a.shape == b.shape
            assert np.allclose(a, b, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(a).max()))
        py, nat = results
        assert py.ok == nat.ok
        if py.ok:
            compared += 1
            assert np.allclose(py.qdd, nat.qdd, atol=1e-5)
            assert np.allclose(py.tau, nat.tau, atol=1e-5)
            for i in py.wrenches:
                assert np.allclose(py.wrenches[i], nat.wrenches[i], atol=1e-5)
        if branch == "joint_limits" and py.ok:      # some joint's acceleration on its bound
            lo, hi = wbc.joint_accel_bounds()
            qdd = py.qdd[6:]
            reached += bool(np.any(np.isclose(qdd, lo, atol=1e-6) | np.isclose(qdd, hi, atol=1e-6)))
            continue
        reached += {"tangential": any(t and t > 0 for _, t in weights),
                    "support_axis": "support_axis" in references,
                    "projected": bool(references.get("swing")),
                    "flat": bool(stance.any())}[branch]
    wbc.dynamics = python_dyn
    wbc.config.solver = solver
    del wbc._run_qp
    # cold starts that reach no certified answer go to DAQP, counted: none but on joint-limit ticks
    assert wbc.fallbacks <= (2 if branch == "joint_limits" else 0) and cold_fallbacks <= wbc.fallbacks
    assert compared > 50
    assert reached > 10, f"the {branch} branch was not exercised"


@pytest.mark.parametrize("backend", ["native", "python"])
def test_an_active_set_solve_without_an_answer_goes_to_daqp_and_is_counted(backend):
    """No iterations allowed: every tick's active-set solve returns no certified answer, DAQP
    solves it, the walk goes on, and the ticks are counted as fallbacks, not failures."""
    from stridelab.studies import CommandSchedule, RunOptions, run_controller
    robot = load_robot("littledog")
    config = ReferenceConfig()
    config.wbc.backend, config.wbc.active_set_max_iter = backend, 0
    controller = ReferenceController(robot, "trot", config=config)
    result = run_controller(Simulator(robot), controller,
                            CommandSchedule.constant_command(Command(vx=0.2, gait="trot")), RunOptions(seconds=0.4))
    assert not result["fell"] and result["qp_failures"] == 0
    assert result["wbc_qp_fallbacks"] == len(controller.wbc.solve_times) == 200


def test_an_unknown_wbc_solver_is_refused_by_name():
    config = ReferenceConfig()
    config.wbc.solver = "qpoases"
    with pytest.raises(ValueError, match="unknown WBC solver 'qpoases'; choose one of active_set, daqp, proxqp"):
        ReferenceController(load_robot("littledog"), "trot", config=config)


def test_the_active_set_solver_finds_the_optimum_from_any_start():
    """A captured LittleDog trot QP started from wrong active sets (random rows held at random
    bounds): the compiled and Python solvers still end at DAQP's answer, or decline."""
    import daqp
    robot, controller, captured = _captured_ticks("littledog", "trot", 0.3, 300)
    wbc = controller.wbc
    wbc.dynamics = make_robot_dynamics(robot, "native")
    core = wbc.dynamics.core
    rng = np.random.default_rng(0)
    answered = 0
    for state, stance, references, torque_limits, _, _ in captured[100::40]:
        wbc.dynamics.update(state)
        wbc._solve(stance, references, torque_limits)     # builds this tick's QP in the core
        H, g, C, lo, up, sense = core.matrices()
        expected, _, flag, _ = daqp.solve(H, g, C, up, lo, sense)
        assert flag == 1
        for _ in range(5):
            start = rng.choice([-1, 0, 0, 1], size=len(lo)).astype(np.intc)
            ok, x, active, _ = core.solve(start, 100)
            x_py, _ = solve_active_set(H, g, C, lo, up, sense == 5, start, 100)
            assert ok == (x_py is not None)
            if ok:
                answered += 1
                assert np.allclose(x, expected, atol=1e-6) and np.allclose(x_py, expected, atol=1e-6)
                assert np.all(C[active > 0] @ x >= up[active > 0] - 1e-8)   # held rows sit on their bounds
    assert answered >= 20


def test_a_core_that_cannot_be_built_falls_back_to_python_and_says_why(monkeypatch, tmp_path, caplog):
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("STRIDELAB_NATIVE_CACHE", str(tmp_path / "cache"))
    monkeypatch.delitem(sys.modules, native._CORE.module_name, raising=False)   # as in a fresh process
    robot = load_robot("littledog")
    native.reset()
    try:
        with caplog.at_level(logging.WARNING):
            dyn = make_robot_dynamics(robot, "auto")
        assert type(dyn) is RobotDynamics
        assert "not available" in caplog.text and "no-such-compiler" in caplog.text
        with pytest.raises(RuntimeError, match="not available"):
            make_robot_dynamics(robot, "native")
        monkeypatch.setenv("STRIDELAB_NATIVE", "0")
        assert type(make_robot_dynamics(robot, "auto")) is RobotDynamics
        assert "STRIDELAB_NATIVE=0" in native.why_unavailable()
    finally:
        native.reset()
    with pytest.raises(ValueError, match="unknown WBC backend"):
        make_robot_dynamics(robot, "fortran")


def test_a_cache_folder_that_cannot_be_written_moves_to_the_temporary_folder(monkeypatch, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    monkeypatch.setenv("STRIDELAB_NATIVE_CACHE", str(locked / "cache"))
    try:
        if os.access(locked, os.W_OK):       # root may write anywhere: make it a file instead
            locked.chmod(0o700)
            (locked / "cache").write_text("not a folder")
        path = native._CORE.cache_path("g++", [])
    finally:
        locked.chmod(0o700)
    assert path.parent.name.startswith("stridelab-native") and locked not in path.parents
