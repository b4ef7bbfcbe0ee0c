"""Publish / subscribe over both transports: in-process always, CycloneDDS on loopback when installed."""
import random
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from stridelab.models import JointCommand, UserError
from stridelab.sdk import (LowCmd, LowState, MotorState, TOPIC_LOW_STATE, joint_command_from_low_cmd,
                           low_cmd_from_joint_command, make_channel_factory)

DDS_DOMAIN = random.randint(20, 200)  # a private domain per test run: parallel runs do not collide


def unique_topic(base: str) -> str:
    return f"{base}_{random.getrandbits(40):010x}"


@pytest.fixture(params=["inprocess", "dds"])
def factory(request):
    if request.param == "dds":
        pytest.importorskip("cyclonedds")
        return make_channel_factory("dds", domain_id=DDS_DOMAIN)
    return make_channel_factory("inprocess")


def low_state(i: float, n: int = 23) -> LowState:
    return LowState(motor_state_serial=[MotorState(q=float(i) + k) for k in range(n)], stamp=float(i))


def test_latest_message_wins(factory):
    topic = unique_topic(TOPIC_LOW_STATE)
    sub = factory.subscriber(topic, LowState)
    pub = factory.publisher(topic, LowState)
    assert pub.wait_for_subscribers(1, timeout=5.0)
    assert sub.read_latest() is None and sub.age() == float("inf")
    for i in range(5):
        pub.write(low_state(i))
        time.sleep(0.002)
    assert sub.wait_for_message(timeout=5.0, min_count=5)
    latest = sub.read_latest()
    assert latest.stamp == 4.0 and latest.motor_state_serial[3].q == 7.0
    assert sub.read_latest().stamp == 4.0  # reading does not consume
    sub.close()
    pub.close()


def test_age_grows_when_nothing_is_published(factory):
    topic = unique_topic(TOPIC_LOW_STATE)
    sub = factory.subscriber(topic, LowState)
    pub = factory.publisher(topic, LowState)
    assert pub.wait_for_subscribers(1, timeout=5.0)
    pub.write(low_state(1))
    assert sub.wait_for_message(timeout=5.0)
    first = sub.age()
    assert 0.0 <= first < 0.5
    time.sleep(0.06)
    later = sub.age()
    assert later >= first + 0.05
    pub.write(low_state(2))
    assert sub.wait_for_message(timeout=5.0, min_count=2)
    assert sub.age() < later


def test_23_motor_low_cmd_crosses_unchanged(factory):
    topic = unique_topic("rt/joint_ctrl")
    rng = np.random.default_rng(4)
    cmd = JointCommand(rng.normal(size=23), rng.normal(size=23), rng.normal(size=23), rng.uniform(0, 300, 23),
                       rng.uniform(0, 8, 23))
    low = low_cmd_from_joint_command(cmd, stamp=12.5)
    low.motor_cmd[0].mode, low.motor_cmd[22].weight = 1, 0.5
    sub = factory.subscriber(topic, LowCmd)
    pub = factory.publisher(topic, LowCmd)
    assert pub.wait_for_subscribers(1, timeout=5.0)
    pub.write(low)
    assert sub.wait_for_message(timeout=5.0)
    got = sub.read_latest()
    assert got == low and got is not low
    back = joint_command_from_low_cmd(got)
    assert all(np.array_equal(getattr(back, k), getattr(cmd, k)) for k in ("q_des", "dq_des", "tau_ff", "kp", "kd"))


def test_wrong_message_type_is_refused(factory):
    topic = unique_topic("rt/joint_ctrl")
    pub = factory.publisher(topic, LowCmd)
    with pytest.raises(UserError, match="carries LowCmd; given LowState"):
        pub.write(low_state(0))


def test_unknown_transport_names_the_choices():
    with pytest.raises(UserError, match="inprocess, dds"):
        make_channel_factory("zenoh")


CHILD = textwrap.dedent("""
    import sys, time
    from stridelab.sdk import LowState, MotorState, make_channel_factory
    domain, topic = int(sys.argv[1]), sys.argv[2]
    pub = make_channel_factory("dds", domain_id=domain).publisher(topic, LowState)
    if not pub.wait_for_subscribers(1, timeout=8.0):
        sys.exit(3)
    time.sleep(0.05)
    t0 = time.monotonic()
    for i in range(200):
        pub.write(LowState(motor_state_serial=[MotorState(q=float(i))] * 23, stamp=float(i)))
        time.sleep(max(0.0, t0 + (i + 1) * 0.002 - time.monotonic()))  # ~500 Hz
    time.sleep(0.3)
""")


def test_two_processes_over_dds_loopback():
    pytest.importorskip("cyclonedds")
    domain = random.randint(20, 200)
    topic = unique_topic(TOPIC_LOW_STATE)
    sub = make_channel_factory("dds", domain_id=domain).subscriber(topic, LowState)
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(domain), topic],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        sub.wait_for_message(timeout=15.0, min_count=200)
        # the burst takes ~0.4 s once matched; after a shortfall, wait for the child to finish sending
        if sub.count < 200:
            try:
                child.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                pass
        received = sub.count
        assert received >= 190, f"received {received} of 200 LowState messages (child rc {child.poll()})"
        assert sub.read_latest().stamp == 199.0 or received < 200
        assert len(sub.read_latest().motor_state_serial) == 23
    finally:
        if child.poll() is None:
            child.terminate()
        try:
            child.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait(timeout=5.0)
        sub.close()


def test_without_cyclonedds_the_sdk_imports_and_dds_names_the_extra():
    code = textwrap.dedent("""
        import sys
        sys.modules["cyclonedds"] = None  # as if the package were not installed
        from stridelab.models import UserError
        from stridelab.sdk import LowState, make_channel_factory
        f = make_channel_factory("inprocess")
        sub = f.subscriber("rt/low_state_nodds", LowState)
        f.publisher("rt/low_state_nodds", LowState).write(LowState(stamp=1.0))
        assert sub.read_latest().stamp == 1.0
        try:
            make_channel_factory("dds")
        except UserError as exc:
            print(exc)
        else:
            sys.exit(5)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "install the dds extra: pip install -e '.[dds]'" in out.stdout
