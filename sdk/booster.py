"""The "booster" transport: the deploy interface on the official Booster SDK's own wire.

Two sides, one wire (topics rt/low_state and rt/joint_ctrl, Booster's message types):

- the controller side (`stridelab deploy --transport booster`, BoosterSdkFactory) talks through
  the official SDK, `booster_robotics_sdk_python` (the `booster` extra; imported only here and only
  when this transport is made): LowCmd out through B1LowCmdPublisher, LowState in through
  B1LowStateSubscriber, robot modes through B1LocoClient.ChangeMode (BoosterModes);
- the robot side (`stridelab bridge --transport booster`, BoosterWireFactory) plays the T1 for
  the SDK's clients: it publishes LowState and takes LowCmd as CycloneDDS IDL types laid out as
  Booster's messages (sdk/_booster_types.py) and answers the locomotion service's mode calls
  (LocoService), because the SDK's Python module exposes neither a LowState publisher, nor a LowCmd
  subscriber, nor a service side.

Joint order: the SDK indexes motors in its own order (SDK_JOINT_ORDER, one table per robot, by
spec joint name); every message here is converted between that order and the spec's at the wire, so
the runner and the bridge see the spec's order only.

The parallel ankles (the T1's ankle pitch and roll, SDK indices 15, 16, 21, 22, driven through a
crank linkage) are commanded the way Booster's deploy code does: by torque, with kp = 0,
tau = tau_ff + kp (q* - q) at the newest measured q, clipped to the effort limit, and q* set to the
measured q; kd is kept. Every other joint goes out as the runner made it. MotorCmd.mode is 0 (the
motor's default mode, as Booster's deploy code sends); weight is passed through (1.0).

What the SDK's LowState lacks: a stamp. The controller side stamps each LowState with its
arrival time (time.monotonic) unless its content is bit-for-bit the previous one's, when it keeps the
old stamp: a state stream that hangs on one message then trips the runner's "stale LowState" check
as it does on the other transports (a real IMU never repeats itself exactly).

Fast DDS and Cyclone DDS: the SDK carries Fast DDS 2.13-era code, which fails to parse a Cyclone DDS
participant announcement (Cyclone sends its vendor-specific parameter 0x8007, which that Fast DDS
reads as its own PID_NETWORK_CONFIGURATION_SET and rejects, dropping the whole announcement; fixed
in Fast DDS 2.14). Cyclone hears Fast DDS, Fast DDS never hears Cyclone, and nothing matches. The
robot side therefore runs a DiscoveryRelay: Cyclone also sends its announcement to a local socket,
the relay drops the vendor-specific parameters (those with bit 0x8000, meaningless to another vendor)
and forwards the rest to the Fast DDS discovery ports of the domain on the bridge's interface, every
0.5 s. Everything after discovery (endpoint matching, data) is plain RTPS between the two.
"""
from __future__ import annotations

import json
import re
import socket
import struct
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from stridelab.models import UserError

from .channels import TOPIC_JOINT_CTRL, TOPIC_LOW_STATE, Publisher, Subscriber
from .messages import MODE_CUSTOM, MODE_DAMPING, MODE_PREPARE, MODE_WALKING, MOTOR_FIELDS, LowCmd, LowState

SDK_EXTRA_HINT = ("install the booster extra: pip install -e '.[booster]' (the wheel booster-robotics-sdk-python "
                  "is built for CPython 3.11 on x86_64 Linux)")

# The SDK's motor order (its JointIndex enum), by the spec's joint names: one table per robot.
SDK_JOINT_ORDER: dict[str, tuple[str, ...]] = {
    "t1": ("head_yaw", "head_pitch",
           "L_shoulder_pitch", "L_shoulder_roll", "L_elbow_pitch", "L_elbow_yaw",
           "R_shoulder_pitch", "R_shoulder_roll", "R_elbow_pitch", "R_elbow_yaw",
           "waist_yaw",
           "L_hip_pitch", "L_hip_roll", "L_hip_yaw", "L_knee", "L_ankle_pitch", "L_ankle_roll",
           "R_hip_pitch", "R_hip_roll", "R_hip_yaw", "R_knee", "R_ankle_pitch", "R_ankle_roll"),
}
# Joints behind a parallel linkage (SDK: kCrankUp/kCrankDown), commanded by torque.
PARALLEL_JOINTS: dict[str, tuple[str, ...]] = {
    "t1": ("L_ankle_pitch", "L_ankle_roll", "R_ankle_pitch", "R_ankle_roll"),
}

