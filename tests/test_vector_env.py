"""envs/vector_env.py: many envs stepped together give exactly what gymnasium's SyncVectorEnv gives
over the same envs, one at a time."""
from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

from stridelab.control.policy import PolicyController
from stridelab.envs import make, make_vector
from stridelab.envs.vector_env import LocomotionVectorEnv
from stridelab.rl.vector import sync_vector_env


def _same(x, y, path="") -> None:
    """Equal structure, dtypes, shapes and values (to 1e-12: the reward sums may round apart)."""
    if isinstance(x, dict):
        assert set(x) == set(y), (path, set(x) ^ set(y))
        for k in x:
            _same(x[k], y[k], f"{path}.{k}")
        return
    if isinstance(x, tuple):
        assert len(x) == len(y), path
        for k, (u, v) in enumerate(zip(x, y)):
            _same(u, v, f"{path}[{k}]")
        return
    x, y = np.asarray(x), np.asarray(y)
    assert (x.dtype, x.shape) == (y.dtype, y.shape), (path, x.dtype, y.dtype, x.shape, y.shape)
    if x.dtype == object:
        assert list(x) == list(y), path
    else:
        np.testing.assert_allclose(x.astype(float), y.astype(float), rtol=0, atol=1e-12, err_msg=path)


def _run(cls, fns, steps, patch=None):
    envs = cls(fns)
    if patch:
        patch(envs.envs)
    out = [envs.reset(seed=3)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        out.append(envs.step(rng.uniform(-1, 1, (envs.num_envs, envs.single_action_space.shape[0]))
                             .astype(np.float32)))
    envs.close()
    return out


@pytest.mark.parametrize("robot, mode, config, steps", [
    # random actions make the quadruped fall: autoresets inside the run; randomised gains,
    # friction and masses, and pushes, draw from each env's own generator
    ("littledog", "direct", {"randomization": {"preset": "thesis"}, "episode_s": 1.0}, 80),
    ("t1", "direct", {"variant": "retracted", "episode_s": 0.6}, 50),          # the biped's feet terms
    ("jidog8", "direct", {"task": "goal", "episode_s": 0.5}, 40),              # the goal task
    ("littledog", "residual", {"episode_s": 0.3}, 20),                         # the reference acting
    ("littledog", "direct", {"action_kind": "torque", "episode_s": 0.5}, 30),  # the per-tick path
])
def test_stepped_together_equals_one_at_a_time(robot, mode, config, steps):
    fns = [lambda: make(robot, mode, **config) for _ in range(3)]
    batched, single = _run(LocomotionVectorEnv, fns, steps), _run(SyncVectorEnv, fns, steps)
    ends = 0
    for i, (b, s) in enumerate(zip(batched, single)):
        _same(b, s, f"step {i}")
        if i:
            ends += int(np.sum(s[2] | s[3]))
    if mode == "direct" and robot == "littledog":
        assert ends > 0      # the comparison went through autoresets


def test_a_fault_is_reported_for_its_env_only():
    """A non-finite observation ends that env's episode with a fault in its info, as one at a time."""
    def poison(envs):
        envs[1]._command_obs = lambda: np.array([np.nan, 0.0, 0.0])     # what the observation shows
    fns = [lambda: make("littledog", "direct", episode_s=1.0) for _ in range(3)]
    batched, single = _run(LocomotionVectorEnv, fns, 3, poison), _run(SyncVectorEnv, fns, 3, poison)
    for b, s in zip(batched, single):
        _same(b, s)
    _, _, terminated, _, info = batched[1]
    assert terminated.tolist() == [False, True, False]
    assert info["_fault"].tolist() == [False, True, False] and info["fault"][1] == "non-finite observation"
    assert np.all(np.isfinite(batched[1][0]["critic"]))


def test_the_batched_direct_step_commands_what_the_policy_controller_does():
    """advance_servo's action map is PolicyController.act's: the servo's ctrl and gains in MuJoCo
    after a step are kp (home + scale a) and the spec's gains times the env's gain scales."""
    envs = LocomotionVectorEnv([lambda: make("littledog", "direct", randomization={"preset": "thesis"})
                                for _ in range(2)])
    envs.reset(seed=1)
    a = np.random.default_rng(2).uniform(-1, 1, (2, 12))
    envs.step(a)
    for env, action in zip(envs.envs, a):
        reference = PolicyController(env.robot, env.action_config, control_dt=env.control_dt)
        reference.set_action(action)
        jc = reference.act(env.state, None)
        kp, kd = jc.kp * env.dr_sample.kp_scale, jc.kd * env.dr_sample.kd_scale
        m, d = env.sim.model, env.sim.data
        np.testing.assert_array_equal(d.ctrl, kp * jc.q_des)
        np.testing.assert_array_equal(-m.actuator_biasprm[:, 1], kp)
        np.testing.assert_array_equal(-m.actuator_biasprm[:, 2], kd)
        assert env.controller.phase == pytest.approx(env.config.policy_dt / env.controller.phase_period)
    envs.close()


def test_envs_pick_the_batched_class_and_wrapped_envs_keep_gymnasiums():
    import gymnasium as gym
    from stridelab.envs import register_all
    register_all()
    assert isinstance(make_vector("littledog", "direct", num_envs=2), LocomotionVectorEnv)
    assert isinstance(sync_vector_env([lambda: make("littledog", "direct")] * 2), LocomotionVectorEnv)
    wrapped = sync_vector_env([lambda: gym.make("stridelab/LittleDog-Direct-v0")] * 2)
    assert type(wrapped) is SyncVectorEnv
    mixed = LocomotionVectorEnv([lambda: make("littledog", "direct"), lambda: make("littledog", "direct", episode_s=2.0)])
    assert not mixed.batched          # configs differ: stepped one at a time
    for envs in (wrapped, mixed):
        envs.close()


def test_a_non_finite_action_is_refused_as_one_at_a_time():
    for cls in (LocomotionVectorEnv, SyncVectorEnv):
        envs = cls([lambda: make("littledog", "direct") for _ in range(2)])
        envs.reset(seed=0)
        bad = np.zeros((2, 12))
        bad[1, 3] = np.nan
        with pytest.raises(ValueError, match="NaN or inf"):
            envs.step(bad)
        envs.close()
