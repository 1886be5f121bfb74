"""The network process of ``footpad serve``: all DDS work, none of the device loop.

Spawned by :class:`footpad.net.server.Server`; it shares with the device
loop only the :class:`~footpad.net.shm.Channel` of each platform and one
control pipe.  Per platform (namespace ``ns``) it

* publishes every state record of the ring as ``ns/joint_states``
  (sensor_msgs/JointState), ``ns/tip_pose`` (geometry_msgs/PoseStamped,
  frame ``footpad_<side>_base``) and, with a wrench sensor, ``ns/wrench``
  (geometry_msgs/WrenchStamped); ``/diagnostics`` at ``diag_period`` and on
  every status change;
* takes ``ns/force_cmd``, ``ns/effort_cmd`` (and ``ns/lockstep_cmd`` when
  lockstepped) in DDS listener callbacks, checks them
  (:mod:`footpad.net.commands`) and puts what passes on the command ring;
* serves ``ns/{home,center,enable,disable,estop,clear_faults}`` as ROS 2
  services (std_srvs/Trigger, rmw_cyclonedds wire format) and the same
  words on the ``ns/command`` topic (std_msgs/String, answered on
  ``ns/command_result``) for RMWs whose service wire differs; the device
  loop executes them and answers through the control pipe.  ``estop``
  also goes on the command ring, which the device loop reads every cycle,
  so it acts even while a procedure runs.

It exits when the control pipe closes (the device loop ended or died).
"""

from __future__ import annotations

import os
import select
import threading
import time
from dataclasses import dataclass
from typing import Any

from footpad.model.spec import JOINT_NAMES, PlatformSpec
from footpad.net import commands, fastpack, msgs
from footpad.net.dds import NetworkConfig, NetworkError, Node, ros_name, service_topics, topic_name
from footpad.net.shm import EFFORT, ESTOP, FORCE, LOCKSTEP, Channel

SERVICES = ("home", "center", "enable", "disable", "estop", "clear_faults")
_NAMES = list(JOINT_NAMES)
_NaN = float("nan")


@dataclass(frozen=True)
class PortSpec:
    """What the network process needs to know of one served platform (picklable)."""

    namespace: str
    side: str
    url: str
    spec: PlatformSpec
    wrench: bool
    lockstep: bool = False
    trace: bool = False  #: keep per-sample hop times (benchmarks: :meth:`Port.trace_summary`)

    @property
    def frame(self) -> str:
        """The platform base frame name (Sigma_0) used in headers."""
        return f"footpad_{self.side}_base"