# The locomotion service's topics and calls (Booster's B1 API)
LOCO_REQUEST_TOPIC, LOCO_RESPONSE_TOPIC = "rt/LocoApiTopicReq", "rt/LocoApiTopicResp"
API_CHANGE_MODE, API_GET_MODE = 2000, 2017
STATUS_OK, STATUS_BAD_REQUEST, STATUS_REFUSED = 0, 400, 501
MODE_WORDS = {MODE_DAMPING: "damping", MODE_PREPARE: "prepare", MODE_WALKING: "walking", MODE_CUSTOM: "custom"}


# --------------------------------------------------------------------------------------------
# joint map


@dataclass(frozen=True)
class JointMap:
    """Between the SDK's motor order and the spec's joint order for one robot."""

    robot: str
    spec_index: np.ndarray      # spec index of each SDK motor: spec_array[spec_index] is in SDK order
    parallel: np.ndarray        # spec indices of the parallel-linkage joints

    @property
    def n(self) -> int:
        return len(self.spec_index)

    def to_sdk(self, spec_rows: np.ndarray) -> np.ndarray:
        return spec_rows[self.spec_index]

    def to_spec(self, sdk_rows: np.ndarray) -> np.ndarray:
        out = np.empty_like(sdk_rows)
        out[self.spec_index] = sdk_rows
        return out


def joint_map(spec) -> JointMap:
    """The JointMap of a robot spec; a UserError for a robot the SDK does not drive here."""
    order = SDK_JOINT_ORDER.get(spec.name)
    if order is None:
        raise UserError(f"the booster transport drives {', '.join(SDK_JOINT_ORDER)} (it maps the SDK's motor "
                        f"order to theirs); {spec.label} has no such map: use the dds or inprocess transport")
    missing = [n for n in order if n not in spec.joint_names]
    if missing or len(order) != spec.n_joints:
        raise UserError(f"{spec.label} does not match the SDK's {spec.name} motor table (joints "
                        f"{', '.join(missing) or 'count'} differ); use the dds or inprocess transport")
    index = np.array([spec.joint_names.index(n) for n in order])
    parallel = np.array([spec.joint_names.index(n) for n in PARALLEL_JOINTS.get(spec.name, ())], dtype=int)
    return JointMap(spec.name, index, parallel)


