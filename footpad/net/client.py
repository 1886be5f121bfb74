"""The other end of ``footpad serve``: a platform's topics and services, seen from a client.

:class:`PlatformClient` subscribes to a served platform's state
(``ns/joint_states``, ``ns/wrench``, ``/diagnostics``), publishes its
commands (``ns/force_cmd``, ``ns/effort_cmd``, ``ns/lockstep_cmd``) and
calls its services (std_srvs/Trigger, rmw_cyclonedds wire format).  It
works against ``footpad serve`` or any ROS 2 node that follows the same
topics.  Used by the ``ros2:`` backend (:mod:`footpad.backends.ros2`);
every received sample goes through the strict decoder.
"""

from __future__ import annotations

import random
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.model.spec import JOINT_NAMES
from footpad.net import cdr, fastpack, msgs
from footpad.net.dds import LOOPBACK, NetworkConfig, NetworkError, Node, check_namespace, ros_name, service_topics
from footpad.net.dds import topic_name, wait_matched


_JOINTS = list(JOINT_NAMES)


@dataclass
class RemoteStatus:
    """A served platform's status from ``/diagnostics``."""

    mode: str = "unknown"
    homed: tuple[bool, ...] = (False,) * 5
    faults: tuple[tuple[str, str], ...] = ()  #: (code, cause text)
    limits: tuple[str, ...] = ()
    side: str = ""
    wrench_sensor: bool = False
    lockstep: bool = False
    period: float = float("nan")
    values: dict[str, str] | None = None  #: every key/value of the status


def parse_status(st: msgs.DiagnosticStatus) -> RemoteStatus:
    """The :class:`RemoteStatus` in one DiagnosticStatus of ``footpad serve``."""
    kv = {v.key: v.value for v in st.values}
    faults = []
    for i in range(int(kv.get("faults", "0") or 0)):
        text = kv.get(f"fault{i}", "")
        code, _, cause = text.partition(": ")
        faults.append((code, cause))
    try:
        period = float(kv.get("period", "nan"))
    except ValueError:
        period = float("nan")
    return RemoteStatus(
        mode=kv.get("mode", "unknown"), homed=tuple(c == "1" for c in kv.get("homed", "")) or (False,) * 5,
        faults=tuple(faults), limits=tuple(x for x in kv.get("limits_active", "").split(",") if x),
        side=kv.get("side", ""), wrench_sensor=kv.get("wrench_sensor") == "true",
        lockstep=kv.get("lockstep") == "true", period=period, values=kv)


