"""The deploy messages: lossless JointCommand <-> LowCmd, LowState from a simulated state, packing."""
import numpy as np
import pytest

from stridelab.envs import Simulator
from stridelab.models import JointCommand, UserError, load_robot
from stridelab.sdk import (LowCmd, LowState, MotorCmd, joint_command_from_low_cmd, low_cmd_from_joint_command,
                           low_state_from_robot_state, robot_state_from_low_state, rpy_to_quat)
from stridelab.models.types import quat_to_rotmat, rotmat_to_rpy


def random_command(n, rng):
    return JointCommand(rng.normal(size=n), rng.normal(size=n), rng.normal(size=n) * 10,
                        rng.uniform(0, 200, n), rng.uniform(0, 10, n))


@pytest.mark.parametrize("name", ["littledog", "t1"])
def test_joint_command_round_trip_is_lossless(name):
    robot = load_robot(name)
    cmd = random_command(robot.spec.n_joints, np.random.default_rng(0))
    low = low_cmd_from_joint_command(cmd, robot, stamp=1.25)
    assert low.cmd_type == "SERIAL" and len(low.motor_cmd) == robot.spec.n_joints and low.stamp == 1.25
    back = joint_command_from_low_cmd(low, robot)
    for key in ("q_des", "dq_des", "tau_ff", "kp", "kd"):
        assert np.array_equal(getattr(back, key), getattr(cmd, key)), key
    # and through the transport packing too
    again = joint_command_from_low_cmd(LowCmd.from_array(low.to_array()), robot)
    for key in ("q_des", "dq_des", "tau_ff", "kp", "kd"):
        assert np.array_equal(getattr(again, key), getattr(cmd, key)), key


def test_low_state_from_simulated_t1():
    robot = load_robot("t1")
    sim = Simulator(robot)
    sim.step(JointCommand.hold(robot.spec.home, robot.spec.kp, robot.spec.kd))
    state = sim.state()
    low = low_state_from_robot_state(state, robot)
    assert np.allclose(low.imu_state.rpy, state.rpy, atol=1e-12)
    assert np.array_equal(low.q(), state.q)
    assert np.array_equal([m.dq for m in low.motor_state_serial], state.dq)
    assert np.array_equal(low.imu_state.gyro, state.imu_gyro)
    assert np.array_equal(low.imu_state.acc, state.imu_acc)
    assert low.stamp == state.t and low.motor_state_parallel == []
    back = robot_state_from_low_state(low, robot=robot)
    assert np.allclose(back.rotation, state.rotation, atol=1e-12)
    assert np.array_equal(back.q, state.q) and np.array_equal(back.base_ang_vel, state.imu_gyro)
    assert np.array_equal(back.base_pos, np.zeros(3)) and np.array_equal(back.base_lin_vel, np.zeros(3))
    with_template = robot_state_from_low_state(low, template=state)
    assert np.array_equal(with_template.base_pos, state.base_pos)
    assert np.array_equal(with_template.base_lin_vel, state.base_lin_vel)


def test_rpy_to_quat_inverts_rotmat_to_rpy():
    rng = np.random.default_rng(1)
    for _ in range(50):
        rpy = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        q = rpy_to_quat(rpy)
        assert abs(np.linalg.norm(q) - 1) < 1e-12 and q[0] >= 0
        assert np.allclose(rotmat_to_rpy(quat_to_rotmat(q)), rpy, atol=1e-9)


def test_array_packing_round_trip():
    rng = np.random.default_rng(2)
    low = low_cmd_from_joint_command(random_command(23, rng), stamp=3.5)
    low.motor_cmd[4].mode, low.motor_cmd[4].weight = 1, 0.25
    assert LowCmd.from_array(low.to_array()) == low
    parallel = LowCmd("PARALLEL", [MotorCmd(q=1.0)], 2.0)
    assert LowCmd.from_array(parallel.to_array()) == parallel

    state = low_state_from_robot_state(Simulator(load_robot("littledog")).state())
    state.motor_state_parallel = [state.motor_state_serial[0]]
    state.motor_state_serial[2].lost, state.motor_state_serial[2].temperature = 3, 41.5
    back = LowState.from_array(state.to_array())
    assert np.array_equal(back.to_array(), state.to_array())
    assert back.motor_state_serial == state.motor_state_serial
    assert back.motor_state_parallel == state.motor_state_parallel
    assert back.stamp == state.stamp and np.array_equal(back.imu_state.rpy, state.imu_state.rpy)


def test_wrong_motor_count_names_expected_and_given():
    t1 = load_robot("t1")
    cmd = random_command(12, np.random.default_rng(3))
    with pytest.raises(UserError, match=r"expected 23, given 12"):
        low_cmd_from_joint_command(cmd, t1)
    with pytest.raises(UserError, match=r"expected 23, given 12"):
        joint_command_from_low_cmd(low_cmd_from_joint_command(cmd), t1)
    state = Simulator(load_robot("littledog")).state()
    with pytest.raises(UserError, match=r"expected 23, given 12"):
        low_state_from_robot_state(state, t1)
    with pytest.raises(UserError, match=r"expected 23, given 12"):
        robot_state_from_low_state(low_state_from_robot_state(state), robot=t1)


def test_bad_packed_arrays_and_types():
    data = low_cmd_from_joint_command(JointCommand.zeros(12)).to_array()
    with pytest.raises(UserError, match=r"has 87 numbers; given 86"):
        LowCmd.from_array(data[:-1])
    state = low_state_from_robot_state(Simulator(load_robot("littledog")).state()).to_array()
    with pytest.raises(UserError, match=r"has 96 numbers; given 97"):
        LowState.from_array(np.append(state, 0.0))
    with pytest.raises(UserError, match="cmd_type"):
        LowCmd("SERIES")
    with pytest.raises(UserError, match="PARALLEL"):
        joint_command_from_low_cmd(LowCmd("PARALLEL", [MotorCmd()]))


def test_pack_low_cmd_is_the_packed_low_cmd():
    """The runner's direct packing (no per-motor objects) gives exactly low_cmd_from_joint_command's
    to_array(), and checks the motor count the same way."""
    from stridelab.sdk.messages import pack_low_cmd
    robot = load_robot("t1", "retracted")
    rng = np.random.default_rng(0)
    n = robot.spec.n_joints
    cmd = JointCommand(*(rng.standard_normal(n) for _ in range(5)))
    for stamp, mode in ((0.0, 0), (12.346, 3)):
        np.testing.assert_array_equal(pack_low_cmd(cmd, robot, stamp=stamp, mode=mode),
                                      low_cmd_from_joint_command(cmd, robot, stamp=stamp, mode=mode).to_array())
    with pytest.raises(UserError, match="expected 23, given 12"):
        pack_low_cmd(JointCommand.zeros(12), robot)


@pytest.mark.parametrize("field", ["q_des", "dq_des", "tau_ff", "kp", "kd"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_joint_command_with_nan_or_inf_anywhere_is_not_finite(field, bad):
    cmd = JointCommand.zeros(4)
    assert cmd.is_finite()
    getattr(cmd, field)[2] = bad
    assert not cmd.is_finite()
