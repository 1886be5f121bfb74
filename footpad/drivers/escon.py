"""Maxon ESCON 50/5 servo controller: set-value model and an I/O-module channel.

The ESCON has no runtime bus: a host drives it through an I/O module.  The
set value is a PWM duty on DigIN1 (10 % .. 90 % mapped to the configured
-I..+I range) or an analog voltage (-10 .. +10 V over -I..+I); enable is a
digital input of the ESCON (driven by a digital output of the module);
"ready" is a digital output of the ESCON (read by a digital input); an
analog output of the ESCON (-4 .. +4 V) monitors the actual current.

Units: amperes, volts and duty fractions (0..1), inside this module only.
Joint efforts never appear here; the platform converts effort <-> current
with the spec's torque constant and transmission.

Limits: 5 A continuous, 15 A peak for < 20 s (datasheet); :class:`CurrentLimiter`
enforces a configurable continuous / peak pair with an I^2 t budget.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from footpad.errors import CommandError, DeviceError
from footpad.drivers.io.base import IOModule


def _numbers(obj: Any, prefix: str) -> None:
    """:class:`CommandError` naming the first field of dataclass ``obj`` that is not an
    int or float (a bool, a string or a TOML table in a setup file)."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CommandError(f"{prefix}{f.name} must be a number, got {v!r}")