def parallel_as_torque(rows: np.ndarray, q: np.ndarray | None, joints: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """Packed MotorCmd rows (spec order, messages.py layout) with the parallel-linkage joints turned
    into torque commands at the measured `q`: tau = clip(tau + kp (q* - q)), q* = q, kp = 0."""
    if q is None or not len(joints) or not np.all(np.isfinite(q[joints])):
        return rows
    rows = rows.copy()
    qj = q[joints]
    tau = rows[joints, 3] + rows[joints, 4] * (rows[joints, 1] - qj)
    rows[joints, 3] = np.clip(tau, -effort[joints], effort[joints])
    rows[joints, 1] = qj
    rows[joints, 4] = 0.0
    return rows


# --------------------------------------------------------------------------------------------
# controller side: the official SDK


def import_sdk():
    """The SDK's module; a UserError naming the extra when it cannot be imported."""
    try:
        import booster_robotics_sdk_python as sdk
    except Exception as exc:   # ImportError, or an OSError from its shared library on another platform
        raise UserError(f"the booster transport needs Booster's SDK, which does not import here ({exc}); "
                        f"{SDK_EXTRA_HINT}") from None
    return sdk


_sdk_init: tuple[int, str] | None = None
_parked: list = []     # SDK channels no longer used, kept alive until the process ends
_sdk_lock = threading.Lock()


def _init_sdk(sdk, domain_id: int, interface: str) -> None:
    """ChannelFactory.Init once per process (the SDK's factory is a singleton)."""
    global _sdk_init
    with _sdk_lock:
        if _sdk_init is None:
            sdk.ChannelFactory.Instance().Init(int(domain_id), str(interface))
            _sdk_init = (domain_id, interface)
        elif _sdk_init != (domain_id, interface):
            raise UserError(f"the Booster SDK is already open on domain {_sdk_init[0]}, interface "
                            f"{_sdk_init[1]!r} in this process; given domain {domain_id}, interface {interface!r}")


def _parking_closer(holder: list):
    """A channel's close(): its SDK objects are parked (kept alive, unused), not closed. The SDK's
    own threads have aborted the process (a Python call without the GIL) after a CloseChannel in
    about 1 run in 10; a parked reader only keeps the newest message, a parked writer sends
    nothing more, and both go with the process (leave_process)."""
    def close() -> None:
        if holder:
            _parked.append(tuple(holder))
            holder.clear()
    return close


def leave_process(code: int) -> int:
    """For a process's entry point, once its work is done and written: where this process opened
    Booster's SDK, flush and end it at once with `code`, skipping the interpreter's finalisation,
    in which the SDK's threads and its parked channels would meet an interpreter shutting down
    (the same abort as above). Elsewhere it returns `code` for sys.exit."""
    if _sdk_init is None:
        return code
    import os
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _status_of(exc: Exception) -> int:
    match = re.search(r"code\s*=\s*(-?\d+)", str(exc))
    return int(match.group(1)) if match else -1


MODE_CALL_TRIES = 3
STATUS_NO_ANSWER = 100     # the SDK's RPC timed out


class BoosterModes:
    """Robot-mode calls through the SDK's B1LocoClient, run one at a time on a worker thread so the
    500 Hz loop never waits on a service call. Each call is recorded in `calls` (mode, status: 0 is
    success, seconds it took); `state(key)` is None while a call is pending, else (ok, text)."""

    def __init__(self, sdk, clock=time.monotonic) -> None:
        self._sdk = sdk
        self._client = None
        self._clock = clock
        self._t0 = clock()
        self.calls: list[dict] = []
        self._results: dict[str, tuple[bool, str]] = {}
        self._jobs: list[tuple[str, object]] = []
        self._cond = threading.Condition()
        self._busy = False
        self._thread = threading.Thread(target=self._work, daemon=True, name="booster-modes")
        self._thread.start()

    def _sdk_mode(self, mode: int):
        m = self._sdk.RobotMode
        return {MODE_DAMPING: m.kDamping, MODE_PREPARE: m.kPrepare, MODE_CUSTOM: m.kCustom}[mode]

    def _change(self, mode: int) -> tuple[bool, str]:
        """One mode change; a call the service does not answer (STATUS_NO_ANSWER: the SDK's RPC timed
        out, as a lost packet or a busy robot computer does) is sent again, up to
        MODE_CALL_TRIES times, before it counts as refused."""
        for _ in range(MODE_CALL_TRIES):
            t = self._clock()
            try:
                if self._client is None:
                    self._client = self._sdk.B1LocoClient()
                    self._client.Init()
                result = self._client.ChangeMode(self._sdk_mode(mode))
                status = 0 if result is None else int(result)
            except Exception as exc:   # the SDK raises RuntimeError("API call failed, code = N")
                status = _status_of(exc)
            took = self._clock() - t
            self.calls.append({"mode": MODE_WORDS[mode], "status": status, "t_s": round(t - self._t0, 4),
                               "took_s": round(took, 4)})
            if status != STATUS_NO_ANSWER:
                break
        if status == 0:
            return True, f"robot in {MODE_WORDS[mode]} mode"
        reason = "no answer from the robot's locomotion service" if status == STATUS_NO_ANSWER else f"status {status}"
        return False, f"the robot did not change to {MODE_WORDS[mode]} mode ({reason})"

    def _custom_sequence(self) -> tuple[bool, str]:
        ok, text = self._change(MODE_PREPARE)
        if not ok:
            return ok, text
        return self._change(MODE_CUSTOM)

    def request(self, key: str, modes: tuple[int, ...]) -> None:
        """Queue mode changes (in order, stopping at the first failure) under `key`."""
        def job():
            ok, text = True, ""
            for mode in modes:
                ok, text = self._change(mode)
                if not ok:
                    break
            return ok, text
        with self._cond:
            self._results.pop(key, None)
            self._jobs.append((key, job))
            self._cond.notify_all()

    def state(self, key: str) -> tuple[bool, str] | None:
        with self._cond:
            return self._results.get(key)

    def wait_idle(self, timeout: float) -> bool:
        """Wait (at most `timeout` s) until every queued call is done."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._jobs and not self._busy, timeout)

    def _work(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._jobs)
                key, job = self._jobs.pop(0)
                self._busy = True
            result = job()
            with self._cond:
                self._results[key] = result
                self._busy = False
                self._cond.notify_all()


class BoosterSdkFactory:
    """Publishers and subscribers for the deploy runner on the official SDK (see the module
    docstring); `robot_modes` makes the runner call the SDK's mode changes."""

    transport = "booster"

    def __init__(self, robot, domain_id: int, interface: str) -> None:
        if not (isinstance(domain_id, int) and 0 <= domain_id <= 232):
            raise UserError(f"DDS domain id must be an integer 0..232; given {domain_id!r}")
        self.map = joint_map(robot.spec)
        self.effort = robot.spec.effort.astype(float)
        self.sdk = import_sdk()
        _init_sdk(self.sdk, domain_id, interface)
        self.domain_id, self.interface = domain_id, interface
        self.robot_modes = BoosterModes(self.sdk)
        self._q: np.ndarray | None = None      # newest measured q (spec order), for the parallel joints
        self._last_rows: np.ndarray | None = None
        self._stamp = 0.0
        self.decode_errors = 0

    # LowState in
    def _pack_state(self, msg) -> np.ndarray:
        n = self.map.n
        imu = msg.imu_state
        motors = msg.motor_state_serial
        if len(motors) != n:
            raise ValueError(f"LowState has {len(motors)} serial motors; expected {n}")
        rows = np.array([(m.mode, m.q, m.dq, m.ddq, m.tau_est, m.temperature, m.lost) for m in motors], dtype=float)
        rows = self.map.to_spec(rows)
        head = np.array([*imu.rpy, *imu.gyro, *imu.acc], dtype=float)
        now = time.monotonic()
        if self._last_rows is None or not (np.array_equal(rows, self._last_rows) and np.array_equal(head, self._head)):
            self._stamp = now
        self._last_rows, self._head = rows, head
        self._q = rows[:, 1].copy()
        out = np.empty(12 + MOTOR_FIELDS * n)
        out[0], out[1], out[2] = self._stamp, n, 0
        out[3:12] = head
        out[12:] = rows.reshape(-1)
        return out

    def subscriber(self, topic: str, msg_type: type) -> Subscriber:
        if topic != TOPIC_LOW_STATE or msg_type is not LowState:
            raise UserError(f"the booster transport's controller side subscribes to {TOPIC_LOW_STATE} (LowState) "
                            f"only; given {topic!r}")
        sub = Subscriber(topic, msg_type)
        latest = sub._latest

        def on_state(msg) -> None:   # the SDK's receive thread: convert, keep the newest
            try:
                latest.put(self._pack_state(msg))
            except Exception:
                self.decode_errors += 1
                latest.put(np.full(12, np.nan))   # undecodable: the runner trips on it

        handle = self.sdk.B1LowStateSubscriber(on_state)
        handle.InitChannel()
        holder = [handle, on_state]

        sub._closer = _parking_closer(holder)   # the callback keeps only the newest LowState
        return sub

    # LowCmd out
    def publisher(self, topic: str, msg_type: type) -> Publisher:
        if topic != TOPIC_JOINT_CTRL or msg_type is not LowCmd:
            raise UserError(f"the booster transport's controller side publishes {TOPIC_JOINT_CTRL} (LowCmd) "
                            f"only; given {topic!r}")
        sdk = self.sdk
        handle = sdk.B1LowCmdPublisher()
        handle.InitChannel()
        motors = [sdk.MotorCmd() for _ in range(self.map.n)]
        cmd = sdk.LowCmd()
        holder = [handle]

        def send(data: np.ndarray) -> None:
            n = int(data[2])
            if n != self.map.n:
                raise UserError(f"a LowCmd for {n} motors on a {self.map.robot} with {self.map.n}")
            if int(data[1]) != 0:
                raise UserError("the booster transport sends SERIAL LowCmds (joint space) only")
            rows = data[3:].reshape(n, MOTOR_FIELDS)
            rows = self.map.to_sdk(parallel_as_torque(rows, self._q, self.map.parallel, self.effort)).tolist()
            for m, r in zip(motors, rows):
                m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.weight = 0, r[1], r[2], r[3], r[4], r[5], r[6]
            cmd.cmd_type = sdk.LowCmdType.SERIAL
            cmd.motor_cmd = motors
            holder[0].Write(cmd)

        return Publisher(topic, msg_type, send, lambda: 1 if holder else 0, closer=_parking_closer(holder))

    def close(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# robot side: Booster's wire on CycloneDDS

# XCDR1 little-endian layouts of Booster's structs (sdk/_booster_types.py), for the 500 Hz path:
# cyclonedds' generic Python serializer takes ~1 ms for one LowState, numpy a few microseconds.
# tests/test_sdk_booster.py checks both against cyclonedds' own encoding.
_MOTOR_STATE = np.dtype({"names": ["mode", "q", "dq", "ddq", "tau_est", "temperature", "lost", "reserve"],
                         "formats": ["u1", "<f4", "<f4", "<f4", "<f4", "u1", "<u4", ("<u4", 2)],
                         "offsets": [0, 4, 8, 12, 16, 20, 24, 28], "itemsize": 36})
_MOTOR_CMD = np.dtype({"names": ["mode", "q", "dq", "tau", "kp", "kd", "weight"],
                       "formats": ["u1", "<f4", "<f4", "<f4", "<f4", "<f4", "<f4"],
                       "offsets": [0, 4, 8, 12, 16, 20, 24], "itemsize": 28})
_CDR_LE, _CDR_BE = b"\x00\x01\x00\x00", b"\x00\x00\x00\x00"


def _motor_states(rows: np.ndarray) -> bytes:
    """Packed MotorState rows (mode, q, dq, ddq, tau_est, temperature, lost) as a CDR sequence."""
    arr = np.zeros(len(rows), dtype=_MOTOR_STATE)
    clean = np.nan_to_num(rows, nan=0.0, posinf=0.0, neginf=0.0)
    arr["mode"] = clean[:, 0].astype(np.int64) & 0xFF
    for k, name in ((1, "q"), (2, "dq"), (3, "ddq"), (4, "tau_est")):
        arr[name] = rows[:, k]            # floats keep a NaN (a fault a robot could send)
    arr["temperature"] = np.clip(clean[:, 5], 0, 255)
    arr["lost"] = clean[:, 6].astype(np.int64) & 0xFFFFFFFF
    return struct.pack("<I", len(rows)) + arr.tobytes()


def encode_low_state(imu: np.ndarray, serial: np.ndarray, parallel: np.ndarray) -> bytes:
    """A booster LowState_ in XCDR1 (encapsulation header included): `imu` is rpy, gyro, acc (9
    numbers), `serial` / `parallel` packed MotorState rows in the SDK's motor order."""
    return _CDR_LE + np.asarray(imu, dtype="<f4").tobytes() + _motor_states(parallel) + _motor_states(serial)


def decode_low_cmd(data: bytes) -> tuple[int, np.ndarray]:
    """(cmd_type, rows) of a booster LowCmd_ in XCDR1: rows are (mode, q, dq, tau, kp, kd, weight)
    per motor, in the SDK's order."""
    head = bytes(data[:4])
    if head[:2] == _CDR_LE[:2]:
        end, dtype = "<", _MOTOR_CMD
    elif head[:2] == _CDR_BE[:2]:
        end, dtype = ">", _MOTOR_CMD.newbyteorder(">")
    else:
        raise ValueError(f"LowCmd encapsulation {head[:2].hex()} is not plain CDR")
    cmd_type, n = struct.unpack(end + "II", data[4:12])
    if len(data) < 12 + 28 * n:
        raise ValueError(f"LowCmd of {n} motors needs {12 + 28 * n} bytes; given {len(data)}")
    arr = np.frombuffer(data, dtype=dtype, count=n, offset=12)
    rows = np.empty((n, MOTOR_FIELDS))
    for k, name in enumerate(("mode", "q", "dq", "tau", "kp", "kd", "weight")):
        rows[:, k] = arr[name]
    return int(cmd_type), rows



SPDP_WRITER = b"\x00\x01\x00\xc2"   # entity id of the participant-announcement writer
RTPS_DATA = 0x15
PID_SENTINEL = 0x0001


def strip_vendor_parameters(packet: bytes) -> bytes | None:
    """An RTPS packet whose participant announcement (DATA from the SPDP writer) has its
    vendor-specific parameters (id bit 0x8000) removed; None when it has none or is no such packet."""
    if packet[:4] != b"RTPS" or len(packet) < 20:
        return None
    out, off, changed = bytearray(packet[:20]), 20, False
    while off + 4 <= len(packet):
        sid, flags = packet[off], packet[off + 1]
        e = "<" if flags & 1 else ">"
        length = struct.unpack(e + "H", packet[off + 2:off + 4])[0]
        end = len(packet) if length == 0 else off + 4 + length
        body = packet[off + 4:end]
        if sid == RTPS_DATA and body[8:12] == SPDP_WRITER and len(body) >= 4:
            start = 4 + struct.unpack(e + "H", body[2:4])[0]   # octetsToInlineQos counts from byte 4
            head, encap, params = body[:start], body[start:start + 4], body[start + 4:]
            if len(encap) < 4 or encap[1] not in (2, 3):       # PL_CDR_BE / PL_CDR_LE
                return None
            pe = "<" if encap[1] == 3 else ">"
            kept, p = bytearray(), 0
            while p + 4 <= len(params):
                pid, plen = struct.unpack(pe + "HH", params[p:p + 4])
                if pid == PID_SENTINEL:
                    kept += params[p:p + 4]
                    break
                if pid & 0x8000:
                    changed = True
                else:
                    kept += params[p:p + 4 + plen]
                p += 4 + plen
            body = head + encap + bytes(kept)
            out += bytes([sid, flags]) + struct.pack(e + "H", len(body)) + body
        else:
            out += packet[off:end]
        off = end
    return bytes(out) if changed else None


class DiscoveryRelay:
    """Forwards this process's Cyclone DDS participant announcements, without their vendor-specific
    parameters, to the Fast DDS discovery ports of `domain_id` on `address` (see the module
    docstring). Cyclone sends them to `port` (a discovery peer in its config)."""

    PARTICIPANTS = 12   # Fast DDS participant indices tried on this host (each has its own port)

    def __init__(self, domain_id: int, address: str = "127.0.0.1", period: float = 0.5) -> None:
        self.address, self.period = address, period
        self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._rx.bind((address, 0))
        self._rx.settimeout(0.2)
        self.port = self._rx.getsockname()[1]
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(address))
        base = 7400 + 250 * domain_id          # the RTPS port mapping: PB + DG * domain
        self.targets = [("239.255.0.1", base)] + [(address, base + 10 + 2 * i) for i in range(self.PARTICIPANTS)]
        self.received = self.forwarded = 0
        self._last: bytes | None = None
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._receive, daemon=True, name="booster-relay-rx"),
                         threading.Thread(target=self._repeat, daemon=True, name="booster-relay-tx")]
        for t in self._threads:
            t.start()

    def _send(self, packet: bytes) -> None:
        for target in self.targets:
            try:
                self._tx.sendto(packet, target)
            except OSError:
                pass
        self.forwarded += 1

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                packet, _ = self._rx.recvfrom(65535)
            except (socket.timeout, OSError):
                continue
            self.received += 1
            clean = strip_vendor_parameters(packet)
            if clean is not None:
                self._last = clean
                self._send(clean)

    def _repeat(self) -> None:
        while not self._stop.wait(self.period):
            if self._last is not None:
                self._send(self._last)

    def close(self) -> None:
        self._stop.set()
        for sock in (self._rx, self._tx):
            sock.close()


