"""The Simulator applies the SDK joint law, delays, pushes and detects falls as docs/metrics.md says."""
import numpy as np
import pytest

from stridelab.envs import Simulator, Terrain
from stridelab.models import JointCommand, UserError, load_robot


@pytest.fixture(scope="module")
def dog():
    return load_robot("littledog")


def test_joint_law_is_applied_and_clipped(dog):
    sim = Simulator(dog)
    n = dog.spec.n_joints
    rng = np.random.default_rng(0)
    cmd = JointCommand(q_des=dog.spec.home + rng.uniform(-0.2, 0.2, n), dq_des=rng.uniform(-1, 1, n),
                       tau_ff=rng.uniform(-0.5, 0.5, n), kp=np.full(n, 5.0), kd=np.full(n, 0.1))
    q, dq = sim.data.qpos[dog.mj_qpos_adr].copy(), sim.data.qvel[dog.mj_dof_adr].copy()
    sim.step(cmd)
    expected = cmd.tau_ff + 5.0 * (cmd.q_des - q) + 0.1 * (cmd.dq_des - dq)
    np.testing.assert_allclose(sim.data.actuator_force, np.clip(expected, -3, 3), atol=1e-12)
    big = JointCommand.hold(dog.spec.home, kp=0.0, kd=0.0, tau_ff=np.full(n, 100.0))
    sim.step(big)
    np.testing.assert_allclose(sim.data.actuator_force, dog.spec.effort)


def test_each_command_acts_with_its_own_gains(dog):
    """The servo gains are written to MuJoCo only when they change: a command after one with
    other gains (and one back to the first) must act with its own."""
    sim = Simulator(dog)
    n = dog.spec.n_joints
    rng = np.random.default_rng(1)
    gains = [(np.full(n, 2.0), np.full(n, 0.05)), (np.full(n, 0.5), np.full(n, 0.2)), (np.full(n, 2.0), np.full(n, 0.05))]
    for kp, kd in gains:
        cmd = JointCommand(q_des=dog.spec.home + rng.uniform(-0.1, 0.1, n), dq_des=np.zeros(n),
                           tau_ff=rng.uniform(-0.2, 0.2, n), kp=kp, kd=kd)
        q, dq = sim.data.qpos[dog.mj_qpos_adr].copy(), sim.data.qvel[dog.mj_dof_adr].copy()
        sim.step(cmd)
        expected = cmd.tau_ff + kp * (cmd.q_des - q) - kd * dq
        assert np.all(np.abs(expected) < dog.spec.effort)          # unclipped: the gains show
        np.testing.assert_allclose(sim.data.actuator_force, expected, atol=1e-12)


@pytest.mark.parametrize("field,value", [("tau_ff", np.nan), ("q_des", np.inf), ("dq_des", np.nan),
                                         ("kp", np.nan), ("kp", np.inf), ("kd", -np.inf)])
def test_a_command_that_is_not_finite_is_refused_before_any_step(dog, field, value):
    sim = Simulator(dog)
    n = dog.spec.n_joints
    fields = {"q_des": dog.spec.home.copy(), "dq_des": np.zeros(n), "tau_ff": np.zeros(n),
              "kp": np.full(n, 2.0), "kd": np.full(n, 0.1)}
    fields[field][3] = value
    qpos = sim.data.qpos.copy()
    with pytest.raises(FloatingPointError, match="not finite"):
        sim.step(JointCommand(**fields), 2)
    assert sim.t == 0.0
    np.testing.assert_array_equal(sim.data.qpos, qpos)


def test_command_delay_holds_the_old_command(dog):
    sim = Simulator(dog, command_delay=0.005)
    n = dog.spec.n_joints
    push = JointCommand.hold(dog.spec.home, 0.0, 0.0, tau_ff=np.full(n, 1.0))
    for _ in range(5):  # 5 ms of delay at 1 ms steps: the initial damping command still acts
        sim.step(push)
        assert np.all(np.abs(sim.data.actuator_force - 1.0) > 0.5)
    sim.step(push)
    np.testing.assert_allclose(sim.data.actuator_force, 1.0)


def test_stand_holds_height_for_every_robot(robot_variant):
    robot = load_robot(*robot_variant)
    sim = Simulator(robot)
    h0 = sim.base_height()
    hold = JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd)
    sim.step(hold, int(2.0 / sim.dt))
    assert sim.fell() is None
    assert abs(sim.base_height() - h0) < 0.02


