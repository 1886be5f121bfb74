"""The second-generation firmware (``epfl-lasa/5_axis_platform``) behind the ``stm32:`` URL.

Opened by :func:`footpad.backends.stm32.open_stm32` when the negotiation
announces the gen2 ``FootOutputMsg`` (md5 ``2008763e...``); see
``docs/firmware-protocol.md`` ("Second generation").

Conversion (the one configurable place is ``spec.firmware``): joint ``i`` =
``sign[i]`` x the message array slot named ``field[i]`` (``x, y, pitch,
roll, yaw``; message order X, Y, PITCH, ROLL, YAW) converted from
``unit[i]`` (deg -> rad); speeds and ``platform_effortD`` (the saturated
total effort) the same way; commanded efforts go into ``ros_effort`` with
the same slot and sign, ``ros_filterAxisForce`` = 1 on every axis.  The
roll/yaw differential is the firmware's business: the host sends joint
efforts.

States and modes: HOMING / CENTERING -> the platform's ``HOMING`` /
``CENTERING`` (the firmware's own procedures); reaching TELEOPERATION ends
them (``IDLE``); ``enable()`` needs TELEOPERATION and a homing seen by this
platform (it requests TELEOPERATION itself when the device sits in
EMERGENCY or STANDBY after a completed homing); EMERGENCY / STANDBY carry no
effort; a device that leaves TELEOPERATION by itself while ``ENABLED`` is a
``device`` fault.  ``home()`` drives setState(HOMING) and follows the
firmware through CENTERING to TELEOPERATION; ``center()`` (no target) drives
setState(CENTERING).  Every setState carries exactly five effort components
(NORMAL only, unless the firmware impedance is on).

Effort frames are paced by the telemetry like the first generation's (at
most one non-zero frame per telemetry frame, none into telemetry older than
``timeout / 2``; :mod:`footpad.backends.rosserial_link`); on stale
telemetry what is still queued is discarded before the zero.

Exit paths (close, exception, Ctrl-C, SIGTERM, garbage collection) and
every latched fault send a zero FootInputMsg, then setState(EMERGENCY): the
firmware has no FootInput watchdog.  The ESCON driver-fault emergency is
sticky in the firmware (only an MCU reset clears it): a device that stays in
EMERGENCY while another state was requested latches a ``device`` fault that
says so, and ``clear_faults()`` refuses it until called as
``clear_faults(reset=True)`` (sends RESET_UC: the MCU reboots, homing is lost).

Backend feature: :meth:`Stm32Gen2Platform.set_firmware_impedance` -- the
firmware's own PD (setController POSITION_CTRL + component
CUSTOM_IMPEDANCE).  Its effort is computed on the device, after the host
supervisor: the firmware saturates it, every fault and exit path clears it.
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.drivers.rosserial import gen2
from footpad.drivers.rosserial.gen2 import EMERGENCY, HOMING, CENTERING, RESET_UC, STANDBY, TELEOPERATION
from footpad.drivers.rosserial.session import RosserialSession
from footpad.errors import CommandError, FaultError, LinkError, NotHomedError, StateError
from footpad.model.spec import N_JOINTS, PlatformSpec
from footpad.backends.rosserial_link import RosserialLinkPlatform, weak_callback
from footpad.state import Capabilities, DeviceReading, Fault, FaultCode, Mode

log = logging.getLogger(__name__)

#: state names accepted by :meth:`Stm32Gen2Platform.request_device_state` ("normal" = teleoperation)
STATE_ALIASES = {**gen2.STATE_CODES, "normal": TELEOPERATION}
_EFFORT_FREE = (EMERGENCY, STANDBY, RESET_UC)
STICKY_CAUSE = ("the firmware stays in EMERGENCY although {req} was requested: a motor driver (ESCON) status "
                "fault latched its emergency, which only an MCU reset clears; call clear_faults(reset=True) to "
                "send RESET_UC (the MCU reboots: re-home afterwards) or power-cycle the platform")


class _Sample:
    __slots__ = ("t", "q", "dq", "effort", "state", "controller", "stamp", "id")

    def __init__(self, t: float, q: NDArray[np.float64], dq: NDArray[np.float64], effort: NDArray[np.float64],
                 state: int, controller: int, stamp: float, sid: int) -> None:
        self.t, self.q, self.dq, self.effort, self.state = t, q, dq, effort, state
        self.controller, self.stamp, self.id = controller, stamp, sid


class Stm32Gen2Platform(RosserialLinkPlatform):
    """A platform driven by the second-generation firmware (module docstring).

    ``session``: a started :class:`RosserialSession` on the port (from
    :func:`footpad.drivers.rosserial.detect.open_session`); this platform
    declares its endpoints on it and waits for the negotiation and the first
    telemetry frame (``connect_timeout`` s)."""

    capabilities = Capabilities(firmware_homing=True)

    def __init__(self, spec: PlatformSpec, url: str = "", *, session: RosserialSession, port_url: str = "",
                 baud: int = gen2.BAUD, timeout: float = 0.1, connect_timeout: float = 5.0, period: float = 0.001,
                 sigterm: bool = True, service_timeout: float = 0.5, sticky_after: float = 0.15,
                 safety: Any = None) -> None:
        super().__init__(spec, url or f"stm32:{port_url}", period=period, safety=safety)
        if not timeout > 0:
            raise CommandError(f"timeout must be positive, got {timeout!r} s")
        self.port_url, self.baud, self.timeout = port_url, int(baud), float(timeout)
        self.write_gate = self.timeout / 2  #: no non-zero effort into older telemetry [s] (see rosserial_link)
        self.service_timeout = float(service_timeout)
        self.sticky_after = float(sticky_after)  #: [s] EMERGENCY against a request before it counts as sticky
        self.profile = gen2.GEN2
        self.names = gen2.names(spec.side)
        self._build_maps()
        self._sample: _Sample | None = None
        self._sid = self._read_id = 0
        self._bad_frames = 0
        self._stale = self._closing = self._stopping = False
        self._homed = False  #: a HOMING -> CENTERING transition was seen by this platform
        self._prev_state: int | None = None
        self._requested: int | None = None  #: the last state this platform asked for (None: unknown)
        self._requested_at = 0.0
        self._pending = False
        self._device_procedure = False
        self._sticky = False
        self._expect_boot = False  # reset_device() is waiting for the reboot it asked for
        self._components: tuple[int, ...] = gen2.DEFAULT_COMPONENTS
        self._impedance: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None
        self._negotiations = 0
        self.last_arrival = 0.0  #: host ``time.monotonic()`` [s] of the newest telemetry frame
        self.session = session
        ref = weakref.ref(self)
        n = self.names
        session.subscribe(n.output, gen2.FOOT_OUTPUT, weak_callback(ref, "_on_output"))
        session.advertise(n.input, gen2.FOOT_INPUT)
        session.service(n.set_state, gen2.SET_STATE)
        session.service(n.set_controller, gen2.SET_CONTROLLER)
        session.events.on_idle = weak_callback(ref, "_on_idle")
        session.events.on_link_lost = weak_callback(ref, "_on_link_lost")
        session.events.on_error = weak_callback(ref, "_on_error")
        session.events.on_configured = weak_callback(ref, "_on_configured")
        session.events.on_device_boot = weak_callback(ref, "_on_device_boot")
        try:
            session.request_topics()
            session.wait_configured(connect_timeout)
            deadline = time.monotonic() + connect_timeout
            while self._sample is None:
                if time.monotonic() > deadline:
                    raise LinkError(f"{self.url}: negotiated, but no valid {gen2.FOOT_OUTPUT.type} on {n.output} "
                                    f"within {connect_timeout:g} s ({self._bad_frames} implausible frames dropped; "
                                    f"a wrong side or platform id?)")
                time.sleep(0.002)
        except BaseException:
            session.close()
            self._finalizer.detach()
            raise
        self._set_emergency_zero(_EmergencyExit(session, n))
        self._sig: tuple[Any, Any] | None = None
        if sigterm:
            self._install_sigterm(_EmergencyExit(self.session, self.names, close=False))

    # ------------------------------------------------------------ mapping

    def _build_maps(self) -> None:
        fm = self.spec.firmware
        if fm.generation != 2:
            raise CommandError(f"spec {self.spec.name or self.spec.side!r} is for firmware generation "
                               f"{fm.generation}, the device speaks generation 2; use PlatformSpec.gen2(side)")
        slots, factor = [], []
        for i in range(N_JOINTS):
            f = fm.field[i]
            if f not in gen2.MSG_AXES:
                raise CommandError(f"spec.firmware.field[{i}] = {f!r} is not a gen2 message axis; accepted: "
                                   f"{', '.join(gen2.MSG_AXES)}")
            slots.append(gen2.MSG_AXES.index(f))
            factor.append(fm.sign[i] * (math.pi / 180.0 if fm.unit[i] == "deg" else 1.0))
        self._slot = np.array(slots)  #: joint i <- message slot
        self._factor = np.array(factor)  #: wire unit -> SI, with the joint's sign
        self._sign = np.array(fm.sign, dtype=float)
        self._max_effort = np.asarray(self.spec.max_effort(), dtype=float)
        self._actuated = np.asarray(self.spec.joints.actuated, dtype=bool)

    def to_input(self, tau: ArrayLike) -> gen2.FootInput:
        """The FootInputMsg carrying joint efforts ``tau`` (q order, N / Nm):
        ``ros_effort`` in message order with the joint signs,
        ``ros_filterAxisForce`` = 1, and the firmware impedance target / gains when on."""
        t = np.asarray(tau, dtype=float)
        eff = [0.0] * 5
        for i in range(N_JOINTS):
            if self._actuated[i]:
                eff[int(self._slot[i])] = float(self._sign[i] * t[i])
        if self._impedance is None:
            return gen2.FootInput(effort=tuple(eff))  # type: ignore[arg-type]
        pos, kp, kd = self._impedance
        return gen2.FootInput(position=pos, effort=tuple(eff), kp=kp, kd=kd)  # type: ignore[arg-type]

    def _to_wire(self, q: ArrayLike) -> tuple[float, ...]:
        """Joint positions [m, rad] -> message order, wire units (m, deg)."""
        v = np.asarray(q, dtype=float)
        out = [0.0] * 5
        for i in range(N_JOINTS):
            out[int(self._slot[i])] = float(v[i] / self._factor[i])
        return tuple(out)

    # ------------------------------------------------------- reader callbacks

    def _on_output(self, payload: bytes, t: float) -> None:
        try:
            v = gen2.unpack_output(payload)
        except Exception:
            self._bad_frames += 1
            return
        state = v[gen2.OUT_STATE]
        arr = np.array(v[3:28], dtype=float)
        if v[gen2.OUT_ID] != self.spec.firmware.platform_id or state not in gen2.STATE_NAMES or \
                not np.all(np.isfinite(arr)):
            self._bad_frames += 1  # a false frame through the 8-bit checksum, or a wrong build
            return
        self._sid += 1
        s = self._slot
        self._sample = _Sample(t, arr[s] * self._factor, arr[5 + s] * self._factor, arr[15 + s] * self._sign,
                               state, v[gen2.OUT_CONTROLLER], v[0] + v[1] * 1e-9, self._sid)
        self.last_arrival = t
        self._stale = False
        prev, self._prev_state = self._prev_state, state
        if prev == HOMING and state == CENTERING:
            self._homed = True  # the firmware set its offsets at this transition
        if state == TELEOPERATION and prev in (HOMING, CENTERING) and self._requested in (HOMING, CENTERING):
            self._requested = TELEOPERATION  # the requested procedure handed over by itself
        if self._pending and state == self._requested:
            self._pending = False
        if self._try_lock():
            try:
                self._telemetry_arrived()
                self._cycle()
                self._after_cycle()
            except Exception:
                log.exception("%s: cycle on a telemetry frame failed", self.url)
            finally:
                self._lock.release()

    def _sticky_fault(self, t: float, state: int) -> Fault | None:
        """The sticky-emergency fault when the sample (arrived at ``t`` [s],
        monotonic) is EMERGENCY although an effort state was requested more
        than ``sticky_after`` ago: the firmware's own stop (an ESCON status
        edge), which only an MCU reset clears.  Part of the reading, so it is
        seen by whichever reads the sample first (the reader's cycle or the
        user's ``read()``): the "left teleoperation" fault of the same reading
        zeroes the effort and requests EMERGENCY, after which it could no
        longer be told apart."""
        req = self._requested
        if self._sticky or state != EMERGENCY or req is None or req in _EFFORT_FREE:
            return None
        if t - self._requested_at <= self.sticky_after:
            return None
        self._sticky = True
        return Fault(FaultCode.DEVICE, STICKY_CAUSE.format(req=gen2.STATE_NAMES.get(req, req)), t)

    def _on_idle(self, now: float) -> None:
        if self._closing or self._sample is None or not self.session.link_up:
            return
        if self._stale or not self.session.configured:
            self._check_foreign(self.names.output, gen2.FOOT_OUTPUT.type)
        if self._stale:
            return
        if now - self._sample.t > self.timeout and self._try_lock():
            self._stale = True
            try:
                self._drop_queued_output()
                self.raise_fault(FaultCode.STALE_TELEMETRY, f"no {gen2.FOOT_OUTPUT.type} for "
                                 f"{now - self._sample.t:.3f} s (timeout {self.timeout:g} s)")
            finally:
                self._lock.release()

    def _on_link_lost(self, reason: str) -> None:
        self._homed = False  # USB powers the Nucleo: a pulled cable is a power cycle
        self._fault_from_reader(FaultCode.LINK_LOSS, f"{self.port_url}: {reason}")

    def _on_device_boot(self) -> None:
        """The firmware announced its topics unprompted: an MCU reset (power
        cycle with the host attached, RESET_UC): its offsets are gone."""
        if self._closing or self._sample is None:
            return
        self._homed = False
        if self._requested == RESET_UC or self._expect_boot:
            self._expect_boot = False
            return  # asked for (reset_device(), request_device_state("reset_uc"))
        self._fault_from_reader(FaultCode.DEVICE, "the firmware rebooted (it announced its topics unprompted): "
                                "homing is lost; clear_faults(), home(), then enable()")

    def _on_configured(self) -> None:
        self._negotiations += 1
        if self._negotiations > 1:
            # a re-negotiation: the device fell to EMERGENCY while unconfigured and stays there
            self._requested, self._pending = None, False

    def _on_error(self, exc: Exception) -> None:
        if self._sample is not None:  # during open, the constructor raises it
            self._fault_from_reader(FaultCode.DEVICE, str(exc))

    # ------------------------------------------------------ backend hooks

    def _read_device(self) -> DeviceReading:
        s = self._sample
        assert s is not None
        fresh = s.id != self._read_id
        self._read_id = s.id
        name = gen2.STATE_NAMES.get(s.state, f"unknown({s.state})")
        homed = self._actuated & self._homed
        sticky = self._sticky_fault(s.t, s.state)
        faults: tuple[Fault, ...] = () if sticky is None else (sticky,)
        mode = self._mode
        if sticky is None and mode not in (Mode.FAULTED, Mode.CLOSED):
            if s.state == HOMING:
                self._mode, self._device_procedure = Mode.HOMING, True
            elif s.state == CENTERING:
                self._mode, self._device_procedure = Mode.CENTERING, True
            elif mode in (Mode.HOMING, Mode.CENTERING) and self._device_procedure:
                if s.state == TELEOPERATION:
                    self._mode, self._device_procedure = Mode.IDLE, False
                elif s.state in _EFFORT_FREE and not self._pending:
                    faults = (Fault(FaultCode.HOMING, f"firmware left its {mode.value} for {name}", s.t),)
            if mode is Mode.ENABLED and s.state != TELEOPERATION and not self._pending:
                faults = (Fault(FaultCode.DEVICE, f"firmware left teleoperation by itself (now {name}): a "
                                "reset, a lost link or a driver fault?", s.t),)
        return DeviceReading(t=s.t, q=s.q.copy(), dq=s.dq.copy(), effort=s.effort.copy(), homed=homed,
                             faults=faults, device_state=name, fresh=fresh)

    def _write_effort(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._stopping:
            self._impedance = None
            self.session.publish(self.names.input, gen2.encode_input(self.to_input(np.zeros(N_JOINTS))), force=True)
            return np.zeros(N_JOINTS)
        self._check_link()
        s = self._sample
        if s is None or s.state != TELEOPERATION:
            tau = np.zeros(N_JOINTS)  # ignored outside TELEOPERATION: never leave a stale effort behind
        applied = np.clip(tau, -self._max_effort, self._max_effort)
        applied[~self._actuated] = 0.0
        if self._effort_gate(tau):  # paced by the telemetry: nothing stale queues up for a stalled firmware
            self.session.publish(self.names.input, gen2.encode_input(self.to_input(tau)))
        return applied

    def _write_zero(self) -> None:
        """Zero effort, then setState(EMERGENCY) (fire and forget: this runs
        on exit paths and on the reader thread for faults)."""
        self._stopping = True
        try:
            super()._write_zero()
        finally:
            self._stopping = False
        self._requested, self._pending = EMERGENCY, True
        self._components = gen2.DEFAULT_COMPONENTS
        try:
            self.session.send_request(self.names.set_state, gen2.encode_set_state(EMERGENCY))
        except LinkError:
            pass

    def _close_device(self) -> None:
        self._closing = True
        try:
            self.session.close()
        finally:
            self._restore_sigterm()

    # ------------------------------------------------------------ public

    @property
    def generation(self) -> int:
        """Firmware generation: 2."""
        return 2

    @property
    def controller(self) -> str:
        """The firmware's controller type (``"torque"``, ``"position"``, ...)."""
        s = self._sample
        return gen2.CONTROLLER_NAMES.get(s.controller, str(s.controller)) if s is not None else ""

    def clear_faults(self, reset: bool = False) -> None:
        """Clear latched faults.  The firmware's sticky driver-fault emergency
        needs an MCU reset: ``reset=True`` sends RESET_UC (the MCU reboots,
        homing is lost) and clears once the firmware is back; without it
        :class:`FaultError` says so."""
        self._check_open()
        self._check_link()
        if self._sticky:
            if not reset:
                raise FaultError(f"{self.url}: the firmware's emergency is latched by a driver fault; "
                                 "clear_faults(reset=True) sends RESET_UC (MCU reboot, homing lost), or power-cycle")
            self.reset_device()
        if self._stale:
            raise LinkError(f"{self.url}: still no telemetry (timeout {self.timeout:g} s); cannot clear the fault")
        super().clear_faults()

    def reset_device(self, timeout: float = 5.0) -> None:
        """Send setState(RESET_UC): the MCU reboots (boot state EMERGENCY,
        homing lost, parameters fetched again); returns once it negotiated
        again and telemetry flows."""
        self._check_open()
        before = self.session.stats.negotiations
        self._requested, self._pending, self._homed = EMERGENCY, False, False
        self._expect_boot = True
        self.session.publish(self.names.input, gen2.encode_input(self.to_input(np.zeros(N_JOINTS))), force=True)
        self.session.send_request(self.names.set_state, gen2.encode_set_state(RESET_UC))
        deadline = time.monotonic() + timeout
        sid = self._sid
        while not (self.session.stats.negotiations > before and self.session.configured and self._sid > sid + 2
                   and not self._stale):
            if time.monotonic() > deadline:
                raise LinkError(f"{self.url}: the firmware did not come back within {timeout:g} s after RESET_UC")
            time.sleep(0.005)
        s = self._sample
        if s is not None and s.state == EMERGENCY:
            self._sticky = False
        self._requested, self._requested_at = EMERGENCY, time.monotonic()

    def enable(self) -> None:
        """Allow effort: the firmware must be homed (by this platform) and in
        TELEOPERATION; from EMERGENCY / STANDBY it is requested here."""
        state = self.read()
        if not self._homed:
            raise NotHomedError(f"{self.url}: home() first (the firmware is in {state.device_state}; the wire "
                                "carries no 'referenced' flag, so footpad trusts only a homing it saw)")
        if state.device_state in ("emergency", "standby") and not self._supervisor.faults:
            self.request_device_state("teleoperation", wait=1.0)
        with self._lock:
            self._check_open()
            if self.read().device_state != "teleoperation":
                raise NotHomedError(f"{self.url}: the firmware is in {self.read().device_state}; enable() needs "
                                    "teleoperation")
            super().enable()

    def _begin_procedure(self, mode: Mode) -> object:
        with self._lock:
            token = super()._begin_procedure(mode)
            self._device_procedure = False
            return token

    def request_device_state(self, state: str, components: ArrayLike | None = None,
                             wait: float | None = None) -> bool:
        """setState: ``"homing"``, ``"centering"``, ``"teleoperation"`` (or
        ``"normal"``), ``"emergency"``, ``"standby"``, ``"reset_uc"`` or
        ``"robot_state_control"``, with the five effort components
        (NORMAL, SOFT_LIMITS, COMPENSATION, CUSTOM_IMPEDANCE, FEEDFORWARD;
        default NORMAL only).  A zero FootInputMsg goes first.  Returns the
        firmware's ``platform_newState``; ``wait`` [s]: block until telemetry
        shows the state (:class:`StateError` if not)."""
        code = STATE_ALIASES.get(state)
        if code is None:
            raise CommandError(f"device state {state!r} not accepted; use one of {', '.join(STATE_ALIASES)}")
        comps = tuple(int(c) for c in (gen2.DEFAULT_COMPONENTS if components is None else np.asarray(components)))
        payload = gen2.encode_set_state(code, comps)  # ValueError for a bad component list
        with self._lock:
            self._check_open()
            latched = self._supervisor.faults
            if code not in _EFFORT_FREE and latched:
                raise FaultError(f"clear faults before {state}: " + "; ".join(map(str, latched)))
            self._check_link()
            if code != TELEOPERATION or comps[gen2.CUSTOM_IMPEDANCE] == 0:
                self._impedance = None
            self._request = [0.0] * N_JOINTS
            self._written = [0.0] * N_JOINTS
            self._applied = np.zeros(N_JOINTS)
            self.session.publish(self.names.input, gen2.encode_input(self.to_input(np.zeros(N_JOINTS))))
            self._requested, self._requested_at, self._pending = code, time.monotonic(), True
            self._components = comps
            self._device_procedure = code in (HOMING, CENTERING)
            if self._mode is not Mode.FAULTED:
                if code == HOMING:
                    self._mode = Mode.HOMING
                elif code == CENTERING:
                    self._mode = Mode.CENTERING
                elif self._mode in (Mode.HOMING, Mode.CENTERING, Mode.ENABLED) and self._procedure is None:
                    self._mode = Mode.IDLE
        # the call waits for the reader thread: never under the platform lock.  The sticky-emergency
        # clock starts when the firmware answered (it applies the state at the end of its next step),
        # not when the request left: a late answer on a loaded host is no driver fault
        self._requested_at = math.inf
        try:
            new = gen2.decode_set_state_response(self.session.call(self.names.set_state, payload,
                                                                   self.service_timeout))
        finally:
            self._requested_at = time.monotonic()
        if wait is not None:
            deadline = time.monotonic() + wait
            while self._sample is None or self._sample.state != code:
                if time.monotonic() > deadline:
                    now = self._sample.state if self._sample is not None else None
                    raise StateError(f"{self.url}: the firmware did not reach {state} within {wait:g} s "
                                     f"(it reports {gen2.STATE_NAMES.get(now, now)})")
                time.sleep(0.002)
        return new

    def set_controller(self, controller: str, default_control: bool = True, axis: int | None = None) -> bool:
        """setControllerSrv: ``controller`` one of ``torque``, ``position``,
        ``speed``, ... (:data:`gen2.CONTROLLER_NAMES`), gains from the
        parameters (``default_control``) or from FootInput, on joint ``axis``
        (q index) or all.  Applied by the firmware only in TELEOPERATION /
        ROBOT_STATE_CONTROL.  Returns ``platform_controlOk``."""
        codes = {v: k for k, v in gen2.CONTROLLER_NAMES.items()}
        if controller not in codes:
            raise CommandError(f"controller {controller!r} not accepted; use one of {', '.join(codes)}")
        slot = -1 if axis is None else int(self._slot[int(axis)])
        payload = gen2.encode_set_controller(codes[controller], default_control, slot)
        self._check_open()
        self._check_link()
        return gen2.decode_set_controller_response(
            self.session.call(self.names.set_controller, payload, self.service_timeout))

    def set_firmware_impedance(self, target: ArrayLike, stiffness: ArrayLike, damping: ArrayLike,
                               axis: int | None = None) -> None:
        """The firmware's own impedance: a PD on the device to ``target``
        (5,) [m, rad] with ``stiffness`` (5,) [N/m, Nm/rad] and ``damping``
        (5,) [N s/m, Nm s/rad] on joint ``axis`` or all (setController
        POSITION_CTRL with FootInput gains, component CUSTOM_IMPEDANCE, in
        TELEOPERATION).  Only while ``ENABLED``; the host supervisor does not
        see this effort (the firmware saturates it); :meth:`clear_firmware_impedance`,
        ``disable()``, faults and exits turn it off."""
        from footpad.platform import validate_vector

        q = validate_vector(target, N_JOINTS, "target")
        k = validate_vector(stiffness, N_JOINTS, "stiffness")
        d = validate_vector(damping, N_JOINTS, "damping")
        if np.any(k < 0) or np.any(d < 0):
            raise CommandError("stiffness and damping must not be negative")
        if self._mode is not Mode.ENABLED:
            raise StateError(f"firmware impedance needs an ENABLED platform (mode {self._mode.value})")
        scale = np.array([1.0, 1.0, 1e-4 * 180 / math.pi, 1e-4 * 180 / math.pi, 1e-4 * 180 / math.pi])
        kp, kd = [0.0] * 5, [0.0] * 5
        for i in range(N_JOINTS):
            sl = int(self._slot[i])
            fw_scale = scale[gen2.FIRMWARE_AXES.index(gen2.MSG_AXES[sl])]  # gain units of that axis
            kp[sl], kd[sl] = float(k[i] / fw_scale), float(d[i] / fw_scale)
        self._impedance = (self._to_wire(q), tuple(kp), tuple(kd))
        comps = list(self._components)
        comps[gen2.CUSTOM_IMPEDANCE] = 1
        self.session.publish(self.names.input, gen2.encode_input(self.to_input(np.array(self._written))))
        self.set_controller("position", default_control=False, axis=axis)
        self.session.call(self.names.set_state, gen2.encode_set_state(TELEOPERATION, comps), self.service_timeout)
        self._components = tuple(comps)

    def clear_firmware_impedance(self) -> None:
        """Turn the firmware impedance off (torque control, NORMAL only)."""
        self._impedance = None
        self.session.call(self.names.set_state, gen2.encode_set_state(TELEOPERATION), self.service_timeout)
        self._components = gen2.DEFAULT_COMPONENTS
        self.set_controller("torque")

    def disable(self) -> None:
        """Zero effort, firmware impedance off, back to IDLE (the firmware stays in TELEOPERATION)."""
        imp = self._impedance is not None
        super().disable()
        if imp and not self.closed and self.session.configured:
            self.clear_firmware_impedance()

    def home(self, **options: Any) -> Any:
        """setState(HOMING); follow the firmware through CENTERING to
        TELEOPERATION (see :func:`footpad.backends.stm32_gen2_procedures.home`)."""
        from footpad.backends import stm32_gen2_procedures

        return stm32_gen2_procedures.home(self, **options)

    def center(self, target: ArrayLike | None = None, **options: Any) -> Any:
        """No ``target``: setState(CENTERING), the firmware's position loop to
        0 on all five axes, until it hands over to TELEOPERATION.  With a
        target: footpad's host-side jerk-limited centering."""
        if target is not None:
            return super().center(target, **options)
        from footpad.backends import stm32_gen2_procedures

        return stm32_gen2_procedures.center(self, **options)

    def telemetry_stats(self) -> dict[str, Any]:
        """Link counters: frames, decoder drops, negotiations, parameters, services..."""
        st, ds = self.session.stats, self.session.decoder.stats
        return {"frames": st.frames, "time_requests": st.time_requests, "negotiations": st.negotiations,
                "link_losses": st.link_losses, "reconnects": st.reconnects, "logs": st.logs,
                "param_requests": st.param_requests, "param_answers": st.param_answers,
                "service_calls": st.service_calls, "service_responses": st.service_responses,
                "decoder_rejected": ds.rejected, "decoder_dropped_bytes": ds.dropped_bytes,
                "bad_payloads": st.bad_payloads + self._bad_frames, "reader_cpu_s": st.cpu_seconds}

class _EmergencyExit:
    """Zero FootInputMsg, setState(EMERGENCY), then (``close``) TX stop: for
    SIGTERM and garbage collection.  Holds the link, never the platform."""

    def __init__(self, session: RosserialSession, names: gen2.Gen2Names, close: bool = True) -> None:
        self.session, self.names, self.close = session, names, close

    def __call__(self) -> None:
        s = self.session
        if s.closed:
            return
        for action in (lambda: s.publish(self.names.input, gen2.encode_input(gen2.FootInput()), force=True),
                       lambda: s.send_request(self.names.set_state, gen2.encode_set_state(EMERGENCY))):
            try:
                action()
            except Exception:
                pass
        if self.close:
            try:
                s.close()
            except Exception:  # pragma: no cover
                pass


__all__ = ["STATE_ALIASES", "Stm32Gen2Platform"]
