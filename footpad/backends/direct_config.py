"""The direct platform's lab file: which devices, on which ports and channels.

:class:`DirectConfig` is the parsed lab file of ``direct:path/to/lab.toml``
(see ``examples/direct_lab.toml`` for every key): the spec, the SPI port of
each LS7366R counter (:class:`CounterPort`), the I/O module and its channel
map, the ESCON set-value configuration, the potentiometer reference and the
Net F/T box, plus the emulation options.  Parsing only: no device is opened
here (:mod:`footpad.backends.direct` opens them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from footpad.drivers.escon import EsconChannelConfig
from footpad.drivers.io.base import NONE, ChannelMap
from footpad.drivers.ls7366 import CounterConfig
from footpad.errors import CommandError, FootpadError, URLError
from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec, load_spec


@dataclass(frozen=True)
class CounterPort:
    """Where one LS7366R sits: ``kind`` ``"spidev"`` (``bus``, ``device``) or
    ``"pyftdi"`` (``url``, ``cs``); ``speed`` SCLK [Hz]."""

    kind: str = "spidev"
    bus: int = 0
    device: int = 0
    url: str = "ftdi://ftdi:232h/1"
    cs: int = 0
    speed: float = 1e6


@dataclass(frozen=True)
class DirectConfig:
    """A parsed lab file (see ``examples/direct_lab.toml`` for every key)."""

    spec: PlatformSpec
    emulate: bool = False
    period: float = 0.001  #: control period [s]
    lockstep: bool = False  #: emulation only: step() advances the twin one period, no sleeping
    seed: int = 0  #: emulation: twin seed (encoder power-up offsets, F/T noise)
    #: emulation, Modbus TCP: the emulated module's server, "lean" or "pymodbus" (RTU framing: always pymodbus)
    modbus_server: str = "lean"
    counters: Mapping[int, CounterPort] = field(default_factory=dict)  #: joint -> port
    counter: CounterConfig = CounterConfig()
    origin: str = "dtr"  #: "dtr" or "offset"
    io: Mapping[str, Any] = field(default_factory=lambda: {"transport": "modbus-tcp"})
    channels: ChannelMap = ChannelMap()
    switch_active_high: bool = True
    escon: Mapping[str, Any] = field(default_factory=dict)  #: EsconChannelConfig.from_dict keys
    reference_volts: float = 10.0  #: potentiometer supply / ADC reference [V]
    netft: Mapping[str, Any] = field(default_factory=dict)  #: {} = no sensor
    #: ``[estop] input``: digital input of the hardware e-stop (-1 = none wired)
    estop_input: int = NONE
    #: ``[estop] active_low``: the input reads low when the e-stop is pressed (normally-closed chain)
    estop_active_low: bool = True
    source: str = ""  #: file the configuration came from

    @classmethod
    def from_toml(cls, path: str | Path, *, spec: PlatformSpec | None = None) -> "DirectConfig":
        """Load a lab file; ``spec`` overrides the file's ``spec`` key."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise URLError(f"cannot read the direct-platform lab file {p}: {exc.strerror}") from None
        except UnicodeDecodeError as exc:  # found by fuzz/ (lab_toml)
            raise URLError(f"the direct-platform lab file {p} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
        try:
            import tomllib  # type: ignore[import-not-found]
        except ModuleNotFoundError:  # pragma: no cover - python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise URLError(f"{p}: not valid TOML: {exc}") from None
        try:
            return cls.from_dict(data, base=p.parent, spec=spec, source=str(p))
        except FootpadError as exc:
            raise type(exc)(f"{p}: {exc}") from None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base: Path | None = None, spec: PlatformSpec | None = None,
                  source: str = "") -> "DirectConfig":
        """Build from the lab file's table structure.  Every problem is a
        :class:`~footpad.errors.FootpadError` (mostly :class:`URLError`)."""
        try:
            return cls._from_dict(data, base=base, spec=spec, source=source)
        except FootpadError:
            raise
        except (TypeError, ValueError, AttributeError, KeyError, IndexError, OverflowError) as exc:
            # a value of the wrong kind (a string where a table or a number belongs, ...): found by fuzz/ (lab_toml)
            raise URLError(f"malformed lab file: {type(exc).__name__}: {exc}") from None

    @classmethod
    def _from_dict(cls, data: Mapping[str, Any], *, base: Path | None, spec: PlatformSpec | None,
                   source: str) -> "DirectConfig":
        data = dict(data)
        known = {"spec", "emulate", "period", "emulation", "counters", "io", "channels", "switches", "escon",
                 "potentiometers", "netft", "estop"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise URLError(f"unknown top-level key(s) {', '.join(unknown)}; accepted: {', '.join(sorted(known))}")
        if spec is None:
            ref = str(data.get("spec", "right"))
            if ref not in ("left", "right") and base is not None and not Path(ref).is_absolute():
                ref = str(base / ref)
            spec = load_spec(ref)
        emulation = dict(data.get("emulation", {}))
        counters_tab = dict(data.get("counters", {}))
        ports: dict[int, CounterPort] = {}
        for name in JOINT_NAMES:
            if name in counters_tab:
                entry = dict(counters_tab.pop(name))
                kind = entry.pop("port", counters_tab.get("port", "spidev"))
                port_keys = {"bus", "device", "url", "cs", "speed"}
                if set(entry) - port_keys:
                    raise URLError(f"counters.{name}: unknown key(s) {', '.join(sorted(set(entry) - port_keys))}; "
                                   f"accepted: port, {', '.join(sorted(port_keys))}")
                ports[JOINT_NAMES.index(name)] = CounterPort(kind=kind, **entry)
        if not ports:  # default: one counter per actuated joint, spidev 0.<k>
            for k, j in enumerate(i for i in range(N_JOINTS) if spec.joints.actuated[i]):
                ports[j] = CounterPort(kind=counters_tab.get("port", "spidev"), device=k)
        counters_tab.pop("port", None)
        origin = counters_tab.pop("origin", "dtr")
        if origin not in ("dtr", "offset"):
            raise URLError(f"counters.origin must be 'dtr' or 'offset', got {origin!r}")
        for p in ports.values():
            if p.kind not in ("spidev", "pyftdi"):
                raise URLError(f"counter port must be 'spidev' or 'pyftdi', got {p.kind!r}")
        counter = CounterConfig.from_dict(counters_tab)
        netft = dict(data.get("netft", {}))
        if not netft.pop("enabled", bool(netft)):
            netft = {}
        elif not spec.force_sensor.present and not netft.get("force", False):
            netft = {}
        netft.pop("force", None)
        for key in ("stale_timeout", "stale_latch", "timeout", "rate"):
            if key in netft:
                value = netft[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                    raise URLError(f"netft.{key} must be a number >= 0 [s], got {value!r}")
        modbus_server = str(emulation.pop("modbus_server", "lean"))
        if modbus_server not in ("lean", "pymodbus"):
            raise URLError(f"emulation.modbus_server must be 'lean' or 'pymodbus', got {modbus_server!r}")
        period = float(data.get("period", 0.001))
        if not period > 0:
            raise URLError(f"period must be > 0 s, got {period}")
        channels = ChannelMap.from_dict(data.get("channels", {}))
        estop = dict(data.get("estop", {}))
        unknown_estop = sorted(set(estop) - {"input", "active_low"})
        if unknown_estop:
            raise URLError(f"estop: unknown key(s) {', '.join(unknown_estop)}; accepted: input, active_low")
        estop_input = estop.get("input", NONE)
        if isinstance(estop_input, bool) or not isinstance(estop_input, int) or estop_input < NONE:
            raise URLError(f"estop.input must be a digital input number >= 0 (or -1: none), got {estop_input!r}")
        taken = {ch: f"{what}[{JOINT_NAMES[j]}]" for what in ("ready", "limit_switch")
                 for j, ch in enumerate(getattr(channels, what)) if ch != NONE}
        if estop_input != NONE and estop_input in taken:
            raise URLError(f"estop.input = {estop_input} is already channels.{taken[estop_input]}; "
                           "wire the e-stop to a free digital input")
        estop_active_low = estop.get("active_low", True)
        if not isinstance(estop_active_low, bool):
            raise URLError(f"estop.active_low must be true or false, got {estop_active_low!r}")
        return cls(
            spec=spec,
            emulate=bool(data.get("emulate", False)),
            period=period,
            lockstep=bool(emulation.pop("lockstep", False)),
            seed=int(emulation.pop("seed", 0)),
            modbus_server=modbus_server,
            counters=ports,
            counter=counter,
            origin=origin,
            io=dict(data.get("io", {"transport": "modbus-tcp"})),
            channels=channels,
            switch_active_high=bool(dict(data.get("switches", {})).get("active_high", True)),
            escon=dict(data.get("escon", {})),
            reference_volts=float(dict(data.get("potentiometers", {})).get("reference_volts", 10.0)),
            netft=(netft | {"rate": emulation.pop("netft_rate")}) if netft and "netft_rate" in emulation else netft,
            estop_input=estop_input,
            estop_active_low=estop_active_low,
            source=source,
        )

    def escon_config(self, joint: int) -> EsconChannelConfig:
        """The ESCON channel config of ``joint``: the ``[escon]`` table with
        defaults from the spec (current range = I_max; continuous / peak
        current from the effort ratings; peak duration from the ratings)."""
        s = self.spec
        kt_tr = s.drive.torque_constant * s.transmission()[joint]
        table = dict(self.escon)
        for key in ("current_range", "continuous"):  # the defaults below compute with them
            value = table.get(key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise CommandError(f"ESCON {key} must be a number, got {value!r}")
        table.setdefault("current_range", s.drive.current_limit)
        nominal = s.ratings.nominal[joint] / kt_tr if kt_tr > 0 else 0.0
        peak = s.ratings.peak[joint] / kt_tr if kt_tr > 0 else 0.0
        table.setdefault("continuous", min(nominal, table["current_range"]) if nominal > 0 else table["current_range"])
        table.setdefault("peak", max(min(peak, 15.0), table["continuous"]) if peak > 0 else table["continuous"])
        table.setdefault("peak_duration", s.ratings.peak_duration)
        c = self.channels
        return EsconChannelConfig.from_dict(
            table, set_value_channel=c.set_value[joint], enable_channel=c.enable[joint],
            ready_channel=c.ready[joint], monitor_channel=c.monitor[joint])


__all__ = ["CounterPort", "DirectConfig"]
