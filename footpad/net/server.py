"""``footpad serve`` as a Python API: any platform (or pair) as a ROS 2 node.

The :class:`Server` keeps the device loop in this process and spawns one
network process (:mod:`footpad.net.node`) that does every DDS operation.
Per cycle the device loop only packs the state into a shared-memory ring
(a precompiled ``struct``, a few microseconds), rings a non-blocking pipe
and reads the command ring: it never waits on the network, and a frozen or
vanished subscriber cannot slow it.

Commands from the network go through the platform's one write path, so
its supervisor decides what reaches the plant exactly as for a local call:
``force_cmd`` becomes ``command_force`` (``J_p^T F + g(q)`` at the current
q, re-evaluated every cycle while the command is fresh), ``effort_cmd``
becomes ``command_effort``.  A command older than
``ServeOptions.command_timeout`` (default 50 ms) is *stale*: its effort
ramps linearly to zero over ``ramp_down`` (50 ms) and zero is held, so a
killed client or a network partition leaves no force applied within 0.1 s
(the supervisor's own watchdog period) of the last command.

Example::

    import footpad
    from footpad.net import Server

    with footpad.open("sim://right") as p, Server(p) as server:   # /footpad/right
        server.serve_forever()          # until Ctrl-C (KeyboardInterrupt)
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any, Callable, Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from footpad.errors import FootpadError
from footpad.net.dds import LOOPBACK, NetworkConfig, NetworkError, check_namespace
from footpad.net.node import PortSpec
from footpad.net.shm import ESTOP, FORCE, LOCKSTEP, Channel
from footpad.platform import Platform
from footpad.state import FaultCode, Mode, PlatformState

PreStep = Callable[[Platform], None]
_ZERO5 = np.zeros(5)


@dataclass(frozen=True)
class ServeOptions:
    """How a :class:`Server` runs.

    ``rate`` [Hz]: state publication rate (None: every device cycle, 1 kHz
    on the twin); ``command_timeout`` [s]: a command older than this is
    stale; ``ramp_down`` [s]: a stale command's effort ramps to zero over
    this; ``lockstep``: twins only advance when a ``lockstep_cmd`` asks
    (the split demo); otherwise a lockstep twin is paced to the wall clock;
    ``diag_period`` [s]: ``/diagnostics`` period (also sent on every
    change); ``start_timeout`` [s]: how long the network process may take
    to come up.  ``priority`` (opt-in, Linux, root or CAP_SYS_NICE): run the
    device loop's thread under ``SCHED_FIFO`` at this priority (2..99) and
    every thread of the network process one below, while serving (restored
    on :meth:`Server.close`); None (default): the ordinary scheduler.
    ``network_nice`` (0..19, default 5): the network process lowers its own
    scheduling priority by this nice increment before it starts DDS (every
    thread it creates inherits it; no privilege needed), so on a busy
    machine the device loop gets the CPU first; 0 keeps the device loop's."""

    rate: float | None = None
    command_timeout: float = 0.05
    ramp_down: float = 0.05
    lockstep: bool = False
    diag_period: float = 0.1
    start_timeout: float = 30.0
    record_stamps: bool = False  #: keep published stamps and hop times (benchmarks: loss, per-hop latency)
    priority: int | None = None
    network_nice: int = 5

    def __post_init__(self) -> None:
        if self.rate is not None and not self.rate > 0:
            raise FootpadError(f"rate must be positive, got {self.rate!r} Hz")
        if not (self.command_timeout > 0 and self.ramp_down >= 0):
            raise FootpadError("command_timeout must be > 0 s and ramp_down >= 0 s")
        if self.priority is not None and not 2 <= self.priority <= 99:
            raise FootpadError(f"priority must be 2..99 (SCHED_FIFO; the network process gets one less), "
                               f"got {self.priority!r}")
        if type(self.network_nice) is not int or not 0 <= self.network_nice <= 19:
            raise FootpadError(f"network_nice must be an integer 0..19 (a nice increment), got {self.network_nice!r}")


