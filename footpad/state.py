"""State, modes, faults and capabilities shared by every platform backend."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


class Mode(str, enum.Enum):
    """Lifecycle of a platform (ros2_control-like).

    ``IDLE``: link up, state readable, no effort.  ``HOMING`` / ``CENTERING``:
    a homing or centering procedure owns the platform (bounded effort).
    ``ENABLED``: effort allowed.  ``FAULTED``: a latched fault forced effort to
    zero; ``clear_faults()`` returns to ``IDLE``.  ``CLOSED``: link released."""

    IDLE = "idle"
    HOMING = "homing"
    CENTERING = "centering"
    ENABLED = "enabled"
    FAULTED = "faulted"
    CLOSED = "closed"


class FaultCode(str, enum.Enum):
    """Why effort went off (like a haptic SDK's status reasons)."""

    ESTOP = "estop"  #: software or hardware emergency stop
    WATCHDOG = "watchdog"  #: no new command within the watchdog period
    VELOCITY = "velocity"  #: joint speed above the threshold ("brake")
    STALE_TELEMETRY = "stale_telemetry"  #: no fresh state from the device in time
    LINK_LOSS = "link_loss"  #: device unplugged, socket closed
    DEVICE = "device"  #: the device or an amplifier reported a fault
    SENSOR = "sensor"  #: the F/T sensor reported a non-zero status or saturated
    HOMING = "homing"  #: homing or centering failed
    THERMAL = "thermal"  #: the thermal budget is exhausted (informational)


@dataclass(frozen=True)
class Fault:
    """One fault: what (``code``), why (``cause``), when (``t`` on the
    platform clock, s), on which joint (``axis`` index or None) and whether
    it latches until :meth:`Platform.clear_faults`."""

    code: FaultCode
    cause: str
    t: float
    axis: int | None = None
    latched: bool = True

    def __str__(self) -> str:
        where = f" (axis {self.axis})" if self.axis is not None else ""
        return f"{self.code.value}{where} at t={self.t:.3f} s: {self.cause}"


@dataclass(frozen=True)
class Capabilities:
    """What a backend can do; procedures and tools consult it."""

    host_homing: bool = False  #: homing runs on the host (switch seek + set_axis_origin)
    firmware_homing: bool = False  #: the device homes itself (request_device_state)
    wrench_sensor: bool = False  #: PlatformState.wrench is measured
    estop_input: bool = False  #: a hardware e-stop input is reported
    lockstep: bool = False  #: step() advances simulated time (deterministic)


def _nan(n: int) -> NDArray[np.float64]:
    return np.full(n, np.nan)


def _zeros(n: int) -> NDArray[np.float64]:
    return np.zeros(n)


def _false5() -> NDArray[np.bool_]:
    return np.zeros(5, dtype=bool)


@dataclass
class PlatformState:
    """One sample of a platform, SI units, joint order ``d1, d2, theta, phi, psi``.

    ``wrench`` is the measured foot interaction wrench at the pedal tip in the
    base frame Sigma_0 (Fx, Fy, Fz [N], Tx, Ty, Tz [Nm]); all NaN when the
    platform has no sensor.  ``effort`` is what the actuators actually apply
    after every limit; ``effort_requested`` is what the caller asked for."""

    t: float = 0.0  #: platform clock [s], monotonic
    seq: int = 0  #: sample counter, +1 per new sample
    q: NDArray[np.float64] = field(default_factory=lambda: _zeros(5))  #: joint positions [m, m, rad, rad, rad]
    dq: NDArray[np.float64] = field(default_factory=lambda: _zeros(5))  #: joint velocities [m/s, rad/s]
    tip: NDArray[np.float64] = field(default_factory=lambda: _zeros(3))  #: pedal-tip position in Sigma_0 [m]
    wrench: NDArray[np.float64] = field(default_factory=lambda: _nan(6))  #: foot wrench at the tip [N, Nm]
    effort: NDArray[np.float64] = field(default_factory=lambda: _zeros(5))  #: applied joint effort [N, Nm]
    effort_requested: NDArray[np.float64] = field(default_factory=lambda: _zeros(5))  #: requested joint effort
    limit_switches: NDArray[np.bool_] = field(default_factory=_false5)  #: switch closed, per joint
    homed: NDArray[np.bool_] = field(default_factory=_false5)  #: encoder referenced, per joint
    mode: Mode = Mode.IDLE
    faults: tuple[Fault, ...] = ()  #: active faults, oldest first
    limits_active: tuple[str, ...] = ()  #: limits that shaped ``effort`` (e.g. ``"saturation:d2"``, ``"wall:d1"``)
    device_state: str = ""  #: backend-specific state text (e.g. firmware state)

    @property
    def has_wrench(self) -> bool:
        """True when ``wrench`` is a measurement (all finite; NaN without a sensor)."""
        return bool(np.all(np.isfinite(self.wrench)))

    def copy(self) -> "PlatformState":
        """A deep copy (arrays are copied)."""
        return PlatformState(
            t=self.t, seq=self.seq, q=self.q.copy(), dq=self.dq.copy(), tip=self.tip.copy(),
            wrench=self.wrench.copy(), effort=self.effort.copy(),
            effort_requested=self.effort_requested.copy(), limit_switches=self.limit_switches.copy(),
            homed=self.homed.copy(), mode=self.mode, faults=self.faults, limits_active=self.limits_active,
            device_state=self.device_state,
        )


@dataclass
class DeviceReading:
    """What a backend's ``_read_device`` returns: raw sensing in SI units.

    The base :class:`~footpad.platform.Platform` adds tip, mode, faults and
    sequencing to make a :class:`PlatformState`."""

    t: float
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    wrench: NDArray[np.float64] = field(default_factory=lambda: _nan(6))
    effort: NDArray[np.float64] = field(default_factory=lambda: _zeros(5))
    limit_switches: NDArray[np.bool_] = field(default_factory=_false5)
    homed: NDArray[np.bool_] = field(default_factory=_false5)
    faults: tuple[Fault, ...] = ()  #: faults the device reports now (the base latches them)
    limits_active: tuple[str, ...] = ()
    device_state: str = ""
    fresh: bool = True  #: False when no new sample arrived since the last read
