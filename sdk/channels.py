"""Publish / subscribe channels for the deploy messages, over two transports picked by name.

    factory = make_channel_factory("inprocess")           # or "dds" (CycloneDDS, domain 1, loopback)
    pub = factory.publisher(TOPIC_LOW_STATE, LowState)
    sub = factory.subscriber(TOPIC_LOW_STATE, LowState)
    pub.write(low_state)
    sub.read_latest()   # newest message, or None before the first one
    sub.age()           # seconds since the newest message arrived (inf before the first one)

Subscribers keep only the newest message ("latest wins", as a 500 Hz control loop wants) and count
every message they receive (`sub.count`).

Transports
- "inprocess": topics live in a dict of this process; no dependencies. Messages cross as packed
  arrays (copies), exactly as they do over DDS, so a reader never shares memory with the writer.
- "booster": the official Booster SDK's wire (sdk/booster.py): the deploy runner talks through the
  SDK itself (the `booster` extra), the bridge through CycloneDDS types laid out as Booster's.
- "dds": CycloneDDS through the `cyclonedds` package (the `dds` extra), imported only when this
  transport is made. Each message travels as an IDL struct holding its packed float64 array
  (messages.py documents the layouts); QoS best effort, keep last 1 (the SDKs' choice for
  low-level state and commands). The default domain is 1, never the robot's domain 0 unless asked,
  and the participant is bound to one network interface (default the loopback "lo", discovery by
  unicast to 127.0.0.1), so a simulation never reaches a robot or sends traffic off the machine.

Arrival times are taken on the receiving side with time.monotonic(); the stamp inside a message is
the sender's and is left to the caller (staleness checks compare both).
"""
from __future__ import annotations

import ipaddress
import threading
import time
from typing import Any, Callable

import numpy as np

from stridelab.models import UserError

from .messages import LowCmd, LowState

TOPIC_LOW_STATE = "rt/low_state"   # LowState, robot -> controller
TOPIC_JOINT_CTRL = "rt/joint_ctrl"  # LowCmd, controller -> robot
TRANSPORTS = ("inprocess", "dds", "booster")
DEFAULT_DOMAIN_ID = 1
MESSAGE_TYPES = {"LowState": LowState, "LowCmd": LowCmd}


def _check_msg_type(msg_type) -> type:
    if not (isinstance(msg_type, type) and hasattr(msg_type, "to_array") and hasattr(msg_type, "from_array")):
        raise UserError(f"channel message type must be one of {', '.join(MESSAGE_TYPES)} "
                        f"(a class with to_array/from_array); given {msg_type!r}")
    return msg_type