@dataclass(frozen=True)
class StaleRamp:
    """The stale-command ramp (pure; time is an input): full effort while
    the command is younger than ``timeout`` [s], then linearly to zero over
    ``ramp`` [s]."""

    timeout: float
    ramp: float

    def factor(self, now: float, received: float) -> float:
        """Scale of the held command at ``now`` for a command received at ``received`` [s, same clock]."""
        age = now - received
        if age <= self.timeout:
            return 1.0
        if self.ramp <= 0.0:
            return 0.0
        return max(0.0, 1.0 - (age - self.timeout) / self.ramp)

    @property
    def zero_after(self) -> float:
        """Age [s] of the last command from which the effort is exactly zero."""
        return self.timeout + self.ramp


@dataclass
class _Held:
    kind: int  #: FORCE or EFFORT
    values: list[float]
    received: float  #: CLOCK_MONOTONIC [s] when the network process took it
    stamp: float  #: sender's header stamp [s, ROS time] (force_cmd), 0 otherwise
    picked: float = 0.0  #: CLOCK_MONOTONIC [s] when the device loop took it from the ring


@dataclass
class _Served:
    """One platform inside the server."""

    platform: Platform
    port: PortSpec
    channel: Channel
    every: int
    pre_step: PreStep | None = None
    k: int = 0
    cmd_next: int = 0
    latest: _Held | None = None  #: the newest command taken from the ring
    taken: _Held | None = None  #: the newest command poll() has seen
    active: _Held | None = None  #: the command being applied (None: none, or stale and ramped out)
    holding_zero: bool = False
    applied_on: PlatformState | None = None  #: the sample the active command was last written on
    applied_f: float = -1.0  #: and the stale-ramp factor it was written with
    lockstep_queue: deque = field(default_factory=deque)
    refused: int = 0
    last_refusal: str = ""
    estops: int = 0
    status_key: Any = None
    status_limits: tuple[str, ...] = ()
    status_t: float = 0.0
    last_state: PlatformState | None = None
    latency_force: list[float] = field(default_factory=list)  #: stamp -> applied [s]
    latency_received: list[float] = field(default_factory=list)  #: network process took it -> applied [s]
    latency_picked: list[float] = field(default_factory=list)  #: network process took it -> device loop took it [s]
    applied_commands: int = 0
    stamps: list[float] = field(default_factory=list)  #: published stamps (ServeOptions.record_stamps)
    applied_at: list[float] = field(default_factory=list)  #: CLOCK_MONOTONIC [s] of each new command's write
    step_starts: list[float] = field(default_factory=list)  #: CLOCK_MONOTONIC [s] of each paced step (record_stamps)