class Port:
    """One platform's DDS endpoints in the network process."""

    def __init__(self, index: int, node: Node, ps: PortSpec, channel: Channel, control: Any,
                 send_lock: threading.Lock) -> None:
        from cyclonedds.core import Listener

        from cyclonedds._clayer import ddspy_write

        self.index = index
        self.ps = ps
        self.ch = channel
        self.control = control
        self.send_lock = send_lock
        self._ddspy_write = ddspy_write
        self.stats = commands.InboxStats()
        self.stats_lock = threading.Lock()
        ns = ps.namespace
        self.js_w = node.writer(topic_name(ros_name(ns, "joint_states")), msgs.JointState)
        self.pose_w = node.writer(topic_name(ros_name(ns, "tip_pose")), msgs.PoseStamped)
        self.wrench_w = node.writer(topic_name(ros_name(ns, "wrench")), msgs.WrenchStamped) if ps.wrench else None
        self.result_w = node.writer(topic_name(ros_name(ns, "command_result")), msgs.String)
        self.js_pack = fastpack.JointStatePacker(ps.frame, _NAMES)
        self.wrench_pack = fastpack.WrenchStampedPacker(ps.frame)
        self.pose_pack = fastpack.PoseStampedPacker(ps.frame)
        self.orientation = fastpack.TipOrientation(ps.spec)
        self._next = 0  # state ring read index
        self._trace: list[tuple[float, float, float, float]] = []  # (stamp, taken, js written, all written) [s]
        self._t_js = 0.0
        self.published = 0
        self.status_version = -1
        self.status: dict[str, Any] | None = None
        self._readers: list[Any] = []
        self._raw: dict[int, Any] = {}  # id(DataReader) -> RawReader, filled before any listener can fire
        self._reply_writers: dict[str, Any] = {}
        self._calls = commands.CallLedger()  # service requests taken: a client's repeat does not run again

        def sub(name: str, cls: type, handler: Any, *, reliable: bool = False, depth: int = 1) -> None:
            listener = Listener(on_data_available=lambda reader, h=handler, n=name: self._on_data(reader, n, h),
                                on_sample_lost=lambda reader, status, n=name: self._on_lost(n, status),
                                on_sample_rejected=lambda reader, status, n=name: self._on_rejected(n, status))
            r = node.reader(topic_name(ros_name(ns, name)), cls, depth=depth, reliable=reliable)
            self._raw[id(r.reader)] = r
            self._readers.append(r)
            r.reader.set_listener(listener)

        sub("force_cmd", msgs.WrenchStamped, self._force)
        sub("effort_cmd", msgs.Float64MultiArray, self._effort)
        sub("command", msgs.String, self._command_word, reliable=True, depth=16)
        if ps.lockstep:
            sub("lockstep_cmd", msgs.Float64MultiArray, self._lockstep, reliable=True, depth=256)
        for svc in SERVICES:
            rq, rr = service_topics(ros_name(ns, svc))
            self._reply_writers[svc] = node.writer(rr, msgs.TriggerResponse)
            listener = Listener(on_data_available=lambda reader, s=svc: self._on_data(reader, s, self._service(s)))
            r = node.reader(rq, msgs.TriggerRequest, depth=16, reliable=True)
            self._raw[id(r.reader)] = r
            self._readers.append(r)
            r.reader.set_listener(listener)

    # ----------------------------------------------------------- inbound

    def _on_data(self, reader: Any, name: str, handler: Any) -> None:
        raw = self._raw.get(id(reader))
        if raw is None:  # pragma: no cover
            return
        bad = False
        for data, _info in raw.take(256):
            with self.stats_lock:
                st = self.stats.topic(name)
                st.received += 1
                try:
                    handler(data)
                    st.accepted += 1
                    continue
                except commands.cdr.MalformedSample as exc:
                    st.malformed += 1
                    st.last_error = f"malformed: {exc}"
                except commands.Refused as exc:
                    st.refused += 1
                    st.last_error = f"refused: {exc}"
                except Exception as exc:  # never let a sample kill the network process
                    st.malformed += 1
                    st.last_error = f"error: {type(exc).__name__}: {exc}"
                bad = True
        if bad:  # a refusal is posted at once; plain counts go out with the periodic post (run())
            self.post_stats()

    def _on_lost(self, name: str, status: Any) -> None:
        with self.stats_lock:
            st = self.stats.topic(name)
            st.dropped = int(status.total_count)
            st.last_error = f"dropped by DDS before delivery: {st.dropped} sample(s) (did not deserialize, or lost)"
        self.post_stats()

    def _on_rejected(self, name: str, status: Any) -> None:
        with self.stats_lock:
            st = self.stats.topic(name)
            st.rejected = int(status.total_count)
            st.last_error = f"rejected by DDS: {st.rejected} sample(s) (resource limits)"
        self.post_stats()

    def _push(self, kind: int, values: list[float], steps: int = 0, stamp: float = 0.0) -> None:
        v = (values + [0.0] * 6)[:6]
        self.ch.commands.write((kind, steps, time.monotonic(), stamp, 0.0, *v))
        self.ch.command_bell.ring()

    def _force(self, data: bytes) -> None:
        force, stamp = commands.parse_force(data, self.ps.frame)
        self._push(FORCE, force, stamp=stamp)

    def _effort(self, data: bytes) -> None:
        self._push(EFFORT, commands.parse_effort(data))

    def _lockstep(self, data: bytes) -> None:
        steps, effort = commands.parse_lockstep(data)
        self._push(LOCKSTEP, effort, steps=steps)

    def _command_word(self, data: bytes) -> None:
        word = commands.cdr.decode(msgs.String, data, max_size=commands.COMMAND_SIZE).data.strip()
        if word not in SERVICES:
            raise commands.Refused(f"command {word[:40]!r} unknown; accepted: {', '.join(SERVICES)}")
        self._request(word, 0, 0, topic=True)

    def _service(self, svc: str) -> Any:
        def handle(data: bytes) -> None:
            guid, seq = commands.parse_trigger(data)
            new, reply = self._calls.take(svc, guid, seq)
            if new:
                self._request(svc, guid, seq, topic=False)
            elif reply is not None:  # a repeat of an answered request: its reply was lost, send it again
                self._reply_writers[svc].write(msgs.TriggerResponse(guid, seq, *reply))
        return handle

    def _request(self, svc: str, guid: int, seq: int, *, topic: bool) -> None:
        if svc == "estop":
            self._push(ESTOP, [])
        with self.send_lock:
            self.control.send(("request", self.index, svc, guid, seq, topic))

    def reply(self, svc: str, guid: int, seq: int, topic: bool, ok: bool, message: str) -> None:
        """Answer a request the device loop has executed."""
        if topic:
            self.result_w.write(msgs.String(data=f"{svc}: {'ok' if ok else 'failed'}: {message}"))
        else:
            self._calls.answered(svc, guid, seq, ok, message)
            self._reply_writers[svc].write(msgs.TriggerResponse(guid, seq, bool(ok), message))

    def post_stats(self) -> None:
        with self.stats_lock:
            d = {"inbound": self.stats.as_dict(), "published": self.published, "lost": self.ch.state.lost}
        self.ch.netstat.post(d)

    # ---------------------------------------------------------- outbound

    def publish_states(self) -> int:
        """Publish every new state record; returns how many."""
        recs, self._next = self.ch.state.read_from(self._next)
        if self.ps.trace and recs:
            wall = time.time
            picked = wall()
            for r in recs:
                self._publish(r)
                self._trace.append((r[0], picked, self._t_js, wall()))
        else:
            for r in recs:
                self._publish(r)
        self.published += len(recs)
        return len(recs)

    def trace_summary(self) -> dict[str, Any]:
        """Hop times of the published states (``PortSpec.trace``), from the device-loop stamp:
        ``picked`` (taken from the ring), ``written`` (joint_states written), ``all_written``
        (wrench and tip_pose too) [s]; median, p99, max each, and the count."""
        import numpy as np

        if not self._trace:
            return {"n": 0}
        a = np.array(self._trace)
        out: dict[str, Any] = {"n": len(a)}
        for key, d in (("picked", a[:, 1] - a[:, 0]), ("written", a[:, 2] - a[:, 0]),
                       ("all_written", a[:, 3] - a[:, 0])):
            out[key] = [float(np.median(d)), float(np.percentile(d, 99)), float(d.max())]
        worst = np.argsort(a[:, 1] - a[:, 0])[-50:]
        out["worst_picked"] = [[float(a[i, 0]), float(a[i, 1] - a[i, 0])] for i in sorted(worst)]  # (stamp, delay)
        return out

    def _publish(self, r: tuple[Any, ...]) -> None:
        # precompiled packers (footpad.net.fastpack): the bytes IdlStruct.serialize gives, in a
        # few microseconds, so the listener that hands force_cmd to the device loop waits less
        t = r[0]
        q = r[3:8]
        self._write(self.js_w, self.js_pack.pack(t, q, r[8:13], r[22:27]))
        if self.ps.trace:
            self._t_js = time.time()
        if self.wrench_w is not None and r[-1]:
            self._write(self.wrench_w, self.wrench_pack.pack(t, r[16:22]))
        if self.ps.lockstep:
            return  # lockstep (the split demo): the client computes the tip from q itself; no tip_pose
        x, y, z, w = self.orientation(q)
        self._write(self.pose_w, self.pose_pack.pack(t, (r[13], r[14], r[15], x, y, z, w)))

    def _write(self, writer: Any, data: bytes) -> None:
        """Publish ready XCDR1 bytes (padded to 4) as ``DataWriter.write`` does after serializing."""
        ret = self._ddspy_write(writer._ref, data)
        if ret < 0:
            raise NetworkError(f"DDS write failed ({ret}) on {writer.topic.get_name()}")

    def refresh_status(self) -> bool:
        """Take the device loop's newest status; True when it changed."""
        version, value = self.ch.status.read()
        if value is None or version == self.status_version:
            return False
        self.status_version, self.status = version, value
        return True

    def diagnostic(self) -> msgs.DiagnosticStatus:
        """This platform's DiagnosticStatus: mode, faults with code and cause, limits, counters."""
        level, name, text, hw, kv = self.diagnostic_fields()
        return msgs.DiagnosticStatus(level=level, name=name, message=text, hardware_id=hw,
                                     values=[msgs.KeyValue(k, v) for k, v in kv])

    def diagnostic_fields(self) -> tuple[int, str, str, str, list[tuple[str, str]]]:
        """:meth:`diagnostic` as plain values ``(level, name, message, hardware_id, [(key, value)])``
        (for :func:`footpad.net.fastpack.pack_diagnostics`)."""
        s = self.status or {"mode": "unknown"}
        faults = s.get("faults", [])
        mode = s.get("mode", "unknown")
        level = msgs.DIAG_ERROR if faults or mode == "faulted" else (
            msgs.DIAG_WARN if s.get("limits") or s.get("command") == "stale" else msgs.DIAG_OK)
        text = mode if not faults else f"{mode}: " + "; ".join(f"{f['code']}: {f['cause']}" for f in faults)
        kv = [("mode", mode), ("homed", "".join("1" if h else "0" for h in s.get("homed", []))),
              ("limits_active", ",".join(s.get("limits", []))), ("faults", str(len(faults)))]
        for i, f in enumerate(faults):
            axis = "" if f.get("axis") is None else f" axis={f['axis']}"
            kv.append((f"fault{i}", f"{f['code']}: {f['cause']} (t={f['t']:.3f}{axis})"))
        kv += [("side", self.ps.side), ("wrench_sensor", "true" if self.ps.wrench else "false"),
               ("lockstep", "true" if self.ps.lockstep else "false"), ("period", repr(s.get("period", _NaN))),
               ("command", str(s.get("command", ""))), ("command_refused", str(s.get("refused", 0))),
               ("command_last_refusal", str(s.get("last_refusal", ""))), ("published", str(self.published)),
               ("state_lost", str(self.ch.state.lost)), ("status_version", str(self.status_version))]
        with self.stats_lock:
            for name, st in self.stats.topics.items():
                kv.append((f"{name}.received", str(st.received)))
                kv.append((f"{name}.malformed", str(st.malformed)))
                kv.append((f"{name}.refused", str(st.refused)))
                if st.last_error:
                    kv.append((f"{name}.last_error", st.last_error[:200]))
        return level, self.ps.namespace.lstrip("/"), text[:500], self.ps.url, kv


