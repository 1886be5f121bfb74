"""Fault scripts: timed faults played against the emulated devices over their real channels.

A :class:`FaultScript` is a list of :class:`TimedFault` (when, what, how
long, how many); a :class:`FaultPlayer` plays it in a background thread
against an emulated Net F/T box (:class:`~footpad.sim.netft.box.NetFTBox`),
an emulated I/O node (:class:`~footpad.sim.io.modbus_server.ModbusIONode`
with the lean engine, :class:`~footpad.sim.io.canopen_node.CanopenIONode`)
and / or a virtual STM32 firmware served on a pty or TCP port
(:class:`~footpad.sim.rosserial.serial_port.FirmwareServer` running a
:class:`~footpad.sim.rosserial.firmware.VirtualFirmware` or
:class:`~footpad.sim.rosserial.firmware_gen2.VirtualFirmware2`).
The faults reach the host through the same UDP / TCP sockets, CAN bus and
serial channel the drivers use; nothing is patched host-side.

=====================  =========  ==============================================================
kind                   device     effect
=====================  =========  ==============================================================
``netft_corrupt``      box        datagrams of ``duration`` s (and/or ``count``) corrupted;
                                  ``mode`` flip / truncate / garbage
``netft_drop``         box        the next ``count`` datagrams are lost
``netft_stall``        box        no datagram for ``duration`` s (50 ms - 5 s in the tests)
``netft_status``       box        status word ``value`` (default 0x80010000) for ``duration`` s
``netft_flood``        box        ``count`` duplicate / junk datagrams at once
``io_stall``           I/O node   the node's link stalls for ``duration`` s (Modbus: requests
                                  held; CANopen: off the bus, no heartbeat)
``modbus_exception``   Modbus     the next ``count`` requests get exception ``value`` (default 4)
``modbus_timeout``     Modbus     the next ``count`` requests are never answered
``canopen_heartbeat``  CANopen    no heartbeat for ``duration`` s (PDOs still served)
``fw_corrupt``         firmware   bytes on the serial line corrupted for ``duration`` s (and/or
                                  ``count`` frames); ``mode`` flip / truncate / garbage;
                                  ``value`` direction: 1 to the host (default), 2 to the device,
                                  3 both
``fw_drop``            firmware   the next ``count`` frames (or all for ``duration`` s) lost;
                                  ``value`` direction as ``fw_corrupt``
``fw_stall``           firmware   the firmware's main loop blocks for ``duration`` s: it neither
                                  reads nor writes, the motors keep their last set values
``fw_reset``           firmware   MCU reset mid-stream (power cycle: the host re-handshakes)
``fw_unplug``          firmware   cable pulled (pty closed / TCP connection closed, the Nucleo
                                  loses its USB power) for ``duration`` s, then plugged back (a
                                  new pty, the ``link`` symlink updated, or the same TCP port)
``fw_timesync_starve`` firmware   the firmware's time replies are lost for ``duration`` s; after
                                  its sync timeout (11 s x ``timer_scale``) it drops to
                                  unconfigured (gen1: silent; gen2: also EMERGENCY)
``fw_wrong_side``      firmware   the other side's build is flashed (announces the other
                                  side's topics and platform id) for ``duration`` s
``fw_emergency``       gen2 fw    the firmware's own stop: an ESCON status edge forces EMERGENCY
                                  (sticky until an MCU reset); gen1 has no such state
=====================  =========  ==============================================================

Scripts load from TOML (``footpad sim netft --faults FILE``,
``footpad sim firmware --faults FILE``)::

    [[fault]]
    at = 2.0                 # s after the player starts
    kind = "netft_stall"
    duration = 0.5

    [[fault]]
    at = 4.0
    kind = "netft_status"
    value = 0x80010000
    duration = 1.0

:meth:`FaultScript.random` draws a script (the soak benchmark uses it).
Times are seconds on ``time.monotonic()``.
"""

from __future__ import annotations

import dataclasses
import random
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from footpad.errors import ConfigError

__all__ = ["KINDS", "NETFT_KINDS", "IO_KINDS", "FW_KINDS", "DIRECT_KINDS", "TimedFault", "FaultScript",
           "FaultPlayer", "PlayedFault"]

NETFT_KINDS = ("netft_corrupt", "netft_drop", "netft_stall", "netft_status", "netft_flood")
MODBUS_KINDS = ("modbus_exception", "modbus_timeout")
CANOPEN_KINDS = ("canopen_heartbeat",)
IO_KINDS = ("io_stall",) + MODBUS_KINDS + CANOPEN_KINDS
#: the virtual STM32 firmware's kinds (``fw_emergency``: second generation only)
FW_KINDS = ("fw_corrupt", "fw_drop", "fw_stall", "fw_reset", "fw_unplug", "fw_timesync_starve", "fw_wrong_side",
            "fw_emergency")
