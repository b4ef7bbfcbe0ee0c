"""MuJoCo and Pinocchio read the same MJCF: their dynamics must agree after the one conversion.

For every robot and variant, at 20 random configurations and velocities: total mass, centre of
mass, joint-space mass matrix, bias forces (gravity + Coriolis), each foot's position and its
Jacobian agree to 1e-6 relative. Pinocchio works in (q, v) with the base velocity in the body
frame; MuJoCo in (qpos, qvel) with it in the world frame: v = T qvel, so M_mj = T' M_pin T,
J_mj = J_pin T, and bias_mj = T' (h_pin + M_pin Tdot qvel).
"""
import mujoco
import numpy as np
import pinocchio as pin

from stridelab.models import load_robot

N_SAMPLES = 20
RTOL = 1e-6


def assert_close(a, b, what):
    scale = max(float(np.max(np.abs(b))), 1e-9)
    err = float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
    assert err <= RTOL * scale, f"{what}: max error {err:.3e} > {RTOL:g} x {scale:.3e}"


def random_state(robot, rng):
    m = robot.mj_model
    qpos = robot.home_qpos()
    qpos[0:3] = rng.uniform(-1, 1, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
    qpos[robot.mj_qpos_adr] = rng.uniform(lo, hi)
    qvel = rng.normal(size=m.nv)
    return qpos, qvel


def test_mujoco_and_pinocchio_agree(robot_variant):
    robot = load_robot(*robot_variant)
    m, pm = robot.mj_model, robot.pin_model
    d, pd = mujoco.MjData(m), pm.createData()
    rng = np.random.default_rng(7)
    assert_close(pin.computeTotalMass(pm), robot.mass, "total mass")
    for _ in range(N_SAMPLES):
        qpos, qvel = random_state(robot, rng)
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        q, v = robot.mj_to_pin(qpos, qvel)
        T = robot.velocity_map(qpos)

        pin.computeAllTerms(pm, pd, q, v)
        pin.updateFramePlacements(pm, pd)
        M_pin = np.triu(pd.M) + np.triu(pd.M, 1).T
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        assert_close(T.T @ M_pin @ T, M_mj, "mass matrix")

        tdot_qvel = np.zeros(m.nv)
        tdot_qvel[:3] = -np.cross(v[3:6], v[:3])
        assert_close(T.T @ (pd.nle + M_pin @ tdot_qvel), d.qfrc_bias, "bias forces")

        assert_close(pd.com[0], d.subtree_com[robot.base_body_id], "centre of mass")
        for site_id, frame_id in zip(robot.foot_site_ids, robot.foot_frame_ids):
            assert_close(pd.oMf[frame_id].translation, d.site_xpos[site_id], "foot position")
            J_pin = pin.getFrameJacobian(pm, pd, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
            J_mj = np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, J_mj, None, site_id)
            assert_close(J_pin @ T, J_mj, "foot Jacobian")

        # The conversion pair is an exact inverse.
        qpos2, qvel2 = robot.pin_to_mj(q, v)
        np.testing.assert_allclose(qpos2, qpos, atol=1e-12)
        np.testing.assert_allclose(qvel2, qvel, atol=1e-12)


def test_conversion_is_not_the_identity():
    """The frame conversion matters: without it the bias forces disagree (guards the test above)."""
    robot = load_robot("littledog")
    m, pm = robot.mj_model, robot.pin_model
    d, pd = mujoco.MjData(m), pm.createData()
    qpos, qvel = random_state(robot, np.random.default_rng(1))
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    q_naive = np.r_[qpos[:3], qpos[4:7], qpos[3], qpos[7:]]
    pin.computeAllTerms(pm, pd, q_naive, qvel)  # linear velocity left in the world frame
    assert np.max(np.abs(pd.nle - d.qfrc_bias)) > 1e-3


def test_state_to_pin_is_mj_to_pin_of_the_state(robot_variant):
    """Robot.state_to_pin (the control tick's path) gives exactly mj_to_pin of the same qpos, qvel."""
    from stridelab.envs import Simulator
    robot = load_robot(*robot_variant)
    assert robot._joints_follow_base       # every built-in robot: its joints follow the free joint
    sim = Simulator(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):
        qpos, qvel = random_state(robot, rng)
        sim.data.qpos[:], sim.data.qvel[:] = qpos, qvel
        mujoco.mj_forward(sim.model, sim.data)
        q_ref, v_ref = robot.mj_to_pin(sim.data.qpos, sim.data.qvel)
        # both paths: the joints right after the free joint (joined), and the general scatter
        # (load_robot caches the robot: the flag is restored for the tests after this one)
        for follows in (False, True):
            robot._joints_follow_base = follows
            q, v = robot.state_to_pin(sim.state())
            np.testing.assert_array_equal(q, q_ref)
            np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-12)


def test_the_feet_drift_terms_are_the_time_derivative_of_their_velocity(robot_variant):
    """RobotDynamics' Jdot v (each foot's acceleration at qdd = 0, as the stance constraint
    J qdd + Jdot v = 0 uses it) against a central difference of the foot's world velocity
    J(q(t)) v along q(t) = q + v t, which holds v constant, for both backends."""
    from stridelab.wbc.dynamics import make_robot_dynamics
    from stridelab.envs import Simulator
    robot = load_robot(*robot_variant)
    pm, pd = robot.pin_model, robot.pin_model.createData()
    sim = Simulator(robot)
    rng = np.random.default_rng(11)
    qpos, qvel = random_state(robot, rng)
    sim.data.qpos[:], sim.data.qvel[:] = qpos, qvel
    mujoco.mj_forward(sim.model, sim.data)
    state = sim.state()
    q, v = robot.state_to_pin(state)
    h = 1e-6

    def foot_velocities(t):
        qt = pin.integrate(pm, q, v * t)
        pin.computeJointJacobians(pm, pd, qt)
        pin.updateFramePlacements(pm, pd)
        return [pin.getFrameJacobian(pm, pd, f, pin.LOCAL_WORLD_ALIGNED)[:3] @ v for f in robot.foot_frame_ids]
    ahead, behind = foot_velocities(h), foot_velocities(-h)
    for backend in ("python", "native"):
        dyn = make_robot_dynamics(robot, backend)
        dyn.update(state)
        for i, (va, vb) in enumerate(zip(ahead, behind)):
            expected = (va - vb) / (2 * h)
            got = dyn.Jdot_v[i][:3]
            assert np.max(np.abs(got - expected)) <= 1e-5 * max(np.max(np.abs(expected)), 1.0), (backend, i, got, expected)