def test_without_motors_the_robot_collapses_and_a_fall_is_reported(dog):
    """Guards the stand test: with zero gains LittleDog cannot hold itself up."""
    sim = Simulator(dog)
    sim.step(JointCommand.zeros(dog.spec.n_joints), 3000)
    assert sim.fell() is not None


def test_bad_contact_count_counts_the_ground_contacts_of_bodies_not_allowed_there(dog):
    """The collision reward's count (one table lookup per contact) against the names."""
    sim = Simulator(dog)
    assert sim.bad_contact_count() == 0          # standing: feet only
    sim.step(JointCommand.zeros(dog.spec.n_joints), 3000)   # collapsed: body and shins down
    allowed = set(dog.spec.allowed_contact_geoms) | {f.geom for f in dog.spec.feet}
    bad = [n for n in sim.ground_contacts() if n not in allowed]
    assert len(bad) >= 1
    assert sim.bad_contact_count() == len(bad)


def test_tilt_beyond_one_radian_is_a_fall(dog):
    sim = Simulator(dog)
    qpos = dog.home_qpos()
    qpos[2] = 0.5
    angle = 1.2
    qpos[3:7] = [np.cos(angle / 2), np.sin(angle / 2), 0, 0]
    sim.reset(qpos=qpos)
    sim.step(JointCommand.hold(dog.spec.home, dog.spec.kp, dog.spec.kd))
    assert "tilt" in sim.fell()


def test_velocity_kick_adds_world_velocity(dog):
    sim = Simulator(dog)
    before = sim.data.qvel[0:3].copy()
    sim.push(velocity=(0.3, -0.2))
    np.testing.assert_allclose(sim.data.qvel[0:3] - before, [0.3, -0.2, 0.0])


def test_impulse_changes_momentum_by_its_value(dog):
    qpos = dog.home_qpos()
    qpos[2] = 2.0  # in the air: momentum change is impulse + gravity only
    sim = Simulator(dog)
    sim.reset(qpos=qpos)
    p0 = dog.mass * sim.data.qvel[0:3].copy()
    sim.push(impulse=(0.5, 0.2, 0.0), duration=0.1)
    zero = JointCommand.zeros(dog.spec.n_joints)
    steps = int(round(0.1 / sim.dt))
    sim.step(zero, steps)
    # momentum of the base subtree from the centre-of-mass velocity
    import mujoco
    mujoco.mj_subtreeVel(sim.model, sim.data)
    p1 = dog.mass * sim.data.subtree_linvel[dog.base_body_id]
    dp = p1 - p0
    assert dp[0] == pytest.approx(0.5, rel=0.03)
    assert dp[1] == pytest.approx(0.2, rel=0.03)
    assert dp[2] == pytest.approx(-dog.mass * 9.81 * steps * sim.dt, rel=0.03)


def test_state_reports_frames_and_imu(dog):
    sim = Simulator(dog)
    st = sim.state()
    assert st.base_quat.shape == (4,) and st.q.shape == (12,)
    np.testing.assert_allclose(st.gravity_body, [0, 0, -1], atol=1e-9)
    # standing still: the accelerometer reads +g up
    sim.step(JointCommand.hold(dog.spec.home, dog.spec.kp, dog.spec.kd), 500)
    assert sim.state().imu_acc[2] == pytest.approx(9.81, abs=0.3)
    assert sim.state().foot_force.sum() == pytest.approx(dog.mass * 9.81, rel=0.05)


@pytest.mark.parametrize("text", ["rough:0.01", "steps:0.02,0.2", "slope:0.1"])
def test_heightfield_terrains(dog, text):
    sim = Simulator(dog, terrain=text)
    # the start patch is flat and the robot starts standing on it
    assert set(sim.ground_contacts()) == {f.geom for f in dog.spec.feet}
    terrain = sim.terrain
    if terrain.kind == "steps":
        assert terrain.height(0.8, 0.0) == pytest.approx(0.04, abs=1e-6)
        assert terrain.height(0.6, 0.0) == pytest.approx(0.02, abs=1e-6)
    if terrain.kind == "slope":
        assert terrain.height(1.5, 0.0) == pytest.approx(np.tan(0.1) * 1.0, abs=0.01)