DIRECT_KINDS = NETFT_KINDS + IO_KINDS  #: the direct platform's emulated stack (box + I/O node)
KINDS = DIRECT_KINDS + FW_KINDS  #: every fault kind
#: kinds that last ``duration`` s
_TIMED = ("netft_stall", "io_stall", "netft_status", "netft_corrupt", "canopen_heartbeat", "fw_corrupt", "fw_stall",
          "fw_unplug", "fw_timesync_starve", "fw_wrong_side")

_DEFAULT_VALUE = {"netft_status": 0x80010000, "modbus_exception": 4, "fw_corrupt": 1, "fw_drop": 1}


@dataclass(frozen=True)
class TimedFault:
    """One fault of a script: ``kind`` at ``at`` s after the start, lasting
    ``duration`` s, ``count`` datagrams / requests / frames, ``value`` a
    status word, exception code or (``fw_corrupt``, ``fw_drop``) direction
    bits (0: the kind's default), ``mode`` for ``netft_corrupt`` / ``fw_corrupt``."""

    at: float
    kind: str
    duration: float = 0.0
    count: int = 1
    value: int = 0
    mode: str = "flip"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"fault kind {self.kind!r} unknown; accepted: {', '.join(KINDS)}")
        if not (self.at >= 0 and self.duration >= 0 and self.count >= 0):
            raise ConfigError(f"fault {self.kind}: at, duration and count must be >= 0, got "
                              f"{self.at}, {self.duration}, {self.count}")
        if self.mode not in ("flip", "truncate", "garbage"):
            raise ConfigError(f"fault {self.kind}: mode must be flip, truncate or garbage, got {self.mode!r}")
        if self.kind in ("fw_corrupt", "fw_drop") and self.value not in (0, 1, 2, 3):
            raise ConfigError(f"fault {self.kind}: value is the direction (1 to the host, 2 to the device, "
                              f"3 both), got {self.value}")

    @property
    def device(self) -> str:
        """``"netft"``, ``"io"`` or ``"firmware"``."""
        if self.kind in NETFT_KINDS:
            return "netft"
        return "firmware" if self.kind in FW_KINDS else "io"

    @property
    def effective_value(self) -> int:
        """``value``, or the kind's default when 0."""
        return self.value or _DEFAULT_VALUE.get(self.kind, 0)

    @property
    def end(self) -> float:
        """When the fault ends [s after the start]."""
        return self.at + self.duration


