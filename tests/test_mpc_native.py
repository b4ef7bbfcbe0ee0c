"""The compiled MPC core (mpc/mpc_core.cpp) against the numpy in convex_mpc.py it mirrors.

The solves are captured from closed-loop runs of the reference controller: LittleDog's trot
(point feet) and the T1's walk (flat soles: moments, CoP and torsion rows that turn with the
sole). Both backends are fed the same sequence, so their warm starts evolve the same way.
"""
from __future__ import annotations

import copy
import os
from dataclasses import replace

import numpy as np
import pytest

from stridelab.control.reference import ReferenceController
from stridelab.envs import Simulator
from stridelab.models import Command, load_robot
from stridelab.mpc import native
from stridelab.mpc.convex_mpc import ConvexMPC

pytestmark = pytest.mark.skipif(os.environ.get("STRIDELAB_NATIVE") == "0",
                                reason="STRIDELAB_NATIVE=0: the native cores are switched off")


def _captured_solves(name, gait, vx, ticks):
    """The arguments of every MPC solve of a closed-loop run, and the controller's MPC."""
    robot = load_robot(name)
    sim = Simulator(robot)
    controller = ReferenceController(robot, gait)
    controller.reset(sim.state())
    mpc = controller.mpc
    solve, calls = mpc.solve, []

    def spy(*args):
        calls.append(copy.deepcopy(args))
        return solve(*args)

    mpc.solve = spy
    command = Command(vx=vx, gait=gait)
    for _ in range(ticks):
        sim.step(controller.act(sim.state(), command))
        assert sim.fell() is None
    return mpc, calls


def _pair(mpc):
    """The same MPC twice, numpy and compiled, each recording the QPs it hands its solver."""
    pair, problems = {}, {}
    for backend in ("python", "native"):
        m = ConvexMPC(mpc.mass, replace(mpc.config, backend=backend))
        run = m._solve_qp

        def grab(*qp, _run=run, _name=backend):
            problems[_name] = [None if a is None else np.array(a) for a in qp]
            return _run(*qp)

        m._solve_qp = grab
        pair[backend] = m
    return pair["python"], pair["native"], problems


@pytest.mark.parametrize("name, gait, vx", [("littledog", "trot", 0.25), ("t1", "walk", 0.3)])
def test_native_mpc_builds_the_same_qp_and_plans_as_numpy(name, gait, vx):
    mpc, calls = _captured_solves(name, gait, vx, 600)
    python, compiled, problems = _pair(mpc)
    assert compiled.native and not python.native
    assert len(calls) >= 40
    warm = 0
    for args in calls:
        a, b = python.solve(*args), compiled.solve(*args)
        assert a.ok and b.ok and a.status == b.status
        # H, g, G, h, lb, ub, warm start
        for x, y in zip(problems["python"], problems["native"]):
            assert (x is None) == (y is None)
            if x is not None:
                assert x.shape == y.shape
                assert np.allclose(x, y, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(x).max()))
        warm += problems["native"][-1] is not None
        for key in ("forces", "moments", "predicted", "force_plan", "moment_plan"):
            x, y = getattr(a, key), getattr(b, key)
            assert x.shape == y.shape and np.allclose(x, y, rtol=1e-7, atol=1e-7), (key, np.abs(x - y).max())
    assert warm == len(calls) - 1        # every solve but the first starts from the last plan
    if name == "t1":
        assert np.abs(b.moment_plan).max() > 0.1     # the soles' moments were planned and compared


def test_native_mpc_forgets_its_warm_start_on_reset_and_plans_nothing_in_flight():
    mpc, calls = _captured_solves("littledog", "trot", 0.25, 60)
    python, compiled, problems = _pair(mpc)
    for m in (python, compiled):
        m.solve(*calls[-2])
        m.reset()
        m.solve(*calls[-1])
    assert problems["python"][-1] is None and problems["native"][-1] is None
    x0, x_ref, contacts, schedule, com, inertia = calls[-1]
    for m in (python, compiled):
        sol = m.solve(x0, x_ref, contacts, np.zeros_like(schedule), com, inertia)
        assert sol.ok and sol.status == "flight" and not sol.forces.any()


def test_a_failed_native_solve_is_counted_and_keeps_the_last_plan_as_warm_start():
    mpc, calls = _captured_solves("littledog", "trot", 0.25, 60)
    python, compiled, problems = _pair(mpc)
    for m in (python, compiled):
        m.solve(*calls[-3])
        solve_qp = m._solve_qp
        m._solve_qp = lambda *qp: None            # the solver finds nothing
        sol = m.solve(*calls[-2])
        assert not sol.ok and m.failures == 1 and not sol.forces.any()
        m._solve_qp = solve_qp
        m.solve(*calls[-1])
    # both start the next solve from the plan before the failure
    assert np.allclose(problems["python"][-1], problems["native"][-1], rtol=1e-9, atol=1e-9)
    x0, x_ref, contacts, schedule, com, inertia = calls[-1]
    with pytest.raises(ValueError, match="singular inertia"):
        compiled.solve(x0, x_ref, contacts, schedule, com, np.zeros((3, 3)))


def test_mpc_backend_is_checked_and_native_says_why_it_is_missing(monkeypatch):
    mass = 2.5
    with pytest.raises(ValueError, match="unknown MPC backend"):
        ConvexMPC(mass, replace(ConvexMPC(mass).config, backend="fortran"))
    monkeypatch.setenv("STRIDELAB_NATIVE", "0")
    native.reset()
    try:
        assert not ConvexMPC(mass).native          # auto: the numpy path
        with pytest.raises(RuntimeError, match="STRIDELAB_NATIVE=0"):
            ConvexMPC(mass, replace(ConvexMPC(mass).config, backend="native"))
    finally:
        native.reset()