def _finite(value: float, what: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise CommandError(f"{what} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class SetValueMap:
    """Current <-> set-value signal of one ESCON (as configured in ESCON Studio).

    ``current_range`` is I in the "-I..+I" mapping [A]; the PWM duty runs
    from ``duty_min`` (-I) to ``duty_max`` (+I), 50 % = 0 A; the analog set
    value from ``-voltage_range`` (-I) to ``+voltage_range`` (+I)."""

    current_range: float = 5.0  #: [A]
    duty_min: float = 0.10  #: duty at -I (0..1)
    duty_max: float = 0.90  #: duty at +I (0..1)
    voltage_range: float = 10.0  #: [V] at +-I

    def __post_init__(self) -> None:
        _numbers(self, "ESCON ")
        if not (math.isfinite(self.current_range) and self.current_range > 0):
            raise CommandError(f"ESCON current_range must be a finite number > 0 A, got {self.current_range}")
        if not 0.0 <= self.duty_min < self.duty_max <= 1.0:
            raise CommandError(f"ESCON duty range must satisfy 0 <= duty_min < duty_max <= 1, got {self.duty_min}..{self.duty_max}")
        if not 0 < self.voltage_range <= 10.0:
            raise CommandError(f"ESCON analog set value range must be in (0, 10] V, got {self.voltage_range}")

    def clamp(self, current: float) -> float:
        """``current`` saturated to +-current_range [A]."""
        i = _finite(current, "current")
        return max(-self.current_range, min(self.current_range, i))

    def current_to_duty(self, current: float) -> float:
        """PWM duty (0..1) for ``current`` [A]; saturates at the range ends."""
        i = self.clamp(current)
        mid = 0.5 * (self.duty_min + self.duty_max)
        return mid + 0.5 * (self.duty_max - self.duty_min) * i / self.current_range

    def duty_to_current(self, duty: float) -> float:
        """Current [A] commanded by ``duty``; duties outside duty_min..duty_max
        saturate (the ESCON treats them as the range end)."""
        d = _finite(duty, "duty")
        d = max(self.duty_min, min(self.duty_max, d))
        mid = 0.5 * (self.duty_min + self.duty_max)
        return (d - mid) / (0.5 * (self.duty_max - self.duty_min)) * self.current_range

    def current_to_voltage(self, current: float) -> float:
        """Analog set value [V] for ``current`` [A]; saturates."""
        return self.clamp(current) / self.current_range * self.voltage_range

    def voltage_to_current(self, volts: float) -> float:
        """Current [A] commanded by an analog set value [V]; saturates."""
        v = max(-self.voltage_range, min(self.voltage_range, _finite(volts, "voltage")))
        return v / self.voltage_range * self.current_range


@dataclass(frozen=True)
class MonitorMap:
    """ESCON analog output configured as "actual current averaged":
    ``-volts_range .. +volts_range`` [V] over ``-current_range .. +current_range`` [A]."""

    current_range: float = 5.0  #: [A]
    volts_range: float = 4.0  #: [V] (the ESCON's analog outputs span -4..+4 V)

    def __post_init__(self) -> None:
        _numbers(self, "ESCON monitor ")
        if not (math.isfinite(self.current_range) and self.current_range > 0):
            raise CommandError(f"ESCON monitor current_range must be a finite number > 0 A, got {self.current_range}")
        if not 0 < self.volts_range <= 4.0:
            raise CommandError(f"ESCON monitor volts_range must be in (0, 4] V, got {self.volts_range}")

    def volts_to_current(self, volts: float) -> float:
        """Monitor voltage [V] -> actual current [A]."""
        return float(volts) / self.volts_range * self.current_range

    def current_to_volts(self, current: float) -> float:
        """Actual current [A] -> monitor voltage [V], clipped to the output range."""
        v = float(current) / self.current_range * self.volts_range
        return max(-self.volts_range, min(self.volts_range, v))


@dataclass(frozen=True)
class CurrentLimits:
    """Continuous and peak current [A]; peak allowed for ``peak_duration`` [s]
    from cold (I^2 t budget).  Defaults: ESCON 50/5 datasheet."""

    continuous: float = 5.0
    peak: float = 15.0
    peak_duration: float = 20.0

    def __post_init__(self) -> None:
        _numbers(self, "current limits: ")
        if not (0 < self.continuous <= self.peak and math.isfinite(self.peak)):
            raise CommandError(f"current limits need 0 < continuous <= peak (finite), got {self.continuous} / {self.peak} A")
        if not (math.isfinite(self.peak_duration) and self.peak_duration >= 0):
            raise CommandError(f"peak_duration must be a finite number >= 0 s, got {self.peak_duration}")


class CurrentLimiter:
    """Saturate a current command: to ``peak`` while the I^2 t budget lasts,
    to ``continuous`` once it is spent; the budget recovers below continuous."""

    def __init__(self, limits: CurrentLimits) -> None:
        self.limits = limits
        self.capacity = (limits.peak**2 - limits.continuous**2) * limits.peak_duration  #: [A^2 s]
        self.used = 0.0  #: spent budget [A^2 s]

    @property
    def exhausted(self) -> bool:
        """True when the peak budget is spent (the limit is the continuous current)."""
        return self.capacity <= 0 or self.used >= self.capacity

    def limit(self, current: float, dt: float) -> tuple[float, bool]:
        """``(applied, limited)`` for a command held for ``dt`` seconds
        (:class:`CommandError` for a non-finite ``current`` or ``dt``; a
        negative ``dt`` counts as 0)."""
        current = _finite(current, "current")
        dt = _finite(dt, "dt")
        lim = self.limits.continuous if self.exhausted else self.limits.peak
        applied = max(-lim, min(lim, current))
        self.used = max(0.0, self.used + (applied**2 - self.limits.continuous**2) * max(dt, 0.0))
        return applied, applied != current


class AmplifierFault(str, enum.Enum):
    """Why an ESCON disabled itself (it clears ready); NONE when healthy."""

    NONE = "none"
    OVER_CURRENT = "over_current"
    POWER_STAGE = "power_stage_protection"
    OVER_VOLTAGE = "over_voltage"
    UNDER_VOLTAGE = "under_voltage"
    THERMAL = "thermal_overload"
    HALL_SENSOR = "hall_sensor_error"
    ENCODER = "encoder_error"
    NOT_READY = "not_ready"  #: ready is low for a reason the host cannot see


@dataclass(frozen=True)
class EsconChannelConfig:
    """How one ESCON is wired to the I/O module.

    ``set_value`` selects the analog set value (``"analog"``, -10..10 V) or a
    PWM output (``"pwm"``, 10..90 %).  Channels ``-1`` are not wired (no
    ready input: ready is assumed; no monitor: current read back as NaN)."""

    set_value_channel: int
    enable_channel: int
    ready_channel: int = -1
    monitor_channel: int = -1
    set_value: str = "analog"
    enable_active_high: bool = True
    ready_active_high: bool = True
    mapping: SetValueMap = SetValueMap()
    monitor: MonitorMap = MonitorMap()
    limits: CurrentLimits = CurrentLimits()

    def __post_init__(self) -> None:
        if self.set_value not in ("analog", "pwm"):
            raise CommandError(f"ESCON set_value must be 'analog' or 'pwm', got {self.set_value!r}")
        if self.set_value_channel < 0 or self.enable_channel < 0:
            raise CommandError("an ESCON channel needs a set-value and an enable channel (>= 0)")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], **channels: int) -> "EsconChannelConfig":
        """From a TOML table (``current_range``, ``duty_min``, ``duty_max``,
        ``voltage_range``, ``monitor_current_range``, ``monitor_volts_range``,
        ``continuous``, ``peak``, ``peak_duration``, ``set_value``,
        ``enable_active_high``, ``ready_active_high``); channel numbers as keywords."""
        data = dict(data)
        m = {f.name: data.pop(f.name) for f in fields(SetValueMap) if f.name in data}
        mon = {}
        if "monitor_current_range" in data:
            mon["current_range"] = data.pop("monitor_current_range")
        elif "current_range" in m:
            mon["current_range"] = m["current_range"]
        if "monitor_volts_range" in data:
            mon["volts_range"] = data.pop("monitor_volts_range")
        lim = {f.name: data.pop(f.name) for f in fields(CurrentLimits) if f.name in data}
        known = {"set_value", "enable_active_high", "ready_active_high"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise CommandError(f"ESCON config: unknown key(s) {', '.join(unknown)}")
        return cls(mapping=SetValueMap(**m), monitor=MonitorMap(**mon), limits=CurrentLimits(**lim), **data, **channels)


@dataclass(frozen=True)
class EsconStatus:
    """One reading of an ESCON channel."""

    enabled: bool  #: what the host commands on the enable line
    ready: bool  #: the ESCON's ready output
    current_command: float  #: last applied set value [A]
    current_measured: float  #: from the monitor output [A] (NaN without monitor)
    fault: AmplifierFault  #: NONE, or NOT_READY when enabled but not ready

    @property
    def ok(self) -> bool:
        """True when the channel reports no fault."""
        return self.fault is AmplifierFault.NONE


class EsconChannel:
    """One ESCON 50/5 driven through an :class:`IOModule`.

    ``set_current(i, dt)`` limits and maps the command and writes the set
    value; ``enable()`` / ``disable()`` drive the enable line (disable writes
    a zero set value first).  ``status()`` reads ready and the current
    monitor.  For cyclic use with many channels, :meth:`set_value_output`
    and :meth:`decode_inputs` let the caller batch the I/O requests."""

    def __init__(self, io: IOModule, config: EsconChannelConfig) -> None:
        self.io = io
        self.config = config
        self.limiter = CurrentLimiter(config.limits)
        self._enabled = False
        self._command = 0.0

    @property
    def enabled(self) -> bool:
        """True when the host drives the enable line active."""
        return self._enabled

    @property
    def current_command(self) -> float:
        """Last applied current [A] (after limits; 0 when disabled)."""
        return self._command

    # -- batching helpers ----------------------------------------------------

    def limit(self, current: float, dt: float = 0.0) -> float:
        """The current that will be applied for ``current`` [A] held ``dt`` s:
        set-value range, limits (I^2 t), 0 when disabled.  The I^2 t budget
        is charged with the current actually applied (after the set-value
        range), not with the request."""
        i = _finite(current, "current")
        if not self._enabled:
            i = 0.0
        i, _ = self.limiter.limit(self.config.mapping.clamp(i), dt)
        return i

    def set_value_output(self, current: float) -> tuple[str, int, float]:
        """``(kind, channel, value)`` to write for an already limited current:
        kind ``"analog"`` (V) or ``"pwm"`` (duty)."""
        m = self.config.mapping
        if self.config.set_value == "pwm":
            return "pwm", self.config.set_value_channel, m.current_to_duty(current)
        return "analog", self.config.set_value_channel, m.current_to_voltage(current)

    def enable_level(self, enabled: bool) -> bool:
        """The enable line's electrical level for ``enabled``."""
        return enabled if self.config.enable_active_high else not enabled

    def decode_inputs(self, ready_level: bool | None, monitor_volts: float | None) -> EsconStatus:
        """Status from the raw input values (None = channel not wired)."""
        ready = True if ready_level is None else (ready_level if self.config.ready_active_high else not ready_level)
        measured = math.nan if monitor_volts is None else self.config.monitor.volts_to_current(monitor_volts)
        fault = AmplifierFault.NOT_READY if (self._enabled and not ready) else AmplifierFault.NONE
        return EsconStatus(self._enabled, ready, self._command, measured, fault)

    def _commit(self, current: float) -> None:
        self._command = current

    # -- direct calls --------------------------------------------------------

    def set_current(self, current: float, dt: float = 0.0) -> float:
        """Command ``current`` [A] (held for ``dt`` s, for the I^2 t budget);
        returns the applied current.  Disabled channels apply 0."""
        applied = self.limit(current, dt)
        kind, ch, value = self.set_value_output(applied)
        if kind == "pwm":
            self.io.write_pwm({ch: value})
        else:
            self.io.write_analog({ch: value})
        self._commit(applied)
        return applied

    def enable(self) -> None:
        """Zero set value, then raise enable."""
        self._enabled = False
        self.set_current(0.0)
        self.io.write_digital({self.config.enable_channel: self.enable_level(True)})
        self._enabled = True

    def disable(self) -> None:
        """Zero set value, then drop enable (never raises for the set value if
        the link is gone: enable is still attempted)."""
        self._enabled = False
        try:
            self.set_current(0.0)
        finally:
            self.io.write_digital({self.config.enable_channel: self.enable_level(False)})

    def status(self) -> EsconStatus:
        """Read ready and the current monitor."""
        c = self.config
        self.io.refresh()
        ready = self.io.read_digital([c.ready_channel])[0] if c.ready_channel >= 0 else None
        mon = self.io.read_analog([c.monitor_channel])[0] if c.monitor_channel >= 0 else None
        return self.decode_inputs(ready, mon)

    def require_ready(self) -> None:
        """Raise :class:`DeviceError` when the ESCON is not ready."""
        s = self.status()
        if not s.ready:
            raise DeviceError(
                f"ESCON on set-value channel {self.config.set_value_channel} is not ready "
                "(fault LED? supply? enable wiring?); clear the fault on the amplifier"
            )


class EsconGroup:
    """Several ESCON channels on one I/O module, driven with one request per
    signal kind (all set values in one write, all enables in one write,
    ready and monitor inputs in one read each): the cyclic path of the
    direct platform.  Keys are caller-chosen ids (the platform uses joint
    indices)."""

    def __init__(self, io: IOModule, channels: Mapping[int, EsconChannel]) -> None:
        self.io = io
        self.channels = dict(channels)
        for ch in self.channels.values():
            if ch.io is not io:
                raise CommandError("every channel of an EsconGroup must use the group's I/O module")

    def _write_set_values(self, currents: Mapping[int, float]) -> None:
        analog: dict[int, float] = {}
        pwm: dict[int, float] = {}
        for key, current in currents.items():
            kind, chan, value = self.channels[key].set_value_output(current)
            (pwm if kind == "pwm" else analog)[chan] = value
        if analog:
            self.io.write_analog(analog)
        if pwm:
            self.io.write_pwm(pwm)
        for key, current in currents.items():
            self.channels[key]._commit(current)

    def _write_enables(self, enabled: bool) -> None:
        self.io.write_digital({c.config.enable_channel: c.enable_level(enabled) for c in self.channels.values()})

    @property
    def enabled(self) -> bool:
        """True when every channel is enabled."""
        return all(c.enabled for c in self.channels.values())

    def enable(self) -> None:
        """Zero set values, then raise every enable line."""
        for c in self.channels.values():
            c._enabled = False
        self._write_set_values({k: 0.0 for k in self.channels})
        self._write_enables(True)
        for c in self.channels.values():
            c._enabled = True

    def disable(self) -> None:
        """Zero set values, then drop every enable line (enables are dropped
        even when the set-value write fails)."""
        for c in self.channels.values():
            c._enabled = False
        try:
            self._write_set_values({k: 0.0 for k in self.channels})
        finally:
            self._write_enables(False)

    def set_currents(self, currents: Mapping[int, float], dt: float = 0.0) -> dict[int, float]:
        """Limit and write ``{key: current [A]}``; returns the applied currents."""
        applied = {k: self.channels[k].limit(i, dt) for k, i in currents.items()}
        self._write_set_values(applied)
        return applied

    def input_channels(self) -> tuple[list[int], list[int]]:
        """(digital ready channels, analog monitor channels) that are wired."""
        ready = [c.config.ready_channel for c in self.channels.values() if c.config.ready_channel >= 0]
        mon = [c.config.monitor_channel for c in self.channels.values() if c.config.monitor_channel >= 0]
        return ready, mon

    def decode(self, digital: Mapping[int, bool], analog: Mapping[int, float]) -> dict[int, EsconStatus]:
        """Statuses from input values already read (``{channel: value}``)."""
        out = {}
        for key, c in self.channels.items():
            cfg = c.config
            out[key] = c.decode_inputs(digital.get(cfg.ready_channel) if cfg.ready_channel >= 0 else None,
                                       analog.get(cfg.monitor_channel) if cfg.monitor_channel >= 0 else None)
        return out

    def status(self) -> dict[int, EsconStatus]:
        """Read ready and monitor inputs (:meth:`IOModule.read_inputs`: one
        request per kind, or one in all) and decode."""
        self.io.refresh()
        ready, mon = self.input_channels()
        dvals, avals = self.io.read_inputs(ready, mon)
        return self.decode(dict(zip(ready, dvals)), dict(zip(mon, avals)))
