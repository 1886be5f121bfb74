"""The safety supervisor as a pure state machine (no I/O, no threads, time is an input).

:class:`Supervisor` decides, for every control cycle, which joint effort may
reach the actuators given the user's request and the latest
:class:`~footpad.state.PlatformState`::

    sup = Supervisor(spec, SafetyConfig())
    d = sup.update(t, state, requested)     # a new command at time t [s]
    d = sup.tick(t, state)                  # a cycle without a new command
    d.effort, d.limits, d.faults            # applied effort, what shaped it, latched faults

Rules, in order (units SI, joint order ``d1, d2, theta, phi, psi``):

1. Latched faults (watchdog, velocity, stale telemetry, e-stop, any latched
   fault the device reported) stop user effort until :meth:`Supervisor.clear_faults`.
   The velocity threshold watches homed joints (before its encoder is
   referenced a joint's reading may jump at the switch latch, and homing
   effort is bounded anyway).
   A velocity fault applies a *brake*: viscous damping ``-b dq`` (bounded by
   the continuous rating) while the joint still moves, like a haptic SDK's
   brake mode; an e-stop applies exactly zero.
2. Outside ``ENABLED`` / ``HOMING`` / ``CENTERING`` the effort is zero; before
   every actuated joint is homed only ``HOMING`` may apply effort, bounded by
   ``homing_effort_factor x spec.homing.seek_effort``.
3. Virtual walls (homed only, not while homing): within ``wall_margin`` of a
   hard stop a spring-damper pushes inward (never outward) and the outward
   part of the request fades to zero at the hard stop.
4. Effort limits: ``|tau| <= peak``; an I^2 t thermal budget
   ``B = (peak^2 - continuous^2) x peak_duration`` is charged by
   ``(tau^2 - continuous^2) dt`` (never below 0); over the last
   ``thermal_taper`` of the budget the limit tapers smoothly down to the
   continuous rating, so the budget is never exceeded for cycles shorter
   than ``thermal_taper x peak_duration``.
5. After (re-)entering an effort mode the effort ramps in ``0 -> 1`` over
   ``ramp_time``: what the request adds ramps from the session's first
   command (a first command that comes seconds after ``enable()`` still
   starts from zero), the walls' own push from the entry (a wall pushing
   before that command goes on without a step): re-enabling never produces
   a jump.

The supervisor assumes what it decides is applied until the next decision
(sample and hold) and charges the thermal budget accordingly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import SpecError
from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec
from footpad.safety.config import SafetyConfig, Vec5
from footpad.state import Fault, FaultCode, Mode, PlatformState

EFFORT_MODES = frozenset((Mode.ENABLED, Mode.HOMING, Mode.CENTERING))
_ZEROS = [0.0] * N_JOINTS  # a zero request (read only)


@dataclass(frozen=True)
class Limits:
    """A :class:`SafetyConfig` resolved against a spec: plain per-joint numbers."""

    actuated: tuple[int, ...]
    continuous: Vec5
    peak: Vec5
    budget: Vec5  #: thermal budget per joint [N^2 s or Nm^2 s]
    lower: Vec5  #: hard stops
    upper: Vec5
    wall_margin: Vec5
    wall_stiffness: Vec5
    wall_damping: Vec5
    walls: bool
    velocity_threshold: Vec5
    brake_damping: Vec5
    brake_release_speed: Vec5
    homing_effort: Vec5
    thermal_taper: float
    watchdog_period: float | None
    stale_period: float | None
    ramp_time: float

    @classmethod
    def resolve(cls, spec: PlatformSpec, config: SafetyConfig) -> "Limits":
        """``config`` with its ``None`` fields filled from ``spec``; :class:`SpecError`
        for a peak below the continuous limit, a wall margin leaving no range or
        a non-positive velocity threshold on an actuated joint."""
        r = spec.ratings
        cont = config.continuous if config.continuous is not None else r.nominal
        peak = config.peak if config.peak is not None else r.peak
        dur = config.peak_duration if config.peak_duration is not None else r.peak_duration
        act = tuple(i for i in range(N_JOINTS) if spec.joints.actuated[i])
        for i in act:
            if peak[i] < cont[i]:
                raise SpecError(f"safety.peak[{i}] ({JOINT_NAMES[i]}): {peak[i]} is below the continuous limit {cont[i]}")
            if config.walls and 2 * config.wall_margin[i] >= spec.joints.upper[i] - spec.joints.lower[i]:
                raise SpecError(f"safety.wall_margin[{i}] ({JOINT_NAMES[i]}): {config.wall_margin[i]} leaves no free range")
        vthr = config.velocity_threshold
        if vthr is None:
            vthr = tuple(3.0 * v for v in spec.joints.velocity_limit)  # type: ignore[assignment]
        for i in act:
            if not vthr[i] > 0:  # type: ignore[index]
                raise SpecError(f"safety.velocity_threshold[{i}] ({JOINT_NAMES[i]}): must be > 0 for an actuated joint")
        budget = tuple((peak[i] ** 2 - cont[i] ** 2) * dur for i in range(N_JOINTS))
        homing = tuple(config.homing_effort_factor * e for e in spec.homing.seek_effort)
        return cls(
            actuated=act, continuous=tuple(cont), peak=tuple(peak), budget=budget,  # type: ignore[arg-type]
            lower=spec.joints.lower, upper=spec.joints.upper, wall_margin=config.wall_margin,
            wall_stiffness=config.wall_stiffness, wall_damping=config.wall_damping, walls=config.walls,
            velocity_threshold=tuple(vthr), brake_damping=config.brake_damping,  # type: ignore[arg-type]
            brake_release_speed=config.brake_release_speed, homing_effort=homing,  # type: ignore[arg-type]
            thermal_taper=config.thermal_taper, watchdog_period=config.watchdog_period,
            stale_period=config.stale_period, ramp_time=config.ramp_time,
        )


class Decision(NamedTuple):
    """What the supervisor decided for one cycle.

    ``effort`` (5,) is what may be applied [N, Nm]; ``requested`` (5,) the
    held request; ``limits`` names every limit that shaped ``effort``
    (``"peak:d2"``, ``"thermal:d2"``, ``"wall:d1"``, ``"homing:theta"``,
    ``"ramp"``, ``"brake"``, ``"fault"``, ``"disabled"``, ``"not_homed"``);
    ``faults`` the supervisor's latched faults, ``new_faults`` those latched
    by this very decision."""

    t: float
    effort: NDArray[np.float64]
    requested: NDArray[np.float64]
    limits: tuple[str, ...] = ()
    faults: tuple[Fault, ...] = ()
    new_faults: tuple[Fault, ...] = ()
    braking: bool = False
    ramp: float = 1.0

    @property
    def blocked(self) -> bool:
        """True when requested effort cannot pass (fault, disabled, not homed)."""
        return any(x in self.limits for x in ("fault", "disabled", "not_homed"))


def _all_homed(homed: list[bool], idx: tuple[int, ...]) -> bool:
    """True when every joint of ``idx`` is homed."""
    for i in idx:
        if not homed[i]:
            return False
    return True


_BRAKE_CODES = frozenset((FaultCode.VELOCITY,))
_NO_BRAKE_CODES = frozenset((FaultCode.ESTOP,))


class Supervisor:
    """Pure safety state machine for one platform (see the module docstring).

    Not thread-safe: its owner (the :class:`~footpad.platform.Platform`)
    serialises calls under its lock."""

    def __init__(self, spec: PlatformSpec, config: SafetyConfig | None = None) -> None:
        self.spec = spec
        self.config = config if config is not None else SafetyConfig()
        self.limits = Limits.resolve(spec, self.config)
        L = self.limits
        self._act = L.actuated
        self._cont = list(L.continuous)
        self._cont2 = [c * c for c in L.continuous]
        self._peak = list(L.peak)
        self._peak2 = [p * p for p in L.peak]
        self._budget = list(L.budget)
        self._taper_b = [L.thermal_taper * b for b in L.budget]
        self._wall_lo = [lo + m for lo, m in zip(L.lower, L.wall_margin)]
        self._wall_hi = [hi - m for hi, m in zip(L.upper, L.wall_margin)]
        self._walls_on = [L.walls and L.wall_margin[i] > 0 and i in L.actuated for i in range(N_JOINTS)]
        self._energy = [0.0] * N_JOINTS
        self._applied = [0.0] * N_JOINTS
        self._req = [0.0] * N_JOINTS
        self._t_last: float | None = None
        self._t_wd = 0.0  # watchdog reference: last command or entry into an effort mode
        self._t_seq = 0.0  # last time a new telemetry sample was seen
        self._seq: int | None = None
        self._t_enter = 0.0  # entry into the effort mode: the walls' ramp starts here
        self._t_cmd = 0.0  # the session's first command: the request's ramp starts here
        self._was_effort_mode = False
        self._armed = False
        self._latched: list[Fault] = []
        self._last: Decision | None = None

    # ----------------------------------------------------------- observers

    @property
    def faults(self) -> tuple[Fault, ...]:
        """Latched faults, oldest first."""
        return tuple(self._latched)

    @property
    def last(self) -> Decision | None:
        """The most recent decision."""
        return self._last

    @property
    def thermal(self) -> NDArray[np.float64]:
        """Fraction of the thermal budget used per joint (0 cold .. 1 exhausted)."""
        return np.array([e / b if b > 0 else 0.0 for e, b in zip(self._energy, self._budget)])

    def effort_bound(self) -> NDArray[np.float64]:
        """The effort magnitude the thermal budget allows right now, per joint."""
        return np.array([self._thermal_limit(i) for i in range(N_JOINTS)])

    def free_range(self) -> tuple[Vec5, Vec5]:
        """The joint range inside the virtual walls, ``(lower, upper)`` [m, rad]
        (the hard stops where walls are off)."""
        L = self.limits
        lo = tuple(self._wall_lo[i] if self._walls_on[i] else L.lower[i] for i in range(N_JOINTS))
        hi = tuple(self._wall_hi[i] if self._walls_on[i] else L.upper[i] for i in range(N_JOINTS))
        return lo, hi  # type: ignore[return-value]

    # ------------------------------------------------------------- control

    def estop(self, t: float, reason: str = "software e-stop") -> Fault:
        """Latch an e-stop (exactly zero effort until :meth:`clear_faults`)."""
        return self.latch(FaultCode.ESTOP, reason, t)

    def latch(self, code: FaultCode, cause: str, t: float, axis: int | None = None) -> Fault:
        """Latch a fault (link loss, a device-reported fault, an e-stop); the
        same code on the same axis latches once."""
        for f in self._latched:
            if f.code == code and f.axis == axis:
                return f
        fault = Fault(code=code, cause=cause, t=float(t), axis=axis, latched=True)
        self._latched.append(fault)
        return fault

    def clear_faults(self, t: float) -> None:
        """Clear every latch.  The next entry into an effort mode ramps again
        and re-arms the watchdog; a cause still present trips again."""
        self._latched.clear()
        self._req = [0.0] * N_JOINTS
        self._was_effort_mode = False
        self._t_wd = self._t_seq = float(t)

    def update(self, t: float, state: PlatformState, requested: ArrayLike) -> Decision:
        """A new command ``requested`` (5,) [N, Nm] at time ``t`` [s] given
        ``state``; ``requested`` must already be validated (finite, (5,))."""
        req = [float(x) for x in np.asarray(requested, dtype=float).reshape(N_JOINTS)]
        return self.decide(float(t), state.mode, state.seq, state.q.tolist(), state.dq.tolist(),
                           [bool(h) for h in state.homed], state.faults, req)

    def tick(self, t: float, state: PlatformState) -> Decision:
        """A cycle without a new command: the held request is re-evaluated
        against ``state`` (walls, thermal budget, watchdog, stale telemetry, velocity)."""
        return self.decide(float(t), state.mode, state.seq, state.q.tolist(), state.dq.tolist(),
                           [bool(h) for h in state.homed], state.faults, None)

    def decide(self, t: float, mode: Mode, seq: int, q: list[float], dq: list[float], homed: list[bool],
               reported: tuple[Fault, ...], req: list[float] | None) -> Decision:
        """One decision from plain inputs: time ``t`` [s], lifecycle ``mode``,
        sample counter ``seq``, joint positions ``q`` and velocities ``dq``
        [SI], ``homed`` flags, faults the platform reports (latched ones are
        mirrored) and a new request ``req`` (None: hold the last one)."""
        t, effort_mode = self._begin(t, mode, seq, req is None)
        n_before = len(self._latched)
        for f in reported:
            if f.latched and not any(g.code == f.code and g.axis == f.axis for g in self._latched):
                self._latched.append(f)
        if effort_mode:
            self._check_latching(t, q, dq, homed)
        if req is not None:
            # after the watchdog check: a command arriving later than one period
            # after the previous one trips it too (no cycle saw the gap otherwise)
            if effort_mode and not self._armed:
                self._t_cmd = t  # the session's first command: the request's ramp starts here
            self._req = req
            self._t_wd = t
            self._armed = effort_mode
        new = tuple(self._latched[n_before:])
        limits: list[str] = []
        braking = False
        ramp = 1.0
        if self._latched or mode is Mode.FAULTED:
            limits.append("fault")
            if any(f.code is FaultCode.VELOCITY for f in self._latched):
                limits.append("velocity")
            out, braking = self._brake(dq)
            if braking:
                limits.append("brake")
        elif not effort_mode:
            out = [0.0] * N_JOINTS
            if any(self._req[i] != 0.0 for i in self._act):
                limits.append("disabled")
        elif mode is not Mode.HOMING and not _all_homed(homed, self._act):
            out = [0.0] * N_JOINTS
            limits.append("not_homed")
        else:
            out = self._shape(mode is Mode.HOMING, q, dq, limits, self._req)
            ramp = self._ramp(t, out, mode is Mode.HOMING, q, dq, limits)
        self._applied = out
        decision = Decision(t, np.array(out), np.array(self._req), tuple(limits), tuple(self._latched), new, braking, ramp)
        self._last = decision
        return decision

    def check(self, t: float, mode: Mode, seq: int, q: list[float], dq: list[float],
              homed: list[bool]) -> tuple[Fault, ...]:
        """The per-sample half of a decision, without shaping effort: the
        clock, the thermal charge, the session and the latching checks
        (non-finite state, watchdog, stale telemetry, velocity) on the sample
        ``(t, seq, q, dq, homed)``.  Returns the faults it latched.  A
        :meth:`decide` at the same ``t`` afterwards repeats the checks (they
        are idempotent) and shapes the effort.  The platform uses it to report
        a sample's faults before the decision on it is due."""
        t, effort_mode = self._begin(t, mode, seq, True)
        n_before = len(self._latched)
        if effort_mode:
            self._check_latching(t, q, dq, homed)
        return tuple(self._latched[n_before:])

    # ------------------------------------------------------------ internals

    def _begin(self, t: float, mode: Mode, seq: int, holding: bool) -> tuple[float, bool]:
        """The start of every decision or check: advance the clock, charge the
        thermal budget, track the session.  Returns ``(t, effort_mode)``."""
        t, dt = self._advance_time(t)
        self._charge_thermal(dt)
        effort_mode = mode in EFFORT_MODES
        self._track_session(t, effort_mode, seq, holding)
        return t, effort_mode

    def _advance_time(self, t: float) -> tuple[float, float]:
        """``(t, dt)``: a clock that went backwards counts as no time elapsed."""
        if self._t_last is None:
            self._t_wd = self._t_seq = t
            self._t_last = t
            return t, 0.0
        dt = t - self._t_last
        if dt < 0.0:
            return self._t_last, 0.0
        self._t_last = t
        return t, dt

    def _charge_thermal(self, dt: float) -> None:
        """Charge the I^2 t budget with what was applied over ``dt`` (sample and hold)."""
        if dt <= 0.0:
            return
        en, ap, c2 = self._energy, self._applied, self._cont2
        for i in self._act:
            e = en[i] + (ap[i] * ap[i] - c2[i]) * dt
            en[i] = e if e > 0.0 else 0.0

    def _track_session(self, t: float, effort_mode: bool, seq: int, holding: bool) -> None:
        """Entering an effort mode restarts the ramp and the watchdog; a new
        sample counter value restarts the stale-telemetry timer."""
        if effort_mode and not self._was_effort_mode:
            if holding:  # nothing is held across a disable / fault: start from zero
                self._req = [0.0] * N_JOINTS
            self._armed = False  # the watchdog arms with the first command of this session
            self._t_enter = self._t_wd = self._t_seq = t
            self._seq = seq
        self._was_effort_mode = effort_mode
        if seq != self._seq:
            self._seq = seq
            self._t_seq = t

    def _check_latching(self, t: float, q: list[float], dq: list[float], homed: list[bool]) -> None:
        """The checks that latch: non-finite state, watchdog, stale telemetry, velocity."""
        L = self.limits
        isfinite = math.isfinite
        finite = True
        for i in self._act:
            if not (isfinite(q[i]) and isfinite(dq[i])):
                finite = False
        if not finite:
            self.latch(FaultCode.SENSOR, "joint state contains NaN or inf", t)
        wd = L.watchdog_period
        if wd is not None and self._armed and t - self._t_wd >= wd:
            self.latch(FaultCode.WATCHDOG, f"no command for {t - self._t_wd:.3f} s (watchdog period {wd:g} s)", t)
        sp = L.stale_period
        if sp is not None and t - self._t_seq >= sp:
            self.latch(FaultCode.STALE_TELEMETRY, f"no new telemetry sample for {t - self._t_seq:.3f} s "
                       f"(limit {sp:g} s)", t)
        if finite:
            vt = L.velocity_threshold
            for i in self._act:
                if homed[i] and abs(dq[i]) > vt[i]:
                    self.latch(FaultCode.VELOCITY, f"{JOINT_NAMES[i]} speed {abs(dq[i]):.3g} above threshold "
                               f"{vt[i]:.3g}", t, axis=i)

    def _brake(self, dq: list[float]) -> tuple[list[float], bool]:
        """Effort while faulted: viscous damping ``-b dq`` bounded by the
        continuous rating after a velocity fault (not after an e-stop), else zero."""
        out = [0.0] * N_JOINTS
        codes = {f.code for f in self._latched}
        if not (codes & _BRAKE_CODES) or codes & _NO_BRAKE_CODES:
            return out, False
        L = self.limits
        braking = False
        for i in self._act:
            v = dq[i]
            if L.brake_damping[i] > 0.0 and math.isfinite(v) and abs(v) > L.brake_release_speed[i]:
                c = self._cont[i]
                out[i] = min(c, max(-c, -L.brake_damping[i] * v))
                braking = True
        return out, braking

    def _shape(self, homing: bool, q: list[float], dq: list[float], limits: list[str],
               req: list[float]) -> list[float]:
        """The request ``req`` through walls (not while homing), the homing bound and the thermal/peak limit."""
        out = [0.0] * N_JOINTS
        hb = self.limits.homing_effort
        for i in self._act:
            u = req[i]
            if not homing and self._walls_on[i]:
                u = self._wall(i, u, q[i], dq[i], limits)
            if homing and abs(u) > hb[i]:
                u = math.copysign(hb[i], u)
                limits.append("homing:" + JOINT_NAMES[i])
            lim = self._thermal_limit(i)
            if abs(u) > lim:
                u = math.copysign(lim, u)
                limits.append(("peak:" if lim >= self._peak[i] else "thermal:") + JOINT_NAMES[i])
            out[i] = u
        return out

    def _wall(self, i: int, u: float, x: float, v: float, limits: list[str]) -> float:
        """Joint ``i``'s effort ``u`` at position ``x``, velocity ``v`` with the
        virtual wall: inside the margin the request's outward part fades to
        zero at the hard stop and a spring-damper pushes inward, never outward."""
        L = self.limits
        m, k, d = L.wall_margin[i], L.wall_stiffness[i], L.wall_damping[i]
        if x > self._wall_hi[i]:
            p = x - self._wall_hi[i]
            if u > 0.0:  # the outward (positive) request fades
                u *= max(0.0, 1.0 - p / m)
            u += min(0.0, -(k * p + d * v))
        elif x < self._wall_lo[i]:
            p = self._wall_lo[i] - x
            if u < 0.0:  # the outward (negative) request fades
                u *= max(0.0, 1.0 - p / m)
            u += max(0.0, k * p - d * v)
        else:
            return u
        limits.append("wall:" + JOINT_NAMES[i])
        return u

    def _ramp(self, t: float, out: list[float], homing: bool, q: list[float], dq: list[float],
              limits: list[str]) -> float:
        """Ramp ``out`` (the shaped request, in place) in after entering an
        effort mode: ``out = W r_enter + (out - W) r_cmd`` with ``W`` the walls'
        push alone (the same shaping of a zero request), ``r_enter`` the ramp
        ``0 -> 1`` over ``ramp_time`` since the entry and ``r_cmd`` since the
        session's first command (0 before it).  ``|out|`` stays within the
        limit (``r_cmd <= r_enter <= 1``); without a wall it is the shaped
        request times ``r_cmd``.  Returns ``r_cmd``."""
        rt = self.limits.ramp_time
        if rt <= 0.0:
            return 1.0
        r_cmd = (t - self._t_cmd) / rt if self._armed else 0.0
        if r_cmd >= 1.0:
            return 1.0
        r_cmd = max(0.0, r_cmd)
        r_enter = min(1.0, max(0.0, (t - self._t_enter) / rt))
        walls = None
        for x in limits:
            if x.startswith("wall:"):
                walls = self._shape(homing, q, dq, [], _ZEROS)
                break
        for i in self._act:
            w = walls[i] if walls is not None else 0.0
            out[i] = w * r_enter + (out[i] - w) * r_cmd
        limits.append("ramp")
        return r_cmd

    def _thermal_limit(self, i: int) -> float:
        """The effort bound joint ``i``'s thermal budget allows now: the peak
        until the last ``thermal_taper`` of the budget, then tapering to the continuous rating."""
        b = self._budget[i]
        if b <= 0.0:
            return self._cont[i]
        x = (b - self._energy[i]) / self._taper_b[i]
        if x >= 1.0:
            return self._peak[i]
        x = max(0.0, x)
        return math.sqrt(self._cont2[i] + (self._peak2[i] - self._cont2[i]) * x)


__all__ = ["Decision", "EFFORT_MODES", "Limits", "SafetyConfig", "Supervisor"]