def booster_dds_config(interface: str, relay_port: int) -> str:
    """CycloneDDS XML for the robot side: one interface, discovery by unicast to the host's Fast DDS
    ports (the SDK's side also finds it by multicast), plus the relay's socket as a peer."""
    from .channels import dds_config
    xml = dds_config(interface)
    peer = f'<Peer address="{_interface_address(interface)}:{relay_port}"/>'
    if "<Peers>" in xml:
        return xml.replace("</Peers>", f"{peer}</Peers>")
    return xml.replace("</General>", f"</General><Discovery><Peers>{peer}</Peers></Discovery>", 1)


def _interface_address(interface: str) -> str:
    """The IPv4 address of an interface name or address ("lo" -> 127.0.0.1)."""
    try:
        socket.inet_aton(interface)
        return interface
    except OSError:
        pass
    if interface in ("lo", "lo0"):
        return "127.0.0.1"
    import fcntl
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", interface[:15].encode()))  # SIOCGIFADDR
        return socket.inet_ntoa(packed[20:24])
    except OSError:
        raise UserError(f"network interface {interface!r} has no IPv4 address here; name one this machine has "
                        "(see `ip addr`), e.g. 'lo'") from None
    finally:
        s.close()


class LocoService:
    """The robot's locomotion service, as far as a deploy program uses it: ChangeMode (damping,
    prepare, custom; walking is refused: the bridge has no walking controller of its own) and
    GetMode, answered on Booster's RPC topics. `mode` is the robot mode now; `changes` lists
    (seconds since start, mode word)."""

    def __init__(self, dds, participant, start_mode: int = MODE_PREPARE) -> None:
        from ._booster_types import RpcReqMsg_, RpcRespMsg_
        self._resp_type = RpcRespMsg_
        self.mode = start_mode
        self._t0 = time.monotonic()
        self.changes: list[tuple[float, str]] = [(0.0, MODE_WORDS[start_mode])]
        self.requests = 0
        best_effort = dds.Qos(dds.Policy.Reliability.BestEffort, dds.Policy.History.KeepLast(64))
        reliable = dds.Qos(dds.Policy.Reliability.Reliable(dds.duration(milliseconds=100)),
                           dds.Policy.History.KeepLast(64), dds.Policy.DataRepresentation(use_cdrv0_representation=True))
        self._reader = dds.DataReader(participant, dds.Topic(participant, LOCO_REQUEST_TOPIC, RpcReqMsg_), best_effort)
        self._writer = dds.DataWriter(participant, dds.Topic(participant, LOCO_RESPONSE_TOPIC, RpcRespMsg_), reliable)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True, name="booster-loco")
        self._thread.start()

    def handle(self, header: str, body: str) -> tuple[int, str, bool]:
        """(status, response body, whether to answer) for one request."""
        try:
            head = json.loads(header or "{}")
            api = int(head.get("api_id", -1))
            expect = bool(head.get("expect_response", True))
        except (ValueError, TypeError, AttributeError):
            return STATUS_BAD_REQUEST, "", True
        if api == API_GET_MODE:
            return STATUS_OK, json.dumps({"mode": self.mode}), expect
        if api != API_CHANGE_MODE:
            return STATUS_REFUSED, "", expect
        try:
            mode = int(json.loads(body or "{}")["mode"])
        except (ValueError, TypeError, KeyError):
            return STATUS_BAD_REQUEST, "", expect
        if mode not in (MODE_DAMPING, MODE_PREPARE, MODE_CUSTOM):
            return STATUS_REFUSED, "", expect
        if mode != self.mode:
            self.mode = mode
            self.changes.append((round(time.monotonic() - self._t0, 4), MODE_WORDS[mode]))
        return STATUS_OK, "", expect

    def _serve(self) -> None:
        while not self._stop.is_set():
            for req in self._reader.take(N=16):
                if not hasattr(req, "header"):
                    continue
                self.requests += 1
                status, body, answer = self.handle(req.header, req.body)
                if answer:
                    self._writer.write(self._resp_type(req.uuid, json.dumps({"status": status}), body))
            self._stop.wait(0.02)      # mode calls are rare: 20 ms of latency costs nothing

    def close(self) -> None:
        self._stop.set()


