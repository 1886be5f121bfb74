"""The host side of a rosserial link, without ROS: :class:`RosserialSession`.

A NodeHandle-like host session on a serial port: a reader thread, topic
negotiation (request topics, parse TopicInfo on topics 0/1 and the service
endpoints on 2/3, map names to ids, check md5 sums), calls of the device's
service servers, answers to the device's parameter requests (topic 6),
time-sync answers, log forwarding to :mod:`logging`, re-negotiation after a
device reset, reconnect after the port disappears, TX stop on close.

The bytes on the wire (frames, checksums, the streaming decoder, the
TopicInfo / Log / Time payloads and the reserved topic ids) are the codec's:
:mod:`footpad.drivers.rosserial.framing`.
"""

from __future__ import annotations

import logging
import select
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from footpad.errors import ChecksumMismatchError, LinkError, ProtocolError
from footpad.drivers.rosserial.framing import (
    ID_LOG, ID_PARAMETER_REQUEST, ID_PUBLISHER, ID_SUBSCRIBER, ID_TIME, ID_TX_STOP, Frame, FrameDecoder, TopicInfo,
    encode_frame, encode_time,
)
from footpad.drivers.rosserial.ros1 import LOG, REQUEST_PARAM, MessageDef, ServiceDef

#: TopicInfo kinds of a device service server: its response publisher and its request subscriber
ID_SERVICE_RESPONSE = 2  # ID_SERVICE_SERVER + ID_PUBLISHER
ID_SERVICE_REQUEST = 3  # ID_SERVICE_SERVER + ID_SUBSCRIBER

#: the RequestParam response with no values: the device takes its compiled default at once
EMPTY_PARAM_ANSWER = REQUEST_PARAM.response.encode({"ints": [], "floats": [], "strings": []})

log = logging.getLogger(__name__)

#: rosserial_msgs/Log level -> Python logging level
LOG_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL}



#: timeouts [s] given to a port opened without any (see :func:`bound_timeouts`)
DEFAULT_READ_TIMEOUT = 0.05
DEFAULT_WRITE_TIMEOUT = 0.5


def bound_timeouts(port: Any) -> Any:
    """Give a pyserial-like ``port`` finite timeouts where it has none
    (``timeout`` / ``write_timeout`` of ``None`` block forever: the reader
    thread could then never stop and :meth:`RosserialSession.close` could
    not join it).  Existing timeouts are kept; returns ``port``."""
    for attr, value in (("timeout", DEFAULT_READ_TIMEOUT), ("write_timeout", DEFAULT_WRITE_TIMEOUT)):
        if hasattr(port, attr) and getattr(port, attr) is None:
            try:
                setattr(port, attr, value)
            except Exception:  # a port that refuses: keep its own behaviour
                log.debug("cannot set %s on %r", attr, port)
    return port


def _read_chunk(port: Any) -> bytes:
    """Whatever the port has now (blocking up to its timeout for the first byte).

    pyserial's ``socket://`` ports report ``in_waiting`` as 0/1 only, which
    would mean one Python loop iteration per byte; read their socket directly."""
    sock = getattr(port, "_socket", None)
    if sock is not None and hasattr(sock, "recv"):
        r, _, _ = select.select([sock], [], [], port.timeout if port.timeout is not None else 0.01)
        if not r:
            return b""
        data = sock.recv(4096)
        if not data:
            raise LinkError("socket disconnected")
        return data
    waiting = port.in_waiting
    return port.read(waiting if waiting > 0 else 1)


def _close_quietly(port: Any) -> None:
    try:
        port.close()
    except Exception:  # pragma: no cover - closing a dead port
        pass


class Port(Protocol):
    """What the session needs of a port (a ``serial.Serial`` fits)."""

    @property
    def in_waiting(self) -> int:  # pragma: no cover
        """Bytes readable without blocking."""

    def read(self, size: int = 1) -> bytes:  # pragma: no cover
        """Up to ``size`` bytes, blocking at most the port's timeout."""

    def write(self, data: bytes) -> int | None:  # pragma: no cover
        """Send ``data`` (raises on a dead port)."""

    def close(self) -> None:  # pragma: no cover
        """Release the port."""