class Server:
    """Serve ``platforms`` (one :class:`~footpad.platform.Platform`, a
    :class:`~footpad.pair.PlatformPair` or a sequence) over DDS.

    ``namespace``: for one platform its ROS namespace (default
    ``/footpad/<side>``); for several, a prefix (default ``/footpad``) under
    which each gets ``<prefix>/<side>``; or a sequence, one per platform.
    ``network``: discovery (loopback by default).  ``pre_step``: called with
    a platform before each of its steps (simulation extras such as the
    task's sole)."""

    def __init__(self, platforms: Any, namespace: str | Sequence[str] | None = None, *,
                 options: ServeOptions | None = None, network: NetworkConfig = LOOPBACK,
                 pre_step: dict[str, PreStep] | None = None) -> None:
        plats = _platform_list(platforms)
        self.options = opts = options or ServeOptions()
        self.network = network
        self.namespaces = _namespaces(plats, namespace)
        self._served: list[_Served] = []
        for p, ns in zip(plats, self.namespaces):
            if opts.lockstep and not p.capabilities.lockstep:
                raise FootpadError(f"{p.url}: lockstep serving needs a lockstep backend (the twin)")
            every = 1 if opts.rate is None else max(1, round(1.0 / (opts.rate * p.period)))
            port = PortSpec(namespace=ns, side=p.spec.side, url=p.url, spec=p.spec,
                            wrench=bool(p.capabilities.wrench_sensor), lockstep=opts.lockstep,
                            trace=opts.record_stamps)
            s = _Served(platform=p, port=port, channel=Channel.create(), every=every,
                        pre_step=(pre_step or {}).get(ns))
            self._served.append(s)
        self._ramp = StaleRamp(opts.command_timeout, opts.ramp_down)
        self._control: Any = None
        self._proc: Any = None
        self._hooks: list[tuple[Platform, Any]] = []
        self._next_tick: float | None = None
        self._cycles = 0
        self._cycle_work = np.zeros(1 << 17)
        self._stop = threading.Event()
        self._last_busy = time.monotonic()
        self._last_publish = 0.0
        self.child_pid: int | None = None
        self._saved_sched: tuple[int, Any] | None = None  # the device loop thread's policy before priority

    # ------------------------------------------------------------ lifecycle

    def start(self) -> "Server":
        """Spawn the network process and hook into every platform's cycle.
        Raises :class:`NetworkError` if it does not come up in ``start_timeout``."""
        if self._proc is not None:
            return self
        parent_sock, child_sock = socket.socketpair()
        self._control = parent = Connection(parent_sock.detach())
        child_fd = child_sock.detach()
        fds = [child_fd] + [fd for s in self._served for fd in s.channel.fds()]
        env = dict(os.environ)
        env.pop("CYCLONEDDS_URI", None)  # the configuration is the NetworkConfig, nothing else
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "footpad.net", str(child_fd)], pass_fds=fds,
                                          env=env, start_new_session=False)
        finally:
            os.close(child_fd)
        parent.send(([s.port for s in self._served], [s.channel.handles() for s in self._served], self.network,
                     self.options.diag_period, self.options.network_nice))
        if not parent.poll(self.options.start_timeout):
            self.close()
            raise NetworkError(f"the network process did not start within {self.options.start_timeout:.0f} s")
        try:
            kind, value = parent.recv()
        except EOFError:
            self.close()
            raise NetworkError("the network process died while starting (see its message above)") from None
        if kind != "ready":
            self.close()
            raise NetworkError(f"the network process failed: {value}")
        self.child_pid = int(value)
        if self.options.priority is not None:
            self._set_priority(self.options.priority)
        for s in self._served:
            if not self.options.lockstep:  # lockstep: _lockstep() does the hook's work once per command
                hook = self._make_hook(s)
                s.platform.add_cycle_hook(hook)
                self._hooks.append((s.platform, hook))
            self._post_status(s, s.platform.read(), force=True)
        return self

    def _set_priority(self, prio: int) -> None:
        """SCHED_FIFO ``prio`` for this (the device loop's) thread, ``prio - 1`` for every thread of
        the network process (``ServeOptions.priority``)."""
        try:
            self._saved_sched = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            for tid in os.listdir(f"/proc/{self.child_pid}/task"):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(prio - 1))
        except (AttributeError, OSError) as exc:
            self.close()
            raise FootpadError(f"real-time priority {prio} refused ({exc}): it needs Linux and root, "
                               "CAP_SYS_NICE or an rtprio limit (ulimit -r); serve without it") from None

    def close(self) -> None:
        """Stop the network process and unhook (the platforms stay open; close them yourself)."""
        saved, self._saved_sched = self._saved_sched, None
        if saved is not None:
            try:
                os.sched_setscheduler(0, saved[0], saved[1])
            except OSError:  # pragma: no cover
                pass
        for p, hook in self._hooks:
            p.remove_cycle_hook(hook)
        self._hooks.clear()
        if self._control is not None:
            try:
                self._control.send(("stop",))
            except (OSError, BrokenPipeError):
                pass
        if self._proc is not None:
            try:
                self._proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self._proc.terminate()
                try:
                    self._proc.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
            self._proc = None
        if self._control is not None:
            self._control.close()
            self._control = None
        for s in self._served:
            s.channel.close()

    def __enter__(self) -> "Server":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def platforms(self) -> list[Platform]:
        """The served platforms, in namespace order."""
        return [s.platform for s in self._served]

    # ------------------------------------------------------------ the cycle

    def _make_hook(self, s: _Served) -> Callable[[Platform, PlatformState], None]:
        ring, bell, cmds = s.channel.state, s.channel.state_bell, s.channel.commands
        lockstep = self.options.lockstep
        record = self.options.record_stamps
        wall = time.time

        def hook(p: Platform, st: PlatformState) -> None:
            s.last_state = st
            if cmds.count() != s.cmd_next:  # also while a procedure blocks the loop (estop acts every cycle)
                self._drain_commands(s)
                if s.latest is not s.taken and p.mode is Mode.ENABLED:
                    self._apply_new(s)  # at once, on the sample just decided on: no wait for the next cycle
            if not lockstep:
                s.k += 1
                if s.k >= s.every:
                    s.k = 0
                    stamp = wall()
                    ring.write(_record(st, stamp))
                    bell.ring()
                    if record:
                        s.stamps.append(stamp)
            self._post_status(s, st)

        return hook

    def _post_status(self, s: _Served, st: PlatformState, force: bool = False) -> None:
        """Post the status bulletin when mode, faults, homing or the command state
        changed (at once) or only the active limits did (at most 20 times a second)."""
        limits = st.limits_active
        key = (st.mode, st.faults, st.homed.tobytes(), s.refused, s.active is None, s.holding_zero)
        now = time.monotonic()
        if not force and key == s.status_key and (limits == s.status_limits or now - s.status_t < 0.05):
            return
        s.status_key, s.status_limits, s.status_t = key, limits, now
        command = "none" if s.active is None and not s.holding_zero else ("stale" if s.holding_zero else "active")
        s.channel.status.post({
            "mode": st.mode.value, "homed": [bool(h) for h in st.homed.tolist()],
            "faults": [{"code": f.code.value, "cause": f.cause[:300], "t": f.t, "axis": f.axis}
                       for f in st.faults[:8]],
            "limits": list(limits[:16]), "period": s.platform.period, "command": command,
            "refused": s.refused, "last_refusal": s.last_refusal[:300], "estops": s.estops,
        })

    def poll(self) -> None:
        """Apply the newest remote commands (with the stale ramp) and run
        requested services.  :meth:`step` calls it; call it yourself once
        per cycle if you run your own loop."""
        for s in self._served:  # what arrived since the last cycle (e.g. during the pacing sleep): applied now
            if s.channel.commands.count() != s.cmd_next:
                self._drain_commands(s)
        now = time.monotonic()
        for s in self._served:
            if s.latest is not s.taken:
                self._apply_new(s, now)
            elif s.active is not None:
                self._apply(s, now, new=False)
            elif s.holding_zero and s.platform.mode is Mode.ENABLED:
                s.platform.command_effort(_ZERO5)  # a stale client: zero is held (and the watchdog fed)
        self._cycles += 1
        if self._control is not None and (self._cycles & 7 == 0 or self.options.lockstep) and _readable(self._control):
            self._services()
        if self._cycles % 128 == 0 and self._proc is not None and self._proc.poll() is not None:
            raise NetworkError("the network process died; effort was ramped to zero "
                               "(restart footpad serve)")

    def _apply_new(self, s: _Served, now: float | None = None) -> None:
        """Apply ``s.latest`` (a command not applied yet) through the supervised write path."""
        s.taken = s.active = s.latest
        s.holding_zero = False
        self._apply(s, time.monotonic() if now is None else now, new=True)

    def _apply(self, s: _Served, now: float, new: bool) -> None:
        held = s.active
        assert held is not None
        p = s.platform
        f = self._ramp.factor(now, held.received)
        if not new and s.applied_on is s.last_state is not None and f == s.applied_f and p.mode is Mode.ENABLED:
            return  # written on this very sample already (on arrival): the same q, the same effort
        try:
            if f <= 0.0:
                s.active = None
                s.holding_zero = True
                p.command_effort(_ZERO5)
                return
            if held.kind == FORCE:
                tau = p.force_to_effort(held.values)
            else:
                tau = np.asarray(held.values, dtype=float)
            p.command_effort(tau if f == 1.0 else f * tau)
            s.applied_on, s.applied_f = s.last_state, f
            if new:
                s.applied_commands += 1
                if held.stamp > 0 and len(s.latency_force) < 1_000_000:
                    s.latency_force.append(time.time() - held.stamp)
                    now_m = time.monotonic()
                    s.applied_at.append(now_m)
                    s.latency_received.append(now_m - held.received)
                    s.latency_picked.append(held.picked - held.received)
        except FootpadError as exc:
            s.refused += 1
            s.last_refusal = f"{'force_cmd' if held.kind == FORCE else 'effort_cmd'}: {type(exc).__name__}: {exc}"
            s.active = None
            if s.last_state is not None:
                self._post_status(s, s.last_state)

    def _services(self) -> None:
        while self._control.poll():
            try:
                msg = self._control.recv()
            except (EOFError, OSError):
                return
            if not self._handle(msg):
                return

    def _handle(self, msg: tuple[Any, ...]) -> bool:
        """Run one control message of the network process; False when the pipe is gone."""
        if msg[0] != "request":
            return True
        _, idx, svc, guid, seq, topic = msg
        s = self._served[idx]
        self._last_busy = time.monotonic()  # a client is there (idle_for): it may still be starting up
        ok, text = self._execute(s, svc)
        st = s.platform.read()
        self._post_status(s, st, force=True)
        try:
            self._control.send(("reply", idx, svc, guid, seq, topic, ok, text))
        except (OSError, BrokenPipeError):
            return False
        return True

    def trace(self, timeout: float = 5.0) -> list[dict[str, Any]]:
        """The network process's hop times of the published states, per platform
        (``ServeOptions(record_stamps=True)``): ``picked`` (device-loop stamp -> taken from the
        ring), ``written`` (-> joint_states written), ``all_written`` (-> wrench, tip_pose too),
        each ``[median, p99, max]`` [s]."""
        if self._control is None:
            return []
        self._control.send(("trace",))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self._control.poll(0.05):
                continue
            msg = self._control.recv()
            if msg[0] == "traced":
                return list(msg[1])
            self._handle(msg)
        raise NetworkError(f"the network process sent no trace within {timeout:.0f} s")

    def _execute(self, s: _Served, svc: str) -> tuple[bool, str]:
        p = s.platform
        s.active = None
        s.holding_zero = False
        try:
            if svc == "home":
                with self._hooked(s):
                    report = p.home()
                return True, f"homed ({getattr(report, 'duration', float('nan')):.2f} s)" \
                    if hasattr(report, "duration") else "homed"
            if svc == "center":
                with self._hooked(s):
                    p.center(enable=True)
                return True, ("centered and enabled, holding the centre: command within "
                              f"{p.safety_config.watchdog_period:g} s")
            if svc == "enable":
                p.enable()
                return True, "enabled"
            if svc == "disable":
                p.disable()
                return True, "disabled"
            if svc == "estop":
                if not any(f.code is FaultCode.ESTOP for f in p.faults):
                    p.estop(f"remote e-stop ({s.port.namespace}/estop)")
                return True, "e-stop latched: clear_faults, then enable"
            if svc == "clear_faults":
                p.clear_faults()
                return True, "faults cleared (idle; call enable)"
        except FootpadError as exc:
            return False, f"{type(exc).__name__}: {exc}"
        return False, f"unknown service {svc!r}"

    @contextlib.contextmanager
    def _hooked(self, s: _Served) -> Iterator[None]:
        """While a procedure blocks the loop: the cycle hook on ``s`` (remote e-stops act
        every cycle), also in lockstep serving, which otherwise runs without one."""
        if not self.options.lockstep:
            yield  # the hook is on for good
            return
        hook = self._make_hook(s)
        s.platform.add_cycle_hook(hook)
        try:
            yield
        finally:
            s.platform.remove_cycle_hook(hook)

    def step(self) -> None:
        """One device cycle of every platform: :meth:`poll`, then step
        (lockstep twins are paced to the wall clock at their period)."""
        t0 = time.perf_counter()
        self.poll()
        if self.options.lockstep:
            self._lockstep()
            return
        paced = False
        record = self.options.record_stamps
        for s in self._served:
            if s.pre_step is not None:
                s.pre_step(s.platform)
            if record and len(s.step_starts) < 1_000_000:
                s.step_starts.append(time.monotonic())
            s.platform.step()
            paced = paced or bool(s.platform.capabilities.lockstep)
        n = self._cycles
        self._cycle_work[n % len(self._cycle_work)] = time.perf_counter() - t0
        if paced:
            period = self._served[0].platform.period
            now = time.monotonic()
            if self._next_tick is None or now - self._next_tick > 10 * period:
                self._next_tick = now
            self._next_tick += period
            self._wait_until(self._next_tick)

    def _wait_until(self, deadline: float) -> None:
        """The pacing wait of a twin: block on the command doorbells until ``deadline``
        [s, monotonic]; a command that arrives meanwhile is applied at once (supervised)."""
        bells = [s.channel.command_bell.r for s in self._served]
        while True:
            delay = deadline - time.monotonic()
            if delay <= 0:
                return
            try:
                ready, _, _ = select.select(bells, [], [], delay)
            except (OSError, ValueError):
                time.sleep(max(0.0, deadline - time.monotonic()))
                return
            if not ready:
                return
            for s in self._served:
                if s.channel.command_bell.r in ready:
                    s.channel.command_bell.drain()
                    self._drain_commands(s)
                    if s.latest is not s.taken and s.platform.mode is Mode.ENABLED:
                        self._apply_new(s)

    def _lockstep(self) -> None:
        """Lockstep serving: run the queued ``lockstep_cmd`` s (effort, then
        ``steps`` periods, then publish), or wait briefly for one."""
        busy = False
        for s in self._served:
            while s.lockstep_queue:
                busy = True
                self._last_busy = time.monotonic()
                r = s.lockstep_queue.popleft()
                steps, tau = int(r[1]), np.asarray(r[5:10], dtype=float)
                p = s.platform
                try:
                    p.command_effort(tau)
                except FootpadError as exc:
                    s.refused += 1
                    s.last_refusal = f"lockstep_cmd: {type(exc).__name__}: {exc}"
                for _ in range(steps):
                    if s.pre_step is not None:
                        s.pre_step(p)
                    p.step()
                st = p.read()  # no cycle hook in lockstep: one state per command, not per period
                s.last_state = st
                self._post_status(s, st)
                s.channel.state.write(_record(st, st.t))
                s.channel.state_bell.ring()
        if not busy:
            bells = [s.channel.command_bell for s in self._served]
            _wait_any(bells, self._control, 0.02)
            for s in self._served:  # the hook reads the ring on each cycle; between cycles read it here
                self._drain_commands(s)
            if not any(s.lockstep_queue for s in self._served) and time.monotonic() - self._last_publish > 0.1:
                self.publish_now()  # idle: repeat the state, so a client that joins late gets a first sample

    def _drain_commands(self, s: _Served) -> None:
        """Take every new record of the command ring: e-stops act at once, lockstep commands
        queue, the newest force/effort command becomes ``s.latest`` (applied by :meth:`poll`)."""
        if s.channel.commands.count() == s.cmd_next:
            return
        recs, s.cmd_next = s.channel.commands.read_from(s.cmd_next)
        picked = time.monotonic()
        for r in recs:
            kind = r[0]
            if kind == LOCKSTEP:
                s.lockstep_queue.append(r)
            elif kind == ESTOP:
                s.estops += 1
                if not any(f.code is FaultCode.ESTOP for f in s.platform.faults):
                    s.platform.estop(f"remote e-stop ({s.port.namespace}/estop)")
            else:
                s.latest = _Held(kind, list(r[5:8]) if kind == FORCE else list(r[5:10]), r[2], r[3], picked)

    def idle_for(self) -> float:
        """Seconds since the last lockstep command or service request was run (since start when none was)."""
        return time.monotonic() - self._last_busy

    def publish_now(self) -> None:
        """Publish every platform's current state once (lockstep serving: the first sample)."""
        self._last_publish = time.monotonic()
        for s in self._served:
            st = s.platform.read()
            s.last_state = st
            stamp = st.t if self.options.lockstep else time.time()
            s.channel.state.write(_record(st, stamp))
            s.channel.state_bell.ring()

    def serve_forever(self, duration: float | None = None) -> None:
        """Run :meth:`step` until :meth:`stop`, ``duration`` [s] of wall time, or Ctrl-C
        (KeyboardInterrupt propagates; the caller's ``with`` closes the platforms)."""
        self.start()
        if self.options.lockstep:
            self.publish_now()
        end = None if duration is None else time.monotonic() + duration
        self._stop.clear()
        while not self._stop.is_set():
            if end is not None and time.monotonic() >= end:
                break
            self.step()

    def stop(self) -> None:
        """Make :meth:`serve_forever` return after the current cycle (thread-safe)."""
        self._stop.set()

    # ------------------------------------------------------------- figures

    def cycle_work(self) -> NDArray[np.float64]:
        """Duration [s] of each recent device cycle's work (poll + steps, without the pacing sleep)."""
        n = min(self._cycles, len(self._cycle_work))
        if self._cycles <= len(self._cycle_work):
            return self._cycle_work[:n].copy()
        i = self._cycles % len(self._cycle_work)
        return np.concatenate([self._cycle_work[i:], self._cycle_work[:i]])

    def stats(self) -> list[dict[str, Any]]:
        """Per platform: namespace, applied and refused commands, force_cmd latencies
        (``latency_force`` [s], sender stamp -> applied), and the network process's counters."""
        out = []
        for s in self._served:
            _, net = s.channel.netstat.read()
            out.append({"namespace": s.port.namespace, "applied": s.applied_commands, "refused": s.refused,
                        "last_refusal": s.last_refusal, "estops": s.estops,
                        "latency_force": list(s.latency_force), "latency_received": list(s.latency_received),
                        "latency_picked": list(s.latency_picked), "applied_at": list(s.applied_at),
                        "step_starts": list(s.step_starts),
                        "network": net or {}})
        return out