class _CycloneModule:
    """The cyclonedds pieces the robot side uses, imported on first use."""

    def __init__(self) -> None:
        try:
            from cyclonedds.core import Listener, Policy, Qos
            from cyclonedds.domain import Domain, DomainParticipant
            from cyclonedds.pub import DataWriter
            from cyclonedds.sub import DataReader
            from cyclonedds.topic import Topic
            from cyclonedds.util import duration
        except ImportError as exc:
            raise UserError(f"the booster transport's robot side (the bridge) needs the cyclonedds package ({exc}); "
                            "install the dds extra: pip install -e '.[dds]'") from None
        self.Listener, self.Policy, self.Qos, self.duration = Listener, Policy, Qos, duration
        self.Domain, self.DomainParticipant, self.Topic = Domain, DomainParticipant, Topic
        self.DataWriter, self.DataReader = DataWriter, DataReader


class BoosterWireFactory:
    """Publishers and subscribers for the bridge on Booster's wire (see the module docstring):
    LowState out, LowCmd in, in Booster's types and motor order; `robot_modes` is the locomotion
    service that the bridge obeys (LowCmds drive the robot in custom mode only)."""

    transport = "booster"

    def __init__(self, robot, domain_id: int, interface: str, start_mode: int = MODE_PREPARE) -> None:
        if not (isinstance(domain_id, int) and 0 <= domain_id <= 232):
            raise UserError(f"DDS domain id must be an integer 0..232; given {domain_id!r}")
        self.map = joint_map(robot.spec)
        dds = self.dds = _CycloneModule()
        from . import _booster_types as types
        self.types = types
        self.relay = DiscoveryRelay(domain_id, _interface_address(interface))
        try:
            self._domain = dds.Domain(domain_id, booster_dds_config(interface, self.relay.port))
            self.participant = dds.DomainParticipant(domain_id)
        except Exception as exc:
            self.relay.close()
            raise UserError(f"could not open DDS domain {domain_id} on interface {interface!r} ({exc}); "
                            "name an interface this machine has (see `ip link`), e.g. 'lo'") from None
        self.domain_id, self.interface = domain_id, interface
        self._qos = dds.Qos(dds.Policy.Reliability.BestEffort, dds.Policy.History.KeepLast(1),
                            dds.Policy.DataRepresentation(use_cdrv0_representation=True))
        self.robot_modes = LocoService(dds, self.participant, start_mode)
        self.rejected = 0

    def publisher(self, topic: str, msg_type: type) -> Publisher:
        if topic != TOPIC_LOW_STATE or msg_type is not LowState:
            raise UserError(f"the booster transport's robot side publishes {TOPIC_LOW_STATE} (LowState) only; "
                            f"given {topic!r}")
        t, dds = self.types, self.dds
        writer = dds.DataWriter(self.participant, dds.Topic(self.participant, topic, t.LowState_), self._qos)
        holder = [writer]
        del writer
        from cyclonedds._clayer import ddspy_write

        def send(data: np.ndarray) -> None:
            ns = int(data[1])
            if ns != self.map.n:
                raise UserError(f"a LowState for {ns} motors on a {self.map.robot} with {self.map.n}")
            rows = self.map.to_sdk(data[12:12 + MOTOR_FIELDS * ns].reshape(ns, MOTOR_FIELDS))
            # the simulator's ankles are serial joints: the parallel (crank) motors repeat their states
            ret = ddspy_write(holder[0]._ref, encode_low_state(data[3:12], rows, rows))
            if ret < 0:
                raise UserError(f"writing a LowState failed (DDS return code {ret})")

        matched = lambda: holder[0].get_publication_matched_status().current_count if holder else 0  # noqa: E731
        return Publisher(topic, msg_type, send, matched, closer=holder.clear)

    def subscriber(self, topic: str, msg_type: type) -> Subscriber:
        if topic != TOPIC_JOINT_CTRL or msg_type is not LowCmd:
            raise UserError(f"the booster transport's robot side subscribes to {TOPIC_JOINT_CTRL} (LowCmd) only; "
                            f"given {topic!r}")
        t, dds = self.types, self.dds
        sub = Subscriber(topic, msg_type)
        latest = sub._latest
        n = self.map.n

        from cyclonedds._clayer import ddspy_take
        from cyclonedds.core import InstanceState, SampleState, ViewState
        mask = SampleState.Any | ViewState.Any | InstanceState.Any

        def on_data_available(reader) -> None:
            # a DDS receive thread: decode what is there, keep the newest
            if reader is None:
                return
            taken = ddspy_take(reader._ref, mask, 64)
            if isinstance(taken, int):
                return
            for data, info in taken:
                if not info.valid_data:
                    continue
                try:
                    cmd_type, rows = decode_low_cmd(data)
                except (ValueError, struct.error):
                    cmd_type, rows = -1, None
                if rows is None or len(rows) != n:
                    self.rejected += 1
                    latest.put(np.array([time.monotonic(), 0.0, 0.0]))  # no motors: the bridge refuses it, damps
                    continue
                out = np.empty(3 + MOTOR_FIELDS * n)
                out[0] = time.monotonic()
                out[1] = 0 if cmd_type == t.BOOSTER_SERIAL else 1
                out[2] = n
                out[3:] = self.map.to_spec(rows).reshape(-1)
                latest.put(out)

        listener = dds.Listener(on_data_available=on_data_available)
        reader = dds.DataReader(self.participant, dds.Topic(self.participant, topic, t.LowCmd_),
                                dds.Qos(dds.Policy.Reliability.BestEffort, dds.Policy.History.KeepLast(1)), listener)
        holder = [reader, listener]
        sub._closer = holder.clear
        sub._dds_entities = holder
        return sub

    def close(self) -> None:
        self.robot_modes.close()
        self.relay.close()


def make_booster_factory(robot, side: str, domain_id: int, interface: str):
    """The booster transport for `robot`: side "controller" (the deploy runner, on the official SDK)
    or "robot" (the bridge, on Booster's wire through CycloneDDS)."""
    if robot is None:
        raise UserError("the booster transport needs the robot (its motor order is mapped at the wire)")
    if side == "controller":
        return BoosterSdkFactory(robot, domain_id, interface)
    if side == "robot":
        return BoosterWireFactory(robot, domain_id, interface)
    raise UserError(f"booster transport side must be 'controller' or 'robot'; given {side!r}")
