"""A virtual first-generation STM32 firmware: the device side of the link.

:class:`VirtualFirmware` behaves like the paper's firmware as described in
``docs/firmware-protocol.md`` (rosserial v2 device node + the platform's
control loop), driving a plant (the pybullet :class:`~footpad.sim.twin.Twin`
or the light :class:`~footpad.sim.rosserial.plant.SimplePlant`; anything
that fits :class:`Plant`).  It is transport-free: feed it received
bytes (:meth:`VirtualFirmware.receive`), advance it to a clock value
(:meth:`VirtualFirmware.advance_to`) and ask it for the next frame to
transmit (:meth:`VirtualFirmware.next_output`).
:mod:`footpad.sim.rosserial.serial_port` serves it over a pty or TCP, paced like a
real UART.

What is modelled (firmware units: m, deg, N, Nm):

* rosserial device: unconfigured until request-topics; then a time request,
  TopicInfo for the publisher (id 125, topic 0) and subscriber (id 100,
  topic 1), configured; a time request every 2.5 s; unconfigured again
  after 11 s without a time reply or on TX stop; partial frames abandoned
  after 20 ms; frames with bad checksums ignored.  Timers scale with
  :attr:`FirmwareConfig.timer_scale` (for short tests).
* state machine homing -> centering -> normal_op: homing pushes with the
  per-side efforts until each axis' limit switch has had a rising edge (the
  edge clears the LS7366 counter and sets the axis offset); with all three
  latched the effort drops to zero and after 0.7 s the firmware moves to
  centering, a joint PID to 0 that hands over to normal_op once within
  30 mm / 30 mm / 3 deg for 0.5 s.  normal_op applies the commanded wrench
  plus an optional spring (stiffness 0).  Every FootInputMsg overwrites the
  desired wrench and the state.  No watchdog.
* actuation: ``I = (tau / k_t) / reduction`` saturated to ``+-I_max``, the
  12-bit set value ``counts = I * 4096*0.8/(2 I_max) + 2048`` (10..90 %
  duty), quantised; the plant receives the effort of the quantised current.
* sensing: LS7366 x4 counters (integer counts, 32-bit wrap, per-side scale
  and sign), 12-bit membrane potentiometers for roll and yaw, first-order
  low-pass filters on positions (alpha 0.005 at the 10 kHz loop) and
  velocities (alpha 0.05 on a 1 ms difference), rescaled to the simulated
  control step.

Simplifications (stated): the control loop runs at the plant step
(``dt`` = 1 ms by default, not 10 kHz; filter constants are converted to
keep their time constants); centering PID gains, potentiometer bias and
the roll/yaw filter are estimates (the reference gives none).
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.drivers.rosserial import gen1
from footpad.drivers.rosserial.gen1 import CENTERING, HOMING, NORMAL, FootInput, FootOutput
from footpad.drivers.rosserial.framing import (
    ID_LOG, ID_PUBLISHER, ID_SUBSCRIBER, ID_TIME, ID_TX_STOP, FrameDecoder, TopicInfo, encode_frame, encode_log,
)
from footpad.drivers.rosserial.ros1 import TIME, join_time
from footpad.model.spec import N_JOINTS, PlatformSpec

log = logging.getLogger(__name__)

AXES = ("x", "y", "phi", "theta", "psi")  #: FootOutputMsg position fields (firmware axes)
ENCODER_AXES = ("x", "y", "phi")  #: axes read by LS7366 counters (X, Y, pitch)
POT_AXES = ("theta", "psi")  #: axes read by membrane potentiometers (roll, yaw)

SUBSCRIBER_ID = 100  #: first user subscriber id of rosserial_arduino (25 publishers, 25 subscribers)
PUBLISHER_ID = 125  #: first user publisher id
BUFFER_SIZE = 512


class Plant(Protocol):
    """What the firmware needs of its plant (the :class:`~footpad.sim.twin.Twin` fits).
    Joint order ``d1, d2, theta, phi, psi``, SI units."""

    dt: float

    @property
    def q(self) -> NDArray[np.float64]:  # pragma: no cover
        """True joint positions (5,) [m, rad]."""

    @property
    def dq(self) -> NDArray[np.float64]:  # pragma: no cover
        """True joint velocities (5,) [m/s, rad/s]."""

    def apply_effort(self, tau: ArrayLike) -> Any:  # pragma: no cover
        """Hold joint efforts (5,) [N, Nm] until the next call."""

    def step(self, n: int = 1) -> None:  # pragma: no cover
        """Advance ``n`` periods of ``dt``."""

    def limit_switches(self) -> NDArray[np.bool_]:  # pragma: no cover
        """Switch closed, per joint (5,)."""


@dataclass(frozen=True)
class FirmwareConfig:
    """Behaviour of the virtual firmware.  Defaults match the reference
    firmware; ``timer_scale`` < 1 shortens the rosserial timers (time-request
    period, sync timeout) for tests, ``homing_scale`` < 1 shortens the homing
    wait and centering hold."""

    baud: int = 230400
    time_request_period: float = 2.5  #: [s] between time requests while configured
    sync_timeout: float = 11.0  #: [s] without a time reply -> unconfigured
    frame_timeout: float = 0.020  #: [s] a partial received frame is abandoned
    timer_scale: float = 1.0  #: multiplies time_request_period and sync_timeout
    homing_wait: float = 0.7  #: [s] zero effort after all switches latched, then centering
    centering_tolerance: tuple[float, float, float] = (0.030, 0.030, 3.0)  #: |x| [m], |y| [m], |pitch| [deg]
    centering_hold: float = 0.5  #: [s] inside the tolerance before normal_op
    homing_scale: float = 1.0  #: multiplies homing_wait and centering_hold
    homing_effort: tuple[float, float, float] | None = None  #: Fx [N], Fy [N], Tphi [Nm]; None = per side
    switch_offset: tuple[float, float, float] | None = None  #: X [m], Y [m], pitch [deg] at the switch; None = per side
    # centering PID on x [m], y [m], pitch [deg]   [est]
    # (gentle: centering from the switches keeps X/Y under ~0.25 m/s on the twin)
    kp: tuple[float, float, float] = (60.0, 60.0, 0.02)  #: [N/m, N/m, Nm/deg]
    ki: tuple[float, float, float] = (20.0, 20.0, 0.02)  #: [N/(m s), N/(m s), Nm/(deg s)]
    kd: tuple[float, float, float] = (60.0, 60.0, 0.01)  #: [N s/m, N s/m, Nm s/deg]
    spring: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: normal_op spring around 0 [N/m, N/m, Nm/deg]
    position_alpha: float = 0.005  #: position low-pass per 10 kHz loop iteration
    velocity_alpha: float = 0.05  #: velocity low-pass per 1 ms difference
    pot_alpha: float = 0.001  #: roll/yaw low-pass per 10 kHz iteration ("heavily filtered") [est]
    boot_state: int = HOMING  #: state after power-up (the firmware's state variable starts at 0)
    stamp: str = "sync"  #: "sync": host-synced time; "monotonic": time.monotonic() (benchmarks)
    max_catchup: float = 0.02  #: [s] of plant time simulated at most per advance (later steps are skipped)


@dataclass(frozen=True)
class FirmwareConstants:
    """Per-side constants the firmware is built with (firmware units)."""

    platform_id: int
    k_t: float  #: [Nm/A]
    i_max: float  #: [A]
    r_pulley: float  #: [m]
    pitch_reduction: float
    scale: dict[str, float]  #: LS7366 scale per encoder axis [m/count, deg/count] and pot scale [deg/count]
    enc_sign: dict[str, float]
    pot_bias: dict[str, float]  #: ADC counts at zero angle
    homing_effort: tuple[float, float, float]
    switch_offset: tuple[float, float, float]
    # joint mapping: firmware axis -> (q index, sign, factor q-unit -> fw-unit)
    joint: dict[str, tuple[int, float, float]]

    @classmethod
    def from_spec(cls, spec: PlatformSpec, config: FirmwareConfig | None = None) -> "FirmwareConstants":
        """Constants of the firmware build for ``spec.side`` (motor, current
        limit, encoder scales/signs from the spec; homing per the reference)."""
        cfg = config or FirmwareConfig()
        fm = spec.firmware
        joint: dict[str, tuple[int, float, float]] = {}
        for i, f in enumerate(fm.field):
            factor = 180.0 / math.pi if fm.unit[i] == "deg" else 1.0
            joint[f] = (i, float(fm.sign[i]), factor)
        scale: dict[str, float] = {}
        sign: dict[str, float] = {}
        bias: dict[str, float] = {}
        adc_full = 2 ** spec.sensing.adc_bits
        for a in AXES:
            i, s, factor = joint[a]
            scale[a] = spec.sensing.scale[i] * factor
            sign[a] = float(spec.sensing.sign[i])
            if a in POT_AXES:
                mid = s * factor * 0.5 * (spec.joints.lower[i] + spec.joints.upper[i])
                bias[a] = adc_full / 2 - mid / (sign[a] * scale[a])
        right = spec.side == "right"
        effort = cfg.homing_effort or ((6.0, 6.0, -0.3) if right else (-6.0, 6.0, -0.3))
        offset = cfg.switch_offset or ((0.175, 0.1465, -77.0) if right else (-0.175, 0.1465, -77.0))
        d = spec.drive
        return cls(fm.platform_id, d.torque_constant, d.current_limit, d.pulley_radius, d.pitch_reduction,
                   scale, sign, bias, tuple(effort), tuple(offset), joint)  # type: ignore[arg-type]


@dataclass
class FirmwareStats:
    """What the firmware saw and did (for tests and diagnostics)."""

    frames_in: int = 0
    frames_out: int = 0
    bytes_out: int = 0
    telemetry: int = 0
    time_requests: int = 0
    time_replies: int = 0
    topic_requests: int = 0
    tx_stops: int = 0
    inputs: int = 0
    bad_inputs: int = 0
    sync_losses: int = 0  #: drops to unconfigured after the sync timeout
    skipped_steps: int = 0  #: plant steps dropped because the host machine fell behind
    resets: int = 0
    time_replies_lost: int = 0  #: time replies lost to an injected starvation (:meth:`starve_time`)
    blocked_steps: int = 0  #: control steps the loop did not run (an injected stall)


def _wrap32(n: int) -> int:
    n &= 0xFFFFFFFF
    return n - (1 << 32) if n & 0x80000000 else n


class VirtualFirmware:
    """The device side of the link (see the module docstring).

    ``plant``: the physical platform (:class:`~footpad.sim.twin.Twin` or
    :class:`~footpad.sim.rosserial.plant.SimplePlant`).  ``spec``: its spec
    (default ``plant.spec`` or the paper's right platform).  Thread-safe: a
    lock serialises all entry points."""

    def __init__(self, plant: Plant, spec: PlatformSpec | None = None, *, config: FirmwareConfig | None = None,
                 profile: gen1.MessageProfile = gen1.GEN1, history: int = 4096) -> None:
        self.plant = plant
        self.spec = spec or getattr(plant, "spec", None) or PlatformSpec.paper("right")
        self.config = config or FirmwareConfig()
        self.profile = profile
        self.constants = FirmwareConstants.from_spec(self.spec, self.config)
        self.dt = float(getattr(plant, "dt", 0.001))
        self.output_topic, self.input_topic = profile.topics(self.spec.side)
        self.stats = FirmwareStats()
        #: received FootInputMsg, newest last: (device clock [s], FootInput)
        self.inputs: collections.deque[tuple[float, FootInput]] = collections.deque(maxlen=history)
        #: (device clock, old state, new state) per transition
        self.transitions: list[tuple[float, int, int]] = []
        self._lock = threading.RLock()
        self._blocked_until = -math.inf  # an injected stall of the main loop (device clock)
        self._starve_until = -math.inf  # time replies lost until then (device clock)
        c = self.config
        n10k = self.dt / 1e-4
        self._a_pos = 1.0 - (1.0 - c.position_alpha) ** n10k
        self._a_vel = 1.0 - (1.0 - c.velocity_alpha) ** (self.dt / 1e-3)
        self._a_pot = 1.0 - (1.0 - c.pot_alpha) ** n10k
        self._boot(None)

    # ---------------------------------------------------------------- power

    def _boot(self, now: float | None) -> None:
        self._t0: float | None = now
        self._steps = 0
        self._clock = now or 0.0
        self.decoder = FrameDecoder(max_payload=BUFFER_SIZE, frame_timeout=self.config.frame_timeout)
        self.configured = False
        self._queue: collections.deque[bytes] = collections.deque()
        self._last_sync_time = 0.0
        self._last_sync_receive = 0.0
        self._sync_host = 0.0
        self._sync_local = 0.0
        self.state = self.config.boot_state
        self.desired = FootInput(stateDes=self.config.boot_state)
        q = self._fw_true()
        self._clear_pos = {a: q[a] for a in ENCODER_AXES}
        self._offset = {a: 0.0 for a in ENCODER_AXES}
        self.counters = {a: 0 for a in ENCODER_AXES}  #: LS7366 counter values
        self.adc = {a: 0 for a in POT_AXES}  #: potentiometer ADC counts
        self._pos = {a: 0.0 for a in AXES}
        self._vel = {a: 0.0 for a in AXES}
        self._prev_pos = dict(self._pos)
        self._raw = dict(self._pos)
        self._init_filters = True
        self._prev_switch = {a: False for a in ENCODER_AXES}
        self.latched = {a: False for a in ENCODER_AXES}
        self._all_latched_at: float | None = None
        self._inside_since: float | None = None
        self._integral = [0.0, 0.0, 0.0]
        self.applied = (0.0, 0.0, 0.0)  #: Fx, Fy, Tphi applied after saturation/quantisation
        self.pwm = {a: 2048 for a in ENCODER_AXES}  #: 12-bit set values to the ESCONs
        self._apply((0.0, 0.0, 0.0))
        self._prev_switch = self._sense(self.dt)  # sensors read once at power-up

    def reset(self) -> None:
        """Power-cycle: protocol unconfigured, state = boot state, counters
        cleared at the current position, offsets lost."""
        with self._lock:
            self.stats.resets += 1
            self._boot(self._t0_clock())

    def _t0_clock(self) -> float | None:
        return None if self._t0 is None else self._clock

    # ------------------------------------------------------------ faults

    def block_until(self, until: float) -> None:
        """The main loop blocks until device clock ``until`` [s] (an injected
        stall): no control update, no protocol timers; the plant keeps the
        last set values.  (The server stops reading and writing meanwhile.)"""
        with self._lock:
            self._blocked_until = float(until)

    def starve_time(self, seconds: float) -> None:
        """Lose every time reply for the next ``seconds`` (0 ends it): after
        the sync timeout the firmware drops to unconfigured, as the real one
        does when its time requests go unanswered."""
        with self._lock:
            self._starve_until = (self._clock + seconds) if seconds > 0 else -math.inf

    # ------------------------------------------------------------ helpers

    def _fw_true(self) -> dict[str, float]:
        q = np.asarray(self.plant.q, dtype=float)
        return {a: s * f * float(q[i]) for a, (i, s, f) in self.constants.joint.items()}

    @property
    def timers(self) -> tuple[float, float]:
        """(time-request period, sync timeout) [s] after ``timer_scale``."""
        s = self.config.timer_scale
        return self.config.time_request_period * s, self.config.sync_timeout * s

    def device_time(self, now: float) -> float:
        """The firmware's notion of host time (``nh.now()``) at device clock ``now``."""
        if self.config.stamp == "monotonic":
            return time.monotonic()
        return self._sync_host + (now - self._sync_local)

    @property
    def state_name(self) -> str:
        """``"homing"``, ``"centering"`` or ``"normal"``."""
        return gen1.STATE_NAMES.get(self.state, str(self.state))

    @property
    def last_input(self) -> FootInput | None:
        """The newest FootInputMsg received (None before any)."""
        with self._lock:
            return self.inputs[-1][1] if self.inputs else None

    def log(self, level: int, text: str) -> None:
        """Queue a rosserial log message (0 debug .. 4 fatal), sent while configured."""
        if self.configured:
            self._queue.append(encode_frame(ID_LOG, encode_log(level, text)))

    # ------------------------------------------------------------ receive

    def receive(self, data: bytes, now: float) -> None:
        """Bytes from the host, received at device clock ``now`` [s]."""
        with self._lock:
            self._ensure_clock(now)
            for frame in self.decoder.feed(data, now):
                self.stats.frames_in += 1
                self._handle(frame.topic, frame.data, now)

    def _handle(self, topic: int, data: bytes, now: float) -> None:
        if topic == ID_PUBLISHER:
            self.stats.topic_requests += 1
            self._request_time(now)
            out, inp = self.profile.output, self.profile.input
            self._queue.append(encode_frame(ID_PUBLISHER, TopicInfo(
                PUBLISHER_ID, self.output_topic, out.type, out.md5, BUFFER_SIZE).encode()))
            self._queue.append(encode_frame(ID_SUBSCRIBER, TopicInfo(
                SUBSCRIBER_ID, self.input_topic, inp.type, inp.md5, BUFFER_SIZE).encode()))
            self.configured = True
            self._last_sync_time = now
            self._last_sync_receive = now
        elif topic == ID_TIME:
            if now < self._starve_until:
                self.stats.time_replies_lost += 1
                return
            try:
                secs, nsecs = TIME.unpack(data)
            except Exception:
                return
            self.stats.time_replies += 1
            self._sync_host = join_time(secs, nsecs)
            self._sync_local = now
            self._last_sync_receive = now
        elif topic == ID_TX_STOP:
            self.stats.tx_stops += 1
            self.configured = False
        elif topic == SUBSCRIBER_ID:
            try:
                msg = gen1.decode_input(data)
            except Exception:
                self.stats.bad_inputs += 1
                return
            if not all(math.isfinite(v) for v in (msg.FxDes, msg.FyDes, msg.TphiDes)):
                self.stats.bad_inputs += 1
                return
            self.stats.inputs += 1
            self.inputs.append((now, msg))
            self.desired = msg
            if msg.stateDes in gen1.STATE_NAMES:
                self._set_state(msg.stateDes, now)

    def _request_time(self, now: float) -> None:
        self.stats.time_requests += 1
        self._queue.append(encode_frame(ID_TIME, TIME.pack(0, 0)))
        self._last_sync_time = now

    # -------------------------------------------------------------- transmit

    def next_output(self, now: float) -> bytes | None:
        """The next frame to put on the wire at ``now`` (protocol frames
        first, else a telemetry frame while configured), or None."""
        with self._lock:
            self._ensure_clock(now)
            self._protocol_timers(now)
            if self._queue:
                frame = self._queue.popleft()
            elif self.configured:
                frame = encode_frame(PUBLISHER_ID, gen1.encode_output(self.output(now)))
                self.stats.telemetry += 1
            else:
                return None
            self.stats.frames_out += 1
            self.stats.bytes_out += len(frame)
            return frame

    def output(self, now: float) -> FootOutput:
        """The FootOutputMsg the firmware would publish now."""
        p, v, a = self._pos, self._vel, self.applied
        return FootOutput(self.device_time(now), self.constants.platform_id, p["x"], p["y"], p["phi"], p["theta"],
                          p["psi"], a[0], a[1], a[2], 0.0, 0.0, v["x"], v["y"], v["phi"], v["theta"], v["psi"],
                          self.state)

    def _protocol_timers(self, now: float) -> None:
        if not self.configured:
            return
        period, timeout = self.timers
        if now - self._last_sync_receive > timeout:
            self.configured = False
            self.stats.sync_losses += 1
            return
        if now - self._last_sync_time > period:
            self._request_time(now)

    # ------------------------------------------------------------ control

    def _ensure_clock(self, now: float) -> None:
        if self._t0 is None:
            self._t0 = now
            self._clock = now
            self._last_sync_time = self._last_sync_receive = now

    def advance_to(self, now: float) -> int:
        """Run the control loop and the plant up to device clock ``now`` [s];
        returns the number of plant steps taken."""
        with self._lock:
            self._ensure_clock(now)
            assert self._t0 is not None
            target = int((now - self._t0) / self.dt)
            n = target - self._steps
            limit = max(1, int(self.config.max_catchup / self.dt))
            if n > limit:
                self.stats.skipped_steps += n - limit
                self._steps += n - limit
                n = limit
            for _ in range(max(0, n)):
                self._steps += 1
                self._clock = self._t0 + self._steps * self.dt
                if self._clock < self._blocked_until:
                    self.stats.blocked_steps += 1  # a blocked loop: the ESCONs hold their set values
                else:
                    self._control(self._clock)
                self.plant.step()
            if now >= self._blocked_until:
                self._protocol_timers(now)
            return max(0, n)

    def _set_state(self, new: int, now: float) -> None:
        if new == self.state:
            return
        old, self.state = self.state, new
        self.transitions.append((now, old, new))
        if new == HOMING:
            self.latched = {a: False for a in ENCODER_AXES}
            self._all_latched_at = None
        elif new == CENTERING:
            self._integral = [0.0, 0.0, 0.0]
            self._inside_since = None
        self.log(1, f"state {gen1.STATE_NAMES.get(old, old)} -> {gen1.STATE_NAMES.get(new, new)}")

    def _sense(self, dt: float) -> dict[str, bool]:
        c = self.constants
        true = self._fw_true()
        for a in ENCODER_AXES:
            counts = math.floor(c.enc_sign[a] * (true[a] - self._clear_pos[a]) / c.scale[a] + 1e-9)
            self.counters[a] = _wrap32(counts)
            self._raw[a] = c.enc_sign[a] * self.counters[a] * c.scale[a] + self._offset[a]
        full = 2 ** self.spec.sensing.adc_bits - 1
        for a in POT_AXES:
            s = c.enc_sign[a] * c.scale[a]
            adc = int(round(c.pot_bias[a] + true[a] / s))
            self.adc[a] = min(max(adc, 0), full)
            self._raw[a] = s * (self.adc[a] - c.pot_bias[a])
        if self._init_filters:
            self._pos.update(self._raw)
            self._prev_pos = dict(self._pos)
            self._init_filters = False
        for a in AXES:
            alpha = self._a_pot if a in POT_AXES else self._a_pos
            self._pos[a] += alpha * (self._raw[a] - self._pos[a])
            v_raw = (self._pos[a] - self._prev_pos[a]) / dt
            self._prev_pos[a] = self._pos[a]
            self._vel[a] += self._a_vel * (v_raw - self._vel[a])
        sw_q = np.asarray(self.plant.limit_switches(), dtype=bool)
        return {a: bool(sw_q[c.joint[a][0]]) for a in ENCODER_AXES}

    def _control(self, now: float) -> None:
        cfg, c = self.config, self.constants
        dt = self.dt
        switches = self._sense(dt)
        wrench: tuple[float, float, float]
        if self.state == HOMING:
            for k, a in enumerate(ENCODER_AXES):
                if switches[a] and not self._prev_switch[a] and not self.latched[a]:
                    self.latched[a] = True
                    # the switch interrupt clears the LS7366 (opcode 0x20) the instant the
                    # switch closes, i.e. at the switch position (not one loop step later)
                    i, sgn, factor = c.joint[a]
                    self._clear_pos[a] = sgn * factor * self.spec.homing.switch_position[i]
                    self._offset[a] = c.switch_offset[k]
            if all(self.latched.values()):
                if self._all_latched_at is None:
                    self._all_latched_at = now
                    self.log(1, "homing: all switches latched")
                wrench = (0.0, 0.0, 0.0)
                if now - self._all_latched_at >= cfg.homing_wait * cfg.homing_scale:
                    self._set_state(CENTERING, now)
            else:
                wrench = c.homing_effort
        elif self.state == CENTERING:
            out = []
            inside = True
            for k, a in enumerate(ENCODER_AXES):
                e = -self._pos[a]
                self._integral[k] += e * dt
                out.append(cfg.kp[k] * e + cfg.ki[k] * self._integral[k] - cfg.kd[k] * self._vel[a])
                inside = inside and abs(self._pos[a]) < cfg.centering_tolerance[k]
            wrench = (out[0], out[1], out[2])
            if inside:
                if self._inside_since is None:
                    self._inside_since = now
                elif now - self._inside_since >= cfg.centering_hold * cfg.homing_scale:
                    self._set_state(NORMAL, now)
            else:
                self._inside_since = None
        elif self.state == NORMAL:
            d = self.desired
            wrench = (d.FxDes - cfg.spring[0] * self._pos["x"], d.FyDes - cfg.spring[1] * self._pos["y"],
                      d.TphiDes - cfg.spring[2] * self._pos["phi"])
        else:
            wrench = (0.0, 0.0, 0.0)
        for a in ENCODER_AXES:
            self._prev_switch[a] = switches[a]
        self._apply(wrench)

    def _apply(self, wrench: tuple[float, float, float]) -> None:
        """Wrench -> ESCON current -> 12-bit set value -> plant effort."""
        c = self.constants
        gain = 4096 * 0.8 / (2 * c.i_max)  # counts per A
        applied = []
        tau = np.zeros(N_JOINTS)
        for k, a in enumerate(ENCODER_AXES):
            transmission = 1.0 / c.r_pulley if k < 2 else c.pitch_reduction  # joint effort per motor Nm
            current = (wrench[k] / transmission) / c.k_t
            current = min(max(current, -c.i_max), c.i_max)
            counts = int(round(current * gain + 2048))
            counts = min(max(counts, 0), 4095)
            self.pwm[a] = counts
            actual = (counts - 2048) / gain * c.k_t * transmission
            applied.append(actual)
            i, s, _ = c.joint[a]
            tau[i] = s * actual
        self.applied = (applied[0], applied[1], applied[2])
        self.plant.apply_effort(tau)

    # ------------------------------------------------------------- views

    def positions(self) -> dict[str, float]:
        """Filtered positions per firmware axis (m / deg), as published."""
        with self._lock:
            return dict(self._pos)
