"""The ``ros2:`` backend: a platform served on the network, with the same Platform API.

URL::

    ros2:/footpad/right                    the platform footpad serve publishes under /footpad/right
    ros2:/footpad/right?domain=3&side=right&timeout=10
    ros2:/footpad/left?interface=eth0&peers=192.168.1.20,127.0.0.1

=============  =========  ======================================================
parameter      default    meaning
=============  =========  ======================================================
``domain``     0          DDS domain id (``ROS_DOMAIN_ID``)
``side``       from the   ``left`` / ``right``: the spec used for kinematics and
               namespace  the local supervisor (the namespace's last word, else
               or status  the server's status)
``timeout``    10         seconds to wait for the server at open and for a
                          service reply (``home`` may take up to 12 x this)
``interface``  lo         network interface for discovery and traffic
``peers``      127.0.0.1  comma-separated unicast discovery peers
``lockstep``   0          1: the server runs the twin in lockstep; ``step()``
                          asks for one period (``lockstep_cmd``), ``read()``
                          waits for it (the split demo)
``lag``        0          lockstep only: ``read()`` returns the state of ``lag``
                          periods before the last one asked for (a pipeline:
                          the server steps those periods while this side
                          computes; a transport delay of ``lag`` periods)
=============  =========  ======================================================

State comes from ``ns/joint_states``, ``ns/wrench`` and ``/diagnostics``
(mode, homed, faults); ``_write_effort`` publishes ``ns/effort_cmd``.  The
local supervisor runs too (safety on both ends): effort is limited here
and again by the server's supervisor, and the server ramps a stale command
to zero on its own, so a client that dies leaves no force applied.  Faults
the server reports latch here as well; :meth:`RemotePlatform.clear_faults`
clears both ends.  ``home()``, ``center()``, ``enable()``, ``disable()``,
``estop()`` call the server's services.

The time base of ``state.t`` is ROS time (the server's wall clock, seconds
since the epoch), or the twin's simulated time with ``lockstep=1``.

Lockstep is deterministic: ``read()`` returns exactly the state stamped
``t0 + (n - lag) * period`` after ``n`` periods were asked for (``t0`` the
first state; never a newer or an older one, whatever the timing), so one
simulated timeline runs on both ends with no period skipped or repeated.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError, FaultError, StateError, URLError
from footpad.model.spec import N_JOINTS, PlatformSpec
from footpad.platform import Platform
from footpad.registry import ParsedURL
from footpad.state import Capabilities, DeviceReading, Fault, FaultCode

_OPTIONS = ("network",)
_CODES = {c.value: c for c in FaultCode}


class RemotePlatform(Platform):
    """A platform served by ``footpad serve`` (or any ROS 2 node with the same topics)."""

    def __init__(self, spec: PlatformSpec, url: str, client: Any, *, timeout: float = 10.0,
                 lockstep: bool = False, safety: Any = None, period: float = 0.001, lag: int = 0) -> None:
        super().__init__(spec, url, period=period, safety=safety)
        self.client = client
        self.timeout = float(timeout)
        self.lockstep = bool(lockstep)
        if lag < 0 or (lag and not self.lockstep):
            raise CommandError(f"{url}: lag={lag}: a lag of periods needs lockstep=1 (and lag >= 0)")
        self.lag = int(lag)
        status = client.status
        self.capabilities = Capabilities(host_homing=False, wrench_sensor=bool(status and status.wrench_sensor),
                                         lockstep=self.lockstep)
        self._tau = np.zeros(N_JOINTS)
        self._steps_requested = 0
        self._unsent = 0  # lockstep periods asked for by step() and not sent yet
        self._t0: float | None = None  # simulated time of the first lockstep sample
        self._seen_stamp = -math.inf
        self._fresh = False
        if self.lockstep:
            if not client.wait_joint_state(self.timeout):
                raise StateError(f"{url}: no joint state from the lockstep server within {self.timeout:.0f} s")
            self._t0 = client.joint_arrays()[0]
            client.js_queue.append((self._t0, client.joint_state))
            if client.wrench is not None:
                client.wrench_queue.append((_stamp(client.wrench), client.wrench))

    # ------------------------------------------------------------- device

    def _expected_t(self) -> float:
        assert self._t0 is not None
        return self._t0 + self._steps_requested * self.period

    def flush(self) -> None:
        """Lockstep: send the periods :meth:`step` asked for as one ``lockstep_cmd`` (the current
        effort, then that many periods) without waiting; :meth:`read` does it by itself."""
        if self.lockstep and self._unsent:
            self.client.send_lockstep(self._unsent, self._tau)
            self._unsent = 0

    def _await_lockstep(self, lag: int | None = None) -> None:
        """Send what :meth:`step` asked for, then wait for the state ``lag`` periods before
        the newest asked for (exactly that stamp) and make it the client's current sample."""
        self.flush()
        assert self._t0 is not None
        want = max(self._t0, self._expected_t() - (self.lag if lag is None else lag) * self.period)
        tol = 0.5 * self.period
        deadline = time.monotonic() + self.timeout
        c = self.client
        need_wrench = self.capabilities.wrench_sensor
        while True:
            c.take_states()
            js = _pick(c.js_queue, want, tol)
            w = _pick(c.wrench_queue, want, tol) if need_wrench else None
            if js is not None and (w is not None or not need_wrench):
                c.joint_state = js
                if w is not None:
                    c.wrench = w
                return
            if time.monotonic() > deadline:
                raise StateError(f"{self.url}: lockstep state for t={want:.3f} s not received within "
                                 f"{self.timeout:.0f} s (server gone?)")
            c.state_waitset.wait(int(50e6))  # wakes on the next joint state or wrench

    def sync(self) -> None:
        """Lockstep: send every period asked for and wait until the server has run them all
        (the newest state, whatever ``lag`` is)."""
        if self.lockstep:
            with self._lock:
                self._await_lockstep(lag=0)

    def _read_device(self) -> DeviceReading:
        c = self.client
        if self.lockstep:
            self._await_lockstep()
        else:
            c.poll()
        t, q, dq, effort = c.joint_arrays()
        fresh = t != self._seen_stamp
        self._seen_stamp = t
        st = c.status
        wrench = np.full(6, np.nan)
        if c.wrench is not None and self.capabilities.wrench_sensor:
            f, tq = c.wrench.wrench.force, c.wrench.wrench.torque
            wrench = np.array([f.x, f.y, f.z, tq.x, tq.y, tq.z])
        faults: tuple[Fault, ...] = ()
        homed = np.zeros(N_JOINTS, dtype=bool)
        limits: tuple[str, ...] = ()
        remote_mode = "unknown"
        if st is not None:
            homed = np.array((list(st.homed) + [False] * N_JOINTS)[:N_JOINTS], dtype=bool)
            limits = tuple(f"remote:{x}" for x in st.limits)
            remote_mode = st.mode
            faults = tuple(Fault(code=_CODES.get(code, FaultCode.DEVICE), cause=f"remote: {cause}", t=self.clock())
                           for code, cause in st.faults)
        if not np.all(np.isfinite(q)):
            q = np.zeros(N_JOINTS) if self._newest is None else self._newest.q.copy()
            dq = np.zeros(N_JOINTS)
            effort = np.zeros(N_JOINTS)
            fresh = False
        if not (np.isfinite(dq).all() and np.isfinite(effort).all()):
            dq, effort = np.nan_to_num(dq), np.nan_to_num(effort)
        return DeviceReading(t=t if math.isfinite(t) else self.clock(), q=q, dq=dq,
                             wrench=wrench, effort=effort, homed=homed, faults=faults,
                             limits_active=limits, device_state=f"remote {remote_mode}", fresh=fresh)

    def _write_effort(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        self._tau = np.array(tau, dtype=float)
        if not self.lockstep:
            self.client.send_effort(self._tau)
        return self._tau.copy()

    def _close_device(self) -> None:
        try:
            if self.lockstep:
                self.client.send_lockstep(max(1, self._unsent), np.zeros(N_JOINTS))
            else:
                self.client.send_effort(np.zeros(N_JOINTS))
        finally:
            self.client.close()

    def clock(self) -> float:
        """ROS time [s] (wall clock since the epoch); the twin's simulated time in lockstep."""
        if self.lockstep:
            return self._expected_t() if self._t0 is not None else 0.0
        return time.time()

    # ----------------------------------------------------------- the loop

    def step(self) -> None:
        """Realtime: wait for the next state sample (at most 3 periods), then run the cycle.
        Lockstep: one more period with the current effort, sent by :meth:`flush` or the next
        :meth:`read` (which waits for it); returns at once."""
        if self.lockstep:
            self._check_open()
            self._steps_requested += 1
            self._unsent += 1
            return
        got = self.client.wait_joint_state(3 * self.period)
        with self._lock:
            self._check_open()
            if got:
                self._cycle()
            else:
                self._decide(None)  # no new sample: the supervisor still runs (stale telemetry)

    # ------------------------------------------------------ remote actions

    def _call(self, service: str, timeout: float | None = None) -> str:
        ok, message = self.client.call(service, timeout or self.timeout)
        if not ok:
            raise StateError(f"{self.url}: remote {service} failed: {message}")
        return message

    def home(self, **options: Any) -> Any:
        """Home the served platform (its own procedure, run by the server)."""
        if options:
            raise CommandError(f"remote home takes no options (got {', '.join(options)}); home on the server")
        message = self._call("home", 12 * self.timeout)
        self.client.wait_status(lambda s: all(s.homed[i] for i in range(N_JOINTS) if self.spec.joints.actuated[i]),
                                self.timeout, "homed joints")
        self.read()
        return message

    def center(self, target: ArrayLike | None = None, **options: Any) -> Any:
        """Center the served platform (its default target).  The server leaves it enabled and
        holding the centre; ``enable=True`` enables this end too (command within the watchdog
        period), otherwise the server is disabled again (zero effort)."""
        enable = bool(options.pop("enable", False))
        if target is not None or options:
            raise CommandError("remote center moves to the server's default centre and takes only enable=")
        message = self._call("center", 6 * self.timeout)
        if enable:
            self.client.wait_status(lambda s: s.mode == "enabled", self.timeout, "mode enabled")
            self.read()
            Platform.enable(self)
        else:
            self._call("disable")
        return message

    def enable(self) -> None:
        """Enable the served platform, then this one (effort ramps in on both ends)."""
        with self._lock:
            self._check_open()
            if self._supervisor.faults:
                raise FaultError("cannot enable with latched faults: " + "; ".join(map(str, self._supervisor.faults)))
        self._call("enable")
        self.client.wait_status(lambda s: s.mode == "enabled", self.timeout, "mode enabled")
        self.read()
        super().enable()

    def disable(self) -> None:
        """Disable both ends (zero effort)."""
        super().disable()
        if not self.closed:
            try:
                self._call("disable")
            except Exception:  # the local side is off already; a dead link cannot apply effort
                pass

    def estop(self, reason: str = "software e-stop") -> None:
        """Latch an e-stop here and on the server."""
        super().estop(reason)
        try:
            self.client.call("estop", self.timeout)
        except Exception:
            pass

    def clear_faults(self) -> None:
        """Clear the server's faults, wait until it reports none, then clear here."""
        self._call("clear_faults")
        self.client.wait_status(lambda s: not s.faults, self.timeout, "no faults")
        with self._lock:
            self._newest = None  # the cached sample still carries the remote faults
        super().clear_faults()


def _stamp(m: Any) -> float:
    """Header stamp of ``m`` [s]."""
    return float(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)


def _pick(queue: Any, want: float, tol: float) -> Any:
    """The message stamped ``want`` (within ``tol``) from a stamp-ordered ``queue`` of
    ``(stamp, message)``; older entries are dropped, the one found stays (a lag may read it twice)."""
    while queue and queue[0][0] < want - tol:
        queue.popleft()
    if queue and queue[0][0] <= want + tol:
        return queue[0][1]
    return None


def _network(parsed: ParsedURL, options: dict[str, Any]) -> Any:
    from footpad.net.dds import NetworkConfig, NetworkError

    net = options.pop("network", None)
    domain = parsed.take_int("domain", 0 if net is None else net.domain, minimum=0)
    interface = parsed.take("interface")
    peers = parsed.take("peers")
    if net is not None and interface is None and peers is None:
        return NetworkConfig(net.interface, net.peers, net.multicast, domain, net.max_participants)
    try:
        return NetworkConfig(interface=interface or "lo",
                             peers=tuple(p.strip() for p in (peers or "127.0.0.1").split(",") if p.strip()),
                             domain=domain)
    except NetworkError as exc:
        raise URLError(f"{parsed.raw}: {exc}") from None


def open_ros2(parsed: ParsedURL, *, spec: PlatformSpec | None = None, safety: Any = None,
              **options: Any) -> RemotePlatform:
    """Factory of the ``ros2`` scheme (see the module docstring for the URL)."""
    from footpad.net.client import PlatformClient
    from footpad.net.dds import NetworkError, check_namespace

    unknown = sorted(set(options) - set(_OPTIONS))
    if unknown:
        raise CommandError(f"open ros2: unknown option(s) {', '.join(unknown)}; accepted: {', '.join(_OPTIONS)}")
    try:
        ns = check_namespace(parsed.target or "/footpad/right")
    except NetworkError as exc:
        raise URLError(f"{parsed.raw}: {exc}") from None
    side = parsed.take("side", None, choices=("left", "right"))
    timeout = parsed.take_float("timeout", 10.0, minimum=0.1)
    lockstep = parsed.take_bool("lockstep", False)
    lag = parsed.take_int("lag", 0, minimum=0)
    network = _network(parsed, dict(options))
    parsed.finish()
    client = PlatformClient(ns, network, reliable_state=lockstep)
    try:
        client.wait_connected(timeout)
        status = client.status
        if side is None:
            last = ns.rsplit("/", 1)[-1]
            side = last if last in ("left", "right") else (status.side if status and status.side else None)
        if side not in ("left", "right"):
            raise URLError(f"{parsed.raw}: cannot tell the side from the namespace or the server; add ?side=right")
        if spec is not None and spec.side != side:
            raise URLError(f"{parsed.raw}: the spec given is for the {spec.side} platform, the server's is {side}")
        period = status.period if status is not None and math.isfinite(status.period) else 0.001
        return RemotePlatform(spec or PlatformSpec.paper(side), parsed.raw, client, timeout=timeout,  # type: ignore[arg-type]
                              lockstep=lockstep, safety=safety, period=period, lag=lag)
    except BaseException:
        client.close()
        raise


__all__ = ["RemotePlatform", "open_ros2"]
