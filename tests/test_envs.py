"""The gymnasium environments: API conformance, physics of the residual and direct paths,
seeding, randomisation, rewards and faults."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from stridelab.control import make_reference_controller
from stridelab.control.policy import ActionConfig, ActionMap
from stridelab.envs import EnvConfig, LocomotionEnv, Simulator, env_ids, make, make_vector
from stridelab.envs.randomization import DomainRandomization, Perturbation, restore_nominal
from stridelab.envs.rewards import REWARD_SETS, TERMS
from stridelab.models import Command, JointCommand, UserError, load_robot
from stridelab.studies import CommandSchedule, RunOptions, run_controller


@pytest.mark.parametrize("env_id", env_ids())
def test_every_registered_env_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id, episode_s=0.2).unwrapped
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert set(obs) == {"actor", "critic"}
    assert len(env.obs_names["actor"]) == obs["actor"].shape[0]
    assert len(env.obs_names["critic"]) == obs["critic"].shape[0]
    env.close()


def test_the_t1_actor_sees_no_base_linear_velocity():
    env = make("t1", "direct", episode_s=0.2)
    actor = env.obs_names["actor"]
    assert not any(n in actor for n in ("vx", "vy", "vz", "base_vx", "base_height"))
    assert {"vx", "vy", "vz", "base_height", "push_vx"} <= set(env.obs_names["critic"])
    # LittleDog was run under motion capture: its actor may see the base velocity
    assert "base_vx" in make("littledog", "direct", episode_s=0.2).obs_names["actor"]


def test_zero_residual_is_the_bare_reference_in_the_simulator():
    """Residual mode with a zero action must drive the robot exactly like the reference alone."""
    env = make("littledog", "residual", command=(0.2, 0.0, 0.0), obs_noise={}, episode_s=1.0)
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.zeros(env.act_dim))
    robot = load_robot("littledog")
    sim = Simulator(robot)
    ctrl = make_reference_controller(robot, "trot", terrain=sim.terrain)
    run_controller(sim, ctrl, CommandSchedule([(0.0, Command(vx=0.2, gait="trot"))]), RunOptions(seconds=1.0))
    assert sim.t == pytest.approx(env.sim.t)
    np.testing.assert_allclose(env.sim.data.qpos, sim.data.qpos, atol=1e-9)


def test_torque_residual_adds_exactly_its_bounded_share_of_the_effort():
    spec = load_robot("littledog").spec
    amap = ActionMap(ActionConfig(mode="residual", kind="torques", scale=0.2), spec)
    n = len(spec.home)
    base = JointCommand(np.zeros(n), np.zeros(n), np.ones(n), np.ones(n), np.ones(n))
    a = np.linspace(-2, 2, n)      # beyond [-1, 1]: clipped
    out = amap.residual(base, a)
    np.testing.assert_allclose(out.tau_ff, 1.0 + 0.2 * np.clip(a, -1, 1) * np.asarray(spec.effort))
    np.testing.assert_array_equal(out.q_des, base.q_des)


@pytest.mark.parametrize("kind", ["torques", "joint_targets"])
def test_the_residual_follows_a_new_action_and_one_changed_in_place(kind):
    """residual() keeps the correction of the action it last saw: a new action, or the same
    array written in place (as a controller's reset does), must give that action's correction."""
    spec = load_robot("littledog").spec
    amap = ActionMap(ActionConfig(mode="residual", kind=kind, scale=0.2), spec)
    n = len(spec.home)
    base = JointCommand(np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n), np.ones(n))

    def correction(a):
        out = amap.residual(base, a)
        return out.tau_ff if kind == "torques" else out.q_des
    scale = np.asarray(spec.effort) * 0.2 if kind == "torques" else 0.2
    a = np.full(n, 0.5)
    np.testing.assert_allclose(correction(a), 0.5 * scale)
    np.testing.assert_allclose(correction(np.full(n, -0.25)), -0.25 * scale)
    a[:] = 0.0
    np.testing.assert_array_equal(correction(a), np.zeros(n))


def test_reference_residual_shifts_the_command_the_mpc_plans_for():
    spec = load_robot("littledog").spec
    amap = ActionMap(ActionConfig(mode="residual", kind="reference"), spec)
    cmd = amap.command(Command(vx=0.2, gait="trot"), np.array([1.0, -1.0, 0.5, 0.0]))
    assert cmd.vx == pytest.approx(0.4) and cmd.vy == pytest.approx(-0.2) and cmd.yaw_rate == pytest.approx(0.2)
    assert cmd.body_height == pytest.approx(spec.nominal_base_height)


def test_a_zero_reference_residual_keeps_the_gaits_own_body_height():
    """The T1 walks on bent knees (its walk gait's 0.62 m, not the spec's 0.667 m home height).
    The reference kind once scaled the height from the spec's, so even a zero action stood the T1
    up on straight knees and every episode fell."""
    env = make("t1", "residual", variant="retracted", action_kind="reference", command=(0.2, 0.0, 0.0),
               obs_noise={}, episode_s=6.0)
    env.reset(seed=0)
    seen = []
    reference = env.controller.reference
    act = reference.act
    reference.act = lambda state, command: (seen.append(command.body_height), act(state, command))[1]
    for _ in range(300):
        _, _, term, trunc, _ = env.step(np.zeros(env.act_dim))
        assert not term
        if trunc:
            break
    gait_height = reference.scheduler.gait.body_height
    assert gait_height is not None and gait_height < env.spec_.nominal_base_height - 0.03
    assert seen and all(h == pytest.approx(gait_height) for h in seen)


def test_the_joint_law_inside_mujoco_is_the_same_as_the_python_one():
    """Simulator.step and step_servo evaluate the joint law inside MuJoCo (actuators as affine
    servos); JointCommand.torque is the law in Python (the command-delay path uses it). The same
    torque at the same state, clipped alike, with tau_ff and dq* too; closed loop, the
    trajectories differ only by MuJoCo's implicit integration of the kd term (implicitfast), a
    small amount over 0.1 s."""
    robot = load_robot("littledog")
    a, b = Simulator(robot), Simulator(robot)
    rng = np.random.default_rng(0)
    n = len(robot.spec.home)
    q = robot.spec.home + rng.uniform(-0.3, 0.3, n)
    kp, kd = np.asarray(robot.spec.kp) * 3, np.asarray(robot.spec.kd)
    effort = np.asarray(robot.spec.effort)
    cmd = JointCommand(q, rng.uniform(-2, 2, n), rng.uniform(-0.5, 0.5, n), kp, kd)
    b.data.qvel[b.robot.mj_dof_adr] = rng.uniform(-5, 5, n)
    q0, dq0 = b.data.qpos[robot.mj_qpos_adr].copy(), b.data.qvel[robot.mj_dof_adr].copy()
    b.step(cmd, 1)
    expected = cmd.torque(q0, dq0, effort)
    np.testing.assert_allclose(b.data.actuator_force, expected, atol=1e-12)
    np.testing.assert_allclose(b.state().tau, expected, atol=1e-12)
    assert np.any(np.abs(expected) >= effort - 1e-12)   # the clip was exercised
    b.reset()
    q1, dq1 = b.data.qpos[robot.mj_qpos_adr].copy(), b.data.qvel[robot.mj_dof_adr].copy()
    b.step_servo(q, kp, kd, 1)
    hold = JointCommand(q, np.zeros(n), np.zeros(n), kp, kd)
    np.testing.assert_allclose(b.data.actuator_force, hold.torque(q1, dq1, effort), atol=1e-12)
    b.reset()
    for _ in range(10):
        a._step_delayed(cmd, 10)      # the Python law (no delay set: each step's own command)
        b.step(cmd, 10)
    np.testing.assert_allclose(b.data.qpos[robot.mj_qpos_adr], a.data.qpos[robot.mj_qpos_adr], atol=0.02)
    assert np.abs(b.data.qpos - a.data.qpos).max() > 1e-9      # not the same integration
    a.step(cmd, 1)            # back to the servo law after the Python one
    assert a._servo


def test_step_servo_with_check_every_below_one_still_steps():
    robot = load_robot("littledog")
    sim = Simulator(robot)
    t0 = sim.t
    sim.step_servo(robot.spec.home, np.asarray(robot.spec.kp), np.asarray(robot.spec.kd), 5, check_every=0)
    assert sim.t == pytest.approx(t0 + 5 * sim.dt)


def _direct_run(physics_dt, actions):
    env = make("littledog", "direct", physics_dt=physics_dt, command=(0.0, 0.0, 0.0))
    env.reset(seed=0)
    heights, qs = [], []
    for a in actions:
        _, _, terminated, _, _ = env.step(a)
        assert not terminated
        heights.append(env.sim.base_height())
        qs.append(env.state.q.copy())
    return env, np.array(heights), np.array(qs)


def test_direct_littledog_steps_its_physics_at_the_control_period_and_follows_the_1ms_dynamics():
    """The direct env's default physics step is the 2 ms control period (LittleDog's MJCF says
    1 ms). Under the same actions, a held home pose and a 2 Hz trot-like joint wave (3 s each),
    the base height and the joints at 2 ms follow the 1 ms run: a coarser step that changed the
    contacts or the PD response (bouncing, sinking, lagging joints) would part them."""
    t = np.arange(150) * 0.02
    wave = np.zeros((150, 12), np.float32)
    for leg, phase in enumerate((0.0, np.pi, np.pi, 0.0)):          # diagonal pairs in antiphase
        wave[:, 3 * leg + 1] = 0.3 * np.sin(2 * np.pi * 2 * t + phase)
        wave[:, 3 * leg + 2] = -0.4 * np.sin(2 * np.pi * 2 * t + phase)
    for actions in (np.zeros((150, 12), np.float32), wave):
        env, h_2ms, q_2ms = _direct_run(None, actions)
        assert env.sim.dt == pytest.approx(0.002) and env.n_sub == 1
        _, h_1ms, q_1ms = _direct_run(0.001, actions)
        assert np.abs(h_2ms - h_1ms).max() < 1e-3                     # m
        assert np.sqrt(((q_2ms - q_1ms) ** 2).mean()) < 5e-3             # rad
        # and the wave moved the joints: the comparison is of motion, not of a robot at rest
        assert np.ptp(q_1ms, axis=0).max() > (0.3 if actions.any() else 0.0)


def test_same_seed_same_episode_other_seed_other_episode():
    def rollout(seed):
        env = make("littledog", "direct", episode_s=0.5)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(7)
        out = [obs["actor"]]
        for _ in range(10):
            obs, *_ = env.step(rng.uniform(-1, 1, env.act_dim))
            out.append(obs["actor"])
        return np.array(out)
    np.testing.assert_array_equal(rollout(5), rollout(5))
    assert np.abs(rollout(5) - rollout(6)).max() > 1e-3


def test_residual_reset_is_bit_exact_wherever_the_solvers_memory_lands():
    """The MPC and WBC build fresh proxsuite solvers after a reset; with proxsuite's AVX builds
    their answers moved in the last bits with the heap layout, and gymnasium's checker (exact
    reward equality) failed about one run in two. Allocations between the runs move the heap."""
    env = make("littledog", "residual", episode_s=0.5)
    action = np.random.default_rng(3).uniform(-1, 1, env.act_dim)
    heap_shuffle, rng = [], np.random.default_rng(0)

    def first_step():
        heap_shuffle.append([np.empty(int(rng.integers(1, 5000))) for _ in range(int(rng.integers(1, 20)))])
        env.reset(seed=11)
        obs, reward, *_ = env.step(action)
        return obs["actor"].copy(), obs["critic"].copy(), reward
    reference = first_step()
    for _ in range(12):
        actor, critic, reward = first_step()
        assert reward == reference[2]
        np.testing.assert_array_equal(actor, reference[0])
        np.testing.assert_array_equal(critic, reference[1])


def test_stridelab_loads_proxsuites_sse_build():
    import proxsuite
    assert proxsuite._submodule.__name__ == "proxsuite.proxsuite_pywrap"


def test_async_vector_env_with_two_workers_steps():
    envs = make_vector("littledog", "direct", num_envs=2, vectorization="async", episode_s=0.2)
    try:
        obs, _ = envs.reset(seed=0)
        assert obs["actor"].shape[0] == 2
        for _ in range(12):     # past one episode: autoreset works
            obs, r, term, trunc, _ = envs.step(np.zeros((2, 12), dtype=np.float32))
        assert np.all(np.isfinite(r))
    finally:
        envs.close()


def test_thesis_randomisation_stays_in_its_ranges_and_never_accumulates():
    robot = load_robot("littledog")
    sim = Simulator(robot)
    base = sim.model.body(robot.spec.base_body).id
    m0 = sim.model.body_mass.copy()
    dr = DomainRandomization.thesis()
    rng = np.random.default_rng(0)
    for _ in range(20):
        restore_nominal(sim)
        s = dr.apply(sim, rng, 12)
        assert 0.2 <= s.friction <= 0.6 and np.all(sim.model.geom_friction[:, 0] == s.friction)
        assert np.all((0.7 <= s.kp_scale) & (s.kp_scale <= 1.3))
        assert np.all(np.abs(s.joint_offset) <= 0.05)
        others = np.arange(1, sim.model.nbody) != base
        ratio = sim.model.body_mass[1:][others] / m0[1:][others]
        assert np.all((ratio >= 0.98 - 1e-12) & (ratio <= 1.02 + 1e-12))
    restore_nominal(sim)
    np.testing.assert_array_equal(sim.model.body_mass, m0)


def test_perturbation_moves_the_simulated_centre_of_mass():
    robot = load_robot("littledog")
    sim = Simulator(robot)
    com0 = sim.com()
    Perturbation(base_mass_scale=1.4, com_offset=(0.02, 0.0, 0.0)).apply(sim)
    sim.reset()
    base_mass = sim.model.body_mass[sim.model.body(robot.spec.base_body).id]
    expected_shift = base_mass * 0.02 / sim.model.body_subtreemass[1]
    assert sim.com()[0] - com0[0] == pytest.approx(expected_shift, rel=0.05)


def test_reward_sets_name_real_terms_and_bad_names_are_refused():
    for weights in REWARD_SETS.values():
        assert set(weights) <= set(TERMS)
    with pytest.raises(UserError, match="unknown reward term"):
        make("littledog", "direct", reward_weights={"speediness": 1.0})
    with pytest.raises(UserError, match="unknown environment setting"):
        make("littledog", "direct", horizon=3)


def test_tracking_reward_prefers_the_commanded_speed():
    env = make("littledog", "residual", command=(0.25, 0.0, 0.0), obs_noise={}, episode_s=2.0)
    env.reset(seed=0)
    good = [env.step(np.zeros(env.act_dim))[4]["reward_terms"]["tracking_vx"] for _ in range(60)]
    env = make("littledog", "residual", command=(0.25, 0.0, 0.0), obs_noise={}, episode_s=2.0,
               action_kind="reference")
    env.reset(seed=0)
    slow = [env.step(np.array([-1.0, 0, 0, 0]))[4]["reward_terms"]["tracking_vx"] for _ in range(60)]
    assert np.mean(good[30:]) > np.mean(slow[30:]) + 0.01


def test_goal_task_observes_the_goal_and_walks_towards_it():
    env = make("littledog", "residual", task="goal", goal_distance=1.0, episode_s=3.0, obs_noise={})
    obs, _ = env.reset(seed=2)
    d0 = obs["actor"][8]           # cmd_2: the distance to the goal
    assert d0 == pytest.approx(1.0, abs=0.02)
    for _ in range(150):
        obs, r, term, trunc, info = env.step(np.zeros(env.act_dim))
        if term or trunc:
            break
    assert not info["fell"]
    assert obs["actor"][8] < d0 - 0.3


def test_a_nan_state_ends_the_episode_with_the_fault_named():
    env = make("littledog", "residual", episode_s=2.0)
    env.reset(seed=0)
    env.step(np.zeros(env.act_dim))
    env.state.q[0] = np.nan                     # what a broken sensor would hand the controller
    obs, r, term, trunc, info = env.step(np.zeros(env.act_dim))
    assert term and "NaN" in info["fault"]
    assert np.all(np.isfinite(obs["actor"])) and np.isfinite(r)


def test_a_non_finite_observation_ends_the_episode_and_is_zeroed():
    """Only the critic group sees the push velocity: an inf there is caught by the one check."""
    env = make("littledog", "direct", episode_s=2.0)
    env.reset(seed=0)
    env.push_vel[:] = np.inf
    obs, r, term, trunc, info = env.step(np.zeros(env.act_dim))
    assert term and info["fault"] == "non-finite observation"
    assert np.all(np.isfinite(obs["actor"])) and np.all(np.isfinite(obs["critic"]))


def test_bad_mode_and_policy_rate_are_user_errors():
    with pytest.raises(UserError, match="mode must be"):
        LocomotionEnv(EnvConfig(mode="hybrid"))
    with pytest.raises(UserError, match="multiple of the control period"):
        make("littledog", "residual", policy_dt=0.021)


@pytest.mark.parametrize("terrain", ["rough:0.01", "slope:0.05", "steps:0.02,0.3"])
def test_envs_run_on_every_terrain_kind(terrain):
    env = make("littledog", "residual", terrain=terrain, episode_s=0.3)
    obs, _ = env.reset(seed=0)
    for _ in range(15):
        obs, r, term, trunc, info = env.step(np.zeros(env.act_dim))
    assert np.isfinite(r) and not info["fell"]
    assert env.sim.terrain.kind == terrain.split(":")[0]


@pytest.mark.parametrize("caller_steps", [True, False])
def test_batched_workers_give_exactly_what_one_process_gives(caller_steps):
    """rl/vector.py: 5 envs over 2 worker processes (3 + 2; the caller stepping the 3, or two
    children) step as a SyncVectorEnv over the same factories: same observations, rewards, ends
    and autoresets (random actions make the direct LittleDog fall, so resets happen inside the run)."""
    from gymnasium.vector import SyncVectorEnv
    from stridelab.rl.vector import BatchedVectorEnv
    fns = [lambda: make("littledog", "direct", episode_s=0.3) for _ in range(5)]
    batched, sync = BatchedVectorEnv(fns, workers=2, caller_steps=caller_steps), SyncVectorEnv(fns)
    try:
        assert batched.num_envs == 5 and batched.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
        ob, _ = batched.reset(seed=4)
        os_, _ = sync.reset(seed=4)
        np.testing.assert_array_equal(ob["critic"], os_["critic"])
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(40):
            a = rng.uniform(-1, 1, (5, sync.single_action_space.shape[0])).astype(np.float32)
            ob, rb, tb, trb, _ = batched.step(a)
            os_, rs, ts, trs, _ = sync.step(a)
            np.testing.assert_array_equal(ob["actor"], os_["actor"])
            np.testing.assert_array_equal(rb, rs)
            np.testing.assert_array_equal(tb, ts)
            np.testing.assert_array_equal(trb, trs)
            ends += int((tb | trb).sum())
        assert ends > 0          # the comparison went through autoresets
    finally:
        batched.close()
        sync.close()


@pytest.mark.parametrize("caller_steps", [True, False])
def test_batched_worker_errors_reach_the_parent(caller_steps):
    """A factory that raises in a child (its traceback sent back) or in the caller's own share."""
    from stridelab.rl.vector import BatchedVectorEnv

    def broken():
        raise RuntimeError("no such robot here")
    with pytest.raises(RuntimeError, match="no such robot here"):
        BatchedVectorEnv([broken, broken], workers=2, caller_steps=caller_steps)
    # only the child's share broken: the caller's share built, then closed with the children
    with pytest.raises(RuntimeError, match="worker failed"):
        BatchedVectorEnv([lambda: make("littledog", "direct", episode_s=0.2), broken], workers=2,
                         caller_steps=caller_steps)