def test_terrain_height_matches_mujoco_surface(dog):
    """Drop a probe on the heightfield: where it rests equals Terrain.height (the same surface)."""
    import mujoco
    sim = Simulator(dog, terrain="slope:0.2")
    z = sim.terrain.height(2.0, 0.3)
    d = sim.data
    geom = sim.model.geom("terrain").id
    dist = mujoco.mj_ray(sim.model, d, np.array([2.0, 0.3, 3.0]), np.array([0, 0, -1.0]),
                         None, 1, -1, np.zeros(1, dtype=np.int32))
    assert 3.0 - dist == pytest.approx(z, abs=0.005)
    assert geom >= 0


def test_bad_terrain_and_dt_are_user_errors(dog):
    with pytest.raises(UserError, match="choose one of"):
        Terrain.parse("lava")
    with pytest.raises(UserError, match="number"):
        Terrain.parse("rough:abc")
    with pytest.raises(UserError, match="dt"):
        Simulator(dog, dt=0.5)


def _flail(sim, steps, kick_at, n_sub, record):
    """Random joint targets every 20 steps and a kick at step `kick_at`: enough to throw a robot
    down and put more of it than its feet on the ground. `record(sim)` of every step."""
    spec, rng = sim.robot.spec, np.random.default_rng(0)
    n, out = len(spec.home), []
    for k in range(steps):
        if k % 20 == 0:
            q = np.asarray(spec.home) + rng.uniform(-0.8, 0.8, n)
        if k == kick_at:
            sim.push(velocity=(1.0, 0.5))
        sim.step(JointCommand(q, np.zeros(n), np.zeros(n), np.asarray(spec.kp), np.asarray(spec.kd)), n_sub)
        out.append(record(sim))
    return out


@pytest.mark.parametrize("robot, terrain", [("littledog", "rough:0.02"), ("t1", "flat")])
def test_explicit_ground_pairs_simulate_exactly_what_the_broad_phase_does(robot, terrain, monkeypatch):
    """envs/simulator.py turns the robot-ground contacts into explicit pairs (no broad phase).
    Against the same model with its broad phase: the same contacts (geoms, frictions, solver
    parameters, positions) and the same states to the bit, through a fall (random joint targets
    and a kick put the body, shins and feet on the ground), on ground of changed friction."""
    from stridelab.envs import simulator
    from stridelab.envs.randomization import Perturbation

    def contacts(sim):
        d, c = sim.data, sim.data.contact
        return (d.qpos.copy(), d.qvel.copy(), c.geom[:d.ncon].copy(), c.friction[:d.ncon].copy(),
                c.solref[:d.ncon].copy(), c.solimp[:d.ncon].copy(), c.pos[:d.ncon].copy())

    def rollout(sim):
        Perturbation(friction=0.6).apply(sim)
        return _flail(sim, 600, kick_at=200, n_sub=1, record=contacts)

    paired = Simulator(load_robot(robot), terrain=terrain)
    monkeypatch.setattr(simulator, "_with_ground_pairs", lambda spec, model, names: model)
    broad = Simulator(load_robot(robot), terrain=terrain)
    assert paired.model.npair > 0 and broad.model.npair == 0
    a, b = rollout(paired), rollout(broad)
    # the fall happened, and more of the robot than its feet touched the ground
    touched = {int(g) for step in a for g in step[2][:, 1]}
    assert paired.fell() is not None and len(touched) > len(paired.robot.spec.feet)
    assert paired.model.pair_friction[0, 0] == 0.6
    for step_a, step_b in zip(a, b):
        for x, y in zip(step_a, step_b):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("robot_affinity, pairs", [(0, 2), (1, 0)])
def test_ground_pairs_only_where_the_robot_touches_nothing_but_the_ground(robot_affinity, pairs):
    """Two robot geoms and a floor: pairs for both when they collide only with the floor; when
    they may also touch each other, the model keeps its broad phase (and its own contacts)."""
    import mujoco
    from stridelab.envs.simulator import _with_ground_pairs
    xml = f"""<mujoco><worldbody>
      <geom name="floor" type="plane" size="0 0 0.05" contype="0" conaffinity="1"/>
      <body name="a" pos="0 0 0.1"><freejoint/><geom name="ga" type="sphere" size="0.05" conaffinity="{robot_affinity}"/>
        <body name="b" pos="0.2 0 0"><joint type="hinge"/><geom name="gb" type="sphere" size="0.05"
          conaffinity="{robot_affinity}"/></body></body></worldbody></mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    model = spec.compile()
    out = _with_ground_pairs(spec, model, ["floor"])
    assert out.npair == pairs
    assert (out is model) == (pairs == 0)
    if pairs:
        assert [out.geom(int(g)).name for g in out.pair_geom2] == ["ga", "gb"]
        assert not out.geom_contype.any() and not out.geom_conaffinity.any()


def test_a_mujoco_with_another_contact_mixing_rule_keeps_the_broad_phase(monkeypatch):
    """Where the pairs' parameters could not be mixed as MuJoCo mixes them (4.1 moved solmix to
    the options), the Simulator keeps the model's own broad phase rather than guess."""
    from stridelab.envs import simulator
    monkeypatch.setattr(simulator, "_geom_mixing", lambda m: False)
    sim = Simulator(load_robot("littledog"))
    assert sim.model.npair == 0 and sim.model.geom_conaffinity.any()


