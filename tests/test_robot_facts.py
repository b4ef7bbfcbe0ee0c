"""Published facts (docs/robots.md) and the home keyframes, checked on the models."""
import numpy as np
import pytest

from stridelab.envs import Simulator
from stridelab.models import load_robot

# Seed 002 (the T1 thesis), table A.3: joint limits in radians.
T1_TABLE_A3 = {
    "head_yaw": (-1.01, 1.01), "head_pitch": (0.31, 0.82),
    "L_shoulder_pitch": (-3.28, 1.19), "L_shoulder_roll": (-1.64, 1.54),
    "L_elbow_pitch": (-2.23, 2.23), "L_elbow_yaw": (-2.09, 0.03),
    "R_shoulder_pitch": (-3.28, 1.19), "R_shoulder_roll": (-1.54, 1.64),
    "R_elbow_pitch": (-2.23, 2.23), "R_elbow_yaw": (-0.03, 2.09),
    "waist_yaw": (-1.01, 1.01),
    "L_hip_pitch": (-2.06, 2.06), "L_hip_roll": (-0.37, 1.54), "L_hip_yaw": (-1.01, 1.01),
    "L_knee": (0.00, 2.15), "L_ankle_pitch": (-0.40, 0.85), "L_ankle_roll": (-0.42, 0.78),
    "R_hip_pitch": (-2.06, 2.06), "R_hip_roll": (-1.54, 0.37), "R_hip_yaw": (-1.01, 1.01),
    "R_knee": (0.00, 2.15), "R_ankle_pitch": (-0.40, 0.85), "R_ankle_roll": (-0.42, 0.78),
}


def test_littledog_published_mass_and_height():
    robot = load_robot("littledog")
    assert robot.mass == pytest.approx(2.75, abs=0.1)
    sim = Simulator(robot)
    assert sim.base_height() == pytest.approx(0.146, abs=0.005)
    assert robot.spec.n_joints == 12


@pytest.mark.parametrize("variant", ["retracted", "rested"])
def test_t1_published_mass_and_height(variant):
    robot = load_robot("t1", variant)
    assert robot.mass == pytest.approx(31.6, abs=1.0)
    sim = Simulator(robot)
    assert sim.base_height() == pytest.approx(0.665, abs=0.02)
    assert robot.spec.n_joints == 23


def test_t1_joint_limits_equal_seed_table_a3():
    robot = load_robot("t1")
    m = robot.mj_model
    assert robot.spec.joint_names == list(T1_TABLE_A3)  # SDK order
    for name, (lo, hi) in T1_TABLE_A3.items():
        got_lo, got_hi = m.jnt_range[m.joint(name).id]
        assert got_lo == pytest.approx(lo, abs=0.02) and got_hi == pytest.approx(hi, abs=0.02), name


def test_t1_manip_has_heavier_seven_dof_arms():
    t1, manip = load_robot("t1"), load_robot("t1_manip")
    assert manip.spec.n_joints == t1.spec.n_joints + 6
    assert manip.mass > t1.mass + 2.0


def test_jidog_joint_counts_and_hip_limits():
    assert load_robot("jidog4").spec.n_joints == 4
    assert load_robot("jidog8").spec.n_joints == 8
    m = load_robot("jidog4").mj_model
    np.testing.assert_allclose(np.abs(m.jnt_range[1:]), np.radians(30.0), atol=1e-3)


def test_home_keyframe_feet_on_ground_and_nothing_else(robot_variant):
    robot = load_robot(*robot_variant)
    sim = Simulator(robot)
    touching = sim.ground_contacts()
    feet = {f.geom for f in robot.spec.feet}
    assert set(touching) == feet, f"touching the ground at home: {sorted(set(touching))}, feet: {sorted(feet)}"
    contact, force = sim.foot_contacts()
    assert contact.all()
    # penetration of the feet into the floor is small
    assert min(sim.data.contact.dist[: sim.data.ncon]) > -0.002


def test_mjcf_keyframe_uses_the_default_variant_home(robot_variant):
    name, _ = robot_variant
    robot = load_robot(name)  # default variant
    key = robot.mj_model.key("home").qpos
    np.testing.assert_allclose(key[robot.mj_qpos_adr], robot.spec.home, atol=1e-9)


def test_variants_override_only_their_joints_and_reach_the_simulator():
    retracted, rested = load_robot("t1", "retracted"), load_robot("t1", "rested")
    differs = [n for n, a, b in zip(retracted.spec.joint_names, retracted.spec.home, rested.spec.home) if a != b]
    assert differs and all("shoulder" in n or "elbow" in n for n in differs)
    sim = Simulator(rested)
    np.testing.assert_allclose(sim.state().q, rested.spec.home, atol=1e-12)
    assert load_robot("t1").variant == "retracted"  # the spec's default