def test_batched_workers_are_pinned_one_to_a_core_where_there_are_enough():
    import os
    from stridelab.rl.vector import BatchedVectorEnv
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        pytest.skip("needs two cores")
    fns = [lambda: make("littledog", "direct", episode_s=0.2) for _ in range(2)]
    envs = BatchedVectorEnv(fns, workers=2, caller_steps=False)
    try:
        assert [os.sched_getaffinity(p.pid) for p in envs._procs] == [{cores[0]}, {cores[1]}]
    finally:
        envs.close()
    # the caller steps the first share, unpinned; its one child takes the last core
    envs = BatchedVectorEnv(fns, workers=2)
    try:
        assert [os.sched_getaffinity(p.pid) for p in envs._procs] == [{cores[-1]}]
        assert os.sched_getaffinity(0) == set(cores)
    finally:
        envs.close()
    free = BatchedVectorEnv(fns, workers=2, pin_workers=False)
    try:
        assert all(os.sched_getaffinity(p.pid) == set(cores) for p in free._procs)
    finally:
        free.close()


def test_batched_infos_merge_keys_one_worker_lacks_with_zeros_and_false_masks():
    """rl/vector.py's info merge: a key only some workers report (a fault, say) gets zeros and a
    False mask for the others' envs; keys all report are joined in worker order, nested ones too."""
    from stridelab.rl.vector import _merge_infos
    a = {"vel": np.ones((2, 3)), "_vel": np.ones(2, bool), "fault": np.array(["nan", ""], object),
         "_fault": np.array([True, False]), "reward_terms": {"x": np.array([1.0, 2.0])}}
    b = {"vel": 2 * np.ones((1, 3)), "_vel": np.ones(1, bool), "reward_terms": {"x": np.array([3.0])}}
    m = _merge_infos([a, b], [2, 1])
    np.testing.assert_array_equal(m["vel"], [[1, 1, 1], [1, 1, 1], [2, 2, 2]])
    np.testing.assert_array_equal(m["_fault"], [True, False, False])
    assert list(m["fault"][:2]) == ["nan", ""] and m["fault"].shape == (3,)
    np.testing.assert_array_equal(m["reward_terms"]["x"], [1.0, 2.0, 3.0])


