"""``stm32:`` -- the STM32 firmware over rosserial, both generations behind one URL.

URL: ``stm32:<any pyserial URL>?side=right`` -- e.g. ``stm32:/dev/ttyACM0``,
``stm32:/dev/footpad-right?side=right``, ``stm32:socket://127.0.0.1:7001?side=left``.
The firmware generation is detected from the negotiation (the md5 of the
``FootOutputMsg`` the device announces, :mod:`footpad.drivers.rosserial.detect`):
the first generation (the paper's, this module's :class:`Stm32Platform`) or
the second (``epfl-lasa/5_axis_platform``,
:class:`~footpad.backends.stm32_gen2.Stm32Gen2Platform`).

=================== ========= ===============================================
parameter           default   meaning
=================== ========= ===============================================
``side``            right     which platform (picks the spec and topic names)
``generation``      auto      ``1`` or ``2`` forces a generation (a device of the
                              other is a ``ChecksumMismatchError`` naming both md5s)
``baud``            per gen.  230400 (gen 1) / 921600 (gen 2); unset: both are
                              tried in turn until ``connect_timeout``
``timeout``         0.1       telemetry staleness [s]: no FootOutputMsg within
                              this -> fault ``stale_telemetry``
``connect_timeout`` 5         [s] to wait for negotiation and first telemetry
=================== ========= ===============================================

Keyword options of :func:`open_stm32` (``footpad.open(url, **options)``):
``baud``, ``timeout``, ``connect_timeout``, ``generation`` (override the URL),
``profile`` (a :class:`~footpad.drivers.rosserial.gen1.MessageProfile`, gen 1),
``firmware_params`` (gen 2: a :class:`~footpad.drivers.rosserial.gen2.FirmwareParams`
answering the firmware's parameter requests; without it every request is
answered empty and the firmware takes its defaults), ``period`` (the control
period of :meth:`~footpad.platform.Platform.step`), ``sigterm`` (install the
SIGTERM zero-effort handler, default True), ``renegotiate_after`` /
``reconnect_interval`` (see
:class:`~footpad.drivers.rosserial.session.RosserialSession`).  Without a
``spec`` the preset of the detected generation is used
(:meth:`PlatformSpec.paper` / :meth:`PlatformSpec.gen2`).

The rest of this docstring is the first generation's.

Conversion: the one configurable place is ``spec.firmware``
(:class:`~footpad.model.spec.FirmwareMap`): joint ``i`` = ``sign[i]`` x the
FootOutputMsg field ``field[i]`` converted from ``unit[i]`` (deg -> rad);
velocities and reported efforts use the companion fields of the profile
(``vx``/``Fx`` for ``x`` ...) with the same sign; commanded efforts go back
the same way into ``FxDes``/``FyDes``/``TphiDes``.

Firmware states and platform modes: the firmware's state machine
(homing -> centering -> normal) is driven by ``stateDes``
(:meth:`Stm32Platform.request_device_state`) and shown as
``state.device_state`` and as the mode (device homing -> ``HOMING``,
centering -> ``CENTERING``; reaching normal ends the procedure -> ``IDLE``;
call ``enable()`` for effort).  While the device homes or centers, effort
commands are not forwarded (the firmware ignores the wrench then, and a
stale ``stateDes`` would pull it back).  ``homed`` = the firmware state is
centering or normal (the switches were latched); the gen1 wire carries no
"referenced" flag, so a device left in normal by an aborted homing (see
below) reads as homed to the next session.

Zero effort on every exit: ``close()``, an exception in a ``with`` block,
Ctrl-C (KeyboardInterrupt unwinds through ``close``), SIGTERM (a handler
chained to the previous one, main thread only, restored on close) and
garbage collection (a finalizer holding only the link) all send
``FootInputMsg(0, 0, 0, 0, 0, stateDes=normal)`` before TX stop: this
firmware has no watchdog, and ``normal`` with a zero wrench is its only
state without effort (a homing in progress is aborted).

Effort frames are paced by the telemetry (at most one non-zero frame per
telemetry frame, none into telemetry older than ``timeout / 2``; see
:mod:`footpad.backends.rosserial_link`): nothing stale queues up for a
firmware whose loop blocked.

Faults: no frame within ``timeout`` -> ``stale_telemetry`` (what is still
queued for the device is discarded first, then the zero); the port fails
(cable pulled, pty closed, socket closed) -> ``link_loss``, commands raise
:class:`~footpad.errors.LinkError`; the session reopens the port and
re-negotiates by itself; ``clear_faults()`` once telemetry flows again.
The firmware has no F/T sensor: ``wrench`` is NaN.
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.drivers.rosserial import gen1
from footpad.drivers.rosserial.session import RosserialSession
from footpad.errors import CommandError, FaultError, LinkError, NotHomedError, ProtocolError, URLError
from footpad.backends.rosserial_link import RosserialLinkPlatform, weak_callback
from footpad.platform import Platform
from footpad.registry import ParsedURL
from footpad.model.spec import N_JOINTS, PlatformSpec
from footpad.state import Capabilities, DeviceReading, Fault, FaultCode, Mode

log = logging.getLogger(__name__)

DEFAULT_BAUD = 230400
_OPTIONS = ("profile", "period", "sigterm", "renegotiate_after", "reconnect_interval", "firmware_params")


class _Sample:
    """One decoded telemetry frame (SI, q order)."""

    __slots__ = ("t", "q", "dq", "effort", "state", "stamp", "id")

    def __init__(self, t: float, q: NDArray[np.float64], dq: NDArray[np.float64], effort: NDArray[np.float64],
                 state: int, stamp: float, pid: int) -> None:
        self.t, self.q, self.dq, self.effort, self.state, self.stamp, self.id = t, q, dq, effort, state, stamp, pid


class Stm32Platform(RosserialLinkPlatform):
    """A platform driven by the first-generation firmware (see the module docstring).

    ``port_url``: any pyserial URL.  Opening blocks until the rosserial
    negotiation completed and the first telemetry frame arrived (or raises
    :class:`~footpad.errors.LinkError` / :class:`~footpad.errors.ChecksumMismatchError`)."""

    capabilities = Capabilities(firmware_homing=True)

    def __init__(
        self,
        spec: PlatformSpec,
        url: str = "",
        *,
        port_url: str,
        baud: int = DEFAULT_BAUD,
        timeout: float = 0.1,
        connect_timeout: float = 5.0,
        profile: gen1.MessageProfile = gen1.GEN1,
        period: float = 0.001,
        sigterm: bool = True,
        renegotiate_after: float = 0.5,
        reconnect_interval: float = 0.25,
        open_port: Callable[[], Any] | None = None,
        session: RosserialSession | None = None,
        safety: Any = None,
    ) -> None:
        super().__init__(spec, url or f"stm32:{port_url}", period=period, safety=safety)
        if not timeout > 0:
            raise CommandError(f"timeout must be positive, got {timeout!r} s")
        self.port_url = port_url
        self.baud = int(baud)
        self.timeout = float(timeout)  #: telemetry staleness [s]
        self.write_gate = self.timeout / 2  #: no non-zero effort into older telemetry [s] (see rosserial_link)
        self.profile = profile
        self.output_topic, self.input_topic = profile.topics(spec.side)
        self._build_maps()
        self._sample: _Sample | None = None
        self._sample_id = 0
        self._read_id = -1
        self._bad_frames = 0
        self._stale = False
        self._closing = False
        self._stopping = False
        self._state_des = gen1.NORMAL
        self._state_pending = False
        self._device_procedure = False  # True while the mode mirrors a firmware procedure
        self._wrong_id_reported = False
        self._wrong_id_count = 0
        self._last_bad_id = 0
        self._opened_at = time.monotonic()
        #: host ``time.monotonic()`` [s] when the newest telemetry frame was decoded
        self.last_arrival = 0.0

        import serial  # pyserial

        baud_rate = self.baud  # the closure must not hold the platform (garbage collection)

        def default_open() -> Any:
            return serial.serial_for_url(port_url, baudrate=baud_rate, timeout=0.01, write_timeout=0.5)

        started = session is not None
        if session is None:
            session = RosserialSession(open_port or default_open, renegotiate_after=renegotiate_after,
                                       reconnect_interval=reconnect_interval, name=f"stm32:{port_url}")
        self.session = session
        ref = weakref.ref(self)
        session.subscribe(self.output_topic, profile.output, weak_callback(ref, "_on_output"))
        session.advertise(self.input_topic, profile.input)
        session.events.on_idle = weak_callback(ref, "_on_idle")
        session.events.on_link_lost = weak_callback(ref, "_on_link_lost")
        session.events.on_link_restored = weak_callback(ref, "_on_link_restored")
        session.events.on_error = weak_callback(ref, "_on_error")
        try:
            if started:
                session.request_topics()  # an opened session (generation detected): negotiate our topics
            else:
                session.start()
            session.wait_configured(connect_timeout)
            deadline = time.monotonic() + connect_timeout
            while self._sample is None:
                if self._wrong_id_count >= 20:
                    raise LinkError(f"{self.url}: the firmware reports platform id {self._last_bad_id}, the spec of "
                                    f"side {spec.side} expects {spec.firmware.platform_id}: wrong platform or spec?")
                if time.monotonic() > deadline:
                    raise LinkError(f"{self.url}: negotiated, but no valid {profile.output.type} on "
                                    f"{self.output_topic} within {connect_timeout:g} s "
                                    f"({self._bad_frames} implausible frames dropped)")
                time.sleep(0.002)
        except BaseException:
            session.close()
            self._finalizer.detach()
            raise
        self._link_finalizer = weakref.finalize(self, _gc_zero, session, self.input_topic, profile)
        self._sig: tuple[Any, Any] | None = None
        if sigterm:
            self._install_sigterm(self._sigterm_zero())

    # ------------------------------------------------------------ mapping

    def _build_maps(self) -> None:
        fm, prof = self.spec.firmware, self.profile
        idx = gen1.OUTPUT_INDEX
        pos, vel, eff, factor, sign = [], [], [], [], []
        cmd_fields = []
        for i in range(N_JOINTS):
            f = fm.field[i]
            if f not in prof.velocity_field:
                raise CommandError(f"spec.firmware.field[{i}] = {f!r} is not a {prof.name} position field; "
                                   f"accepted: {', '.join(prof.velocity_field)}")
            pos.append(idx[f])
            vel.append(idx[prof.velocity_field[f]])
            eff.append(idx[prof.effort_field[f]])
            factor.append(fm.sign[i] * (math.pi / 180.0 if fm.unit[i] == "deg" else 1.0))
            sign.append(fm.sign[i])
            cmd_fields.append(prof.command_field[f])
        self._pos_idx = np.array(pos)
        self._vel_idx = np.array(vel)
        self._eff_idx = np.array(eff)
        self._factor = np.array(factor)
        self._eff_sign = np.array(sign, dtype=float)
        self._cmd_fields = cmd_fields
        self._state_idx = idx["state"]
        self._id_idx = idx["id"]
        self._actuated = np.asarray(self.spec.joints.actuated, dtype=bool)
        self._max_effort = np.asarray(self.spec.max_effort(), dtype=float)

    def to_input(self, tau: ArrayLike, state_des: int) -> gen1.FootInput:
        """The FootInputMsg carrying joint efforts ``tau`` (q order, N/Nm)."""
        values = dict.fromkeys(self.profile.command_field.values(), 0.0)
        t = np.asarray(tau, dtype=float)
        for i, f in enumerate(self._cmd_fields):
            if self._actuated[i]:
                values[f] = float(self._eff_sign[i] * t[i])
        return gen1.FootInput(stateDes=state_des, **values)

    # ------------------------------------------------------- reader callbacks

    def _on_output(self, payload: bytes, t: float) -> None:
        try:
            v = np.array(self.profile.output.unpack(payload))
        except ProtocolError:
            self._bad_frames += 1
            return
        state = int(v[self._state_idx])
        pid = int(v[self._id_idx])
        if pid != self.spec.firmware.platform_id or state not in self.profile.states or \
                not np.all(np.isfinite(v)):
            # an 8-bit checksum lets about 1 in 256 truncated frames through as a
            # false frame: drop implausible telemetry; a steady wrong id is a wrong platform
            self._bad_frames += 1
            self._last_bad_id = pid
            self._wrong_id_count = self._wrong_id_count + 1 if pid != self.spec.firmware.platform_id else 0
            if self._wrong_id_count >= 20 and not self._wrong_id_reported:
                self._wrong_id_reported = True
                if self._try_lock():
                    try:
                        self.raise_fault(FaultCode.DEVICE, f"firmware reports platform id {pid}, the spec of side "
                                         f"{self.spec.side} expects {self.spec.firmware.platform_id}: wrong platform?")
                    finally:
                        self._lock.release()
            return
        self._wrong_id_count = 0
        self._sample_id += 1
        self._sample = _Sample(t, v[self._pos_idx] * self._factor, v[self._vel_idx] * self._factor,
                               v[self._eff_idx] * self._eff_sign, state, float(v[0] + v[1] * 1e-9), self._sample_id)
        self.last_arrival = t
        self._stale = False
        if self._state_pending and state == self._state_des:
            self._state_pending = False
        if self._try_lock():
            try:
                self._telemetry_arrived()
                # the supervisor decides on every frame (watchdog, walls, velocity), then the hooks run
                self._cycle()
                self._after_cycle()
            except Exception:
                log.exception("%s: cycle on a telemetry frame failed", self.url)
            finally:
                self._lock.release()

    def _on_idle(self, now: float) -> None:
        if self._closing or self._sample is None or not self.session.link_up:
            return
        if self._stale or not self.session.configured:
            self._check_foreign(self.output_topic, self.profile.output.type)
        if self._stale:
            return
        last = self._sample.t
        if now - last > self.timeout:
            self._stale = True
            if self._try_lock():
                try:
                    self._drop_queued_output()
                    self.raise_fault(FaultCode.STALE_TELEMETRY,
                                     f"no {self.profile.output.type} for {now - last:.3f} s (timeout {self.timeout:g} s)")
                finally:
                    self._lock.release()

    def _on_link_lost(self, reason: str) -> None:
        self._fault_from_reader(FaultCode.LINK_LOSS, f"{self.port_url}: {reason}")

    def _on_link_restored(self) -> None:
        log.info("%s: port back, re-negotiating; clear_faults() once telemetry flows", self.url)

    def _on_error(self, exc: Exception) -> None:
        if self._sample is not None:  # during open, wait_configured raises it
            self._fault_from_reader(FaultCode.DEVICE, str(exc))

    # ------------------------------------------------------ backend hooks

    def _read_device(self) -> DeviceReading:
        s = self._sample
        assert s is not None  # the constructor waited for the first frame
        fresh = s.id != self._read_id
        self._read_id = s.id
        name = self.profile.states.get(s.state, f"unknown({s.state})")
        homed = self._actuated & (s.state in (gen1.CENTERING, gen1.NORMAL))
        faults: tuple[Fault, ...] = ()
        mode = self._mode
        if mode not in (Mode.FAULTED, Mode.CLOSED):
            if s.state == gen1.HOMING:
                self._mode, self._device_procedure = Mode.HOMING, True
            elif s.state == gen1.CENTERING:
                self._mode, self._device_procedure = Mode.CENTERING, True
            elif s.state == gen1.NORMAL and mode in (Mode.HOMING, Mode.CENTERING) and self._device_procedure:
                # the firmware's own procedure ended; a host procedure (e.g. host
                # centering through begin_procedure) keeps its mode
                self._mode, self._device_procedure = Mode.IDLE, False
            if mode is Mode.ENABLED and s.state != gen1.NORMAL and not self._state_pending:
                faults = (Fault(FaultCode.DEVICE, f"firmware left normal operation by itself (now {name}): reset?",
                                s.t),)
        return DeviceReading(t=s.t, q=s.q.copy(), dq=s.dq.copy(), effort=s.effort.copy(), homed=homed,
                             faults=faults, device_state=name, fresh=fresh)

    def _send(self, tau: NDArray[np.float64], state_des: int, force: bool = False) -> None:
        msg = self.to_input(tau, state_des)
        self.session.publish(self.input_topic, gen1.encode_input(msg), force=force)

    def _write_effort(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        s = self._sample
        dev = s.state if s is not None else gen1.NORMAL
        if self._stopping:
            # the exit / stop path: zero wrench in normal (the only effort-free
            # state), sent even during a re-negotiation
            self._state_des, self._state_pending = gen1.NORMAL, dev != gen1.NORMAL
            self._send(np.zeros(N_JOINTS), gen1.NORMAL, force=True)
            return np.zeros(N_JOINTS)
        self._check_link()
        if dev in (gen1.HOMING, gen1.CENTERING) and not self._state_pending:
            return np.zeros(N_JOINTS)  # the firmware ignores the wrench while it homes / centers
        state_des = self._state_des if self._state_pending else dev
        applied = np.clip(tau, -self._max_effort, self._max_effort)
        applied[~self._actuated] = 0.0
        if self._effort_gate(tau):  # paced by the telemetry: nothing stale queues up for a stalled firmware
            self._send(tau, state_des)
        return applied

    def _close_device(self) -> None:
        self._closing = True
        try:
            self._link_finalizer.detach()
            self.session.close()
        finally:
            self._restore_sigterm()

    def _write_zero(self) -> None:
        self._stopping = True
        try:
            super()._write_zero()
        finally:
            self._stopping = False

    # ------------------------------------------------------------ public

    def close(self) -> None:
        """Send zero effort, TX stop, release the port (idempotent)."""
        super().close()

    def clear_faults(self) -> None:
        """Clear latched faults; :class:`~footpad.errors.LinkError` while the
        link is down or telemetry is still missing."""
        self._check_open()
        self._check_link()
        if self._stale:
            raise LinkError(f"{self.url}: still no telemetry (timeout {self.timeout:g} s); cannot clear the fault")
        super().clear_faults()

    def enable(self) -> None:
        """Allow effort; the firmware must be in normal operation (homed)."""
        with self._lock:
            self._check_open()
            state = self.read()
            if state.device_state != "normal":
                raise NotHomedError(f"{self.url}: the firmware is in {state.device_state}; request_device_state"
                                    "('homing') (or home()) and wait for 'normal' before enable()")
            super().enable()

    def _begin_procedure(self, mode: Mode) -> object:
        """A host procedure (e.g. host-side centering) owns the mode until it
        ends; the device reaching normal does not end it."""
        with self._lock:
            token = super()._begin_procedure(mode)
            self._device_procedure = False
            return token

    def request_device_state(self, state: str) -> None:
        """Set the firmware's state via ``stateDes``: ``"homing"``,
        ``"centering"`` or ``"normal"`` (sends a zero wrench with it).  The
        firmware then moves on by itself (homing -> centering -> normal)."""
        code = gen1.STATE_CODES.get(state)
        if code is None:
            raise CommandError(f"device state {state!r} not accepted; use one of {', '.join(gen1.STATE_CODES)}")
        with self._lock:
            self._check_open()
            latched = self._supervisor.faults
            if code != gen1.NORMAL and latched:
                raise FaultError(f"clear faults before {state}: " + "; ".join(map(str, latched)))
            self._check_link()
            self._state_des, self._state_pending = code, True
            self._request = [0.0] * N_JOINTS
            # a state change carries a zero wrench: nothing for the supervisor to limit
            self._send(np.zeros(N_JOINTS), code)
            self._written = [0.0] * N_JOINTS
            self._applied = np.zeros(N_JOINTS)
            self._device_procedure = code != gen1.NORMAL
            if self._mode is not Mode.FAULTED:
                if code == gen1.HOMING:
                    self._mode = Mode.HOMING
                elif code == gen1.CENTERING:
                    self._mode = Mode.CENTERING
                elif self._mode in (Mode.HOMING, Mode.CENTERING, Mode.ENABLED):
                    self._mode = Mode.IDLE

    def telemetry_stats(self) -> dict[str, Any]:
        """Link counters: frames, decoder drops, negotiations, time requests..."""
        st, ds = self.session.stats, self.session.decoder.stats
        return {"frames": st.frames, "time_requests": st.time_requests, "negotiations": st.negotiations,
                "link_losses": st.link_losses, "reconnects": st.reconnects, "logs": st.logs,
                "decoder_rejected": ds.rejected, "decoder_dropped_bytes": ds.dropped_bytes,
                "bad_payloads": st.bad_payloads + self._bad_frames, "reader_cpu_s": st.cpu_seconds}

    # ------------------------------------------------------------ signals

    def _sigterm_zero(self) -> Callable[[], None]:
        """What SIGTERM does before the previous handler: a zero wrench in
        normal operation (holds the platform weakly, never keeps it alive)."""
        ref = weakref.ref(self)

        def action() -> None:
            p = ref()
            if p is not None and not p.closed:
                p._send(np.zeros(N_JOINTS), gen1.NORMAL, force=True)

        return action


def _gc_zero(session: RosserialSession, topic: str, profile: gen1.MessageProfile) -> None:
    """Finalizer: the platform was garbage-collected without close()."""
    try:
        session.publish(topic, gen1.encode_input(gen1.FootInput(stateDes=gen1.NORMAL)), force=True)
    except Exception:
        pass
    try:
        session.close()
    except Exception:  # pragma: no cover
        pass


def open_stm32(parsed: ParsedURL, *, spec: PlatformSpec | None = None, safety: Any = None,
               **options: Any) -> Platform:
    """Factory of the ``stm32:`` scheme (see the module docstring): detect
    the generation, then build the first- or second-generation platform."""
    from footpad.drivers.rosserial import detect

    port_url = parsed.target
    if not port_url:
        raise URLError(f"{parsed.raw}: no serial port; expected e.g. 'stm32:/dev/ttyACM0?side=right' or "
                       "'stm32:socket://127.0.0.1:7001'")
    side = parsed.take("side", spec.side if spec is not None else "right", choices=("right", "left"))
    gen_text = parsed.take("generation", "auto", choices=("auto", "1", "2"))
    baud_text = parsed.take("baud", None)
    timeout = parsed.take_float("timeout", 0.1, minimum=0.001)
    connect_timeout = parsed.take_float("connect_timeout", 5.0, minimum=0.01)
    parsed.finish()
    accepted = _OPTIONS + ("baud", "timeout", "connect_timeout", "generation")
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise URLError(f"stm32: unknown option(s) {', '.join(unknown)}; accepted: {', '.join(accepted)}")
    try:
        baud = int(options.pop("baud")) if "baud" in options else (int(baud_text) if baud_text else None)
    except ValueError:
        raise URLError(f"{parsed.raw}: baud must be an integer, got {baud_text!r}") from None
    if baud is not None and baud < 1:
        raise URLError(f"{parsed.raw}: baud must be >= 1, got {baud}")
    gen_opt = options.pop("generation", None if gen_text == "auto" else int(gen_text))
    generation = None if gen_opt in (None, "auto") else int(gen_opt)
    if generation not in (None, 1, 2):
        raise URLError(f"stm32: generation must be 1, 2 or auto, got {gen_opt!r}")
    timeout = float(options.pop("timeout", timeout))
    connect_timeout = float(options.pop("connect_timeout", connect_timeout))
    if spec is not None and spec.side != side:
        raise URLError(f"{parsed.raw}: side={side} but the given spec is for the {spec.side} platform")
    params = options.pop("firmware_params", None)
    import serial  # pyserial

    def open_port(rate: int) -> Any:
        return serial.serial_for_url(port_url, baudrate=rate, timeout=0.01, write_timeout=0.5)

    def param_source(name: str) -> bytes | None:
        return params.answer(name, side) if params is not None else None  # type: ignore[union-attr]

    session_options = {"param_source": param_source}
    for key in ("renegotiate_after", "reconnect_interval"):
        if key in options:
            session_options[key] = options[key]
    t0 = time.monotonic()
    found = detect.open_session(open_port, side, baud=baud, generation=generation, timeout=connect_timeout,
                                session_options=session_options, name=f"stm32:{port_url}")
    left = max(0.5, connect_timeout - (time.monotonic() - t0))
    try:
        if spec is None:
            spec = PlatformSpec.gen2(side) if found.generation == 2 else PlatformSpec.paper(side)  # type: ignore[arg-type]
        elif spec.firmware.generation != found.generation:
            raise URLError(f"{parsed.raw}: the device speaks firmware generation {found.generation} "
                           f"({detect.NAMES[found.generation]}), the given spec {spec.name or spec.side!r} is for "
                           f"generation {spec.firmware.generation}")
    except BaseException:
        found.session.close()
        raise
    if found.generation == 2:
        from footpad.backends.stm32_gen2 import Stm32Gen2Platform

        for key in ("profile", "renegotiate_after", "reconnect_interval"):
            options.pop(key, None)
        return Stm32Gen2Platform(spec, parsed.raw, session=found.session, port_url=port_url, baud=found.baud,
                                 timeout=timeout, connect_timeout=left, safety=safety, **options)
    return Stm32Platform(spec, parsed.raw, port_url=port_url, baud=found.baud, timeout=timeout,
                         connect_timeout=left, safety=safety, session=found.session, **options)