@dataclass
class SessionStats:
    """Counters of a :class:`RosserialSession` (read them any time)."""

    frames: int = 0  #: user-topic frames delivered to callbacks
    time_requests: int = 0  #: time requests answered
    negotiations: int = 0  #: completed negotiations (1 + re-negotiations)
    topic_requests: int = 0  #: request-topics frames sent
    logs: int = 0  #: device log messages forwarded
    unknown_topics: int = 0  #: frames on ids nobody negotiated
    bad_payloads: int = 0  #: frames whose payload did not decode
    link_losses: int = 0
    reconnects: int = 0
    cpu_seconds: float = 0.0  #: CPU time used by the reader thread so far
    last_frame: float = 0.0  #: clock of the last frame of any topic
    param_requests: int = 0  #: RequestParam frames from the device (topic 6)
    param_answers: int = 0  #: of them answered with values (the others empty: device defaults)
    service_calls: int = 0  #: service requests sent
    service_responses: int = 0  #: service responses received
    output_drops: int = 0  #: output buffers discarded on a fault (:meth:`RosserialSession.drop_output`)
    #: the device announced its topics unprompted while configured (more announcement bursts
    #: than request-topics sent): it rebooted (a gen2 firmware announces at boot)
    device_boots: int = 0


@dataclass
class _Sub:
    name: str
    msg: MessageDef
    callback: Callable[[bytes, float], None]
    topic_id: int | None = None
    seen: bool = False


@dataclass
class _Pub:
    name: str
    msg: MessageDef
    topic_id: int | None = None
    seen: bool = False


@dataclass
class _Service:
    name: str
    srv: ServiceDef
    request_id: int | None = None  #: the device's request subscriber (TopicInfo kind 3)
    response_id: int | None = None  #: the device's response publisher (TopicInfo kind 2)
    seen_request: bool = False
    seen_response: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)
    responses: int = 0
    response: bytes | None = None

    @property
    def seen(self) -> bool:
        return self.seen_request and self.seen_response

    @seen.setter
    def seen(self, value: bool) -> None:
        self.seen_request = self.seen_response = value


@dataclass
class _Events:
    on_configured: Callable[[], None] | None = None
    on_link_lost: Callable[[str], None] | None = None
    on_link_restored: Callable[[], None] | None = None
    on_idle: Callable[[float], None] | None = None
    on_error: Callable[[Exception], None] | None = None
    on_device_boot: Callable[[], None] | None = None


