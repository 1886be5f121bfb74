"""One TOML file describing a whole lab setup.

A *setup file* names both platforms (URL and spec), the force sensor, safety
overrides and the telefunctioning maps, so scripts and CLI commands share one
description of the bench instead of repeating URLs::

    name = "bench A"

    [left]
    url  = "stm32:/dev/footpad-left?side=left"
    spec = "left"                    # paper default for that side
    usb_serial = "066DFF545052836687043621"  # optional: the board's USB serial (`footpad udev`)

    [right]
    url  = "stm32:/dev/footpad-right?side=right"
    spec = "specs/right-bench-a.toml"   # a spec file, relative to this file

    [right.spec_overrides]           # optional: change a few spec fields
    drive = { current_limit = 5.0 }

    [sensor]                         # optional: the Net F/T box
    kind = "netft"
    host = "192.168.1.1"
    port = 49152
    side = "right"

    [safety]                         # optional: footpad.safety.SafetyConfig fields, both sides
    watchdog_period = 0.05
    [safety.right]                   # optional: per-side overrides
    ramp_time = 1.0

    [telefunctioning]                # optional: preset for both sides, per-side overrides
    preset = "paper"
    [telefunctioning.right]
    scale = [5.0, 5.0, 5.0]

    [right.firmware_params]          # optional, second-generation firmware: its RequestParam answers
    yaml = "lab-params/"             # the lab's YAML files (firmware order Y, X, PITCH, ROLL, YAW)
    wall_lower = [-0.14, -0.17, -1.3, -0.4, -0.7]   # or walls in footpad's units and joint order

    [network]                        # optional: footpad serve / ros2: URLs between two computers
    interface = "eth0"               # default "lo": loopback only
    peers = ["192.168.10.2", "127.0.0.1"]   # the other computer (unicast discovery), and this one
    domain = 0                       # ROS_DOMAIN_ID
    namespace = "/footpad"           # platforms under /footpad/left, /footpad/right

``spec`` is ``"left"`` / ``"right"`` (paper defaults), ``"gen2-left"`` /
``"gen2-right"`` (the second-generation presets), a path to a spec TOML
(relative paths are relative to the setup file) or an inline table holding a
complete spec.  ``spec_overrides`` is a partial spec merged on top (nested
tables merge key by key, arrays are replaced).  When ``spec`` is omitted the
platform uses its backend's default spec.

Load with :func:`load_setup`; every problem is a :class:`ConfigError` naming
the file, the key and what is accepted.  CLI commands take ``--config FILE``
and resolve a URL with :func:`resolve_url`; the environment variable
``FOOTPAD_CONFIG`` names a default setup file.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from footpad.errors import ConfigError, FootpadError, SpecError, URLError
from footpad.registry import parse_url
from footpad.model.spec import PlatformSpec

if TYPE_CHECKING:  # pragma: no cover
    from footpad.pair import PlatformPair
    from footpad.platform import Platform
    from footpad.teleop.mapping import Telefunctioning

__all__ = [
    "ConfigError", "ENV_VAR", "PlatformConfig", "SensorConfig", "Setup", "TelefunctioningConfig", "load_setup",
    "parse_setup", "resolve_target", "resolve_url",
]

ENV_VAR = "FOOTPAD_CONFIG"
SIDES = ("left", "right")
_TOP_KEYS = ("name", "left", "right", "sensor", "safety", "telefunctioning", "network")
_PLATFORM_KEYS = ("url", "spec", "spec_overrides", "usb_serial", "firmware_params")
_SENSOR_KEYS = ("kind", "host", "port", "side", "rate", "timeout")
_SENSOR_KINDS = ("netft",)
_TELE_KEYS = ("preset", "scale", "gain", "rotation", "platform_origin", "robot_origin")
_PRESETS = ("paper", "identity")


# ---------------------------------------------------------------------------
# dataclasses
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class PlatformConfig:
    """One platform of the setup: its ``side``, ``url`` and ``spec`` (None =
    the backend's default).  ``spec_source`` says where the spec came from.
    ``usb_serial``: the board's USB serial number (optional; ``footpad udev
    --config`` writes the stable ``/dev/footpad-<side>`` rules from it).
    ``options``: backend options from the file, handed to ``footpad.open``
    (``firmware_params``: the second-generation firmware's parameters, a
    :class:`~footpad.drivers.rosserial.gen2.FirmwareParams` built from the
    ``[<side>.firmware_params]`` table)."""

    side: str
    url: str
    spec: PlatformSpec | None = None
    spec_source: str = "backend default"
    usb_serial: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    def open(self, **options: Any) -> "Platform":
        """``footpad.open(url, spec=spec, **file options, **options)``."""
        from footpad.registry import open_platform

        return open_platform(self.url, spec=self.spec, **{**self.options, **options})


@dataclass(frozen=True)
class SensorConfig:
    """The F/T sensor box: ``kind`` (``"netft"``), ``host``, UDP ``port``
    (RDT, default 49152), the ``side`` whose pedal carries it, the stream
    ``rate`` [Hz] and a receive ``timeout`` [s]."""

    kind: str = "netft"
    host: str = ""
    port: int = 49152
    side: str | None = None
    rate: float = 1000.0
    timeout: float = 0.1


@dataclass(frozen=True)
class TelefunctioningConfig:
    """Telefunctioning of one side (see :mod:`footpad.teleop.mapping`):
    a ``preset`` (``"paper"``: position x5, z force x1/5; ``"identity"``)
    with optional overrides of ``scale`` (3,), ``gain`` (3,), ``rotation``
    (3x3, platform axes -> robot axes), ``platform_origin`` and
    ``robot_origin`` (3,) [m]."""

    side: str
    preset: str = "paper"
    scale: tuple[float, float, float] | None = None
    gain: tuple[float, float, float] | None = None
    rotation: tuple[tuple[float, float, float], ...] | None = None
    platform_origin: tuple[float, float, float] | None = None
    robot_origin: tuple[float, float, float] | None = None

    def build(self) -> "Telefunctioning":
        """The :class:`~footpad.teleop.mapping.Telefunctioning` maps."""
        import numpy as np

        from footpad.teleop.mapping import Omega, Telefunctioning, Upsilon, paper_preset

        if self.preset == "paper":
            base = paper_preset(self.side)  # type: ignore[arg-type]
        else:
            base = Telefunctioning(upsilon=Upsilon(), omega=Omega(), side=self.side)  # type: ignore[arg-type]
        rot = np.asarray(self.rotation, float) if self.rotation is not None else base.upsilon.rotation
        up = Upsilon(
            rotation=rot,
            scale=np.asarray(self.scale, float) if self.scale is not None else base.upsilon.scale,
            platform_origin=(np.asarray(self.platform_origin, float) if self.platform_origin is not None
                             else base.upsilon.platform_origin),
            robot_origin=np.asarray(self.robot_origin, float) if self.robot_origin is not None else base.upsilon.robot_origin,
        )
        om = Omega(rotation=rot, gain=np.asarray(self.gain, float) if self.gain is not None else base.omega.gain)
        return Telefunctioning(upsilon=up, omega=om, side=self.side)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Setup:
    """A whole bench, from :func:`load_setup`.  ``left`` / ``right`` are
    None when the file does not configure that side; ``safety`` is the raw
    ``[safety]`` table (validated; :meth:`safety_config` gives the
    :class:`~footpad.safety.SafetyConfig` of a side, passed to
    :func:`footpad.open` as ``safety=``)."""

    path: Path | None
    name: str = ""
    left: PlatformConfig | None = None
    right: PlatformConfig | None = None
    sensor: SensorConfig | None = None
    safety: dict[str, Any] = field(default_factory=dict)
    telefunctioning: dict[str, TelefunctioningConfig] = field(default_factory=dict)
    network: Any = None  #: the ``[network]`` section, a :class:`footpad.net.dds.NetworkSetup` (None: absent)

    @property
    def sides(self) -> tuple[str, ...]:
        """The configured sides, left first."""
        return tuple(s for s in SIDES if getattr(self, s) is not None)

    def platform(self, side: str | None = None) -> PlatformConfig:
        """The platform of ``side``; with ``side=None`` the only one configured."""
        where = str(self.path) if self.path else "setup"
        if side is None:
            if len(self.sides) == 1:
                side = self.sides[0]
            elif not self.sides:
                raise ConfigError(f"{where}: no platform configured; add a [left] or [right] table with url = ...")
            else:
                raise ConfigError(f"{where} configures both left and right; choose one with side='left'|'right' (CLI: --side)")
        if side not in SIDES:
            raise ConfigError(f"{where}: side must be 'left' or 'right', got {side!r}")
        cfg = getattr(self, side)
        if cfg is None:
            raise ConfigError(f"{where} has no [{side}] platform; configured: {', '.join(self.sides) or 'none'}")
        return cfg  # type: ignore[no-any-return]

    def safety_config(self, side: str | None = None) -> Any:
        """The :class:`footpad.safety.SafetyConfig` for ``side``: the
        ``[safety]`` table's common keys with ``[safety.<side>]`` merged on top
        (None when there is nothing to override, i.e. the spec-derived defaults)."""
        table = _safety_table(self.safety, side)
        if not table:
            return None
        where = str(self.path) if self.path else "setup"
        return _safety_from_dict(table, lambda problem: ConfigError(f"{where}: safety: {problem}"))

    def open(self, side: str | None = None, **options: Any) -> "Platform":
        """Open the platform of ``side`` with its spec and the safety overrides.
        A URL the backend rejects raises :class:`~footpad.errors.URLError`
        naming this file and the key (:meth:`url_error`)."""
        cfg = self.platform(side)
        if "safety" not in options:
            options["safety"] = self.safety_config(cfg.side)
        try:
            return cfg.open(**options)
        except URLError as exc:
            raise self.url_error(cfg.side, exc) from None

    def url_error(self, side: str, exc: Exception) -> URLError:
        """``exc`` (a rejected URL) restated with this file and key:
        ``"bench.toml: right.url: sim://right?homd=1: unknown parameter(s) homd; ..."``."""
        where = str(self.path) if self.path else "setup"
        return URLError(f"{where}: {side}.url: {exc}")

    def open_pair(self, **options: Any) -> "PlatformPair":
        """Open left and right together (both must be configured)."""
        from footpad.pair import PlatformPair

        left = self.open("left", **options)
        try:
            right = self.open("right", **options)
        except BaseException:
            left.close()
            raise
        return PlatformPair(left, right)

    def telefunctioning_for(self, side: str) -> "Telefunctioning":
        """The telefunctioning maps of ``side`` (the paper preset when the file has none)."""
        cfg = self.telefunctioning.get(side) or TelefunctioningConfig(side=side)
        try:
            return cfg.build()
        except FootpadError as exc:
            raise ConfigError(f"{self.path or 'setup'}: telefunctioning.{side}: {exc}") from None


# ---------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------

class _Ctx:
    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.base = path.parent if path is not None else Path.cwd()

    def fail(self, key: str, problem: str) -> "ConfigError":
        where = str(self.path) if self.path is not None else "setup"
        return ConfigError(f"{where}: {key}: {problem}")


def _check_keys(ctx: _Ctx, table: dict[str, Any], accepted: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in accepted:
            name = f"{where}.{key}" if where else key
            raise ctx.fail(name, f"unknown key; accepted here: {', '.join(accepted)}")


def _table(ctx: _Ctx, value: Any, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ctx.fail(key, f"must be a table, got {type(value).__name__}")
    return value


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def _spec(ctx: _Ctx, side: str, table: dict[str, Any]) -> tuple[PlatformSpec | None, str]:
    raw = table.get("spec")
    overrides = table.get("spec_overrides")
    key = f"{side}.spec"
    spec: PlatformSpec | None
    if raw is None:
        spec, source = None, "backend default"
    elif isinstance(raw, str):
        if raw in SIDES:
            spec, source = PlatformSpec.paper(raw), f"paper default ({raw})"  # type: ignore[arg-type]
        elif raw in ("gen2-left", "gen2-right"):
            spec, source = PlatformSpec.gen2(raw[5:]), f"second-generation preset ({raw})"  # type: ignore[arg-type]
        else:
            try:
                p = Path(raw).expanduser()
            except RuntimeError as exc:  # "~user" of an unknown user; found by fuzz/ (setup_toml)
                raise ctx.fail(key, f"cannot expand {raw!r}: {exc}") from None
            if not p.is_absolute():
                p = ctx.base / p
            try:
                text = p.read_text(encoding="utf-8")
            except OSError as exc:
                raise ctx.fail(key, f"cannot read spec file {p}: {exc.strerror}; give 'left', 'right', "
                                    "'gen2-left', 'gen2-right', a spec TOML path or an inline table") from None
            except UnicodeDecodeError as exc:  # found by fuzz/ (setup_toml)
                raise ctx.fail(key, f"spec file {p} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
            try:
                spec = PlatformSpec.from_toml(text)
            except SpecError as exc:
                raise ctx.fail(key, f"{p}: {exc}") from None
            source = str(p)
    elif isinstance(raw, dict):
        try:
            spec = PlatformSpec.from_dict(raw)
        except SpecError as exc:
            raise ctx.fail(key, f"inline spec: {exc}") from None
        source = "inline"
    else:
        raise ctx.fail(key, f"must be 'left', 'right', a spec file path or a table, got {raw!r}")
    if overrides is not None:
        over = _table(ctx, overrides, f"{side}.spec_overrides")
        base = spec if spec is not None else PlatformSpec.paper(side)  # type: ignore[arg-type]
        try:
            spec = PlatformSpec.from_dict(_deep_merge(base.to_dict(), over))
        except SpecError as exc:
            raise ctx.fail(f"{side}.spec_overrides", str(exc)) from None
        source += " + overrides"
    if spec is not None and spec.side != side:
        raise ctx.fail(key, f"the spec is for the {spec.side} side but is configured as [{side}]")
    return spec, source


def _resolve_target(ctx: _Ctx, url: str) -> str:
    """Make the file target of a ``direct:`` URL relative to the setup file."""
    parsed = parse_url(url)
    if parsed.scheme == "direct" and parsed.target and not parsed.target.startswith("/"):
        candidate = ctx.base / parsed.target
        if candidate.exists():
            query = url[url.rindex("?"):] if "?" in url else ""
            return f"direct:{candidate}{query}"
    return url


def _platform(ctx: _Ctx, side: str, value: Any) -> PlatformConfig:
    table = _table(ctx, value, side)
    _check_keys(ctx, table, _PLATFORM_KEYS, side)
    url = table.get("url")
    if not isinstance(url, str) or not url.strip():
        raise ctx.fail(f"{side}.url", "missing or empty; e.g. url = \"sim://" + side + "\" or \"stm32:/dev/footpad-"
                       + side + "?side=" + side + "\"")
    try:
        url = _resolve_target(ctx, url.strip())
    except FootpadError as exc:
        raise ctx.fail(f"{side}.url", str(exc)) from None
    spec, source = _spec(ctx, side, table)
    serial = table.get("usb_serial")
    if serial is not None and (not isinstance(serial, str) or not serial.strip()):
        raise ctx.fail(f"{side}.usb_serial", f"must be a non-empty string (the board's USB serial number, "
                                             f"see `footpad list`), got {serial!r}")
    options: dict[str, Any] = {}
    fw = table.get("firmware_params")
    if fw is not None:
        options["firmware_params"] = _firmware_params(ctx, side, fw, spec)
    return PlatformConfig(side=side, url=url, spec=spec, spec_source=source,
                          usb_serial=serial.strip() if serial is not None else None, options=options)


def _firmware_params(ctx: _Ctx, side: str, value: Any, spec: PlatformSpec | None) -> Any:
    """The ``[<side>.firmware_params]`` table as the gen2 firmware's parameters
    (the lab's YAML, lab keys in firmware order, or walls in footpad's units)."""
    from footpad.drivers.rosserial.gen2 import FirmwareParams

    table = _table(ctx, value, f"{side}.firmware_params")
    fm = (spec if spec is not None else PlatformSpec.gen2(side)).firmware  # type: ignore[arg-type]
    try:
        return FirmwareParams.from_table(table, joint_sign=fm.sign, joint_unit=fm.unit,
                                         base=ctx.base)
    except (FootpadError, OSError) as exc:
        raise ctx.fail(f"{side}.firmware_params", str(exc)) from None


def _number(ctx: _Ctx, value: Any, key: str, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ctx.fail(key, f"must be a finite number, got {value!r}")
    if minimum is not None and value <= minimum:
        raise ctx.fail(key, f"must be > {minimum}, got {value!r}")
    return float(value)


def _sensor(ctx: _Ctx, value: Any) -> SensorConfig:
    table = _table(ctx, value, "sensor")
    _check_keys(ctx, table, _SENSOR_KEYS, "sensor")
    kind = table.get("kind", "netft")
    if kind not in _SENSOR_KINDS:
        raise ctx.fail("sensor.kind", f"{kind!r} not accepted; use one of {', '.join(_SENSOR_KINDS)}")
    host = table.get("host")
    if not isinstance(host, str) or not host:
        raise ctx.fail("sensor.host", "missing; the Net F/T box address, e.g. host = \"192.168.1.1\"")
    port = table.get("port", 49152)
    if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
        raise ctx.fail("sensor.port", f"must be a UDP port 1..65535, got {port!r}")
    side = table.get("side")
    if side is not None and side not in SIDES:
        raise ctx.fail("sensor.side", f"must be 'left' or 'right', got {side!r}")
    rate = _number(ctx, table.get("rate", 1000.0), "sensor.rate", minimum=0.0)
    timeout = _number(ctx, table.get("timeout", 0.1), "sensor.timeout", minimum=0.0)
    return SensorConfig(kind=kind, host=host, port=port, side=side, rate=rate, timeout=timeout)


def _vector(ctx: _Ctx, value: Any, key: str, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ctx.fail(key, f"must be an array of {n} numbers, got {value!r}")
    return tuple(_number(ctx, v, key) for v in value)


def _tele(ctx: _Ctx, side: str, table: dict[str, Any], key: str) -> TelefunctioningConfig:
    _check_keys(ctx, table, _TELE_KEYS, key)
    preset = table.get("preset", "paper")
    if preset not in _PRESETS:
        raise ctx.fail(f"{key}.preset", f"{preset!r} not accepted; use one of {', '.join(_PRESETS)}")
    kwargs: dict[str, Any] = {"side": side, "preset": preset}
    for name in ("scale", "gain", "platform_origin", "robot_origin"):
        if name in table:
            kwargs[name] = _vector(ctx, table[name], f"{key}.{name}")
    if "rotation" in table:
        rot = table["rotation"]
        if not isinstance(rot, list) or len(rot) != 3:
            raise ctx.fail(f"{key}.rotation", "must be a 3x3 array (three rows of three numbers)")
        kwargs["rotation"] = tuple(_vector(ctx, row, f"{key}.rotation") for row in rot)
    cfg = TelefunctioningConfig(**kwargs)
    try:  # validate now (rotation proper, non-zero scale) so errors point at the file
        cfg.build()
    except FootpadError as exc:
        raise ctx.fail(key, str(exc)) from None
    return cfg


def _telefunctioning(ctx: _Ctx, value: Any) -> dict[str, TelefunctioningConfig]:
    table = _table(ctx, value, "telefunctioning")
    _check_keys(ctx, table, _TELE_KEYS + SIDES, "telefunctioning")
    common = {k: v for k, v in table.items() if k not in SIDES}
    out = {}
    for side in SIDES:
        per = table.get(side, {})
        per = _table(ctx, per, f"telefunctioning.{side}")
        out[side] = _tele(ctx, side, {**common, **per}, f"telefunctioning.{side}" if per else "telefunctioning")
    return out


def _safety_table(safety: dict[str, Any], side: str | None) -> dict[str, Any]:
    common = {k: v for k, v in safety.items() if k not in SIDES}
    per = safety.get(side, {}) if side is not None else {}
    return {**common, **(per if isinstance(per, dict) else {})}


def _safety_from_dict(table: dict[str, Any], error: Any) -> Any:
    from footpad.safety.config import SafetyConfig

    try:
        return SafetyConfig.from_dict(table)
    except (FootpadError, TypeError, ValueError) as exc:
        raise error(str(exc).removeprefix("safety: ")) from None


def parse_setup(data: dict[str, Any], path: str | Path | None = None) -> Setup:
    """Build a :class:`Setup` from already-parsed TOML ``data`` (``path`` is
    used for messages and relative file names)."""
    ctx = _Ctx(Path(path) if path is not None else None)
    _check_keys(ctx, data, _TOP_KEYS, "")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise ctx.fail("name", "must be a string")
    left = _platform(ctx, "left", data["left"]) if "left" in data else None
    right = _platform(ctx, "right", data["right"]) if "right" in data else None
    sensor = _sensor(ctx, data["sensor"]) if "sensor" in data else None
    safety = dict(_table(ctx, data.get("safety", {}), "safety"))
    for side in (None, *SIDES):
        if side is not None and side in safety:
            _table(ctx, safety[side], f"safety.{side}")
        table = _safety_table(safety, side)
        if table:
            _safety_from_dict(table, lambda problem, side=side: ctx.fail("safety" + (f".{side}" if side else ""), problem))
    tele = _telefunctioning(ctx, data["telefunctioning"]) if "telefunctioning" in data else {}
    network = _network(ctx, data["network"]) if "network" in data else None
    return Setup(path=ctx.path, name=name, left=left, right=right, sensor=sensor, safety=safety, telefunctioning=tele,
                 network=network)


def _network(ctx: _Ctx, value: Any) -> Any:
    """The ``[network]`` section (docs/network.md): interface, peers, domain, multicast, namespace."""
    from footpad.net.dds import NetworkError, network_from_table

    try:
        return network_from_table(_table(ctx, value, "network"))
    except NetworkError as exc:
        key, _, problem = str(exc).partition(": ")
        raise ctx.fail(f"network.{key}", problem) from None


def load_setup(path: str | Path) -> Setup:
    """Read and validate a setup file (see the module docstring)."""
    try:
        import tomllib  # type: ignore[import-not-found]
    except ModuleNotFoundError:  # pragma: no cover - python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        p = Path(path).expanduser()
    except RuntimeError as exc:  # "~user" of an unknown user
        raise ConfigError(f"cannot expand the setup file path {str(path)!r}: {exc}") from None
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read setup file {p}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:  # found by fuzz/ (setup_toml)
        raise ConfigError(f"setup file {p} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return parse_setup(data, p)


def resolve_target(
    url: str | None,
    config: str | Path | None = None,
    side: str | None = None,
) -> tuple[str, PlatformSpec | None, Any]:
    """What a CLI command should open: ``(url, spec, safety)``.

    An explicit ``url`` wins.  With a setup file as well, a platform of the
    file with that exact URL gives its spec and safety overrides; any other
    URL gets the backend's default spec (None) and the file's common
    ``[safety]`` keys (plus ``[safety.<side>]`` when ``side`` is given), so
    the bench's safety settings are not dropped.  Without a URL the
    platform of ``side`` in the setup file ``config`` (or in the file named by
    ``$FOOTPAD_CONFIG``) is used.  Neither -> :class:`ConfigError` saying what
    to pass."""
    if config is None and os.environ.get(ENV_VAR):
        config = os.environ[ENV_VAR]
    if url:
        if config is None:
            return url, None, None
        setup = load_setup(config)
        for cfg in (setup.left, setup.right):
            if cfg is not None and cfg.url == url:
                return url, cfg.spec, setup.safety_config(cfg.side)
        return url, None, setup.safety_config(side)
    if config is None:
        raise ConfigError("no platform given: pass a URL (e.g. sim://right, stm32:/dev/footpad-right?side=right) "
                          f"or --config SETUP.toml (or set ${ENV_VAR})")
    setup = load_setup(config)
    cfg = setup.platform(side)
    return cfg.url, cfg.spec, setup.safety_config(cfg.side)


def resolve_options(url: str | None, config: str | Path | None = None, side: str | None = None) -> dict[str, Any]:
    """The backend options the setup file gives the platform
    :func:`resolve_target` picks (e.g. ``firmware_params``); ``{}`` without one."""
    if config is None and os.environ.get(ENV_VAR):
        config = os.environ[ENV_VAR]
    if config is None:
        return {}
    setup = load_setup(config)
    for cfg in (setup.left, setup.right):
        if cfg is not None and ((url and cfg.url == url) or (not url and cfg.side == setup.platform(side).side)):
            return dict(cfg.options)
    return {}


def resolve_url(url: str | None, config: str | Path | None = None, side: str | None = None) -> str:
    """The URL to open: ``url`` itself, or the ``side`` platform's URL from
    the setup file ``config`` (see :func:`resolve_target`, which also gives
    the spec and safety overrides)."""
    return resolve_target(url, config, side)[0]