class _Latest:
    """Newest packed message, its arrival time and a count; shared by both transports' subscribers."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._data: np.ndarray | None = None
        self._arrived = -np.inf
        self.count = 0

    def put(self, data: np.ndarray) -> None:
        now = time.monotonic()
        with self._cond:
            self._data, self._arrived = data, now
            self.count += 1
            self._cond.notify_all()

    def wait_newer(self, seen: int, timeout: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self.count > seen, timeout)

    def get(self) -> tuple[np.ndarray | None, float]:
        with self._lock:
            return self._data, self._arrived



def _wait_until(done, timeout: float, poll: float) -> bool:
    """Poll `done()` every `poll` s (sleeping: a spinning loop starves DDS's listener thread) for at
    most `timeout` s."""
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll)
    return True

class Subscriber:
    """Reads the newest message of one topic. Thread-safe; `count` is the number of messages received."""

    def __init__(self, topic: str, msg_type: type, closer: Callable[[], None] | None = None) -> None:
        self.topic, self.msg_type = topic, msg_type
        self._latest = _Latest()
        self._closer = closer

    @property
    def count(self) -> int:
        return self._latest.count

    def read_latest(self):
        """The newest message (a fresh object each call), or None if none has arrived."""
        data, _ = self._latest.get()
        return None if data is None else self.msg_type.from_array(data)

    def read_latest_packed(self):
        """(message, its packed array as received), or (None, None): for a reader that wants
        both, without packing the message again (the deploy runner logs the array)."""
        data, _ = self._latest.get()
        return (None, None) if data is None else (self.msg_type.from_array(data), data.copy())

    def age(self) -> float:
        """Seconds since the newest message arrived; inf if none has."""
        _, arrived = self._latest.get()
        return time.monotonic() - arrived

    def wait_newer(self, seen: int, timeout: float) -> bool:
        """Block (no polling) until more than `seen` messages have arrived, at most `timeout` s:
        a loop that runs once per message of a 500 Hz stream."""
        return self._latest.wait_newer(seen, timeout)

    def wait_for_message(self, timeout: float, min_count: int = 1) -> bool:
        """Wait (polling every 1 ms, at most `timeout` s) until `min_count` messages have arrived."""
        return _wait_until(lambda: self.count >= min_count, timeout, poll=0.001)

    def close(self) -> None:
        if self._closer is not None:
            self._closer()
            self._closer = None


class Publisher:
    """Writes messages of one type to one topic."""

    def __init__(self, topic: str, msg_type: type, send: Callable[[np.ndarray], None],
                 matched: Callable[[], int], closer: Callable[[], None] | None = None) -> None:
        self.topic, self.msg_type = topic, msg_type
        self._send, self._matched, self._closer = send, matched, closer

    def write(self, msg) -> None:
        if self._send is None:
            raise UserError(f"the publisher of {self.topic!r} is closed")
        if not isinstance(msg, self.msg_type):
            raise UserError(f"topic {self.topic!r} carries {self.msg_type.__name__}; given {type(msg).__name__}")
        self._send(msg.to_array())

    def write_packed(self, data: np.ndarray) -> None:
        """A message already packed as its type's to_array() packs it (messages.pack_low_cmd):
        the deploy runner's 500 Hz commands skip building one object per motor."""
        if self._send is None:
            raise UserError(f"the publisher of {self.topic!r} is closed")
        self._send(np.asarray(data, dtype=float))

    def matched_subscribers(self) -> int:
        return self._matched()

    def wait_for_subscribers(self, count: int = 1, timeout: float = 5.0) -> bool:
        """Wait (at most `timeout` s) until `count` subscribers are connected (DDS discovery takes
        some milliseconds; messages written before it completes are lost, as on a robot)."""
        return _wait_until(lambda: self._matched() >= count, timeout, poll=0.002)

    def close(self) -> None:
        if self._closer is not None:
            self._closer()
            self._closer = None
        self._send, self._matched = None, lambda: 0


# --------------------------------------------------------------------------------------------
# in-process transport


class InProcessFactory:
    """Topics in a dict of this process (shared by every in-process factory: one process, one bus)."""

    transport = "inprocess"
    _topics: dict[str, tuple[type, list[_Latest]]] = {}
    _lock = threading.Lock()

    def _topic(self, topic: str, msg_type: type) -> list[_Latest]:
        with self._lock:
            entry = self._topics.setdefault(topic, (msg_type, []))
        if entry[0] is not msg_type:
            raise UserError(f"topic {topic!r} already carries {entry[0].__name__}; given {msg_type.__name__}")
        return entry[1]

    def publisher(self, topic: str, msg_type: type) -> Publisher:
        readers = self._topic(topic, _check_msg_type(msg_type))

        def send(data: np.ndarray) -> None:
            for latest in list(readers):
                latest.put(data.copy())

        return Publisher(topic, msg_type, send, lambda: len(readers))

    def subscriber(self, topic: str, msg_type: type) -> Subscriber:
        readers = self._topic(topic, _check_msg_type(msg_type))
        sub = Subscriber(topic, msg_type)

        def close() -> None:
            with self._lock:
                if sub._latest in readers:
                    readers.remove(sub._latest)

        sub._closer = close
        with self._lock:
            readers.append(sub._latest)
        return sub

    def close(self) -> None:
        pass


# --------------------------------------------------------------------------------------------
# CycloneDDS transport


def dds_config(interface: str = "lo") -> str:
    """CycloneDDS XML for one network interface (a name such as "lo" or an IPv4 address). On the
    loopback, which has no multicast, discovery goes by unicast to 127.0.0.1."""
    try:
        ipaddress.ip_address(interface)
        nic = f'<NetworkInterface address="{interface}"/>'
        loopback = interface.startswith("127.")
    except ValueError:
        nic = f'<NetworkInterface name="{interface}"/>'
        loopback = interface in ("lo", "lo0")
    discovery = ("<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto"
                 "</ParticipantIndex><MaxAutoParticipantIndex>120</MaxAutoParticipantIndex><Peers>"
                 '<Peer address="127.0.0.1"/></Peers></Discovery>' if loopback else "</General>")
    return (f'<CycloneDDS><Domain id="any"><General><Interfaces>{nic}</Interfaces>{discovery}'
            f"</Domain></CycloneDDS>")


class _DdsModule:
    """The cyclonedds pieces this transport uses, imported on first use."""

    def __init__(self) -> None:
        try:
            from cyclonedds.core import Listener, Policy, Qos
            from cyclonedds.domain import Domain, DomainParticipant
            from cyclonedds.pub import DataWriter
            from cyclonedds.sub import DataReader
            from cyclonedds.topic import Topic

            from ._dds_types import PackedMessage
        except ImportError as exc:
            raise UserError(f"the dds transport needs the cyclonedds package ({exc}); "
                            "install the dds extra: pip install -e '.[dds]'") from None

        self.Listener, self.Policy, self.Qos = Listener, Policy, Qos
        self.Domain, self.DomainParticipant, self.Topic = Domain, DomainParticipant, Topic
        self.DataWriter, self.DataReader, self.PackedMessage = DataWriter, DataReader, PackedMessage


_dds: _DdsModule | None = None
_dds_domains: dict[int, tuple[Any, Any, str]] = {}  # domain id -> (Domain, DomainParticipant, interface)
_dds_lock = threading.Lock()


def _dds_participant(domain_id: int, interface: str):
    """One Domain (configured for `interface`) and one participant per domain id and process."""
    global _dds
    with _dds_lock:
        if _dds is None:
            _dds = _DdsModule()
        if domain_id in _dds_domains:
            domain, participant, iface = _dds_domains[domain_id]
            if iface != interface:
                raise UserError(f"DDS domain {domain_id} is already open on interface {iface!r} in this "
                                f"process; given {interface!r}")
            return _dds, participant
        try:
            domain = _dds.Domain(domain_id, dds_config(interface))
            participant = _dds.DomainParticipant(domain_id)
        except Exception as exc:  # cyclonedds raises DDSException for a bad interface or config
            raise UserError(f"could not open DDS domain {domain_id} on interface {interface!r} ({exc}); "
                            "name an interface this machine has (see `ip link`), e.g. 'lo'") from None
        _dds_domains[domain_id] = (domain, participant, interface)
        return _dds, participant


class DdsFactory:
    """Publishers and subscribers on one CycloneDDS domain, bound to one interface."""

    transport = "dds"

    def __init__(self, domain_id: int = DEFAULT_DOMAIN_ID, interface: str = "lo") -> None:
        if not (isinstance(domain_id, int) and 0 <= domain_id <= 232):
            raise UserError(f"DDS domain id must be an integer 0..232; given {domain_id!r}")
        self.domain_id, self.interface = domain_id, interface
        self._dds, self._participant = _dds_participant(domain_id, interface)
        self._topics: dict[str, tuple[type, Any]] = {}
        dds = self._dds
        self._qos = dds.Qos(dds.Policy.Reliability.BestEffort, dds.Policy.History.KeepLast(1))

    def _topic(self, topic: str, msg_type: type):
        if topic in self._topics:
            known, handle = self._topics[topic]
            if known is not msg_type:
                raise UserError(f"topic {topic!r} already carries {known.__name__}; given {msg_type.__name__}")
            return handle
        handle = self._dds.Topic(self._participant, topic, self._dds.PackedMessage)
        self._topics[topic] = (msg_type, handle)
        return handle

    def publisher(self, topic: str, msg_type: type) -> Publisher:
        handle = self._topic(topic, _check_msg_type(msg_type))
        writer = self._dds.DataWriter(self._participant, handle, self._qos)
        packed = self._dds.PackedMessage

        holder = [writer]  # the only reference: close() drops it and DDS deletes the writer
        del writer

        def send(data: np.ndarray) -> None:
            holder[0].write(packed(data.tolist()))

        def matched() -> int:
            return holder[0].get_publication_matched_status().current_count if holder else 0

        return Publisher(topic, msg_type, send, matched, closer=holder.clear)

    def subscriber(self, topic: str, msg_type: type) -> Subscriber:
        handle = self._topic(topic, _check_msg_type(msg_type))
        sub = Subscriber(topic, msg_type)
        latest = sub._latest

        def on_data_available(reader) -> None:
            # runs in a DDS receive thread: take what is there, keep the newest, nothing more
            if reader is None:      # the reader is being deleted (subscriber closed, process exiting)
                return
            for sample in reader.take(N=64):
                if getattr(sample, "data", None) is not None:
                    latest.put(np.asarray(sample.data, dtype=float))

        listener = self._dds.Listener(on_data_available=on_data_available)
        reader = self._dds.DataReader(self._participant, handle, self._qos, listener)
        holder = [reader, listener]  # keep both alive as long as the subscriber is open
        sub._closer = holder.clear
        sub._dds_entities = holder
        return sub

    def close(self) -> None:
        self._topics.clear()


def make_channel_factory(transport: str = "inprocess", domain_id: int = DEFAULT_DOMAIN_ID,
                         interface: str = "lo", robot=None, side: str = "controller"):
    """A factory of publishers and subscribers on `transport` ("inprocess", "dds" or "booster").
    For "dds" and "booster", `domain_id` (default 1, the simulation's) and `interface` (default the
    loopback) apply. "booster" (sdk/booster.py) also needs the `robot` (its motor order is mapped at
    the wire) and the `side`: "controller" (the deploy runner, on the official Booster SDK) or
    "robot" (the bridge, on Booster's wire through CycloneDDS)."""
    if transport == "inprocess":
        return InProcessFactory()
    if transport == "dds":
        return DdsFactory(domain_id, interface)
    if transport == "booster":
        from .booster import make_booster_factory
        return make_booster_factory(robot, side, domain_id, interface)
    raise UserError(f"unknown transport {transport!r}; choose one of {', '.join(TRANSPORTS)}")