class PlatformClient:
    """Topics and services of the platform served under ``namespace``."""

    def __init__(self, namespace: str, network: NetworkConfig = LOOPBACK, *, reliable_state: bool = False) -> None:
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet

        self.namespace = ns = check_namespace(namespace)
        self.node = Node(network)
        depth = 64 if reliable_state else 1
        self.js = self.node.reader(topic_name(ros_name(ns, "joint_states")), msgs.JointState, depth=depth,
                                   reliable=reliable_state)
        self.wrench_r = self.node.reader(topic_name(ros_name(ns, "wrench")), msgs.WrenchStamped, depth=depth,
                                         reliable=reliable_state)
        self.diag = self.node.reader(topic_name("/diagnostics"), msgs.DiagnosticArray, depth=32, reliable=True)
        self.force_w = self.node.writer(topic_name(ros_name(ns, "force_cmd")), msgs.WrenchStamped)
        self.effort_w = self.node.writer(topic_name(ros_name(ns, "effort_cmd")), msgs.Float64MultiArray)
        self.lockstep_w = self.node.writer(topic_name(ros_name(ns, "lockstep_cmd")), msgs.Float64MultiArray,
                                           depth=256)
        self._svc: dict[str, tuple[Any, Any]] = {}
        self._guid = random.getrandbits(63) | 1
        self._seq = 0
        self.waitset = WaitSet(self.node.participant)
        mask = SampleState.NotRead | ViewState.Any | InstanceState.Any
        self._js_cond = ReadCondition(self.js.reader, mask)
        self.waitset.attach(self._js_cond)
        #: wakes on a joint state *or* a wrench (lockstep waits for both of one stamp; the wrench may
        #: come after the joint state was taken)
        self.state_waitset = WaitSet(self.node.participant)
        self.state_waitset.attach(ReadCondition(self.js.reader, mask))
        self.state_waitset.attach(ReadCondition(self.wrench_r.reader, mask))
        self.status: RemoteStatus | None = None
        self.joint_state: msgs.JointState | None = None
        self.wrench: msgs.WrenchStamped | None = None
        self.malformed = 0
        self.last_error = ""
        self._status_name = ns.lstrip("/")
        self._status_key = self._status_name.encode()
        self._fast = fastpack.StateDecoder()  # the strict decoder's result, read by template when it can
        self._lockstep_pack = fastpack.Float64ArrayPacker(6)
        from cyclonedds._clayer import ddspy_write

        self._ddspy_write = ddspy_write
        #: lockstep: every joint state / wrench received and not yet passed, ``(stamp [s], message)``
        self.js_queue: deque[tuple[float, msgs.JointState]] = deque()
        self.wrench_queue: deque[tuple[float, msgs.WrenchStamped]] = deque()

    # --------------------------------------------------------------- state

    def _newest(self, reader: Any, cls: type) -> Any:
        samples = reader.take(256)
        dec = self._fast.joint_state if cls is msgs.JointState else (
            self._fast.wrench if cls is msgs.WrenchStamped else lambda d: cdr.decode(cls, d))
        for data, _info in reversed(samples):
            try:
                return dec(data)
            except cdr.MalformedSample as exc:
                self.malformed += 1
                self.last_error = str(exc)
        return None

    def poll(self) -> bool:
        """Take what arrived (non-blocking); True when a new joint state came."""
        js = self._newest(self.js, msgs.JointState)
        if js is not None:
            self.joint_state = js
        w = self._newest(self.wrench_r, msgs.WrenchStamped)
        if w is not None:
            self.wrench = w
        self.poll_status()
        return js is not None

    def take_states(self) -> None:
        """Lockstep: decode every joint state and wrench that arrived into :attr:`js_queue` /
        :attr:`wrench_queue` (arrival order = stamp order on one RELIABLE writer), and the status."""
        pairs: tuple[tuple[Any, Any, Any], ...] = ((self.js, self._fast.joint_state, self.js_queue),
                                                   (self.wrench_r, self._fast.wrench, self.wrench_queue))
        for reader, dec, queue in pairs:
            for data, _info in reader.take(256):
                try:
                    m = dec(data)
                except cdr.MalformedSample as exc:
                    self.malformed += 1
                    self.last_error = str(exc)
                    continue
                queue.append((msgs.seconds(m.header.stamp), m))
        self.poll_status()

    def poll_status(self) -> bool:
        """Take new ``/diagnostics`` samples; True when this platform's status changed."""
        # only the newest sample that names this platform matters (a status replaces the one before;
        # the server's faults latch, so a later status repeats them): decode that one alone
        for data, _info in reversed(self.diag.take(64)):
            if self._status_key not in data:
                continue  # another server's, or another platform's alone
            try:
                arr = cdr.decode(msgs.DiagnosticArray, data)
            except cdr.MalformedSample as exc:
                self.malformed += 1
                self.last_error = str(exc)
                continue
            for st in arr.status:
                if st.name == self._status_name:
                    self.status = parse_status(st)
                    return True
        return False

    def wait_joint_state(self, timeout: float) -> bool:
        """Block up to ``timeout`` [s] until a joint state arrives (then :meth:`poll`); True if one came."""
        from cyclonedds.util import duration

        if self.poll():
            return True
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.waitset.wait(duration(seconds=min(left, 0.05)))
            if self.poll():
                return True

    def wait_status(self, predicate: Any, timeout: float, what: str) -> RemoteStatus:
        """Wait until ``predicate(status)`` holds; NetworkError naming ``what`` after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while True:
            self.poll_status()
            if self.status is not None and predicate(self.status):
                return self.status
            if time.monotonic() > deadline:
                seen = "no status at all" if self.status is None else f"mode {self.status.mode}, faults " \
                       f"{list(self.status.faults)}"
                raise NetworkError(f"{self.namespace}: {what} not seen within {timeout:.1f} s ({seen}; is "
                                   "footpad serve running with this namespace, domain and network?)")
            time.sleep(0.002)

    # ------------------------------------------------------------ commands

    def send_force(self, force: ArrayLike, frame: str = "") -> None:
        """Publish a ``force_cmd`` [N] at the pedal tip, base frame, stamped now."""
        f = np.asarray(force, dtype=float).reshape(3)
        self.force_w.write(msgs.WrenchStamped(msgs.Header(msgs.stamp(time.time()), frame),
                                              msgs.Wrench(msgs.Vector3(*f.tolist()), msgs.Vector3())))

    def send_effort(self, tau: ArrayLike) -> None:
        """Publish an ``effort_cmd`` (5 joint efforts [N, Nm])."""
        self.effort_w.write(msgs.Float64MultiArray(msgs.MultiArrayLayout(), np.asarray(tau, float).tolist()))

    def send_lockstep(self, steps: int, tau: ArrayLike) -> None:
        """Publish a ``lockstep_cmd``: apply ``tau``, then advance ``steps`` periods."""
        vals = [float(steps), *np.asarray(tau, float).reshape(5).tolist()]
        ret = self._ddspy_write(self.lockstep_w._ref, self._lockstep_pack.pack(vals))  # = write(Float64MultiArray)
        if ret < 0:
            raise NetworkError(f"{self.namespace}/lockstep_cmd: DDS write failed ({ret})")

    def call(self, service: str, timeout: float = 10.0, resend: float = 1.0) -> tuple[bool, str]:
        """Call the Trigger service ``ns/<service>``; ``(success, message)``.
        NetworkError when nobody answers within ``timeout`` [s].  Without a
        reply after ``resend`` [s] the same request (same sequence number) is
        sent again, then every ``resend``: right after discovery DDS can lose
        the request or the reply (their topics match independently); footpad
        serve runs a request once however often it comes and answers a repeat
        with the stored reply."""
        if service not in self._svc:
            rq, rr = service_topics(ros_name(self.namespace, service))
            w = self.node.writer(rq, msgs.TriggerRequest)
            r = self.node.reader(rr, msgs.TriggerResponse, depth=16, reliable=True)
            self._svc[service] = (w, r)
            wait_matched([w, r], min(timeout, 10.0), what=f"server of {self.namespace}/{service}")
        w, r = self._svc[service]
        self._seq += 1
        seq = self._seq
        request = msgs.TriggerRequest(self._guid, seq, 0)
        w.write(request)
        now = time.monotonic()
        deadline, next_send = now + timeout, now + resend
        while time.monotonic() < deadline:
            if time.monotonic() >= next_send:
                w.write(request)  # the same request again (see the docstring)
                next_send += resend
            for data, _info in r.take(16):
                try:
                    rep = cdr.decode(msgs.TriggerResponse, data)
                except cdr.MalformedSample:
                    self.malformed += 1
                    continue
                if rep.guid == self._guid and rep.seq == seq:
                    return rep.success, rep.message
            time.sleep(0.001)
        raise NetworkError(f"{self.namespace}/{service}: no reply within {timeout:.1f} s")

    def wait_connected(self, timeout: float) -> None:
        """Wait until the command topics are matched and a status arrived."""
        wait_matched([self.effort_w, self.js], timeout, what=f"footpad serve on {self.namespace}")
        self.wait_status(lambda s: True, timeout, "a /diagnostics status")

    def joint_arrays(self) -> tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(stamp [s], position, velocity, effort)`` of the newest joint state (5 each, NaN-filled if short)."""
        js = self.joint_state
        if js is None:
            nan = np.full(5, np.nan)
            return float("nan"), nan, nan.copy(), nan.copy()

        names = list(js.name)
        if names == _JOINTS and len(js.position) == len(js.velocity) == len(js.effort) == 5:  # footpad serve's order
            return (msgs.seconds(js.header.stamp), np.array(js.position, dtype=float),
                    np.array(js.velocity, dtype=float), np.array(js.effort, dtype=float))
        order = [names.index(n) if n in names else -1 for n in JOINT_NAMES] if names else list(range(5))

        def five(v: list[float]) -> NDArray[np.float64]:
            out = np.full(5, np.nan)
            for i, k in enumerate(order):
                if 0 <= k < len(v):
                    out[i] = v[k]
            return out

        return msgs.seconds(js.header.stamp), five(js.position), five(js.velocity), five(js.effort)

    def close(self) -> None:
        """Delete every endpoint."""
        self.node.close()


__all__ = ["PlatformClient", "RemoteStatus", "parse_status"]