def test_a_t1_direct_policy_drives_its_legs_and_holds_the_rest_at_the_variants_pose():
    """The T1 thesis's policy: 12 leg joints in the action and the actor's joint groups, arms,
    waist and head held by their PD at the variant's home; deploy builds the same observation."""
    from stridelab.control.observation import actor_observation
    from stridelab.control.policy import command_vector
    env = make("t1", "direct", variant="rested", obs_noise={}, episode_s=1.0, command=(0.2, 0.0, 0.0))
    spec = env.spec_
    legs = [j for j in spec.joint_names if j.startswith(("L_hip", "R_hip", "L_knee", "R_knee", "L_ankle", "R_ankle"))]
    assert env.act_dim == 12 == len(legs)
    assert [n[2:] for n in env.obs_names["actor"] if n.startswith("q_")] == legs
    home = np.asarray(spec.home)
    jc = env.controller.map.direct(np.ones(12))
    held = np.array([j not in legs for j in spec.joint_names])
    np.testing.assert_allclose(jc.q_des[held], home[held])
    np.testing.assert_allclose(jc.q_des[~held], home[~held] + env.action_config.scale)
    np.testing.assert_allclose(jc.kp, spec.kp)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(25):                      # 0.5 s of shaking legs
        obs, *_ = env.step(rng.uniform(-0.3, 0.3, 12))
    state = env.sim.state()
    assert np.max(np.abs(state.q[held] - home[held])) < 0.1       # the arms stay where the variant holds them
    deployed = actor_observation(state, home, command_vector(Command(vx=0.2)), env.controller.phase,
                                 env.controller.action, joints=env.controller.map.joint_idx)
    np.testing.assert_allclose(deployed, obs["actor"], atol=1e-5)
    # all joints on request; a quadruped drives all its joints by default
    assert make("t1", "direct", action_joints="all", episode_s=0.2).act_dim == len(spec.joint_names)
    assert make("littledog", "direct", episode_s=0.2).act_dim == 12


