"""The booster transport: the official Booster SDK on the controller side, Booster's wire (CycloneDDS
types laid out as Booster's, a discovery relay, the locomotion service) on the bridge side.

Pure tests (the joint map, the parallel-ankle torque commands, the discovery relay's packet edit, the
message when the SDK is missing) run everywhere. The wire tests run real processes on loopback on a
random domain and need the SDK wheel (CPython 3.11, x86_64 Linux) and cyclonedds; elsewhere they are
skipped with the reason.
"""
import json
import random
import struct
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from stridelab.models import UserError, load_robot
from stridelab.sdk.booster import (SDK_JOINT_ORDER, joint_map, parallel_as_torque, strip_vendor_parameters)
from stridelab.sdk.messages import MOTOR_FIELDS, LowCmd, LowState


def _sdk_reason():
    try:
        import booster_robotics_sdk_python  # noqa: F401
    except Exception as exc:
        return f"the Booster SDK wheel does not import here ({exc}); it is built for CPython 3.11 on x86_64 Linux"
    try:
        import cyclonedds  # noqa: F401
    except Exception as exc:
        return f"cyclonedds does not import here ({exc})"
    return None


SDK_MISSING = _sdk_reason()
needs_sdk = pytest.mark.skipif(SDK_MISSING is not None, reason=SDK_MISSING or "")


def domain():
    return random.randint(60, 200)


# --------------------------------------------------------------------------------------------
# pure


def test_t1_joint_map_follows_the_sdk_motor_table():
    spec = load_robot("t1", "retracted").spec
    jm = joint_map(spec)
    assert [spec.joint_names[i] for i in jm.spec_index] == list(SDK_JOINT_ORDER["t1"])
    # SDK indices 15, 16, 21, 22 are the crank (parallel) motors: the ankles
    assert [SDK_JOINT_ORDER["t1"][i] for i in (15, 16, 21, 22)] == [spec.joint_names[j] for j in jm.parallel]
    rows = np.arange(23 * 7, dtype=float).reshape(23, 7)
    assert np.array_equal(jm.to_spec(jm.to_sdk(rows)), rows)


def test_a_robot_without_an_sdk_table_is_refused():
    with pytest.raises(UserError, match="dds or inprocess transport"):
        joint_map(load_robot("littledog").spec)


def test_parallel_joints_go_out_as_torque_at_the_measured_position():
    rows = np.zeros((4, MOTOR_FIELDS))
    rows[:, 1] = [0.5, 0.1, -0.2, 0.3]      # q*
    rows[:, 3] = [1.0, 0.0, 0.0, 0.0]       # tau_ff
    rows[:, 4] = [10.0, 20.0, 200.0, 30.0]  # kp
    rows[:, 5] = 2.0                        # kd
    q = np.array([0.4, 0.0, 0.0, 0.3])
    effort = np.array([50.0, 50.0, 15.0, 50.0])
    out = parallel_as_torque(rows, q, np.array([0, 2]), effort)
    assert out[0, 3] == pytest.approx(1.0 + 10.0 * 0.1) and out[0, 1] == 0.4 and out[0, 4] == 0.0
    assert out[2, 3] == -15.0                       # 200 * -0.2 = -40, clipped to the effort limit
    assert np.all(out[:, 5] == 2.0)                 # kd kept
    assert np.array_equal(out[[1, 3]], rows[[1, 3]])  # other joints untouched
    assert np.array_equal(parallel_as_torque(rows, None, np.array([0]), effort), rows)


def _spdp_packet(params):
    body = struct.pack("<HH", 0, 16) + b"\x00\x01\x00\xc7" + b"\x00\x01\x00\xc2" + struct.pack("<iI", 0, 1)
    pl = b"".join(struct.pack("<HH", pid, len(v)) + v for pid, v in params) + struct.pack("<HH", 1, 0)
    body += b"\x00\x03\x00\x00" + pl
    sub = bytes([0x15, 0x05]) + struct.pack("<H", len(body)) + body
    info_ts = bytes([0x09, 0x01]) + struct.pack("<H", 8) + b"\x00" * 8
    return b"RTPS\x02\x05\x01\x10" + b"\x01" * 12 + info_ts + sub