class RosserialSession:
    """A host-side rosserial node on one port (NodeHandle-like).

    ``open_port()`` returns a connected :class:`Port` (e.g.
    ``lambda: serial.serial_for_url(url, baudrate=230400, timeout=0.01)``);
    the session calls it again to reconnect after the port fails.  A port
    without read / write timeouts gets finite ones (:func:`bound_timeouts`).

    Declare topics, then :meth:`start` and :meth:`wait_configured`::

        s = RosserialSession(open_port)
        s.subscribe("/FI_Output/Right", FOOT_OUTPUT, on_output)   # a device publisher
        s.advertise("/FI_Input/Right", FOOT_INPUT)                 # a device subscriber
        s.start(); s.wait_configured(5.0)
        s.publish("/FI_Input/Right", payload)

    Callbacks run on the reader thread: ``callback(payload, t_arrival)`` where
    ``t_arrival`` is ``clock()`` [s] when the frame completed.  Keep them
    short; exceptions in them are logged, never kill the reader.

    Behaviour: request-topics is sent on start and again every
    ``renegotiate_after`` s while no negotiation has completed, and whenever
    the device falls silent that long (it reset, or dropped out of sync);
    while configured, an announcement re-negotiates when it changes a topic
    id or comes unprompted (the device booted: ``on_device_boot``), never
    when it is a late answer to an earlier request with the same ids;
    every time request (topic 10) is answered with ``time_source()``; device
    log messages go to the ``footpad.device`` logger (``logger_name``);
    a TopicInfo whose md5 differs from ours raises
    :class:`ChecksumMismatchError` from :meth:`wait_configured` (and is
    reported to ``on_error``); a port error closes the port, reports
    ``on_link_lost(reason)`` and retries ``open_port`` every
    ``reconnect_interval`` s.  :meth:`close` sends TX stop and closes.

    Services (the device's ``ros::ServiceServer``): :meth:`service` declares
    one; its request subscriber (TopicInfo kind 3) and response publisher
    (kind 2) are negotiated like topics, and :meth:`call` sends a request
    and waits for the response.  Parameter requests (topic 6,
    ``rosserial_msgs/RequestParam``) are answered at once from
    ``param_source(name)`` (a RequestParam response payload, or None); by
    default, and whenever the source has no value, with the empty answer,
    so a device never waits for its parameter timeout.

    Topics and services may be declared after :meth:`start` (e.g. once the
    firmware generation is known from :meth:`wait_announced`); call
    :meth:`request_topics` then."""

    def __init__(
        self,
        open_port: Callable[[], Port],
        *,
        renegotiate_after: float = 0.5,
        reconnect_interval: float = 0.25,
        max_payload: int = 1024,
        frame_timeout: float | None = 0.05,
        answer_time: bool = True,
        clock: Callable[[], float] = time.monotonic,
        time_source: Callable[[], float] = time.time,
        logger_name: str = "footpad.device",
        name: str = "rosserial",
        param_source: Callable[[str], bytes | None] | None = None,
    ) -> None:
        self._open_port = open_port
        self.renegotiate_after = float(renegotiate_after)
        self.reconnect_interval = float(reconnect_interval)
        self.answer_time = answer_time
        self._clock = clock
        self._time_source = time_source
        self.device_log = logging.getLogger(logger_name)
        self.name = name
        self.decoder = FrameDecoder(max_payload=max_payload, frame_timeout=frame_timeout)
        self.stats = SessionStats()
        self.events = _Events()
        self.param_source = param_source
        # declarations are replaced, never mutated, so the reader thread can
        # iterate them while the owner declares more
        self._subs: dict[str, _Sub] = {}
        self._pubs: dict[str, _Pub] = {}
        self._services: dict[str, _Service] = {}
        self._by_id: dict[int, _Sub] = {}
        self._responses: dict[int, _Service] = {}
        self._port: Port | None = None
        self._write_lock = threading.RLock()
        self._cond = threading.Condition()
        self._configured = False
        self._error: Exception | None = None
        self._link_reason = "not started"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_request = -1e9
        self._last_rx = 0.0
        #: every TopicInfo the device sent, by topic name (for diagnostics)
        self.announced: dict[str, TopicInfo] = {}
        #: every TopicInfo by (kind 0..3, name)
        self.announced_kinds: dict[tuple[int, str], TopicInfo] = {}
        self._since_request: dict[tuple[int, str], TopicInfo] = {}
        self._unanswered = 0  # request-topics frames sent and not answered by an announcement yet
        self._frames_at_request = 0

    # ------------------------------------------------------------ topics

    def subscribe(self, topic_name: str, msg: MessageDef, callback: Callable[[bytes, float], None]) -> None:
        """Receive the device publisher ``topic_name`` (TopicInfo on topic 0)."""
        self._subs = {**self._subs, topic_name: _Sub(topic_name, msg, callback)}

    def advertise(self, topic_name: str, msg: MessageDef) -> None:
        """Publish to the device subscriber ``topic_name`` (TopicInfo on topic 1)."""
        self._pubs = {**self._pubs, topic_name: _Pub(topic_name, msg)}

    def service(self, service_name: str, srv: ServiceDef) -> None:
        """Call the device's service server ``service_name`` (TopicInfo kinds 3 and 2)."""
        self._services = {**self._services, service_name: _Service(service_name, srv)}

    def _entries(self) -> list[Any]:
        """Every declared endpoint: device publishers, subscribers, services."""
        return [*self._subs.values(), *self._pubs.values(), *self._services.values()]

    def topic_ids(self) -> dict[str, int | None]:
        """Negotiated ids by topic name (None = not negotiated yet); a service
        appears as ``name`` (its request id) and ``name#response``."""
        out: dict[str, int | None] = {n: s.topic_id for n, s in self._subs.items()}
        out.update({n: p.topic_id for n, p in self._pubs.items()})
        for n, v in self._services.items():
            out[n] = v.request_id
            out[n + "#response"] = v.response_id
        return out

    def wait_announced(self, topic_name: str, timeout: float, kind: int = ID_PUBLISHER) -> TopicInfo:
        """Block until the device announced ``topic_name`` (TopicInfo of
        ``kind``, default a publisher) and return its TopicInfo (re-requesting
        topics every ``renegotiate_after``).  :class:`LinkError` after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                info = self.announced_kinds.get((kind, topic_name))
                if info is not None:
                    return info
                left = deadline - time.monotonic()
                if left <= 0:
                    seen = ", ".join(f"{n} ({i.message_type})" for n, i in self.announced.items())
                    where = f"link down: {self._link_reason}" if self._port is None else \
                        f"the device announced: {seen or 'nothing'}"
                    raise LinkError(f"{self.name}: no TopicInfo for {topic_name} within {timeout:g} s ({where})")
                self._cond.wait(min(left, 0.02))

    def send_request(self, service_name: str, request: bytes) -> None:
        """Send a service request without waiting for the response (exit and
        fault paths, which may run on the reader thread): on the last id the
        device announced, also during a re-negotiation.  :class:`LinkError`
        when the link is down or the service was never negotiated."""
        svc = self._services.get(service_name)
        if svc is None or svc.request_id is None:
            raise LinkError(f"{self.name}: service {service_name!r} not negotiated")
        self.write_frame(svc.request_id, request)
        self.stats.service_calls += 1

    def call(self, service_name: str, request: bytes, timeout: float = 0.5) -> bytes:
        """Call a negotiated device service: send ``request`` (the request
        payload) on its request id, wait for the response payload.  One call
        at a time per service.  :class:`LinkError` when the link is down, the
        service is not negotiated or no response came within ``timeout`` s."""
        svc = self._services.get(service_name)
        if svc is None:
            raise LinkError(f"{self.name}: service {service_name!r} was not declared")
        if not svc.lock.acquire(timeout=timeout):
            raise LinkError(f"{self.name}: service {service_name} busy for {timeout:g} s")
        try:
            if svc.request_id is None or not self.configured:
                raise LinkError(f"{self.name}: service {service_name} not negotiated with the device "
                                f"({'link down: ' + self._link_reason if self._port is None else 'negotiating'})")
            with self._cond:
                before = svc.responses
            self.write_frame(svc.request_id, request)
            self.stats.service_calls += 1
            deadline = time.monotonic() + timeout
            with self._cond:
                while svc.responses == before:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise LinkError(f"{self.name}: no response from service {service_name} within {timeout:g} s")
                    if self._port is None:
                        raise LinkError(f"{self.name}: link lost during the call of {service_name} "
                                        f"({self._link_reason})")
                    self._cond.wait(min(left, 0.02))
                assert svc.response is not None
                return svc.response
        finally:
            svc.lock.release()

    # --------------------------------------------------------- lifecycle

    @property
    def configured(self) -> bool:
        """Every declared topic has been negotiated and the link is up."""
        return self._configured and self._port is not None

    @property
    def link_up(self) -> bool:
        """The port is open (negotiated or not)."""
        return self._port is not None

    @property
    def link_reason(self) -> str:
        """Why the link is down (empty while up)."""
        return "" if self._port is not None else self._link_reason

    def start(self) -> None:
        """Open the port (errors raise :class:`LinkError`), request topics and
        start the reader thread."""
        if self._thread is not None:
            return
        try:
            self._port = bound_timeouts(self._open_port())
        except Exception as exc:
            raise LinkError(f"{self.name}: cannot open the port: {exc}") from exc
        self._request_topics(self._clock())
        self._thread = threading.Thread(target=self._run, name=f"{self.name}-reader", daemon=True)
        self._thread.start()

    def wait_configured(self, timeout: float) -> None:
        """Block until negotiation completed.  Raises the negotiation error
        (e.g. :class:`ChecksumMismatchError`) or :class:`LinkError` on timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self.configured:
                if self._error is not None:
                    raise self._error
                left = deadline - time.monotonic()
                if left <= 0:
                    missing = [n for n, i in self.topic_ids().items() if i is None]
                    where = f"link down: {self._link_reason}" if self._port is None else \
                        f"topics not negotiated: {', '.join(missing) or 'none'}"
                    if self._port is not None:
                        seen = ", ".join(f"{n} ({i.message_type})" for n, i in self.announced.items())
                        where += f"; the device announced: {seen or 'nothing'}"
                    raise LinkError(f"{self.name}: no rosserial negotiation within {timeout:g} s ({where}); "
                                    "is the firmware running, the port and baud rate right?")
                self._cond.wait(min(left, 0.05))
            if self._error is not None:
                raise self._error

    def close(self, tx_stop: bool = True) -> None:
        """Send TX stop (unless ``tx_stop=False``), stop the reader, close the port."""
        if tx_stop and self._port is not None:
            try:
                self.write_frame(ID_TX_STOP, b"")
            except LinkError:
                pass
        self._stop.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        with self._write_lock:
            port, self._port = self._port, None
            self._link_reason = "session closed"
        self._configured = False
        if port is not None:
            try:
                port.close()
            except Exception:  # pragma: no cover - closing a dead port
                pass

    @property
    def closed(self) -> bool:
        """:meth:`close` was called."""
        return self._stop.is_set()

    # ------------------------------------------------------------- writing

    def write_frame(self, topic_id: int, data: bytes) -> None:
        """Send one frame; :class:`LinkError` when the port is down or fails."""
        frame = encode_frame(topic_id, data)
        failure: Exception | None = None
        with self._write_lock:
            port = self._port
            if port is None:
                raise LinkError(f"{self.name}: link down ({self._link_reason})")
            try:
                port.write(frame)
            except Exception as exc:
                failure = exc
        if failure is not None:
            # outside the write lock: dropping the port reports the loss to the platform, which takes
            # its own lock -- held by a user thread that may be waiting for this write lock (a
            # deadlock the soak found when a starved firmware's pty filled up)
            reason = f"write failed: {failure}"
            self._drop_port(reason, port)
            raise LinkError(f"{self.name}: {reason}") from failure

    def publish(self, topic_name: str, payload: bytes, *, force: bool = False) -> None:
        """Send ``payload`` on a negotiated topic (:class:`LinkError` if the
        link is down or the topic is not negotiated).  ``force=True`` also
        sends during a re-negotiation on the last id the device announced
        (for safety messages: a rosserial device dispatches subscriber frames
        even while unconfigured)."""
        pub = self._pubs.get(topic_name)
        if pub is None:
            raise LinkError(f"{self.name}: topic {topic_name!r} was not advertised")
        tid = pub.topic_id
        if self._port is None:
            raise LinkError(f"{self.name}: link down ({self._link_reason})")
        if tid is None or not (self._configured or force):
            raise LinkError(f"{self.name}: topic {topic_name!r} not negotiated with the device yet")
        self.write_frame(tid, payload)

    def request_topics(self) -> None:
        """Ask the device to (re-)announce its topics."""
        self._request_topics(self._clock())

    def drop_output(self) -> bool:
        """Discard what was written to the port but not sent yet (pyserial's
        ``reset_output_buffer()``: the tty's output queue; on a USB CDC device
        that stopped reading, the bytes still on the host).  For a fault path:
        the next frame written is then the first the device can read.  Bytes
        already handed to the device side (its receive buffer, a pty's
        master, a TCP peer) cannot be recalled: hence the platforms write no
        effort into a link whose telemetry is late.  True if the port has
        such a buffer and it was reset."""
        with self._write_lock:
            port = self._port
            reset = getattr(port, "reset_output_buffer", None) if port is not None else None
            if reset is None:
                return False
            try:
                reset()
            except Exception as exc:  # a dead port: its close follows
                log.debug("%s: reset_output_buffer failed: %s", self.name, exc)
                return False
            self.stats.output_drops += 1
            return True

    def foreign_announcements(self) -> dict[tuple[int, str], TopicInfo]:
        """TopicInfo the device announced since the last request-topics for
        names this host did not declare, by (kind, name) (e.g. the other
        side's topics of a wrong-side firmware)."""
        declared = {n for n in (*self._subs, *self._pubs, *self._services)}
        return {k: v for k, v in self._since_request.items() if k[1] not in declared}

    def _request_topics(self, now: float) -> None:
        self._last_request = now
        self._since_request = {}
        self._unanswered += 1
        self._frames_at_request = self.stats.frames
        if not self._configured:
            for e in self._entries():
                e.seen = False
        self.stats.topic_requests += 1
        try:
            self.write_frame(ID_PUBLISHER, b"")
        except LinkError:
            pass

    # ------------------------------------------------------------- reader

    def _drop_port(self, reason: str, failed: Any = None) -> None:
        """Close the port and report the loss (never called with the write lock held).
        ``failed``: the port that failed (nothing happens if another one replaced it meanwhile)."""
        with self._write_lock:
            if failed is not None and self._port is not failed:
                return
            port, self._port = self._port, None
            if port is None:
                return
            self._link_reason = reason
        self._configured = False
        self.stats.link_losses += 1
        try:
            # nothing queued survives the link: and a tty's close would wait for it to drain
            reset = getattr(port, "reset_output_buffer", None)
            if reset is not None:
                reset()
        except Exception:
            pass
        log.warning("%s: link lost: %s", self.name, reason)
        self._emit(self.events.on_link_lost, reason)
        # closed off the caller's thread (a user loop or the reader): pyserial's socket:// close()
        # sleeps 0.3 s ("give the server some time") and a tty's close may wait for its output
        threading.Thread(target=_close_quietly, args=(port,), name=f"{self.name}-close", daemon=True).start()

    def _emit(self, cb: Callable[..., None] | None, *args: Any) -> None:
        if cb is None:
            return
        try:
            cb(*args)
        except Exception:  # a callback must never kill the reader
            log.exception("%s: event callback failed", self.name)

    def _run(self) -> None:
        last_open_try = 0.0
        while not self._stop.is_set():
            port = self._port
            now = self._clock()
            if port is None:
                if self._stop.wait(max(0.0, self.reconnect_interval - (now - last_open_try))):
                    break
                last_open_try = self._clock()
                try:
                    new = bound_timeouts(self._open_port())
                except Exception as exc:
                    log.debug("%s: reopen failed: %s", self.name, exc)
                    continue
                with self._write_lock:
                    if self._stop.is_set():
                        new.close()
                        break
                    self._port = new
                self.decoder.reset()
                self._unanswered = 0  # a new port: nothing is outstanding on it
                self.stats.reconnects += 1
                log.info("%s: port reopened, negotiating", self.name)
                self._last_rx = self._clock()
                self._request_topics(self._last_rx)
                self._emit(self.events.on_link_restored)
                continue
            try:
                data = _read_chunk(port)
            except Exception as exc:
                if self._stop.is_set():
                    break
                self._drop_port(f"read failed: {exc}")
                continue
            now = self._clock()
            if data:
                self._last_rx = now
                for frame in self.decoder.feed(data, now):
                    self._dispatch(frame)
            self._housekeeping(now)
            self.stats.cpu_seconds = time.thread_time()

    def _housekeeping(self, now: float) -> None:
        silent = now - self._last_rx
        if self._configured and silent > self.renegotiate_after:
            log.info("%s: device silent for %.2f s, re-negotiating", self.name, silent)
            self._configured = False
        if not self._configured and now - self._last_request > self.renegotiate_after:
            self._request_topics(now)
        self._emit(self.events.on_idle, now)

    def _dispatch(self, frame: Frame) -> None:
        self.stats.last_frame = frame.t
        tid = frame.topic
        sub = self._by_id.get(tid)
        if sub is not None:
            if self._configured:
                self.stats.frames += 1
                try:
                    sub.callback(frame.data, frame.t)
                except Exception:
                    log.exception("%s: callback for %s failed", self.name, sub.name)
            return
        svc = self._responses.get(tid)
        if svc is not None:
            self.stats.service_responses += 1
            with self._cond:
                svc.response = frame.data
                svc.responses += 1
                self._cond.notify_all()
            return
        if tid == ID_TIME:
            self.stats.time_requests += 1
            if self.answer_time:
                try:
                    self.write_frame(ID_TIME, encode_time(self._time_source()))
                except LinkError:
                    pass
        elif tid in (ID_PUBLISHER, ID_SUBSCRIBER, ID_SERVICE_RESPONSE, ID_SERVICE_REQUEST):
            self._on_topic_info(tid, frame.data)
        elif tid == ID_LOG:
            try:
                d = LOG.decode(frame.data)
            except ProtocolError:
                self.stats.bad_payloads += 1
                return
            self.stats.logs += 1
            self.device_log.log(LOG_LEVELS.get(d["level"], logging.INFO), "%s: %s", self.name, d["msg"])
        elif tid == ID_PARAMETER_REQUEST:
            self._on_param_request(frame.data)
        else:
            self.stats.unknown_topics += 1

    def _on_param_request(self, data: bytes) -> None:
        """Answer a RequestParam at once: the source's value or the empty
        answer (never silence: the device would block for its 1 s timeout)."""
        self.stats.param_requests += 1
        try:
            name = str(REQUEST_PARAM.request.decode(data)["name"])
        except ProtocolError:
            self.stats.bad_payloads += 1
            name = ""
        answer: bytes | None = None
        if name and self.param_source is not None:
            try:
                answer = self.param_source(name)
            except Exception:
                log.exception("%s: parameter source failed for %s", self.name, name)
        if answer:
            self.stats.param_answers += 1
        log.debug("%s: parameter %s -> %s", self.name, name, "value" if answer else "empty (device default)")
        try:
            self.write_frame(ID_PARAMETER_REQUEST, answer or EMPTY_PARAM_ANSWER)
        except LinkError:
            pass

    def _on_topic_info(self, kind: int, data: bytes) -> None:
        try:
            info = TopicInfo.decode(data)
        except ProtocolError as exc:
            self.stats.bad_payloads += 1
            log.debug("%s: bad TopicInfo: %s", self.name, exc)
            return
        with self._cond:
            self.announced[info.topic_name] = info
            self.announced_kinds[(kind, info.topic_name)] = info
            # the newest announcement of a message type wins (a build flashed back replaces the foreign one)
            self._since_request = {**{k: v for k, v in self._since_request.items()
                                      if not (k[0] == kind and v.message_type == info.message_type)},
                                   (kind, info.topic_name): info}
            self._cond.notify_all()
        if kind == ID_PUBLISHER and info.message_type in {s.msg.type for s in self._subs.values()}:
            # one announcement burst per request-topics (its publisher of our telemetry type, whatever
            # its name): a burst nobody asked for while configured is a device that booted (a gen2
            # firmware announces at boot; a stalled one answers its queued requests late, still asked)
            if self._unanswered > 0 and self.stats.frames - self._frames_at_request > 50:
                self._unanswered = 0  # telemetry flowed since: those requests were lost (e.g. at another baud)
            if self._unanswered > 0:
                self._unanswered -= 1
            elif self._configured:
                self.stats.device_boots += 1
                log.info("%s: device announced %s unprompted: it rebooted, re-negotiating", self.name,
                         info.topic_name)
                self._configured = False
                self._emit(self.events.on_device_boot)
        entry: Any
        if kind in (ID_SERVICE_RESPONSE, ID_SERVICE_REQUEST):
            entry = self._services.get(info.topic_name)
            expected = None if entry is None else \
                (entry.srv.response if kind == ID_SERVICE_RESPONSE else entry.srv.request)
        else:
            table: dict[str, Any] = self._subs if kind == ID_PUBLISHER else self._pubs
            entry = table.get(info.topic_name)
            expected = None if entry is None else entry.msg
        if entry is None or expected is None:
            what = {ID_PUBLISHER: "publishes", ID_SUBSCRIBER: "subscribes", ID_SERVICE_RESPONSE: "serves",
                    ID_SERVICE_REQUEST: "serves"}[kind]
            log.debug("%s: device %s %s (%s), not used by this host", self.name, what, info.topic_name,
                      info.message_type)
            return
        if info.md5sum != expected.md5 or info.message_type != expected.type:
            part = {ID_SERVICE_RESPONSE: "service response", ID_SERVICE_REQUEST: "service request"}.get(kind, "topic")
            err = ChecksumMismatchError(
                f"{self.name}: {part} {info.topic_name}: the device advertises {info.message_type} md5 {info.md5sum}, "
                f"the host expects {expected.type} md5 {expected.md5}; the firmware and the host's message "
                "definitions differ (wrong firmware build or message profile?)")
            with self._cond:
                self._error = err
                self._cond.notify_all()
            self._emit(self.events.on_error, err)
            return
        if isinstance(entry, _Service):
            old = entry.response_id if kind == ID_SERVICE_RESPONSE else entry.request_id
            # the same id again is a late answer to a request sent while negotiating: nothing changed
            if self._configured and old is not None and old != info.topic_id:
                log.info("%s: device re-announced service %s, re-negotiating", self.name, info.topic_name)
                self._configured = False
            if kind == ID_SERVICE_RESPONSE:
                if old is not None:
                    self._responses.pop(old, None)
                self._responses[info.topic_id] = entry
                entry.response_id = info.topic_id
                entry.seen_response = True
            else:
                entry.request_id = info.topic_id
                entry.seen_request = True
            self._check_complete()
            return
        if self._configured and entry.topic_id is not None and entry.topic_id != info.topic_id:
            log.info("%s: device re-announced %s (id %d), re-negotiating", self.name, info.topic_name, info.topic_id)
            self._configured = False
        if kind == ID_PUBLISHER:
            if entry.topic_id is not None:
                self._by_id.pop(entry.topic_id, None)
            self._by_id[info.topic_id] = entry
        entry.topic_id = info.topic_id
        entry.seen = True
        self._check_complete()

    def _check_complete(self) -> None:
        """Negotiation completes when every declared endpoint was announced."""
        entries = self._entries()
        if all(e.seen for e in entries):
            for e in entries:
                e.seen = False
            if self._configured:
                return  # a repeated answer with the same ids: nothing to negotiate
            with self._cond:
                self._error = None
                self._configured = True
                self.stats.negotiations += 1
                self._cond.notify_all()
            log.info("%s: negotiated %s", self.name, self.topic_ids())
            self._emit(self.events.on_configured)
