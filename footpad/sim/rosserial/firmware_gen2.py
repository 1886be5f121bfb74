"""A virtual second-generation firmware (``epfl-lasa/5_axis_platform``): the device side.

:class:`VirtualFirmware2` behaves like the five-motor platform's firmware as
described in ``docs/firmware-protocol.md`` ("Second generation"), on a plant
with five actuated joints (:class:`~footpad.sim.rosserial.plant.SimplePlant`
built from :meth:`PlatformSpec.gen2`, or the twin).  Transport-free like
:class:`~footpad.sim.rosserial.firmware.VirtualFirmware` (``receive``,
``advance_to``, ``next_output``, plus ``next_due``); served by
:class:`~footpad.sim.rosserial.serial_port.FirmwareServer`.

Modelled (firmware units m, deg, N, Nm; firmware axis order Y, X, PITCH,
ROLL, YAW inside, message order X, Y, PITCH, ROLL, YAW on the wire):

* rosserial device: endpoints registered like ``Platform_init.cpp`` (pub 125
  FootOutputMsg, service response pubs 126 / 127, service request subs
  100 / 101, sub 102 FootInputMsg; TopicInfo kinds 0, 2, 3, 1); time request
  every 2.5 s, unconfigured after 11 s without a reply or on TX stop, and
  EMERGENCY forced while unconfigured.  A power-up with no host leaves it
  unconfigured until request-topics; :meth:`reset` (RESET_UC, power cycle
  with the host attached) announces its topics unprompted.
* parameters: on each (re)connection the 14 float[5] parameters are
  requested one by one (topic 6), again (+ ``comp_``) on entering
  TELEOPERATION and on entering ROBOT_STATE_CONTROL; each request **blocks
  the loop** (no control update, no telemetry) until answered or 1 s; an
  answer of the wrong length keeps the compiled default.  :attr:`param_log`
  records every fetch.
* services: setState (response ``requested != current``; applied at the end
  of the next control step with the five effort components) and
  setController (applied in TELEOPERATION / ROBOT_STATE_CONTROL only).
* states: boot EMERGENCY; HOMING (speed loop toward the switches at the
  per-side speeds, all three latched + 1.5 s -> offsets set -> CENTERING);
  CENTERING (position loop to 0 on all five axes, X/Y within 3 mm and pitch
  within 3 deg for 1.5 s -> TELEOPERATION); TELEOPERATION (NORMAL =
  ``ros_effort``; CUSTOM_IMPEDANCE = PD to ``ros_position`` with
  POSITION_CTRL; SOFT_LIMITS = walls); ROBOT_STATE_CONTROL (PD to
  ``ros_position``); EMERGENCY / STANDBY zero effort (STANDBY blocks the loop
  1 s on entry); RESET_UC reboots.  :meth:`driver_fault` emulates an ESCON
  status pin falling edge: EMERGENCY forced every step until a reset.
  No FootInput watchdog.
* actuation: per-axis saturation, roll/yaw through the differential
  (``motor4 = (yaw + roll) / 2``, ``motor5 = (yaw - roll) / 2``), motor
  currents clipped to I_max; sensing: x4 encoder counts per axis, roll/yaw
  from the two motor encoders (``roll = (e4 - e5) / 2``, ``yaw = (e4 + e5) / 2``),
  speeds by difference + low-pass.

Estimates (not in the reference): the homing / centering loop gains (tuned
to the plant), the compiled parameter defaults (the lab's YAML values), no
COMPENSATION terms (the model terms need the platform's dynamics; the
component is accepted and adds 0), no ESCON duty quantisation, the 1 ms
control step.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from footpad.drivers.rosserial import gen2
from footpad.drivers.rosserial.framing import (
    ID_LOG, ID_PARAMETER_REQUEST, ID_PUBLISHER, ID_SUBSCRIBER, ID_TIME, ID_TX_STOP, FrameDecoder, TopicInfo,
    encode_frame, encode_log,
)
from footpad.drivers.rosserial.ros1 import REQUEST_PARAM, TIME, join_time
from footpad.drivers.rosserial.gen2 import (
    CENTERING, CUSTOM_IMPEDANCE, EMERGENCY, HOMING, NORMAL, POSITION_CTRL, RESET_UC, ROBOT_STATE_CONTROL,
    SOFT_LIMITS, STANDBY, TELEOPERATION, TORQUE_CTRL, FootInput, FootOutput,
)
from footpad.model.spec import N_JOINTS, PlatformSpec
from footpad.sim.rosserial.firmware import FirmwareStats, Plant

AXES = gen2.FIRMWARE_AXES  #: firmware order Y, X, PITCH, ROLL, YAW
MSG_INDEX = tuple(AXES.index(a) for a in gen2.MSG_AXES)  #: message slot k carries firmware axis MSG_INDEX[k]
ID_SERVICE_RESPONSE, ID_SERVICE_REQUEST = 2, 3
PUB_OUTPUT, PUB_STATE, PUB_CONTROLLER = 125, 126, 127
SUB_STATE, SUB_CONTROLLER, SUB_INPUT = 100, 101, 102
BUFFER_SIZE = 512

# [est] compiled parameter defaults: the lab's right/*.yaml (firmware order, parameter units)
DEFAULT_PARAMS: dict[str, tuple[float, ...]] = {
    "p_pos": (5000.0, 5000.0, 10000.0, 5000.0, 5000.0), "i_pos": (0.0,) * 5, "d_pos": (10.0, 10.0, 45.0, 35.0, 35.0),
    "v_wall/point_min": (-0.045, -0.04875, -13.75, -15.4, -40.5),
    "v_wall/point_max": (0.045, 0.04875, 13.75, 15.4, 40.5),
    "v_wall/p_pos": (5000.0, 5000.0, 10000.0, 10000.0, 10000.0), "v_wall/i_pos": (0.0,) * 5,
    "v_wall/d_pos": (10.0, 10.0, 80.0, 80.0, 80.0),
    "p_vel": (2500.0, 2500.0, 1700.0, 2500.0, 1700.0), "i_vel": (0.0,) * 5, "d_vel": (0.0,) * 5,
    "p_fs": (1.0,) * 5, "i_fs": (0.0,) * 5, "d_fs": (0.0,) * 5,
    "comp_": (1.0, 0.0, 1.0, 1.0, 0.0, 1.0),
}
_ANG = (False, False, True, True, True)
_POS_SCALE = tuple(1e-4 * 180.0 / math.pi if a else 1.0 for a in _ANG)  #: param -> N/m, Nm/rad [fw2 §5]


@dataclass(frozen=True)
class Firmware2Config:
    """Behaviour of the virtual gen2 firmware; defaults follow the reference.
    ``timer_scale`` shortens the rosserial timers, ``homing_scale`` the
    homing / centering holds (for short tests)."""

    baud: int = gen2.BAUD
    comm_period: float = 0.004  #: [s] publish + spin ticker (250 Hz)
    time_request_period: float = 2.5
    sync_timeout: float = 11.0
    frame_timeout: float = 0.020
    param_timeout: float = 1.0  #: [s] a RequestParam blocks the loop this long if unanswered
    timer_scale: float = 1.0
    homing_hold: float = 1.5  #: [s] all switches latched -> offsets set
    centering_hold: float = 1.5  #: [s] inside the tolerance -> TELEOPERATION
    centering_tolerance: tuple[float, float, float] = (0.003, 0.003, 3.0)  #: Y [m], X [m], pitch [deg]
    homing_scale: float = 1.0
    standby_pulse: float = 1.0  #: [s] ESCON enable pulse on entering STANDBY (blocks the loop)
    # [est] homing speed loop [N/(m/s), Nm/(deg/s)] and centering position loop [N/m, Nm/deg; N s/m, Nm s/deg]
    homing_kv: tuple[float, ...] = (80.0, 80.0, 0.01, 0.01, 0.01)
    centering_kp: tuple[float, ...] = (400.0, 400.0, 0.035, 0.035, 0.035)
    centering_kd: tuple[float, ...] = (60.0, 60.0, 0.0045, 0.0026, 0.0026)
    speed_alpha: float = 0.2  #: speed low-pass per control step
    boot_state: int = EMERGENCY
    stamp: str = "sync"  #: "sync" (host-synced clock) or "monotonic" (time.monotonic(), benchmarks)
    max_catchup: float = 0.02


@dataclass(frozen=True)
class ParamFetch:
    """One parameter request: name, device clock of the request and of the
    answer (None = timed out) and whether the value was taken."""

    name: str
    t_request: float
    t_answer: float | None
    used: bool

    @property
    def waited(self) -> float:
        """How long the loop was blocked [s]."""
        return (self.t_answer if self.t_answer is not None else math.inf) - self.t_request


@dataclass
class Firmware2Stats(FirmwareStats):
    """What the firmware saw and did: the first generation's counters plus
    the service calls and parameter timeouts of the second."""

    state_calls: int = 0
    controller_calls: int = 0
    param_timeouts: int = 0


@dataclass
class _Pending:
    name: str
    t: float


@dataclass
class _Axis:
    """Per-side constants in firmware order."""

    platform_id: int
    joint: list[tuple[int, float, float]]  #: firmware axis -> (q index, sign, q-unit -> fw-unit)
    scale: list[float]  #: [m or deg per count]
    enc_sign: list[float]
    homing_speed: tuple[float, float, float]  #: Y, X [m/s], pitch [deg/s]
    offset: tuple[float, float, float]  #: Y, X [m], pitch [deg] at the switch
    saturation: list[float]
    homing_saturation: list[float]
    lower: list[float]  #: workspace limits [m, deg]
    upper: list[float]
    k_t: list[float] = field(default_factory=list)
    i_max: list[float] = field(default_factory=list)
    reduction: list[float] = field(default_factory=list)

    @classmethod
    def from_spec(cls, spec: PlatformSpec) -> "_Axis":
        fm, d = spec.firmware, spec.drive
        joint: list[tuple[int, float, float]] = [(0, 1.0, 1.0)] * 5
        for i, f in enumerate(fm.field):
            joint[AXES.index(f)] = (i, float(fm.sign[i]), 180.0 / math.pi if fm.unit[i] == "deg" else 1.0)
        right = spec.side == "right"
        scale = [spec.sensing.scale[joint[k][0]] * joint[k][2] for k in range(5)]
        lo, hi = [], []
        for k in range(5):
            i, s, f = joint[k]
            a, b = s * f * spec.joints.lower[i], s * f * spec.joints.upper[i]
            lo.append(min(a, b))
            hi.append(max(a, b))
        sat = list(spec.max_effort())
        sat = [sat[joint[k][0]] for k in range(5)]
        hsat = [spec.homing.seek_effort[joint[k][0]] for k in range(5)]
        kt = d.joint_torque_constant or (d.torque_constant,) * 5
        im = d.joint_current_limit or (d.current_limit,) * 5
        tr = spec.transmission()
        return cls(fm.platform_id, joint, scale, [float(spec.sensing.sign[joint[k][0]]) for k in range(5)],
                   (0.3, 0.3 if right else -0.3, -100.0 if right else 100.0),
                   (0.09, 0.0975 if right else -0.0975, -27.5 if right else 22.16), sat, hsat, lo, hi,
                   [kt[joint[k][0]] for k in range(5)], [im[joint[k][0]] for k in range(5)],
                   [tr[joint[k][0]] for k in range(5)])


class VirtualFirmware2:
    """The device side of the gen2 link (see the module docstring).  Thread-safe."""

    generation = 2

    def __init__(self, plant: Plant, spec: PlatformSpec | None = None, *, config: Firmware2Config | None = None,
                 history: int = 4096) -> None:
        self.plant = plant
        self.spec = spec or getattr(plant, "spec", None) or PlatformSpec.gen2("right")
        self.config = config or Firmware2Config()
        self.ax = _Axis.from_spec(self.spec)
        self.dt = float(getattr(plant, "dt", 0.001))
        n = gen2.names(self.spec.side)
        self.output_topic, self.input_topic = n.output, n.input
        self.state_service, self.controller_service = n.set_state, n.set_controller
        self.stats = Firmware2Stats()
        #: received FootInputMsg, newest last: (device clock [s], FootInput)
        self.inputs: collections.deque[tuple[float, FootInput]] = collections.deque(maxlen=history)
        self.transitions: list[tuple[float, int, int]] = []  #: (clock, old, new)
        self.state_requests: list[tuple[float, int, tuple[int, ...]]] = []  #: (clock, state, components)
        self.controller_requests: list[tuple[float, int, bool, int]] = []
        self.param_log: list[ParamFetch] = []
        self.sticky_fault = False
        self._lock = threading.RLock()
        self._t0: float | None = None
        self._starve_until = -math.inf  # time replies lost until then (device clock)
        self._boot(None, announce=False)

    # ---------------------------------------------------------------- power

    def _boot(self, now: float | None, *, announce: bool) -> None:
        self._steps = 0
        self._t0 = now
        self._clock = now or 0.0
        self.decoder = FrameDecoder(max_payload=BUFFER_SIZE, frame_timeout=self.config.frame_timeout)
        self.configured = False
        self._queue: collections.deque[bytes] = collections.deque()
        self._param_queue: collections.deque[str] = collections.deque()
        self._param_wait: _Pending | None = None
        self._blocked_until = -math.inf
        self._last_sync_time = self._last_sync_receive = self._clock
        self._sync_host = self._sync_local = 0.0
        self._next_pub = self._clock
        self.state = self.config.boot_state
        self.controller = TORQUE_CTRL
        self.components: tuple[int, ...] = gen2.DEFAULT_COMPONENTS
        self.default_control = True
        self.controlled_axis = -1
        self.desired = FootInput(filter_axis_force=(0.0,) * 5)
        self._state_request: tuple[int, tuple[int, ...]] | None = None
        self._controller_request: tuple[int, bool, int] | None = None
        self.params: dict[str, tuple[float, ...]] = dict(DEFAULT_PARAMS)
        self.sticky_fault = False
        true = self._fw_true()
        self._clear = list(true)
        self._clear_motor = (true[4] + true[3], true[4] - true[3])  # motor4, motor5 [deg] at the last clear
        self._offset = [0.0] * 5
        self.counters = [0] * 5  #: Y, X, pitch, motor4, motor5 encoder counts
        self._pos = [0.0] * 5
        self._vel = [0.0] * 5
        self._prev = [0.0] * 5
        self._sensed = False
        self.latched = [False, False, False]
        self._latched_at: float | None = None
        self._inside_since: float | None = None
        self.effort = [0.0] * 5  #: effortD, firmware order [N, Nm]
        self.effort_ref = [0.0] * 5
        self.motor_current = [0.0] * 5  #: Y, X, pitch, motor4, motor5 [A]
        self._apply([0.0] * 5)
        if announce:
            self._announce(self._clock)
            self._connect(self._clock)

    def reset(self) -> None:
        """MCU reset (RESET_UC or a power cycle with the host attached): boot
        state, offsets lost, topics announced unprompted, parameters fetched."""
        with self._lock:
            self.stats.resets += 1
            self._boot(self._clock if self._t0 is not None else None, announce=True)

    def block_until(self, until: float) -> None:
        """The main loop blocks until device clock ``until`` [s] (an injected
        stall): no control update, no protocol timers, no telemetry; the plant
        keeps the last set values."""
        with self._lock:
            self._blocked_until = max(self._blocked_until, float(until)) if until > self._clock else float(until)

    def starve_time(self, seconds: float) -> None:
        """Lose every time reply for the next ``seconds`` (0 ends it): after
        the sync timeout the firmware drops to unconfigured and EMERGENCY."""
        with self._lock:
            self._starve_until = (self._clock + seconds) if seconds > 0 else -math.inf

    def driver_fault(self) -> None:
        """An ESCON status pin's falling edge: EMERGENCY forced every step until a reset."""
        with self._lock:
            self.sticky_fault = True

    # ------------------------------------------------------------ helpers

    def _fw_true(self) -> list[float]:
        q = np.asarray(self.plant.q, dtype=float)
        return [s * f * float(q[i]) for (i, s, f) in self.ax.joint]

    @property
    def timers(self) -> tuple[float, float]:
        """(time-request period, sync timeout) [s] after ``timer_scale``."""
        s = self.config.timer_scale
        return self.config.time_request_period * s, self.config.sync_timeout * s

    @property
    def state_name(self) -> str:
        """The state's name (``"emergency"``, ``"teleoperation"``...)."""
        return gen2.STATE_NAMES.get(self.state, str(self.state))

    @property
    def blocked(self) -> bool:
        """The loop waits (a parameter request, the STANDBY pulse)."""
        return self._param_wait is not None or self._clock < self._blocked_until

    @property
    def last_input(self) -> FootInput | None:
        """The newest FootInputMsg (None before any)."""
        with self._lock:
            return self.inputs[-1][1] if self.inputs else None

    def device_time(self, now: float) -> float:
        """``nh.now()`` at device clock ``now``."""
        if self.config.stamp == "monotonic":
            return time.monotonic()
        return self._sync_host + (now - self._sync_local)

    def log(self, level: int, text: str) -> None:
        """Queue a rosserial log message (sent while configured)."""
        if self.configured:
            self._queue.append(encode_frame(ID_LOG, encode_log(level, text)))

    def positions(self) -> list[float]:
        """Positions in firmware order [m, deg] (as published, before clipping)."""
        with self._lock:
            return list(self._pos)

    # ------------------------------------------------------------ protocol

    def _announce(self, now: float) -> None:
        out, inp, st, ct = gen2.FOOT_OUTPUT, gen2.FOOT_INPUT, gen2.SET_STATE, gen2.SET_CONTROLLER
        self._request_time(now)
        for kind, tid, name, msg in (
                (ID_PUBLISHER, PUB_OUTPUT, self.output_topic, out),
                (ID_SERVICE_RESPONSE, PUB_STATE, self.state_service, st.response),
                (ID_SERVICE_RESPONSE, PUB_CONTROLLER, self.controller_service, ct.response),
                (ID_SERVICE_REQUEST, SUB_STATE, self.state_service, st.request),
                (ID_SERVICE_REQUEST, SUB_CONTROLLER, self.controller_service, ct.request),
                (ID_SUBSCRIBER, SUB_INPUT, self.input_topic, inp)):
            self._queue.append(encode_frame(kind, TopicInfo(tid, name, msg.type, msg.md5, BUFFER_SIZE).encode()))

    def _connect(self, now: float) -> None:
        self.configured = True
        self._last_sync_time = self._last_sync_receive = now
        self._fetch_params(now, gen2.FLOAT_PARAMS)

    def _fetch_params(self, now: float, shorts: tuple[str, ...]) -> None:
        side = self.spec.side
        for s in shorts:
            self._param_queue.append(gen2.param_name(side, s))
        self._next_param(now)

    def _next_param(self, now: float) -> None:
        if self._param_wait is not None or not self._param_queue or not self.configured:
            return
        name = self._param_queue.popleft()
        self._param_wait = _Pending(name, now)
        self._queue.append(encode_frame(ID_PARAMETER_REQUEST, REQUEST_PARAM.request.encode({"name": name})))

    def _param_answer(self, data: bytes | None, now: float) -> None:
        p = self._param_wait
        if p is None:
            return
        self._param_wait = None
        used = False
        if data is not None:
            try:
                d = REQUEST_PARAM.response.decode(data)
            except Exception:
                d = {"ints": [], "floats": []}
            short = p.name.split("/", 2)[2]
            n = gen2.PARAM_LENGTH.get(short, 0)
            vals = d["ints"] if short in gen2.INT_PARAMS else d["floats"]
            if n and len(vals) == n:
                self.params[short] = tuple(float(v) for v in vals)
                used = True
        else:
            self.stats.param_timeouts += 1
            self.log(2, f"Failed to get param: timeout expired ({p.name})")
        self.param_log.append(ParamFetch(p.name, p.t, now if data is not None else None, used))
        self._next_param(now)

    def receive(self, data: bytes, now: float) -> None:
        """Bytes from the host at device clock ``now`` [s]."""
        with self._lock:
            self._ensure_clock(now)
            for frame in self.decoder.feed(data, now):
                self.stats.frames_in += 1
                self._handle(frame.topic, frame.data, now)

    def _handle(self, topic: int, data: bytes, now: float) -> None:
        if topic == ID_PUBLISHER:
            self.stats.topic_requests += 1
            self._announce(now)
            if not self.configured:
                self._connect(now)
            self._last_sync_time = self._last_sync_receive = now
        elif topic == ID_TIME:
            if now < self._starve_until:
                self.stats.time_replies_lost += 1
                return
            try:
                secs, nsecs = TIME.unpack(data)
            except Exception:
                return
            self.stats.time_replies += 1
            self._sync_host, self._sync_local, self._last_sync_receive = join_time(secs, nsecs), now, now
        elif topic == ID_TX_STOP:
            self.stats.tx_stops += 1
            self.configured = False
            self._param_wait = None
            self._param_queue.clear()
        elif topic == ID_PARAMETER_REQUEST:
            self._param_answer(data, now)
        elif topic == SUB_INPUT:
            try:
                msg = gen2.decode_input(data)
            except Exception:
                self.stats.bad_inputs += 1
                return
            vals = (*msg.position, *msg.effort, *msg.kp, *msg.kd, *msg.filter_axis_force)
            if not all(math.isfinite(v) for v in vals):
                self.stats.bad_inputs += 1
                return
            self.stats.inputs += 1
            self.inputs.append((now, msg))
            self.desired = msg
        elif topic == SUB_STATE:
            try:
                state, comps = gen2.decode_set_state(data)
            except Exception:
                self.stats.bad_inputs += 1
                return
            self.stats.state_calls += 1
            self.state_requests.append((now, state, comps))
            self._state_request = (state, comps)
            self._queue.append(encode_frame(PUB_STATE, gen2.encode_set_state_response(state != self.state)))
        elif topic == SUB_CONTROLLER:
            try:
                req = gen2.decode_set_controller(data)
            except Exception:
                self.stats.bad_inputs += 1
                return
            self.stats.controller_calls += 1
            self.controller_requests.append((now, *req))
            self._controller_request = req
            self._queue.append(encode_frame(PUB_CONTROLLER, gen2.encode_set_controller_response(True)))

    def _request_time(self, now: float) -> None:
        self.stats.time_requests += 1
        self._queue.append(encode_frame(ID_TIME, TIME.pack(0, 0)))
        self._last_sync_time = now

    # -------------------------------------------------------------- transmit

    def next_due(self, now: float) -> float:
        """Device clock of the next frame to send (``now`` when one is queued)."""
        with self._lock:
            if self._queue:
                return now
            if not self.configured or self.blocked:
                return now + 0.005
            return self._next_pub

    def next_output(self, now: float) -> bytes | None:
        """The next frame to put on the wire at ``now`` (protocol frames first,
        then telemetry on the 4 ms ticker while configured and not blocked)."""
        with self._lock:
            self._ensure_clock(now)
            self._protocol_timers(now)
            if self._queue:
                frame = self._queue.popleft()
            elif self.configured and not self.blocked and now >= self._next_pub:
                period = self.config.comm_period
                # a ticker interrupt never misses a tick: a host thread starved by the OS catches up (<= 100 ms)
                self._next_pub = max(self._next_pub + period, now - 25 * period)
                frame = encode_frame(PUB_OUTPUT, gen2.encode_output(self.output(now)))
                self.stats.telemetry += 1
            else:
                return None
            self.stats.frames_out += 1
            self.stats.bytes_out += len(frame)
            return frame

    def output(self, now: float) -> FootOutput:
        """The FootOutputMsg the firmware would publish now (message order)."""
        ax = self.ax
        pos = [min(max(self._pos[k], ax.lower[k]), ax.upper[k]) for k in range(5)]
        m = [MSG_INDEX[j] for j in range(5)]
        e_m = self.desired.effort_m
        return FootOutput(self.device_time(now), ax.platform_id, tuple(pos[k] for k in m),  # type: ignore[arg-type]
                          tuple(self._vel[k] for k in m), tuple(self.effort_ref[k] for k in m),  # type: ignore[arg-type]
                          tuple(self.effort[k] for k in m), tuple(e_m), self.state, self.controller)  # type: ignore[arg-type]

    def _protocol_timers(self, now: float) -> None:
        if self._param_wait is not None and now - self._param_wait.t > self.config.param_timeout:
            self._param_answer(None, now)
        if not self.configured or self.blocked:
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
            self._t0 = self._clock = now
            self._last_sync_time = self._last_sync_receive = self._next_pub = now

    def advance_to(self, now: float) -> int:
        """Run the control loop and the plant up to device clock ``now`` [s]."""
        with self._lock:
            self._ensure_clock(now)
            assert self._t0 is not None
            n = int((now - self._t0) / self.dt) - self._steps
            limit = max(1, int(self.config.max_catchup / self.dt))
            if n > limit:
                self.stats.skipped_steps += n - limit
                self._steps += n - limit
                n = limit
            for _ in range(max(0, n)):
                self._steps += 1
                self._clock = self._t0 + self._steps * self.dt
                self._protocol_timers(self._clock)
                if not self.blocked:
                    self._control(self._clock)
                else:
                    self.stats.blocked_steps += 1
                self.plant.step()  # a blocked loop leaves the last set values on the ESCONs
            self._protocol_timers(now)
            return max(0, n)

    def _set_state(self, new: int, now: float) -> None:
        if new == self.state:
            return
        old, self.state = self.state, new
        self.transitions.append((now, old, new))
        self.log(1, f"state {gen2.STATE_NAMES.get(old, old)} -> {gen2.STATE_NAMES.get(new, new)}")
        if new == HOMING:
            self.latched = [False, False, False]
            self._latched_at = None
        elif new == CENTERING:
            self._inside_since = None
        elif new == TELEOPERATION:
            self.controller = TORQUE_CTRL
            self._fetch_params(now, gen2.FLOAT_PARAMS + gen2.INT_PARAMS)
        elif new == ROBOT_STATE_CONTROL:
            self.controller = POSITION_CTRL
            self._fetch_params(now, gen2.FLOAT_PARAMS)
        elif new == EMERGENCY:
            self.controller = TORQUE_CTRL
            self.desired = FootInput(filter_axis_force=self.desired.filter_axis_force)
        elif new == STANDBY:
            self._blocked_until = now + self.config.standby_pulse
        elif new == RESET_UC:
            self.stats.resets += 1
            self._boot(now, announce=True)

    def _sense(self) -> None:
        ax, true = self.ax, self._fw_true()
        raw = [0.0] * 5
        for k in range(3):
            c = math.floor(ax.enc_sign[k] * (true[k] - self._clear[k]) / ax.scale[k] + 1e-9)
            self.counters[k] = c
            raw[k] = ax.enc_sign[k] * c * ax.scale[k] + self._offset[k]
        m = (true[4] + true[3], true[4] - true[3])  # differential: motor angles at the joint side [deg]
        e = []
        for j in range(2):
            k = 3 + j
            c = math.floor(ax.enc_sign[k] * (m[j] - self._clear_motor[j]) / ax.scale[k] + 1e-9)
            self.counters[k] = c
            e.append(ax.enc_sign[k] * c * ax.scale[k])
        raw[3] = (e[0] - e[1]) / 2 + self._offset[3]
        raw[4] = (e[0] + e[1]) / 2 + self._offset[4]
        a = self.config.speed_alpha
        for k in range(5):
            if self._sensed:
                v = (raw[k] - self._prev[k]) / self.dt
                self._vel[k] += a * (v - self._vel[k])
            self._prev[k] = raw[k]
        self._pos = raw
        self._sensed = True

    def _control(self, now: float) -> None:
        cfg, ax = self.config, self.ax
        self._sense()
        pos, vel = self._pos, self._vel
        effort = [0.0] * 5
        ref = [0.0] * 5
        sat = ax.saturation
        if self.state == HOMING:
            sat = ax.homing_saturation
            sw_q = np.asarray(self.plant.limit_switches(), dtype=bool)
            for k in range(3):
                if sw_q[ax.joint[k][0]]:
                    self.latched[k] = True
                effort[k] = cfg.homing_kv[k] * (ax.homing_speed[k] - vel[k])  # keeps pressing on the switch
            for k in (3, 4):
                effort[k] = -cfg.centering_kp[k] * pos[k] - cfg.centering_kd[k] * vel[k]  # hold roll/yaw
            if all(self.latched):
                if self._latched_at is None:
                    self._latched_at = now
                elif now - self._latched_at >= cfg.homing_hold * cfg.homing_scale:
                    true = self._fw_true()
                    self._clear = list(true)
                    self._clear_motor = (true[4] + true[3], true[4] - true[3])
                    self._offset = [*ax.offset, 0.0, 0.0]
                    self._sensed = False
                    self._set_state(CENTERING, now)
        elif self.state == CENTERING:
            sat = ax.homing_saturation
            for k in range(5):
                effort[k] = -cfg.centering_kp[k] * pos[k] - cfg.centering_kd[k] * vel[k]
            tol = cfg.centering_tolerance
            if abs(pos[0]) < tol[0] and abs(pos[1]) < tol[1] and abs(pos[2]) < tol[2]:
                if self._inside_since is None:
                    self._inside_since = now
                elif now - self._inside_since >= cfg.centering_hold * cfg.homing_scale:
                    self._set_state(TELEOPERATION, now)
            else:
                self._inside_since = None
        elif self.state in (TELEOPERATION, ROBOT_STATE_CONTROL):
            d = self.desired
            target = [d.position[MSG_INDEX.index(k)] for k in range(5)]
            pd = self._pd(target)
            if self.state == TELEOPERATION:
                if self.components[NORMAL]:
                    for k in range(5):
                        effort[k] += d.effort[MSG_INDEX.index(k)]
                if self.components[CUSTOM_IMPEDANCE] and self.controller == POSITION_CTRL:
                    for k in range(5):
                        if self.controlled_axis in (-1, k):
                            ref[k] += pd[k]
                if self.components[SOFT_LIMITS]:
                    walls = self._walls()
                    for k in range(5):
                        ref[k] += walls[k]
            elif self.controller == POSITION_CTRL:
                effort = pd
            effort = [effort[k] + ref[k] for k in range(5)]
        self.effort_ref = ref
        self._apply([min(max(effort[k], -sat[k]), sat[k]) for k in range(5)])
        self._apply_requests(now)

    def _pd(self, target: list[float]) -> list[float]:
        """PD to ``target`` (firmware order, m / deg) with the position gains
        (params, or FootInput ``ros_kp/kd`` when ``ros_defaultControl`` is 0)."""
        d, out = self.desired, []
        for k in range(5):
            if self.default_control:
                kp, kd = self.params["p_pos"][k] * _POS_SCALE[k], self.params["d_pos"][k] * _POS_SCALE[k]
            else:
                m = MSG_INDEX.index(k)
                kp, kd = d.kp[m] * _POS_SCALE[k], d.kd[m] * _POS_SCALE[k]
            f = math.pi / 180.0 if _ANG[k] else 1.0  # gains act on rad internally
            out.append(kp * (target[k] - self._pos[k]) * f - kd * self._vel[k] * f)
        return out

    def _walls(self) -> list[float]:
        lo, hi = self.params["v_wall/point_min"], self.params["v_wall/point_max"]
        out = []
        for k in range(5):
            kp, kd = self.params["v_wall/p_pos"][k] * _POS_SCALE[k], self.params["v_wall/d_pos"][k] * _POS_SCALE[k]
            f = math.pi / 180.0 if _ANG[k] else 1.0
            p = self._pos[k]
            e = lo[k] - p if p < lo[k] else hi[k] - p if p > hi[k] else 0.0
            out.append((kp * e - (kd * self._vel[k] if e else 0.0)) * f)
        return out

    def _apply_requests(self, now: float) -> None:
        """setState / setController take effect at the end of the step; the
        emergency conditions force EMERGENCY every step."""
        req, self._state_request = self._state_request, None
        if req is not None:
            state, comps = req
            before = self.components
            self.components = tuple((list(comps) + [0] * 5)[:5])
            if state in gen2.STATE_NAMES:
                self._set_state(state, now)
            if state == TELEOPERATION and not before[SOFT_LIMITS] and self.components[SOFT_LIMITS]:
                self._fetch_params(now, tuple(s for s in gen2.FLOAT_PARAMS if s.startswith("v_wall/")))
        creq, self._controller_request = self._controller_request, None
        if creq is not None and self.state in (TELEOPERATION, ROBOT_STATE_CONTROL):
            ctrl, default, axis = creq
            if default and not self.default_control:
                self._fetch_params(now, ("p_pos", "i_pos", "d_pos", "p_vel", "i_vel", "d_vel"))
            self.controller, self.default_control = ctrl, default
            self.controlled_axis = -1 if axis == -1 else MSG_INDEX[axis]
        if (self.sticky_fault or not self.configured) and self.state != EMERGENCY:
            self._set_state(EMERGENCY, now)
            self._apply([0.0] * 5)

    def _apply(self, effort: list[float]) -> None:
        """Firmware-order joint efforts -> motor currents (differential on
        roll/yaw, clipped to I_max) -> the plant's joint efforts."""
        ax = self.ax
        if self.state in (EMERGENCY, STANDBY, RESET_UC):
            effort = [0.0] * 5
        m4, m5 = (effort[4] + effort[3]) / 2.0, (effort[4] - effort[3]) / 2.0  # [fw2 §5] motor mixing
        joint_side = [effort[0], effort[1], effort[2], m4, m5]
        applied = []
        for k in range(5):
            i = joint_side[k] / (ax.k_t[k] * ax.reduction[k])
            i = min(max(i, -ax.i_max[k]), ax.i_max[k])
            self.motor_current[k] = i
            applied.append(i * ax.k_t[k] * ax.reduction[k])
        out = [applied[0], applied[1], applied[2], applied[3] - applied[4], applied[3] + applied[4]]
        self.effort = out
        tau = np.zeros(N_JOINTS)
        for k, (i, s, _) in enumerate(ax.joint):
            tau[i] = s * out[k]
        self.plant.apply_effort(tau)