_NO_WRENCH = np.zeros(6)


def _record(st: PlatformState, stamp: float) -> tuple[Any, ...]:
    """The :data:`footpad.net.shm.STATE` record of ``st`` stamped ``stamp`` [s]."""
    w = st.wrench
    has_w = bool(np.isfinite(w).all())
    vals = np.concatenate((st.q, st.dq, st.tip, w if has_w else _NO_WRENCH, st.effort, st.effort_requested)).tolist()
    return (stamp, st.t, st.seq, *vals, 1 if has_w else 0)


def _readable(conn: Connection) -> bool:
    try:
        return bool(select.select([conn.fileno()], [], [], 0)[0])
    except (OSError, ValueError):
        return True  # let recv() report the closed pipe


def _wait_any(bells: list[Any], control: Any, timeout: float) -> None:
    fds = [b.r for b in bells]
    if control is not None:
        fds.append(control.fileno())
    try:
        ready, _, _ = select.select(fds, [], [], timeout)
    except (OSError, ValueError):
        return
    for b in bells:
        if b.r in ready:
            b.drain()


def _platform_list(platforms: Any) -> list[Platform]:
    from footpad.pair import PlatformPair

    if isinstance(platforms, Platform):
        return [platforms]
    if isinstance(platforms, PlatformPair):
        return [platforms.left, platforms.right]
    out = list(platforms)
    if not out or not all(isinstance(p, Platform) for p in out):
        raise FootpadError("serve: give a Platform, a PlatformPair or a sequence of Platforms")
    return out


def _namespaces(plats: list[Platform], namespace: str | Sequence[str] | None) -> list[str]:
    if namespace is not None and not isinstance(namespace, str):
        names = [check_namespace(n) for n in namespace]
        if len(names) != len(plats):
            raise NetworkError(f"{len(names)} namespaces for {len(plats)} platforms")
    elif len(plats) == 1:
        names = [check_namespace(namespace or f"/footpad/{plats[0].spec.side}")]
    else:
        prefix = check_namespace(namespace or "/footpad")
        names = [f"{prefix}/{p.spec.side}" for p in plats]
    if len(set(names)) != len(names):
        raise NetworkError(f"two platforms would share a namespace: {names}")
    return names


def install_sigterm() -> None:
    """Turn SIGTERM into KeyboardInterrupt (so ``footpad serve`` leaves zero effort on ``kill``)."""
    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


__all__ = ["ServeOptions", "Server", "StaleRamp", "install_sigterm"]
