"""``footpad sim netft``: run an emulated ATI Net F/T box streaming a test wrench."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Optional

import typer

from footpad.cli._common import config_option, footpad_errors, load_config


def test_wrench(t0: float | None = None):  # type: ignore[no-untyped-def]
    """A slowly varying test load [N, N m]: Fz = -(20 + 10 sin(2 pi 0.5 t)) N, small Fx/Tx/Ty."""
    start = time.monotonic() if t0 is None else t0

    def wrench() -> tuple[float, ...]:
        t = time.monotonic() - start
        s = math.sin(2 * math.pi * 0.5 * t)
        c = math.cos(2 * math.pi * 0.5 * t)
        return (2.0 * c, 1.0 * s, -(20.0 + 10.0 * s), 0.2 * s, -0.1 * c, 0.0)

    return wrench


def register(app: typer.Typer) -> None:
    """Add the ``netft`` command to the ``sim`` sub-app ``app``."""

    @app.command("netft")
    @footpad_errors
    def netft(
        port: Optional[int] = typer.Option(None, "--port", min=0, max=65535, help="RDT UDP port (0 = pick a free one; default: the "
                                           "--config sensor's port, else 49152)."),
        cal_port: int = typer.Option(49151, "--cal-port", min=0, max=65535, help="READCALINFO TCP port (0 = pick a free one)."),
        http_port: Optional[int] = typer.Option(None, "--http-port", min=0, max=65535, help="Serve netftapi2.xml on this TCP port."),
        host: str = typer.Option("127.0.0.1", "--host", help="Bind address (loopback by default)."),
        rate: Optional[float] = typer.Option(None, "--rate", help="RDT output rate [Hz], at most the internal 7000 Hz "
                                             "(default: the --config sensor's rate, else 7000)."),
        buffer_size: int = typer.Option(1, "--buffer", help="Records per datagram in buffered mode (1..40)."),
        duration: float = typer.Option(0.0, "--duration", help="Stop after this many seconds (0 = until Ctrl-C).",
                                       hidden=True),
        faults: Optional[Path] = typer.Option(None, "--faults", help="Play this fault script (TOML \\[\\[fault]] tables, "
                                              "see footpad.sim.faults; netft_* kinds) against the box, its clock "
                                              "starting when the box starts."),
        config: Optional[Path] = config_option("Emulate its \\[sensor] box: its UDP port and streaming rate (explicit "
                                               "--port/--rate win); the box still binds --host (loopback), not "
                                               "the sensor's host address."),
    ) -> None:
        """Run an emulated Net F/T box (RDT on UDP, READCALINFO on TCP) until Ctrl-C."""
        from footpad.errors import ConfigError
        from footpad.errors import LinkError
        from footpad.sim.netft.box import NetFTBox

        setup = load_config(config)
        if setup is not None:
            if setup.sensor is None:
                raise ConfigError(f"{config} has no [sensor] table; add one (kind = \"netft\", host, port) "
                                  "or drop --config")
            port = setup.sensor.port if port is None else port
            rate = setup.sensor.rate if rate is None else rate
        port = 49152 if port is None else port
        rate = 7000.0 if rate is None else rate

        if not 0 < rate <= 7000.0:
            raise typer.BadParameter(f"--rate must be in (0, 7000] Hz, got {rate}")
        script = None
        if faults is not None:
            from footpad.sim.faults import NETFT_KINDS, FaultScript

            script = FaultScript.load(faults)
            other = script.kinds_outside(NETFT_KINDS)
            if other:
                raise ConfigError(f"{faults}: fault kind(s) {', '.join(other)} need an I/O node; "
                                  f"footpad sim netft plays {', '.join(NETFT_KINDS)}")
        try:
            box = NetFTBox(test_wrench(), host=host, port=port, cal_port=cal_port, http_port=http_port,
                           rdt_rate=rate, buffer_size=buffer_size)
        except OSError as exc:
            raise LinkError(f"cannot bind the emulated Net F/T box on {host} (ports {port}/{cal_port}): {exc}; "
                            "pick free ports with --port/--cal-port (0 = any)") from None
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
        with box:
            h, p = box.address
            ch, cp = box.cal_address  # type: ignore[misc]
            typer.echo(f"RDT udp {h} {p}")
            typer.echo(f"READCALINFO tcp {ch} {cp}")
            if box.http_address is not None:
                hh, hp = box.http_address
                typer.echo(f"HTTP http://{hh}:{hp}/netftapi2.xml")
            typer.echo(f"emulated Net F/T box streaming a test wrench at {box.internal_rate / box.stride:g} Hz "
                       f"({box.calinfo.force_unit}, {box.calinfo.torque_unit}); Ctrl-C to stop", err=True)
            deadline = time.monotonic() + duration if duration > 0 else None
            player = None
            if script is not None:
                from footpad.sim.faults import FaultPlayer

                player = FaultPlayer(script, box=box).start()
                typer.echo(f"playing {len(script.faults)} fault(s) from {faults}", err=True)
            try:
                while deadline is None or time.monotonic() < deadline:
                    time.sleep(0.05 if deadline is None else min(0.05, max(0.0, deadline - time.monotonic())))
            finally:
                if player is not None:
                    player.stop()
                    for pf in player.played:
                        typer.echo(f"fault {pf.fault.kind} at {pf.began - (player.t0 or 0.0):.3f} s"
                                   + (f": {pf.error}" if pf.error else ""), err=True)
                s = box.stats
                typer.echo(f"sent {s.datagrams_sent} datagrams ({s.records_sent} records), "
                           f"{s.late_skipped} records skipped late, {s.skipped} dropped on purpose", err=True)