def test_the_run_loop_steps_a_direct_policy_exactly_as_its_training_env_does():
    """A direct LittleDog policy (random weights) from the home pose, no observation noise: the
    env's batched servo path and `run_controller`'s PolicyController at the env's physics step
    give the same states to the bit, so what a study measures is what training saw."""
    import torch
    from stridelab.control.policy import PolicyController
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(50, 12), torch.nn.Tanh())
    env = make("littledog", "direct", obs_noise={}, command=(0.3, 0.0, 0.0), episode_s=2.0)
    obs, _ = env.reset(seed=0)
    robot = load_robot("littledog")
    sim = Simulator(robot, dt=env.sim.dt)
    sim.reset(perturb=0.0, seed=0)
    controller = PolicyController(robot, env.action_config, policy=net, control_dt=env.control_dt,
                                  phase_period=env.controller.phase_period, base_velocity=True)
    controller.reset(sim.state())
    np.testing.assert_array_equal(sim.data.qpos, env.sim.data.qpos)
    for _ in range(30):
        with torch.no_grad():
            action = net(torch.as_tensor(obs["actor"]).unsqueeze(0)).squeeze(0).numpy()
        obs, *_ = env.step(action)
        for _ in range(env.n_control):
            sim.step(controller.act(sim.state(), Command(vx=0.3)), env.n_sub)
    np.testing.assert_array_equal(controller.action, np.clip(action, -1, 1))
    np.testing.assert_array_equal(sim.data.qpos, env.sim.data.qpos)
