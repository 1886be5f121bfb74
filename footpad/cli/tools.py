"""Everyday lab tools: ``list``, ``monitor``, ``record``, ``replay``, ``plot``,
``udev``, ``bench``.

Exit codes: 0 success; 1 a footpad error (message on stderr: device absent,
bad URL, unreadable file, a benchmark failed); 2 bad usage (unknown option,
missing argument); 130 interrupted (``record``; ``monitor`` treats Ctrl-C as
its normal stop and exits 0).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

import typer

from footpad.cli._common import (check_side, config_option, ctrl_c_stops, footpad_errors, load_config, name_the_file,
                                 require_platform, side_option, usage_error)

if TYPE_CHECKING:  # pragma: no cover
    from footpad.platform import Platform
    from footpad.state import PlatformState

JOINTS = ("d1", "d2", "theta", "phi", "psi")
_UNITS = ("m", "m", "rad", "rad", "rad")

ConfigOpt = config_option("Its --side platform (spec included) is used when URL is omitted.", env=True)
SideOpt = side_option()
_NO_PLATFORM = "This command opens no platform: the file is only validated (accepted for uniformity)."


def _open(url: Optional[str], config: Optional[Path], side: Optional[str], *, observe_only: bool = False) -> "Platform":
    """Open the platform a command names (URL, or --config/--side), supervised
    like every platform.  ``observe_only``: the command never commands effort
    (monitor, record); the supervisor's command watchdog arms only with a
    first command, so a device that reports an effort mode by itself (a
    firmware homing after power-up) is observed without a fault.  ``close()``
    still writes zero effort."""
    from footpad.registry import open_platform
    from footpad.tools.setup_file import resolve_options, resolve_target

    require_platform(url, config)
    check_side(side)
    target, spec, safety = resolve_target(url, config, side)
    options = resolve_options(url, config, side)
    return name_the_file(lambda: open_platform(target, spec=spec, safety=safety, **options), url, config, side)


# ---------------------------------------------------------------------------
# formatting
# ---------------------------------------------------------------------------

def _fmt(x: float, digits: int = 4) -> str:
    if x != x:
        return "-"
    return f"{x:+.{digits}f}"


def _vec(values: Any, digits: int = 4) -> str:
    return " ".join(_fmt(float(v), digits) for v in values)


def state_table(state: "PlatformState", *, url: str = "", loop_rate: float | None = None,
                sim_factor: float | None = None) -> Any:
    """A rich renderable of one state: a joint table (q, dq, effort,
    requested effort, switch, homed) and a field table (tip, wrench, mode,
    faults, active limits, loop rate, clock)."""
    from rich.console import Group
    from rich.markup import escape
    from rich.table import Table

    title = f"footpad monitor  {url}" if url else "footpad monitor"
    joints = Table(title=title, title_justify="left", expand=False)
    joints.add_column("joint")
    for col in ("q", "dq", "effort", "requested"):
        joints.add_column(col, justify="right")
    joints.add_column("switch")
    joints.add_column("homed")
    for i, name in enumerate(JOINTS):
        joints.add_row(escape(f"{name} [{_UNITS[i]}]"), _fmt(float(state.q[i])), _fmt(float(state.dq[i])),
                       _fmt(float(state.effort[i]), 3), _fmt(float(state.effort_requested[i]), 3),
                       "closed" if state.limit_switches[i] else "open", "yes" if state.homed[i] else "no")
    info = Table(show_header=False, expand=False)
    info.add_column("field")
    info.add_column("value", overflow="fold")
    info.add_row(escape("tip [m]"), _vec(state.tip))
    if state.has_wrench:
        info.add_row("wrench", _vec(state.wrench[:3], 2) + " N   " + _vec(state.wrench[3:], 3) + " Nm")
    else:
        info.add_row("wrench", "no sensor")
    info.add_row("mode", escape(state.mode.value + (f" ({state.device_state})" if state.device_state else "")))
    info.add_row("faults", escape("; ".join(str(f) for f in state.faults) or "none"))
    info.add_row("limits", escape(", ".join(state.limits_active) or "none"))
    rate = "-" if loop_rate is None else f"{loop_rate:.0f} Hz"
    if sim_factor is not None:
        rate += f"  (simulated time x{sim_factor:.2f} real time)"
    info.add_row("loop rate", rate)
    info.add_row("t, seq", f"{state.t:.3f} s   #{state.seq}")
    return Group(joints, info)


class _RateMeter:
    """New samples per second (seq increments) over a sliding window."""

    def __init__(self, window: float = 1.0) -> None:
        self.window = window
        self._hist: deque[tuple[float, int]] = deque()

    def update(self, now: float, seq: int) -> float | None:
        self._hist.append((now, seq))
        while len(self._hist) > 2 and now - self._hist[0][0] > self.window:
            self._hist.popleft()
        t0, s0 = self._hist[0]
        return (seq - s0) / (now - t0) if now > t0 else None


class _Pacer:
    """Drive a platform in real time: a lockstep twin is stepped until its
    clock catches up with the wall clock; a wall-clock backend is just
    polled every ``period`` seconds."""

    def __init__(self, platform: "Platform", poll: float) -> None:
        self.p = platform
        self.lockstep = bool(platform.capabilities.lockstep)
        self.poll = poll
        self.wall0 = time.monotonic()
        self.sim0 = platform.clock()
        self.progressed = False

    def advance(self, on_state: Any = None, max_steps: int = 2000, *, sleep: bool = True) -> "PlatformState":
        """Advance/poll once; ``on_state(state)`` is called for each new sample
        (every step of a twin).  Returns the latest state.  With
        ``sleep=False`` the caller does the waiting (:attr:`progressed` says
        whether a twin was stepped)."""
        self.progressed = False
        if self.lockstep:
            target = time.monotonic() - self.wall0
            steps = 0
            state = self.p.read()
            while self.p.clock() - self.sim0 < target and steps < max_steps:
                self.p.step()
                state = self.p.read()
                if on_state is not None:
                    on_state(state)
                steps += 1
            self.progressed = steps > 0
            if steps == 0 and sleep:
                time.sleep(min(self.poll, self.p.period))
            return state
        if sleep:
            time.sleep(self.poll)
        state = self.p.read()
        if on_state is not None:
            on_state(state)
        return state

    def sim_factor(self) -> float | None:
        wall = time.monotonic() - self.wall0
        if not self.lockstep or wall <= 0:
            return None
        return (self.p.clock() - self.sim0) / wall


# ---------------------------------------------------------------------------
# list
# ---------------------------------------------------------------------------

def list_devices(
    port: list[str] = typer.Option([], "--port", "-p", help="Also probe this serial port or pyserial URL (repeatable), e.g. a pty path."),
    netft: list[str] = typer.Option([], "--netft", help="Probe for Net F/T boxes at HOST, HOST:PORT or SUBNET (e.g. 192.168.1.0/24; repeatable; opt-in)."),
    all_ports: bool = typer.Option(False, "--all-ports", help="Probe every serial port, not only ST-Link/STM32 CDC ones."),
    scan: bool = typer.Option(True, "--scan/--no-scan", help="Scan the USB serial ports (off: only --port and --netft)."),
    probe: bool = typer.Option(True, "--probe/--no-probe", help="Ask each port for its rosserial topics (off: list USB ids only)."),
    baud: int = typer.Option(230400, "--baud", min=1, help="Baud rate for probing (first generation 230400; a silent port is asked again at the second generation's 921600)."),
    timeout: float = typer.Option(1.5, "--timeout", min=0.0, help="Seconds to wait for each port's answer."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per device instead of a table."),
    config: Optional[Path] = config_option("Also probe its stm32: ports and its \\[sensor] box."),
) -> None:
    """Find platforms and Net F/T boxes; print the URL to use for each.

    Scans USB serial ports with the firmware's ids (ST-Link VCP 0483:374b,
    STM32 CDC 0483:5740), probes each for the rosserial handshake to tell the
    side and message type, and (opt-in, --netft) asks hosts or a subnet for one
    RDT sample.  Exit 0 even when nothing is found (the table says so)."""
    from footpad.tools.discovery import discover

    port, netft = list(port), list(netft)
    if config is not None:
        from footpad.tools.setup_file import load_setup
        from footpad.registry import parse_url

        setup = load_setup(config)
        for side in setup.sides:
            parsed = parse_url(setup.platform(side).url)
            if parsed.scheme == "stm32" and parsed.target not in port:
                port.append(parsed.target)
        if setup.sensor is not None:
            netft.append(f"{setup.sensor.host}:{setup.sensor.port}")
    devices = discover(ports=port, scan=scan, all_ports=all_ports, probe=probe, netft=netft, baud=baud,
                       timeout=timeout)
    if as_json:
        for d in devices:
            typer.echo(json.dumps({
                "kind": d.kind, "address": d.address, "url": d.url, "side": d.side, "generation": d.generation,
                "message_type": d.message_type,
                "md5": d.md5, "serial_number": d.serial_number,
                "vid": None if d.vid is None else f"{d.vid:04x}", "pid": None if d.pid is None else f"{d.pid:04x}",
                "status": d.status, "use": d.use, "topics": list(d.topics), "details": d.details,
            }))
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(width=160)
    if not devices:
        console.print("no platform or sensor found.  Plug a platform in (ST-Link VCP 0483:374b or STM32 CDC 0483:5740), "
                      "probe a port with --port PATH, or look for Net F/T boxes with --netft SUBNET.")
        return
    table = Table(title="footpad devices", title_justify="left")
    for col in ("kind", "address", "side", "gen", "message type", "USB id", "serial", "status", "use"):
        table.add_column(col, overflow="fold")
    for d in devices:
        usb = f"{d.vid:04x}:{d.pid:04x}" if d.vid is not None and d.pid is not None else "-"
        gen = str(d.generation) if d.generation is not None else "-"
        table.add_row(*(escape(str(c)) for c in (d.kind, d.address, d.side or "-", gen, d.message_type or "-", usb,
                                                  d.serial_number or "-", d.status, d.use or "-")))
    console.print(table)
    serials = {d.side: d.serial_number for d in devices if d.side and d.serial_number}
    if serials:
        args = " ".join(f"--{s} {n}" for s, n in sorted(serials.items()))
        console.print(escape(f"stable names: footpad udev {args}"))


# ---------------------------------------------------------------------------
# monitor
# ---------------------------------------------------------------------------

def monitor(
    url: Optional[str] = typer.Argument(None, help="Platform URL, e.g. sim://right?homed=1 or stm32:/dev/footpad-right?side=right."),
    config: Optional[Path] = ConfigOpt,
    side: Optional[str] = SideOpt,
    duration: Optional[float] = typer.Option(None, "--duration", "-d", min=0.0, help="Stop after S seconds (default: until Ctrl-C)."),
    rate: float = typer.Option(10.0, "--rate", "-r", min=0.5, max=100.0, help="Display refresh rate [Hz]."),
    foxglove: bool = typer.Option(False, "--foxglove", help="Also serve a Foxglove live view (WebSocket; docs/foxglove.md)."),
    port: int = typer.Option(8765, "--port", min=0, max=65535, help="Foxglove live view TCP port (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address the Foxglove live view binds (default loopback only; 0.0.0.0 exposes it)."),
    view_rate: float = typer.Option(50.0, "--view-rate", min=1.0, max=1000.0, help="Samples per second sent to Foxglove [Hz] (decimated from the control rate; fault and mode changes always sent)."),
) -> None:
    """Live state table: q, tip, wrench, effort, mode, faults, loop rate.

    Refreshes in place; commands no effort.  A lockstep twin is run in real
    time.  Ctrl-C stops (exit 0).  With --foxglove the platform is also
    streamed to Foxglove (ws://HOST:PORT; layout docs/foxglove-layout.json)."""
    import contextlib

    from rich.console import Console
    from rich.live import Live

    console = Console()
    with _open(url, config, side, observe_only=True) as p, contextlib.ExitStack() as views:
        if foxglove:
            from footpad.tools.live_view import LiveView

            view = views.enter_context(LiveView(host=host, port=port, rate=view_rate))
            view.add_platform(p)
            console.print(f"Foxglove live view: {view.url} (Foxglove: Open connection -> Foxglove WebSocket)",
                          markup=False, highlight=False)
        pacer = _Pacer(p, poll=min(0.01, 1.0 / rate))
        meter = _RateMeter()
        state = p.read()
        loop_rate: float | None = None
        next_draw = time.monotonic()
        t_end = None if duration is None else time.monotonic() + duration
        try:
            with Live(state_table(state, url=p.url), console=console, refresh_per_second=rate,
                      auto_refresh=False, transient=False) as live:
                while t_end is None or time.monotonic() < t_end:
                    state = pacer.advance()
                    now = time.monotonic()
                    loop_rate = meter.update(now, state.seq)
                    if now >= next_draw:
                        live.update(state_table(state, url=p.url, loop_rate=loop_rate, sim_factor=pacer.sim_factor()),
                                    refresh=True)
                        next_draw = now + 1.0 / rate
                live.update(state_table(state, url=p.url, loop_rate=loop_rate, sim_factor=pacer.sim_factor()),
                            refresh=True)
        except KeyboardInterrupt:
            console.print("monitor stopped")


# ---------------------------------------------------------------------------
# record / replay / plot
# ---------------------------------------------------------------------------

def _open_many(urls: list[str], config: Optional[Path], side: Optional[str]) -> list["Platform"]:
    """Open one or two platforms for an observing command (URLs, or the
    setup file's platforms: ``side`` or every configured one)."""
    from footpad.tools.setup_file import ENV_VAR, load_setup, resolve_target
    from footpad.errors import FootpadError, URLError
    from footpad.registry import open_platform

    if len(urls) > 2:
        raise typer.BadParameter("give at most two URLs (a left and a right platform)", param_hint="URL")
    setup = None
    targets: list[tuple[str, Any, Optional[str]]]  # url, spec, the setup file's side (None: a URL given)
    if urls:
        targets = [(*resolve_target(u, config, side)[:2], None) for u in urls]
    else:
        require_platform(None, config)
        setup = load_setup(config if config is not None else os.environ[ENV_VAR])
        cfgs = [setup.platform(side)] if side is not None else [setup.platform(s) for s in setup.sides]
        if not cfgs:
            setup.platform()  # raises "no platform configured"
        targets = [(c.url, c.spec, c.side) for c in cfgs]
    platforms: list["Platform"] = []
    try:
        for url, spec, file_side in targets:
            try:
                platforms.append(open_platform(url, spec=spec))
            except URLError as exc:
                if setup is None or file_side is None:
                    raise
                raise setup.url_error(file_side, exc) from None
        sides = [p.spec.side for p in platforms]
        if len(set(sides)) != len(sides):
            raise FootpadError(f"two platforms of the {sides[0]} side; record a left and a right platform")
    except BaseException:
        for p in platforms:
            p.close()
        raise
    return platforms


def record(
    url: Optional[list[str]] = typer.Argument(None, help="Platform URL, or a left and a right URL (or use --config)."),
    out: Path = typer.Option(..., "--out", "-o", help="MCAP file to write (e.g. run.mcap)."),
    config: Optional[Path] = config_option("Its platforms (specs included) are recorded when URL is omitted.", env=True),
    side: Optional[str] = side_option("Record only this platform of --config (default: every platform it names)."),
    duration: float = typer.Option(10.0, "--duration", "-d", min=0.0, help="Seconds to record."),
    rate: float = typer.Option(1000.0, "--rate", "-r", min=1.0, help="Poll rate for wall-clock backends [Hz] (a twin records every control step)."),
) -> None:
    """Record platform state and faults to an MCAP file.

    Records one platform, or both feet (two URLs, or a setup file naming both),
    for --duration seconds and commands no effort; the specs are stored inside
    the file.  Read it back with `footpad replay` or any MCAP viewer."""
    import contextlib

    from footpad.tools.recording import Recorder

    check_side(side)
    interrupted = False
    spans: dict[str, list[float]] = {}  # side -> [first t, last t] of the recorded states [s, platform clock]
    with contextlib.ExitStack() as stack:
        platforms = [stack.enter_context(p) for p in _open_many(list(url or []), config, side)]
        meta = {"url": " ".join(p.url for p in platforms), "side": ",".join(p.spec.side for p in platforms),
                "command": "footpad record"}
        with Recorder(out, metadata=meta) as rec:
            pacers, callbacks = [], []
            for p in platforms:
                side_name = p.spec.side
                rec.add_attachment(f"spec-{side_name}.toml", p.spec.to_toml().encode("utf-8"), "application/toml")
                rec.set_spec(side_name, p.spec)  # the Foxglove channels' frames and robot description
                last_seq = {"seq": None}

                def on_state(s: "PlatformState", side_name: str = side_name, last_seq: dict = last_seq) -> None:
                    if s.seq != last_seq["seq"]:
                        last_seq["seq"] = s.seq
                        rec.write_state(side_name, s)
                        span = spans.setdefault(side_name, [s.t, s.t])
                        span[1] = s.t

                on_state(p.read())
                pacers.append(_Pacer(p, poll=1.0 / rate))
                callbacks.append(on_state)
            poll = min(1.0 / rate, min(p.period for p in platforms))
            t_end = time.monotonic() + duration
            # Ctrl-C stops between samples: every sample written is in the summary's span too
            with ctrl_c_stops() as stop:
                while time.monotonic() < t_end and not stop.is_set():
                    stepped = False
                    for pacer, cb in zip(pacers, callbacks):
                        pacer.advance(cb, sleep=False)
                        stepped |= pacer.progressed
                    if not stepped:
                        time.sleep(poll if all(pc.lockstep for pc in pacers) else 1.0 / rate)
                interrupted = stop.is_set()  # the recorder and the platforms still close properly
            counts = dict(rec.counts)
    summary = record_summary(out, counts, spans)
    if interrupted:
        typer.echo(f"footpad: interrupted; the recording is complete and valid: {summary}", err=True)
        raise typer.Exit(130)
    typer.echo(f"recorded {summary}")


def record_summary(out: Path, counts: dict[str, int], spans: dict[str, list[float]]) -> str:
    """One line on what a recording holds: messages, state samples and the
    platform-clock span [s] per side, and the file; the messages of the
    Foxglove channels (docs/foxglove.md) are counted apart."""
    own = {k: v for k, v in counts.items() if k.rsplit("/", 1)[-1] in ("state", "command", "faults", "arm")}
    n = sum(own.values())
    sides = []
    for side_name, (t0, t1) in sorted(spans.items()):
        samples = counts.get(f"/footpad/{side_name}/state", 0)
        sides.append(f"{side_name}: {samples} samples over {t1 - t0:.3f} s")
    topics = ", ".join(f"{k} {v}" for k, v in sorted(own.items()))
    fox = sum(counts.values()) - n
    extra = f"; + {fox} messages on the Foxglove channels" if fox else ""
    return f"{n} messages to {out} ({'; '.join(sides) or 'no samples'}; {topics}{extra})"


def _json_value(value: Any) -> Any:
    import dataclasses

    import numpy as np

    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _json_value(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return [None if (isinstance(v, float) and v != v) else v for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if hasattr(value, "value") and isinstance(getattr(value, "value"), str):  # enums
        return value.value
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, float) and math.isinf(value):
        return 1e999 if value > 0 else -1e999
    return value


def replay(
    file: Path = typer.Argument(..., help="A recording (MCAP) made by `footpad record` or footpad.tools.recording.Recorder."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Also render the main signals to this PNG."),
    rows: int = typer.Option(20, "--rows", "-n", min=0, help="State rows to print (evenly spaced; 0 = every sample)."),
    as_json: bool = typer.Option(False, "--json", help="Print every message as one JSON line (in recorded order)."),
    config: Optional[Path] = config_option(_NO_PLATFORM + " The recording carries its own specs."),
) -> None:
    """Print (or plot) a recording.

    Shows a per-channel summary and a table of states, or every message as
    JSON lines with --json; --plot renders the main signals to a PNG.  Opens
    no platform (--config is only validated)."""
    from footpad.tools.recording import read_recording, recording_info

    load_config(config)

    info = recording_info(file)
    samples = list(read_recording(file))
    if as_json:
        for s in samples:
            typer.echo(json.dumps({"topic": s.topic, "log_time": s.log_time, "sequence": s.sequence,
                                   "value": _json_value(s.value)}))
    else:
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        console = Console(width=160)
        summary = Table(title=escape(f"{file}  ({info.duration:.2f} s wall clock)"), title_justify="left")
        summary.add_column("topic")
        summary.add_column("messages", justify="right")
        for topic, n in sorted(info.counts.items()):
            summary.add_row(topic, str(n))
        console.print(summary)
        if info.metadata:
            console.print(escape("metadata: " + ", ".join(f"{k}={v}" for k, v in sorted(info.metadata.items()))))
        if info.attachments:
            console.print(escape("attachments: " + ", ".join(info.attachments)))
        states = [s for s in samples if s.kind == "state"]
        if states:
            if rows == 0 or len(states) <= rows:
                pick = states
            elif rows == 1:
                pick = states[:1]
            else:
                pick = [states[round(i * (len(states) - 1) / (rows - 1))] for i in range(rows)]
            table = Table(title="states", title_justify="left")
            for col in ("side", "t [s]", "seq", "mode", "q (d1 d2 theta phi psi)", "tip [m]", "effort", "faults"):
                table.add_column(escape(col))
            for s in pick:
                v = s.value
                table.add_row(s.side, f"{v.t:.4f}", str(v.seq), v.mode.value, _vec(v.q), _vec(v.tip), _vec(v.effort, 3),
                              str(len(v.faults)))
            console.print(table)
        for s in samples:
            if s.kind == "faults":
                fl = "; ".join(str(f) for f in s.value.faults) or "cleared"
                console.print(escape(f"faults {s.side} t={s.value.t:.3f} s: {fl}"))
    if plot is not None:
        plot_recording(file, plot)
        typer.echo(f"plot written to {plot}", err=as_json)


def plot_recording(path: Path, out: Path) -> Path:
    """Render a recording's main signals to a PNG (matplotlib, Agg): per
    side joint positions, tip position, applied vs requested effort, wrench."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from footpad.errors import FootpadError
    from footpad.tools.recording import read_recording

    by_side: dict[str, list[Any]] = {}
    for s in read_recording(path, kinds=("state",)):
        by_side.setdefault(s.side, []).append(s.value)
    if not by_side:
        raise FootpadError(f"{path} holds no platform states to plot")
    sides = [s for s in ("left", "right") if s in by_side]
    fig, axes = plt.subplots(4, len(sides), figsize=(7 * len(sides), 11), squeeze=False, sharex="col")
    for col, side in enumerate(sides):
        st = by_side[side]
        t = np.array([s.t for s in st])
        q = np.array([s.q for s in st])
        tip = np.array([s.tip for s in st])
        eff = np.array([s.effort for s in st])
        req = np.array([s.effort_requested for s in st])
        wr = np.array([s.wrench for s in st])
        ax = axes[0][col]
        for i, name in enumerate(JOINTS):
            ax.plot(t, q[:, i], label=f"{name} [{_UNITS[i]}]")
        ax.set_title(f"{side}: joint positions")
        ax.legend(fontsize=7, ncol=5)
        ax = axes[1][col]
        for i, name in enumerate("xyz"):
            ax.plot(t, tip[:, i], label=name)
        ax.set_title("pedal tip [m]")
        ax.legend(fontsize=7)
        ax = axes[2][col]
        drawn = False
        for i, name in enumerate(JOINTS):
            if np.any(eff[:, i]) or np.any(req[:, i]):
                line, = ax.plot(t, eff[:, i], label=f"{name} applied")
                ax.plot(t, req[:, i], "--", color=line.get_color(), label=f"{name} requested")
                drawn = True
        if drawn:
            ax.set_title("joint effort [N, Nm] (solid applied, dashed requested)")
            ax.legend(fontsize=7, ncol=3)
        else:
            ax.plot(t, np.zeros_like(t), color="grey")
            ax.set_title("joint effort [N, Nm]: zero throughout")
        ax = axes[3][col]
        if np.any(np.isfinite(wr)):
            for i, name in enumerate(("Fx", "Fy", "Fz")):
                ax.plot(t, wr[:, i], label=f"{name} [N]")
            ax.legend(fontsize=7)
            ax.set_title("foot wrench (forces)")
        else:
            ax.set_title("foot wrench: no sensor")
        ax.set_xlabel("t [s] (platform clock)")
        for a in axes[:, col]:
            a.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(out)
    try:
        fig.savefig(out, dpi=90)
    except OSError as exc:
        raise FootpadError(f"cannot write {out}: {exc.strerror}") from None
    finally:
        plt.close(fig)
    return out


def plot(
    file: Path = typer.Argument(..., help="A recording (MCAP)."),
    out: Path = typer.Option(..., "--out", "-o", help="PNG to write."),
    config: Optional[Path] = config_option(_NO_PLATFORM + " The recording carries its own specs."),
) -> None:
    """Plot a recording's main signals to a PNG.

    Joint positions, tip, applied and requested effort, and wrench, per side
    (matplotlib, no display needed).  Opens no platform (--config is only
    validated)."""
    load_config(config)
    plot_recording(file, out)
    typer.echo(f"plot written to {out}")


# ---------------------------------------------------------------------------
# udev
# ---------------------------------------------------------------------------

def udev(
    left: Optional[str] = typer.Option(None, "--left", help="USB serial number of the left board (see `footpad list`)."),
    right: Optional[str] = typer.Option(None, "--right", help="USB serial number of the right board."),
    group: str = typer.Option("dialout", "--group", "-g", help="Group given read/write access (MODE 0660); see docs/cli.md."),
    native_cdc: bool = typer.Option(False, "--native-cdc", help="Boards enumerate as STM32 native USB CDC (0483:5740) instead of the ST-Link VCP (0483:374b)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the rules to this file instead of stdout."),
    config: Optional[Path] = config_option("Take the boards' serials from its usb_serial keys (\\[left] / \\[right]); "
                                           "--left / --right win. Opens no platform."),
) -> None:
    """Print udev rules for stable /dev/footpad-left and /dev/footpad-right.

    Boards are matched by USB serial number (--left/--right, or the
    usb_serial keys of a --config setup file); access is MODE 0660 for one
    group (never world-writable).  The rules go to stdout (or --out), the
    install commands to stderr."""
    from footpad.tools.udev import NATIVE_CDC, RULES_FILENAME, STLINK_VCP, install_commands, render_rules

    setup = load_config(config)
    if setup is not None:
        for name in setup.sides:
            serial = setup.platform(name).usb_serial
            if name == "left" and left is None:
                left = serial
            elif name == "right" and right is None:
                right = serial
    if left is None and right is None:
        where = (f"; {config} has no usb_serial key in [left] or [right]" if setup is not None else "")
        raise typer.BadParameter("give --left SERIAL and/or --right SERIAL (serials: `footpad list`)" + where,
                                 param_hint="--left/--right")
    ids = NATIVE_CDC if native_cdc else STLINK_VCP
    text = render_rules(left, right, group=group, vendor_id=ids[0], product_id=ids[1])
    if out is not None:
        from footpad.errors import FootpadError

        try:
            Path(out).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise FootpadError(f"cannot write {out}: {exc.strerror}") from None
        typer.echo(f"# rules written to {out}", err=True)
        rules_file = str(out)
    else:
        typer.echo(text, nl=False)
        rules_file = RULES_FILENAME
    typer.echo("", err=True)
    typer.echo("# install (save the rules above as " + rules_file + " first when printed):", err=True)
    for cmd in install_commands(rules_file, group=group):
        typer.echo("#   " + cmd, err=True)


# ---------------------------------------------------------------------------
# bench
# ---------------------------------------------------------------------------

def _default_bench_dir() -> Path:
    return Path(__file__).resolve().parents[2] / "benchmarks"


def bench(
    only: list[str] = typer.Option([], "--only", help="Run only scripts whose name contains this (repeatable)."),
    directory: Optional[Path] = typer.Option(None, "--dir", help="Benchmark directory (default: benchmarks/ of the footpad source tree)."),
    full: bool = typer.Option(False, "--full", help="Full runs instead of --quick."),
    list_only: bool = typer.Option(False, "--list", help="List the scripts and exit."),
    timeout: float = typer.Option(600.0, "--timeout", min=1.0, help="Seconds allowed per script."),
    config: Optional[Path] = config_option(_NO_PLATFORM + " The scripts run on their own twins."),
) -> None:
    """Run the benchmark scripts and print their tables.

    Runs every benchmarks/*.py with --quick (unless --full).  Exit 1 when a
    script fails or times out.  Opens no platform (--config is only
    validated)."""
    from footpad.errors import FootpadError

    load_config(config)

    folder = directory or _default_bench_dir()
    if not folder.is_dir():
        raise FootpadError(f"no benchmark directory at {folder}; run from a source checkout or pass --dir")
    scripts = sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))
    if only:
        chosen = [p for p in scripts if any(o in p.stem for o in only)]
        if scripts and not chosen:
            raise usage_error(f"{', '.join(only)} matches none of {', '.join(p.stem for p in scripts)}", "--only")
        scripts = chosen
    if not scripts:
        raise FootpadError(f"no benchmark scripts in {folder}")
    if list_only:
        for p in scripts:
            typer.echo(p.name)
        return
    failed = []
    for p in scripts:
        cmd = [sys.executable, str(p)] + ([] if full else ["--quick"])
        typer.echo(f"== {p.name} ({'full' if full else 'quick'}) ==")
        start = time.monotonic()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=folder.parent)
        except subprocess.TimeoutExpired:
            typer.echo(f"   timed out after {timeout:g} s", err=True)
            failed.append(p.name)
            continue
        typer.echo(proc.stdout.rstrip())
        if proc.returncode != 0:
            typer.echo(proc.stderr.rstrip(), err=True)
            typer.echo(f"   failed with exit code {proc.returncode}", err=True)
            failed.append(p.name)
        else:
            typer.echo(f"   ({time.monotonic() - start:.1f} s)")
    if failed:
        raise FootpadError(f"{len(failed)} benchmark(s) failed: {', '.join(failed)}")


# ---------------------------------------------------------------------------

def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("list")(footpad_errors(list_devices))
    app.command("monitor")(footpad_errors(monitor))
    app.command("record")(footpad_errors(record))
    app.command("replay")(footpad_errors(replay))
    app.command("plot")(footpad_errors(plot))
    app.command("udev")(footpad_errors(udev))
    app.command("bench")(footpad_errors(bench))