@dataclass(frozen=True)
class FaultScript:
    """Timed faults, sorted by start time."""

    faults: tuple[TimedFault, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "faults", tuple(sorted(self.faults, key=lambda f: f.at)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "FaultScript":
        """From the TOML structure ``{"fault": [{at, kind, ...}, ...]}``."""
        unknown = sorted(set(data) - {"fault"})
        if unknown:
            raise ConfigError(f"fault script: unknown top-level key(s) {', '.join(unknown)}; use [[fault]] tables")
        items = data.get("fault", [])
        if not isinstance(items, list):
            raise ConfigError("fault script: 'fault' must be an array of tables ([[fault]])")
        names = {f.name for f in dataclasses.fields(TimedFault)}
        out = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise ConfigError(f"fault script: fault #{i + 1} is not a table")
            bad = sorted(set(item) - names)
            if bad:
                raise ConfigError(f"fault script: fault #{i + 1}: unknown key(s) {', '.join(bad)}; "
                                  f"accepted: {', '.join(sorted(names))}")
            if "at" not in item or "kind" not in item:
                raise ConfigError(f"fault script: fault #{i + 1} needs 'at' and 'kind'")
            try:
                out.append(TimedFault(at=float(item["at"]), kind=str(item["kind"]),
                                      duration=float(item.get("duration", 0.0)), count=int(item.get("count", 1)),
                                      value=int(item.get("value", 0)), mode=str(item.get("mode", "flip"))))
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"fault script: fault #{i + 1}: {exc}") from None
        return cls(tuple(out))

    @classmethod
    def from_toml(cls, text: str) -> "FaultScript":
        """Parse a TOML fault script."""
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"fault script is not valid TOML: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path: str | Path) -> "FaultScript":
        """Read a TOML fault script file."""
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read fault script {p}: {exc}") from None
        try:
            return cls.from_toml(text)
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None

    def kinds_outside(self, allowed: Iterable[str]) -> list[str]:
        """The script's fault kinds that are not in ``allowed`` (sorted): what
        a device-specific player (``footpad sim firmware``, ``sim netft``) refuses."""
        return sorted({f.kind for f in self.faults} - set(allowed))

    def to_toml(self) -> str:
        """The script as TOML (what :meth:`from_toml` reads)."""
        lines = []
        for f in self.faults:
            lines += ["[[fault]]", f"at = {f.at!r}", f'kind = "{f.kind}"', f"duration = {f.duration!r}",
                      f"count = {f.count}", f"value = {f.value}", f'mode = "{f.mode}"', ""]
        return "\n".join(lines)

    @classmethod
    def random(cls, seed: int, length: float, kinds: Iterable[str] = DIRECT_KINDS, *, mean_gap: float = 10.0,
               stall: tuple[float, float] = (0.05, 5.0), start: float = 1.0) -> "FaultScript":
        """A random script over ``length`` s: faults of ``kinds`` (default the
        direct stack's, :data:`DIRECT_KINDS`; pass :data:`FW_KINDS` for a
        firmware) with exponential gaps of mean ``mean_gap`` s (no two
        overlapping), stalls and bursts log-uniform within ``stall`` s."""
        rng = random.Random(seed)
        kinds = tuple(kinds)
        out = []
        t = start + rng.expovariate(1.0 / mean_gap)
        lo, hi = stall
        while t < length:
            kind = rng.choice(kinds)
            dur = 0.0
            if kind in _TIMED:
                dur = lo * (hi / lo) ** rng.random()
            count = {"netft_drop": rng.randint(1, 20), "netft_flood": rng.randint(10, 500),
                     "modbus_exception": rng.randint(1, 3), "modbus_timeout": 1,
                     "fw_drop": rng.randint(1, 100)}.get(kind, 0)
            mode = rng.choice(("flip", "truncate", "garbage"))
            out.append(TimedFault(at=round(t, 3), kind=kind, duration=round(dur, 3), count=count, mode=mode))
            t += dur + rng.expovariate(1.0 / mean_gap)
        return cls(tuple(out))

    def for_devices(self, netft: bool, io: str | None, firmware: int | None = None) -> "FaultScript":
        """The faults that apply to a stack with (``netft``) a box, an I/O
        node of transport ``io`` (``"modbus"``, ``"canopen"`` or None) and a
        virtual firmware of generation ``firmware`` (1, 2 or None)."""
        keep = []
        for f in self.faults:
            if f.device == "firmware":
                ok = firmware is not None and (f.kind != "fw_emergency" or firmware == 2)
            elif f.device == "netft":
                ok = netft
            elif f.kind == "io_stall":
                ok = io is not None
            elif f.kind in MODBUS_KINDS:
                ok = io == "modbus"
            else:
                ok = io == "canopen"
            if ok:
                keep.append(f)
        return FaultScript(tuple(keep))


@dataclass
class PlayedFault:
    """A fault the player applied: the script entry and when it began / ended (``time.monotonic()``)."""

    fault: TimedFault
    began: float
    ended: float | None = None
    error: str = ""  #: why the device refused it (e.g. a flood before any client), else ""


@dataclass
class FaultPlayer:
    """Play a :class:`FaultScript` against ``box``, ``io_node`` and / or
    ``firmware`` (a :class:`~footpad.sim.rosserial.serial_port.FirmwareServer`)
    in a background thread.

    ``start()`` makes ``time.monotonic()`` the script's zero; ``stop()`` ends
    every running fault (stalls resumed, status word restored, cable plugged
    back, the right firmware flashed back) and joins the thread.  ``played``
    lists what was applied.  Use as a context manager."""

    script: FaultScript
    box: Any = None
    io_node: Any = None
    played: list[PlayedFault] = field(default_factory=list)
    t0: float | None = None
    firmware: Any = None

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._status_before = 0
        self._flashed: Any = None  # the firmware a fw_wrong_side replaced

    def start(self) -> "FaultPlayer":
        """Start playing (idempotent)."""
        if self._thread is None:
            self.t0 = time.monotonic()
            self._thread = threading.Thread(target=self._run, name="footpad-fault-player", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """End running faults and stop the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            for p in self.played:
                if p.ended is None:
                    self._end(p, early=True)

    def __enter__(self) -> "FaultPlayer":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def done(self) -> bool:
        """True when every fault of the script began and ended."""
        return len(self.played) == len(self.script.faults) and all(p.ended is not None for p in self.played)

    def _run(self) -> None:
        assert self.t0 is not None
        pending = list(self.script.faults)
        while not self._stop.is_set():
            now = time.monotonic() - self.t0
            with self._lock:
                while pending and pending[0].at <= now:
                    f = pending.pop(0)
                    p = PlayedFault(f, began=time.monotonic())
                    self.played.append(p)  # before it acts: what it causes can already look it up
                    try:
                        self._begin(f)
                    except Exception as exc:  # a device that cannot take it now: record, go on
                        p.error = f"{type(exc).__name__}: {exc}"
                        p.ended = p.began
                for p in self.played:
                    if p.ended is None and p.fault.end <= now:
                        self._end(p)
            if not pending and all(p.ended is not None for p in self.played):
                return
            self._stop.wait(0.002)

    # -- what each kind does -----------------------------------------------------------------------

    def _need(self, what: str) -> Any:
        dev = {"netft": self.box, "io": self.io_node, "firmware": self.firmware}[what]
        if dev is None:
            name = {"netft": "a Net F/T box", "io": "an I/O node", "firmware": "a firmware server"}[what]
            raise ConfigError(f"this fault needs {name}")
        return dev

    def _begin(self, f: TimedFault) -> None:
        k = f.kind
        if k in NETFT_KINDS:
            box = self._need("netft")
            if k == "netft_corrupt":
                box.corrupt(seconds=f.duration, count=f.count if f.duration == 0 else 0, mode=f.mode)
            elif k == "netft_drop":
                box.drop_next(f.count)
            elif k == "netft_stall":
                box.stall(f.duration)
            elif k == "netft_status":
                self._status_before = box.status
                box.status = f.effective_value
            else:
                box.flood(f.count)
            return
        if k in FW_KINDS:
            self._begin_firmware(f)
            return
        node = self._need("io")
        if k == "io_stall":
            node.stall()
        elif k == "modbus_exception":
            node.inject_exception(f.effective_value, f.count)
        elif k == "modbus_timeout":
            node.drop_requests(f.count)
        elif k == "canopen_heartbeat":
            node.stop_heartbeat()

    def _begin_firmware(self, f: TimedFault) -> None:
        srv = self._need("firmware")
        k = f.kind
        if k == "fw_corrupt":
            srv.corrupt(seconds=f.duration, count=f.count if f.duration == 0 else 0, mode=f.mode,
                        direction=f.effective_value)
        elif k == "fw_drop":
            srv.drop(count=f.count if f.duration == 0 else 0, seconds=f.duration, direction=f.effective_value)
        elif k == "fw_stall":
            srv.stall(f.duration)
        elif k == "fw_reset":
            srv.reset_firmware()
        elif k == "fw_unplug":
            srv.unplug(reset=True)
        elif k == "fw_timesync_starve":
            srv.firmware.starve_time(f.duration)
        elif k == "fw_wrong_side":
            self._flashed = srv.firmware
            srv.swap_firmware(wrong_side_firmware(srv.firmware))
        elif k == "fw_emergency":
            fault = getattr(srv.firmware, "driver_fault", None)
            if fault is None:
                raise ConfigError("fw_emergency: the first-generation firmware has no emergency state")
            fault()

    def _end(self, p: PlayedFault, early: bool = False) -> None:
        f = p.fault
        p.ended = time.monotonic()
        if p.error:
            return
        if f.kind == "netft_status":
            self.box.status = self._status_before
        elif f.kind == "io_stall":
            self.io_node.resume()
        elif f.kind == "canopen_heartbeat":
            self.io_node.resume_heartbeat()
        elif f.kind == "fw_unplug":
            self.firmware.replug()
        elif f.kind == "fw_wrong_side" and self._flashed is not None:
            right, self._flashed = self._flashed, None
            self.firmware.swap_firmware(right)  # flashed back: a power cycle
        elif f.kind == "fw_timesync_starve" and early:
            self.firmware.firmware.starve_time(0.0)
        elif f.kind in ("fw_stall", "fw_corrupt", "fw_drop") and early:
            self.firmware.end_faults()  # the server times these itself; stop() ends them at once


def wrong_side_firmware(fw: Any) -> Any:
    """A firmware of ``fw``'s class built for the other side (its topics, its
    platform id; the per-side presets of :meth:`PlatformSpec.paper` /
    :meth:`PlatformSpec.gen2`) on the same plant, with the same config."""
    from footpad.model.spec import PlatformSpec

    other = "left" if fw.spec.side == "right" else "right"
    if getattr(fw, "generation", 1) == 2:
        return type(fw)(fw.plant, PlatformSpec.gen2(other), config=fw.config)  # type: ignore[arg-type]
    return type(fw)(fw.plant, PlatformSpec.paper(other), config=fw.config, profile=fw.profile)  # type: ignore[arg-type]