def test_discovery_relay_drops_only_vendor_parameters():
    params = [(0x15, b"\x02\x05\x00\x00"), (0x8007, b"\x00" * 48), (0x50, b"\x07" * 16), (0x8019, b"\x00\x00\x20\x00")]
    packet = _spdp_packet(params)
    clean = strip_vendor_parameters(packet)
    assert clean is not None and len(clean) == len(packet) - (4 + 48) - (4 + 4)
    assert b"\x07" * 16 in clean and b"\x00" * 48 not in clean
    sub = clean[20 + 12:]
    assert sub[0] == 0x15 and struct.unpack("<H", sub[2:4])[0] == len(sub) - 4
    assert strip_vendor_parameters(_spdp_packet(params[:1])) is None     # nothing to drop
    assert strip_vendor_parameters(b"not rtps") is None


def test_without_the_sdk_the_transport_names_the_extra_and_deploy_exits_2(tmp_path):
    code = textwrap.dedent("""
        import sys
        sys.modules["booster_robotics_sdk_python"] = None   # as if the wheel were not installed
        from stridelab.sdk.deploy import main
        sys.exit(main(["--config", "t1_retracted", "--transport", "booster", "--seconds", "1"]))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install -e '.[booster]'" in lines[0] and "Traceback" not in out.stderr


def test_the_fast_codecs_match_cyclonedds_own_encoding():
    pytest.importorskip("cyclonedds")
    from stridelab.sdk import _booster_types as t
    from stridelab.sdk.booster import decode_low_cmd, encode_low_state
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(23, MOTOR_FIELDS))
    rows[:, 0], rows[:, 5], rows[:, 6] = np.arange(23) % 5, 20 + np.arange(23), 7 * np.arange(23)
    f = lambda v: float(np.float32(v))  # noqa: E731
    motors = [t.MotorState_(int(r[0]), f(r[1]), f(r[2]), f(r[3]), f(r[4]), int(r[5]), int(r[6]), [0, 0]) for r in rows]
    par = motors[::-1]
    imu = rng.normal(size=9)
    ref = t.LowState_(t.ImuState_([f(v) for v in imu[:3]], [f(v) for v in imu[3:6]], [f(v) for v in imu[6:]]),
                      par, motors).serialize(use_version_2=False)
    assert encode_low_state(imu, rows, rows[::-1]) == ref
    cmds = [t.MotorCmd_(i % 9, *(f(v) for v in rng.normal(size=6))) for i in range(23)]
    cmd_type, got = decode_low_cmd(t.LowCmd_(t.BOOSTER_SERIAL, cmds).serialize(use_version_2=False))
    assert cmd_type == t.BOOSTER_SERIAL
    assert got.tolist() == [[m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.weight] for m in cmds]


# --------------------------------------------------------------------------------------------
# over the wire, real processes


SDK_LOW_CMD = """
import sys, time
import booster_robotics_sdk_python as br
br.ChannelFactory.Instance().Init(int(sys.argv[1]), "lo")
pub = br.B1LowCmdPublisher(); pub.InitChannel()
cmd = br.LowCmd(); cmd.cmd_type = br.LowCmdType.SERIAL
motors = []
for i in range(23):
    m = br.MotorCmd()
    m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.weight = i % 7, 0.05 * i - 0.4, 0.5 - 0.03 * i, -1.25 + 0.1 * i, 3.0 * i, 0.25 * i, 0.125 * (i % 5)
    motors.append(m)
cmd.motor_cmd = motors
t0 = time.time()
while time.time() - t0 < float(sys.argv[2]):
    pub.Write(cmd)
    time.sleep(0.005)
"""

SDK_LOW_STATE = """
import json, sys, time
import booster_robotics_sdk_python as br
br.ChannelFactory.Instance().Init(int(sys.argv[1]), "lo")
got = []
def on_state(m):
    mot = lambda x: [x.mode, x.q, x.dq, x.ddq, x.tau_est, x.temperature, x.lost]
    got.append({"rpy": list(m.imu_state.rpy), "gyro": list(m.imu_state.gyro), "acc": list(m.imu_state.acc),
                "serial": [mot(x) for x in m.motor_state_serial], "parallel": [mot(x) for x in m.motor_state_parallel]})
sub = br.B1LowStateSubscriber(on_state); sub.InitChannel()
t0 = time.time()
while time.time() - t0 < float(sys.argv[2]) and len(got) < 20:
    time.sleep(0.01)
print(json.dumps({"count": len(got), "last": got[-1] if got else None}))
"""


def _f32(x):
    return np.asarray(x, dtype=np.float32).astype(float)


@needs_sdk
def test_a_low_cmd_from_the_sdk_class_arrives_in_the_bridge_intact():
    from stridelab.sdk.booster import BoosterWireFactory
    d = domain()
    robot = load_robot("t1", "retracted")
    factory = BoosterWireFactory(robot, d, "lo")
    sub = factory.subscriber("rt/joint_ctrl", LowCmd)
    child = subprocess.Popen([sys.executable, "-c", SDK_LOW_CMD, str(d), "15"], stderr=subprocess.PIPE)
    try:
        assert sub.wait_for_message(12.0, min_count=3), "no LowCmd from the SDK's publisher reached the bridge side"
        low = sub.read_latest()
    finally:
        child.kill()
        child.wait()
        sub.close()
        factory.close()
    assert low.cmd_type == "SERIAL" and len(low.motor_cmd) == 23
    jm = joint_map(robot.spec)
    for sdk_i in range(23):
        i = sdk_i
        m = low.motor_cmd[jm.spec_index[sdk_i]]
        expect = _f32([0.05 * i - 0.4, 0.5 - 0.03 * i, -1.25 + 0.1 * i, 3.0 * i, 0.25 * i, 0.125 * (i % 5)])
        assert m.mode == i % 7
        assert [m.q, m.dq, m.tau, m.kp, m.kd, m.weight] == expect.tolist()


@needs_sdk
def test_a_low_state_from_the_bridge_arrives_in_the_sdk_subscriber_intact():
    from stridelab.sdk.booster import BoosterWireFactory
    d = domain()
    robot = load_robot("t1", "retracted")
    factory = BoosterWireFactory(robot, d, "lo")
    pub = factory.publisher("rt/low_state", LowState)
    n = 23
    rows = np.zeros((n, MOTOR_FIELDS))
    rows[:, 0] = np.arange(n) % 3
    rows[:, 1] = np.linspace(-1.0, 1.0, n)
    rows[:, 2] = np.linspace(2.0, -2.0, n)
    rows[:, 3] = 0.75
    rows[:, 4] = np.linspace(-5.0, 5.0, n)
    rows[:, 5] = 30 + np.arange(n)
    rows[:, 6] = np.arange(n) * 2
    head = [0.0, n, 0, 0.1, -0.2, 0.3, 1.5, -2.5, 3.5, 0.25, -0.5, 9.75]
    packed = np.concatenate([head, rows.reshape(-1)])
    child = subprocess.Popen([sys.executable, "-c", SDK_LOW_STATE, str(d), "12"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 14
        while child.poll() is None and time.monotonic() < deadline:
            pub.write_packed(packed)
            time.sleep(0.005)
        out, err = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
        pub.close()
        factory.close()
    got = json.loads(out.strip().splitlines()[-1])
    assert got["count"] > 0, f"no LowState reached the SDK's subscriber: {err[-400:]}"
    last = got["last"]
    assert last["rpy"] == _f32(head[3:6]).tolist() and last["gyro"] == _f32(head[6:9]).tolist()
    assert last["acc"] == _f32(head[9:12]).tolist()
    jm = joint_map(robot.spec)
    sdk_rows = rows[jm.spec_index]
    expect = [[int(r[0]), *_f32(r[1:5]).tolist(), int(r[5]), int(r[6])] for r in sdk_rows]
    assert last["serial"] == expect
    assert last["parallel"] == expect          # the simulator's ankles are serial: the crank motors repeat them


def _run_pair(tmp_path, config, seconds, bridge_seconds):
    d = domain()
    truth = tmp_path / "truth.json"
    summary = tmp_path / "deploy.json"
    bridge = subprocess.Popen([sys.executable, "-m", "stridelab.sdk.bridge", "--robot", "t1", "--variant", "retracted",
                               "--transport", "booster", "--domain", str(d), "--seconds", str(bridge_seconds),
                               "--json", str(truth)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(1.0)
        dep = subprocess.run([sys.executable, "-m", "stridelab.sdk.deploy", "--config", str(config), "--transport",
                              "booster", "--domain", str(d), "--seconds", str(seconds), "--json", str(summary)],
                             capture_output=True, text=True, timeout=seconds + 120)
        out, err = bridge.communicate(timeout=bridge_seconds * 3 + 60)
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait()
    assert bridge.returncode == 0, err[-800:]
    return dep, json.loads(summary.read_text()), json.loads(truth.read_text()), out


def _stand_config(tmp_path):
    import yaml

    from stridelab.sdk.deploy import CONFIG_DIR
    raw = yaml.safe_load((CONFIG_DIR / "t1_retracted.yaml").read_text())
    raw["controller"] = {"name": "stand", "control_dt": raw["common"]["dt"]}
    raw.pop("command", None)
    path = tmp_path / "t1_stand.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@needs_sdk
def test_t1_stands_through_deploy_and_bridge_on_the_booster_wire(tmp_path):
    dep, summary, truth, bridge_out = _run_pair(tmp_path, _stand_config(tmp_path), 5, 9)
    assert dep.returncode == 0, dep.stderr[-800:]
    assert summary["safety_trips"] == [] and summary["transport"] == "booster"
    calls = summary["robot_mode_calls"]
    # a call the bridge's service leaves unanswered (status 100: its RPC server is still being
    # discovered) is tried again (BoosterModes), up to MODE_CALL_TRIES times; every mode is answered
    from stridelab.sdk.booster import MODE_CALL_TRIES, STATUS_NO_ANSWER
    answered = [c for c in calls if c["status"] != STATUS_NO_ANSWER]
    assert [c["mode"] for c in answered] == ["prepare", "custom", "damping"] and all(c["status"] == 0 for c in answered)
    assert len(calls) - len(answered) <= MODE_CALL_TRIES - 1
    run = truth["bridge_run"]
    assert [m for _, m in run["robot_modes"]] == ["prepare", "custom", "damping"]
    assert truth["custom_window_s"] is not None and truth["seconds"] > 1.0
    assert truth["fell"] is False


@needs_sdk
@pytest.mark.slow
def test_t1_walks_through_deploy_and_bridge_on_the_booster_wire(tmp_path):
    from stridelab.sdk.deploy import CONFIG_DIR
    dep, summary, truth, _ = _run_pair(tmp_path, CONFIG_DIR / "t1_retracted.yaml", 8, 12)
    run = truth["bridge_run"]
    if run["slipped_s"] > 0.25 * run["sim_s"]:
        # the bridge could not keep its physics on the wall clock (a busy machine): the runner then
        # sees LowStates late and a walk measures the machine, not the transport
        pytest.skip(f"the bridge slipped {run['slipped_s']} s behind the wall clock in {run['sim_s']} s")
    assert summary["safety_trips"] == [], summary["safety_trips"]
    assert dep.returncode == 0, dep.stderr[-800:]
    assert truth["fell"] is False
    # 8 s from the first LowState: prepare 2 s, re-centring and settling ~1.7 s, then the first
    # steps (a stand moves the base by millimetres)
    assert truth["distance_m"] > 0.05, truth
    assert summary["robot_mode_calls"][-1]["mode"] == "damping"
