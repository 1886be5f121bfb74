"""Supervisor settings: :class:`SafetyConfig` and how a setup names one.

A :class:`SafetyConfig` is fixed when a platform is opened
(``footpad.open(url, safety=...)``): no call changes limits of an open
platform.  Per-joint tuples are in ``d1, d2, theta, phi, psi`` order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from footpad.errors import SpecError
from footpad.model.spec import JOINT_NAMES, N_JOINTS

Vec5 = tuple[float, float, float, float, float]

_DEG = math.pi / 180.0

#: the per-joint fields of :class:`SafetyConfig`, and whether ``None`` ("from the spec") is allowed
_PER_JOINT: dict[str, bool] = {
    "continuous": True, "peak": True, "wall_margin": False, "wall_stiffness": False, "wall_damping": False,
    "velocity_threshold": True, "brake_damping": False, "brake_release_speed": False,
}


def _is_number(v: Any) -> bool:
    """An int or float (a bool is not a number here: ``true`` in a TOML file is a mistake)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclass(frozen=True)
class SafetyConfig:
    """Supervisor settings.  ``None`` means "take it from the spec" (see each
    field).  Per-joint tuples are in ``d1, d2, theta, phi, psi`` order, N or
    Nm for efforts, m or rad for distances.  Periods in s; ``None`` disables
    that check.  Walls and brakes act on actuated joints only: the roll and
    yaw entries matter on platforms that drive them (the second generation)
    and are ignored on the paper's, where phi and psi are passive.
    TOML-friendly: :meth:`to_dict` / :meth:`from_dict`."""

    continuous: Vec5 | None = None  #: continuous effort limit; default ``spec.ratings.nominal``
    peak: Vec5 | None = None  #: absolute effort limit; default ``spec.ratings.peak``
    peak_duration: float | None = None  #: how long peak may be held from cold [s]; default ``spec.ratings.peak_duration``
    thermal_taper: float = 0.1  #: fraction of the thermal budget over which the limit tapers to continuous
    walls: bool = True  #: render virtual walls inside the hard stops
    wall_margin: Vec5 = (0.015, 0.015, 5.0 * _DEG, 5.0 * _DEG, 5.0 * _DEG)  #: wall distance inside each hard stop [m, rad]
    wall_stiffness: Vec5 = (2000.0, 2000.0, 10.0, 10.0, 10.0)  #: wall spring [N/m, Nm/rad]
    wall_damping: Vec5 = (40.0, 40.0, 0.2, 0.2, 0.2)  #: wall damper, acts only outward-moving [N s/m, Nm s/rad]
    velocity_threshold: Vec5 | None = None  #: speed that latches a VELOCITY fault; default 3 x spec.joints.velocity_limit
    brake_damping: Vec5 = (20.0, 20.0, 0.1, 0.1, 0.1)  #: brake after a velocity fault [N s/m, Nm s/rad]; 0 = off
    brake_release_speed: Vec5 = (0.002, 0.002, 0.01, 0.01, 0.01)  #: below this speed the brake lets go [m/s, rad/s]
    #: no command for this long in an effort mode -> WATCHDOG fault [s]; 0.15 s is over 3x the p99.9 gap
    #: of a 1 kHz commanding loop measured on a loaded 2-core machine (docs/reliability.md)
    watchdog_period: float | None = 0.15
    stale_period: float | None = 0.1  #: no new telemetry sample for this long -> STALE_TELEMETRY fault [s]
    ramp_time: float = 0.5  #: effort ramps 0 -> 1 over this time after (re-)entering an effort mode [s]
    homing_effort_factor: float = 1.5  #: effort bound while HOMING = factor x spec.homing.seek_effort

    def __post_init__(self) -> None:
        for name, optional in _PER_JOINT.items():
            value = getattr(self, name)
            if value is None and optional:
                continue
            if hasattr(value, "tolist"):  # a numpy array
                value = value.tolist()
            if not isinstance(value, (list, tuple)):
                raise SpecError(f"safety.{name}: expected {N_JOINTS} values (d1, d2, theta, phi, psi), got {value!r}")
            if len(value) != N_JOINTS:
                raise SpecError(f"safety.{name}: expected {N_JOINTS} values (d1, d2, theta, phi, psi), got {len(value)}")
            for i, v in enumerate(value):
                if not (_is_number(v) and math.isfinite(v) and v >= 0):
                    raise SpecError(f"safety.{name}[{i}] ({JOINT_NAMES[i]}): must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if not isinstance(self.walls, bool):
            raise SpecError(f"safety.walls: must be true or false, got {self.walls!r}")
        for name in ("peak_duration", "watchdog_period", "stale_period"):
            v = getattr(self, name)
            if v is not None and not (_is_number(v) and math.isfinite(v) and v > 0):
                raise SpecError(f"safety.{name}: must be a positive number of seconds or None, got {v!r}")
        if not (_is_number(self.thermal_taper) and 0.0 < self.thermal_taper <= 1.0):
            raise SpecError(f"safety.thermal_taper: must be within (0, 1], got {self.thermal_taper!r}")
        if not (_is_number(self.ramp_time) and math.isfinite(self.ramp_time) and self.ramp_time >= 0):
            raise SpecError(f"safety.ramp_time: must be >= 0 s, got {self.ramp_time!r}")
        if not (_is_number(self.homing_effort_factor) and math.isfinite(self.homing_effort_factor)
                and self.homing_effort_factor > 0):
            raise SpecError(f"safety.homing_effort_factor: must be > 0, got {self.homing_effort_factor!r}")

    def replace(self, **changes: Any) -> "SafetyConfig":
        """A copy with fields replaced (validated again)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for TOML (``None`` fields are left out: they mean "from the spec")."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SafetyConfig":
        """Build from a dict (e.g. a TOML ``[safety]`` table); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SpecError(f"safety: unknown key(s) {', '.join(unknown)}; accepted: {', '.join(sorted(known))}")
        return cls(**dict(data))

    @classmethod
    def from_toml(cls, text: str) -> "SafetyConfig":
        """Parse TOML text: either top-level keys or a ``[safety]`` table."""
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"safety config is not valid TOML: {exc}") from exc
        return cls.from_dict(data.get("safety", data))

    def to_toml(self) -> str:
        """TOML text with a ``[safety]`` table (:meth:`from_toml` reads it back)."""
        import tomli_w

        return tomli_w.dumps({"safety": self.to_dict()})



def resolve_config(config: SafetyConfig | Mapping[str, Any] | str | None) -> SafetyConfig:
    """Accept a :class:`SafetyConfig`, a dict, a TOML file path or None (defaults)."""
    if config is None:
        return SafetyConfig()
    if isinstance(config, SafetyConfig):
        return config
    if isinstance(config, Mapping):
        return SafetyConfig.from_dict(config)
    if isinstance(config, str):
        from pathlib import Path

        try:
            text = Path(config).read_text(encoding="utf-8")
        except OSError as exc:
            raise SpecError(f"cannot read safety config {config}: {exc.strerror}") from exc
        return SafetyConfig.from_toml(text)
    raise SpecError(f"safety config: expected SafetyConfig, dict, TOML path or None, got {type(config).__name__}")


__all__ = ["SafetyConfig", "Vec5", "resolve_config"]