@pytest.mark.parametrize("robot", ["littledog", "t1"])
def test_sensors_skipped_between_the_steps_of_a_command_change_no_state_or_reading(robot, monkeypatch):
    """A command held for n steps computes the sensors on its last step only. Against MuJoCo
    stepping with its sensors on all along: the same states and IMU readings to the bit, through
    a kick and a fall, with the sensors on again for whoever steps the model next."""
    import mujoco

    def rollout(sim):
        spec, rng = sim.robot.spec, np.random.default_rng(1)
        n, out = len(spec.home), []
        for k in range(150):
            q = np.asarray(spec.home) + rng.uniform(-0.6, 0.6, n)
            if k == 50:
                sim.push(velocity=(1.0, 0.5))
            sim.step_servo(q, np.asarray(spec.kp, float), np.asarray(spec.kd, float), n=5, check_every=5)
            state = sim.state()
            out.append(np.r_[sim.data.qpos, sim.data.qvel, state.imu_gyro, state.imu_acc])
        return np.array(out)

    skipping = Simulator(load_robot(robot))
    a = rollout(skipping)
    assert (skipping.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR) == 0
    monkeypatch.setattr(Simulator, "_mj_step", lambda self, steps: mujoco.mj_step(self.model, self.data, steps))
    b = rollout(Simulator(load_robot(robot)))
    assert skipping.fell() is not None and np.abs(a[:, -3:]).max() > 20.0   # the fall's impacts were read
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("robot, terrain", [("littledog", "rough"), ("t1", "rough"), ("t1_manip", "flat")])
def test_without_island_discovery_the_robot_moves_exactly_as_with_it(robot, terrain):
    """The Simulator turns MuJoCo's constraint islands off (one robot is one island): the same
    states to the bit as with them on, through a kick and a fall."""
    import mujoco
    no_islands = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)

    def rollout(islands):
        sim = Simulator(load_robot(robot), terrain=terrain)
        assert sim.model.opt.disableflags & no_islands
        if islands:
            sim.model.opt.disableflags &= ~no_islands
        out = _flail(sim, 400, kick_at=100, n_sub=2, record=lambda s: np.r_[s.data.qpos, s.data.qvel, s.data.ncon])
        return np.array(out), sim

    a, sim = rollout(islands=False)
    b, _ = rollout(islands=True)
    assert sim.fell() is not None and a[:, -1].max() > len(sim.robot.spec.feet)   # more than the feet touched
    np.testing.assert_array_equal(a, b)


def test_center_of_pressure_of_a_standing_t1_is_under_its_com_and_matches_mujoco():
    """Standing still, gravity's moment is carried by the ground: the centre of pressure lies
    under the whole-body CoM. The fast path agrees with mj_contactForce contact by contact, and
    the support polygon holds the CoP (a positive margin)."""
    import mujoco
    from stridelab.mpc.support import stability_margin
    robot = load_robot("t1")
    sim = Simulator(robot)
    sim.step(JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd), int(1.5 / sim.dt))
    assert sim.fell() is None
    cop = sim.center_of_pressure()
    f6, total, moment = np.zeros(6), 0.0, np.zeros(2)
    for i in range(sim.data.ncon):
        if sim._contact_feet()[i] >= 0:
            mujoco.mj_contactForce(sim.model, sim.data, i, f6)
            total += f6[0]
            moment += f6[0] * sim.data.contact.pos[i][:2]
    np.testing.assert_allclose(cop, moment / total, atol=1e-12)
    assert total == pytest.approx(sim.model.body_subtreemass[1] * 9.81, rel=0.05)
    np.testing.assert_allclose(cop, sim.com()[:2], atol=0.01)
    assert stability_margin(cop, sim.support_points()) > 0.02
