"""envs/servo_batch.py: the compiled servo-batch core (servo_core.cpp) against the Python path it
mirrors (Simulator.step_servo and the env's reads of each Simulator), to the bit.

Both backends step envs from the same seeds with the same actions, through falls, resets,
randomised gains, pushes and rough ground, so any difference in a state, an observation, a reward
or a fall compounds and shows."""
from __future__ import annotations

import os

import numpy as np
import pytest

from stridelab.envs import Simulator, make
from stridelab.envs import servo_batch
from stridelab.envs.servo_batch import ServoBatch
from stridelab.envs.vector_env import LocomotionVectorEnv
from stridelab.models import load_robot

pytestmark = pytest.mark.skipif(os.environ.get("STRIDELAB_NATIVE") == "0",
                                reason="STRIDELAB_NATIVE=0: the native cores are switched off")

STATE_FIELDS = ("t", "base_pos", "base_quat", "base_lin_vel", "base_ang_vel", "q", "dq", "imu_gyro", "imu_acc",
                "foot_contact", "tau")


def _rollout(backend, robot, config, steps, n_envs=3):
    """Observations, rewards, ends, infos and every env's state and fall after each step."""
    envs = LocomotionVectorEnv([lambda: make(robot, "direct", **config) for _ in range(n_envs)])
    for env in envs.envs:
        env.servo_backend = backend
    out = [envs.reset(seed=11)[0]]
    rng = np.random.default_rng(4)
    for _ in range(steps):
        obs, rewards, terminated, truncated, info = envs.step(
            rng.uniform(-1, 1, (n_envs, envs.single_action_space.shape[0])))
        states = [{f: np.copy(getattr(e.state, f)) for f in STATE_FIELDS} for e in envs.envs]
        forces = [e.state.foot_force.copy() for e in envs.envs]
        out.append((obs, rewards, terminated, truncated, info, states, forces, [e.sim.fell() for e in envs.envs]))
    assert envs.envs[0].servo_batch.native == (backend == "native")
    envs.close()
    return out


def _equal(x, y, path=""):
    if isinstance(x, dict):
        assert set(x) == set(y), path
        for k in x:
            _equal(x[k], y[k], f"{path}.{k}")
    elif isinstance(x, (list, tuple)):
        assert len(x) == len(y), path
        for k, (u, v) in enumerate(zip(x, y)):
            _equal(u, v, f"{path}[{k}]")
    elif x is None or isinstance(x, str):
        assert x == y, (path, x, y)
    else:
        x, y = np.asarray(x), np.asarray(y)
        assert x.dtype == y.dtype and x.shape == y.shape, path
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), path


@pytest.mark.parametrize("robot, config, steps", [
    # random actions: falls and autoresets; randomised gains, masses, friction; pushes
    ("littledog", {"randomization": {"preset": "thesis"}, "episode_s": 1.0}, 90),
    ("littledog", {"terrain": "rough", "episode_s": 1.5}, 60),     # the ground's height under the base
    ("t1", {"variant": "retracted", "episode_s": 0.6}, 40),          # flat soles: a contact's 4 edges
])
def test_native_servo_batch_gives_the_python_paths_bits(robot, config, steps):
    native, python = _rollout("native", robot, config, steps), _rollout("python", robot, config, steps)
    falls = 0
    for k, (a, b) in enumerate(zip(native, python)):
        if k == 0:
            _equal(a, b, "reset")
            continue
        *rest_a, forces_a, fell_a = a
        *rest_b, forces_b, fell_b = b
        _equal(rest_a, rest_b, f"step {k}")
        assert fell_a == fell_b, k
        # the contact forces: summed in the same order (the bits on Python 3.11; later Pythons'
        # sum() compensates its rounding)
        np.testing.assert_allclose(np.array(forces_a), np.array(forces_b), rtol=1e-12, atol=1e-9)
        falls += sum(f is not None for f in fell_a)
    if robot == "littledog" and "terrain" not in config:
        assert falls > 0                    # the fall check ran on both paths and agreed
    moved = np.array([s["base_pos"] for s in native[-1][5]]) - np.array([s["base_pos"] for s in native[1][5]])
    assert np.abs(moved).max() > 1e-3       # the physics did run


def _sims(n, terrain="flat"):
    robot = load_robot("littledog")
    return [Simulator(robot, terrain=terrain, dt=0.002) for _ in range(n)]


def test_a_timed_impulse_and_the_python_paths_own_gain_cache_stay_right():
    """A sim with an impulse running takes the Python path for the step (the impulse ends on its
    own physics step); a Python step after a native one sets its gains again."""
    robot = load_robot("littledog")
    home = np.asarray(robot.spec.home, dtype=float)
    kp, kd = np.asarray(robot.spec.kp, dtype=float), np.asarray(robot.spec.kd, dtype=float)
    a, b = _sims(2)
    batch = ServoBatch(a, "native")
    a.push(impulse=(3.0, 0.0, 0.0), duration=0.011)
    b.push(impulse=(3.0, 0.0, 0.0), duration=0.011)
    for _ in range(3):                           # the impulse ends within the first step
        batch.step([a], home[None], kp[None], kd[None], 10)
        b.step_servo(home, kp, kd, 10, check_every=10)
    batch.step([a], home[None], 2 * kp[None], 2 * kd[None], 10)      # the core writes other gains
    b.step_servo(home, 2 * kp, 2 * kd, 10, check_every=10)
    a.step_servo(home, kp, kd, 10, check_every=10)                  # and Python its own again
    b.step_servo(home, kp, kd, 10, check_every=10)
    assert a._impulse_until < 0
    for f in STATE_FIELDS:
        assert np.array_equal(getattr(a.state(), f), getattr(b.state(), f)), f
    assert np.array_equal(a.model.actuator_biasprm, b.model.actuator_biasprm)


def test_servo_batch_refuses_what_it_cannot_step(monkeypatch):
    (sim,) = _sims(1)
    other = Simulator(load_robot("jidog8"), dt=0.002)
    batch = ServoBatch(sim, "native")
    n = sim.model.nu
    with pytest.raises(ValueError, match="cannot step a Simulator"):
        batch.step([other], np.zeros((1, n)), np.ones((1, n)), np.ones((1, n)), 10)
    with pytest.raises(ValueError, match="unknown servo batch backend"):
        ServoBatch(sim, "fortran")
    delayed = Simulator(load_robot("littledog"), dt=0.002, command_delay=0.004)
    with pytest.raises(ValueError, match="command delay"):
        batch.step([delayed], np.zeros((1, n)), np.ones((1, n)), np.ones((1, n)), 10)
    # the core writes its outputs in place: an array it would have to convert is refused
    rows = servo_batch.ServoRows.empty(1, sim)
    models, datas = np.array([sim.mj_addresses], dtype=np.int64).T
    with pytest.raises(ValueError, match="writeable C-ordered array of float64"):
        batch._core.step(models, datas, np.zeros((1, n)), np.ones((1, n)), np.ones((1, n)), 10,
                         rows.qpos.astype(np.float32), rows.qvel, rows.sensordata, rows.tau, rows.feet,
                         rows.contact, rows.force, rows.bad, rows.time)
    monkeypatch.setenv("STRIDELAB_NATIVE", "0")
    servo_batch.reset()
    try:
        assert not ServoBatch(sim).native                   # auto: the Python path
        with pytest.raises(RuntimeError, match="STRIDELAB_NATIVE=0"):
            ServoBatch(sim, "native")
    finally:
        servo_batch.reset()