def run(ports: list[PortSpec], handles: list[tuple[Any, ...]], control: Any, network: NetworkConfig,
        diag_period: float = 0.1) -> None:
    """Entry point of the network process (see the module docstring)."""
    try:
        node = Node(network)
        send_lock = threading.Lock()
        channels = [Channel.attach(*h) for h in handles]
        active = [Port(i, node, ps, ch, control, send_lock) for i, (ps, ch) in enumerate(zip(ports, channels))]
        diag_w = node.writer(topic_name("/diagnostics"), msgs.DiagnosticArray)
    except Exception as exc:
        control.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    with send_lock:
        control.send(("ready", os.getpid()))
    bells = {p.ch.state_bell.r: p for p in active}
    ctl = control.fileno()

    def write_diag() -> None:  # precompiled-style packing: IdlStruct would hold the GIL ~1 ms per array
        active[0]._write(diag_w, fastpack.pack_diagnostics(time.time(), [q.diagnostic_fields() for q in active]))

    next_diag = 0.0
    last_diag = 0.0
    while True:
        now = time.monotonic()
        timeout = max(0.0, min(next_diag - now, 0.05))
        try:
            ready, _, _ = select.select([ctl, *bells], [], [], timeout)
        except (OSError, ValueError):
            break
        for fd in ready:
            if fd in bells:
                bells[fd].ch.state_bell.drain()
        for p in active:
            p.publish_states()
        changed = any([p.refresh_status() for p in active])
        if ctl in ready:
            try:
                while control.poll():
                    msg = control.recv()
                    if msg[0] == "reply":
                        _, idx, svc, guid, seq, topic, ok, text = msg
                        p = active[idx]
                        if p.refresh_status():
                            changed = True
                        if changed:
                            write_diag()
                            changed = False
                            last_diag = time.monotonic()
                        p.reply(svc, guid, seq, topic, ok, text)
                    elif msg[0] == "trace":
                        summaries = [q.trace_summary() for q in active]
                        with send_lock:
                            control.send(("traced", summaries))
                    elif msg[0] == "stop":
                        node.close()
                        return
            except (EOFError, OSError):
                break  # the device loop is gone
        now = time.monotonic()
        if now >= next_diag or (changed and now - last_diag > 0.005):
            write_diag()
            for p in active:
                p.post_stats()
            last_diag = now
            next_diag = now + diag_period
    node.close()


def main(argv: list[str] | None = None) -> None:
    """``python -m footpad.net CONTROL_FD``: the network process (started by the Server).

    Everything else arrives as the first message on the control socket;
    the shared blocks and doorbells are inherited descriptors."""
    import signal
    import sys
    from multiprocessing.connection import Connection

    args = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the device loop's to handle; we end on its EOF
    control = Connection(int(args[0]))
    try:
        ports, handles, network, diag_period, nice = control.recv()
    except EOFError:
        return
    if nice:
        lower_priority(nice)  # before DDS starts: its threads inherit it (ServeOptions.network_nice)
    run(ports, handles, control, network, diag_period)


def lower_priority(increment: int) -> None:
    """Make every thread of this process ``increment`` nicer (Linux: nice is per thread, and
    threads started at import, e.g. a BLAS pool, would keep the old value); threads started
    afterwards inherit it.  Elsewhere: ``os.nice`` for the calling thread."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # pragma: no cover - not Linux
        os.nice(increment)
        return
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + increment))
        except OSError:  # pragma: no cover - the thread just ended
            pass


__all__ = ["PortSpec", "SERVICES", "main", "run"]
