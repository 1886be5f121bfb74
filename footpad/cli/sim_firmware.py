"""``footpad sim firmware``: run the virtual first-generation STM32 firmware.

    footpad sim firmware --side right --port pty
    footpad sim firmware --side left --port socket://127.0.0.1:7001
    footpad sim firmware --generation 2 --side right --port pty   # 5_axis_platform, 921600 baud
    footpad sim firmware --config bench.toml --side right   # that side's spec
    footpad sim firmware --port pty --link /tmp/fw --faults faults.toml   # play fw_* faults

prints the ``stm32:`` URL to open (``footpad.open(url)`` in another
process) and runs until Ctrl-C.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Optional

import typer

from footpad.cli._common import config_option, footpad_errors, load_config, setup_spec, usage_error


def _port_ok(port: str) -> bool:
    """``port`` is ``"pty"`` or ``socket://127.0.0.1:PORT`` (also ``localhost``) with PORT in 0..65535."""
    if port == "pty":
        return True
    if not port.startswith("socket://"):
        return False
    host, _, number = port[len("socket://"):].rpartition(":")
    return host in ("127.0.0.1", "localhost", "") and number.isdigit() and int(number) <= 65535


def register(app: typer.Typer) -> None:
    """Add the ``firmware`` command to the ``sim`` sub-app ``app``."""

    @app.command("firmware")
    @footpad_errors
    def firmware(
        side: Optional[str] = typer.Option(None, "--side", help="Platform side: right or left (default right; with "
                                           "--config the file's only platform, required when it has both)."),
        config: Optional[Path] = config_option("Emulate the --side platform with its spec (geometry, drive, "
                                               "sensing, firmware map); the URL in the file is not used."),
        port: str = typer.Option("pty", "--port", help="'pty' or 'socket://127.0.0.1:PORT' (PORT 0 = any free)."),
        baud: int = typer.Option(230400, "--baud", min=1, help="UART baud rate the output is paced to (8N1)."),
        link: Optional[str] = typer.Option(None, "--link", help="Keep a symlink to the pty at this path "
                                           "(like a udev rule's /dev/footpad-right)."),
        plant: str = typer.Option("twin", "--plant", help="'twin' (pybullet) or 'simple' (numpy, no gravity)."),
        boot_state: str = typer.Option("homing", "--boot-state", help="State after power-up: homing, centering "
                                       "or normal (the real firmware starts in homing)."),
        timer_scale: float = typer.Option(1.0, "--timer-scale", help="Scale the rosserial timers (2.5 s time "
                                          "requests, 11 s sync timeout)."),
        stamp: str = typer.Option("sync", "--stamp", help="FootOutputMsg stamp: 'sync' (host-synced, like the "
                                  "firmware) or 'monotonic' (time.monotonic(), for latency benchmarks).", hidden=True),
        duration: float = typer.Option(0.0, "--duration", help="Stop after this many seconds (0 = until Ctrl-C).",
                                       hidden=True),
        generation: int = typer.Option(1, "--generation", min=1, max=2, help="Firmware generation: 1 (the paper's, "
                                       "230400 baud) or 2 (5_axis_platform: five motors, services, parameters; "
                                       "921600 baud unless --baud is given; boots in emergency)."),
        faults: Optional[Path] = typer.Option(None, "--faults", help="Play this fault script (TOML \\[\\[fault]] "
                                              "tables, see footpad.sim.faults; fw_* kinds) against the firmware, "
                                              "its clock starting when the firmware starts. Use --link with "
                                              "fw_unplug on a pty (the replugged pty is a new device)."),
    ) -> None:
        """Serve a virtual STM32 firmware on a pty or TCP port until Ctrl-C."""
        from footpad.drivers.rosserial import gen1
        from footpad.sim.rosserial.firmware import FirmwareConfig, VirtualFirmware
        from footpad.sim.rosserial.plant import SimplePlant
        from footpad.sim.rosserial.serial_port import FirmwareServer
        from footpad.model.spec import PlatformSpec

        if side is not None and side not in ("right", "left"):
            raise typer.BadParameter(f"--side must be right or left, got {side!r}")
        if plant not in ("twin", "simple"):
            raise typer.BadParameter(f"--plant must be twin or simple, got {plant!r}")
        if generation == 2:
            from footpad.drivers.rosserial import gen2

            baud = gen2.BAUD if baud == 230400 else baud  # the option's default is gen 1's rate
            boot_state = "emergency" if boot_state == "homing" else boot_state  # gen 2 boots in emergency
            if boot_state not in gen2.STATE_CODES:
                raise typer.BadParameter(f"--boot-state must be one of {', '.join(gen2.STATE_CODES)} with "
                                         f"--generation 2, got {boot_state!r}")
        elif boot_state not in gen1.STATE_CODES:
            raise typer.BadParameter(f"--boot-state must be one of {', '.join(gen1.STATE_CODES)}, got {boot_state!r}")
        if stamp not in ("sync", "monotonic"):
            raise typer.BadParameter("--stamp must be sync or monotonic")
        if not timer_scale > 0:
            raise typer.BadParameter("--timer-scale must be positive")
        script = None
        if faults is not None:
            from footpad.errors import ConfigError
            from footpad.sim.faults import FW_KINDS, FaultScript

            script = FaultScript.load(faults)
            other = script.kinds_outside(FW_KINDS)
            if other:
                raise ConfigError(f"{faults}: fault kind(s) {', '.join(other)} are not firmware faults; "
                                  f"footpad sim firmware plays {', '.join(FW_KINDS)}")
            if generation == 1 and any(f.kind == "fw_emergency" for f in script.faults):
                raise ConfigError(f"{faults}: fw_emergency needs --generation 2 (the first-generation firmware "
                                  "has no emergency state)")
        if not _port_ok(port):
            raise usage_error(f"must be 'pty' or 'socket://127.0.0.1:PORT' (PORT 0..65535, 0 = any free), "
                              f"got {port!r}", "--port")
        setup = load_config(config)
        if setup is not None:
            spec = setup_spec(setup, side)
            side = spec.side
        else:
            side = side or "right"
            spec = PlatformSpec.gen2(side) if generation == 2 else PlatformSpec.paper(side)  # type: ignore[arg-type]
        if plant == "twin":
            from footpad.sim.twin import Twin

            the_plant = Twin(spec)
        else:
            the_plant = SimplePlant(spec)  # type: ignore[assignment]
        fw: Any
        if generation == 2:
            from footpad.sim.rosserial.firmware_gen2 import Firmware2Config, VirtualFirmware2

            fw = VirtualFirmware2(the_plant, spec, config=Firmware2Config(
                baud=baud, boot_state=gen2.STATE_CODES[boot_state], timer_scale=timer_scale, stamp=stamp))
        else:
            fw_config = FirmwareConfig(baud=baud, boot_state=gen1.STATE_CODES[boot_state], timer_scale=timer_scale,
                                       stamp=stamp)
            fw = VirtualFirmware(the_plant, spec, config=fw_config)
        try:
            server = FirmwareServer(fw, port, baud=baud, link=link)
        except OSError as exc:
            from footpad.errors import LinkError

            raise LinkError(f"cannot serve on {port}: {exc}; pick a free port (socket://127.0.0.1:0 = any)") from None
        with server:
            typer.echo(server.platform_url() + ("" if baud in (230400, 921600) else f"&baud={baud}"))
            typer.echo(f"virtual {side} firmware, generation {generation} ({plant} plant, {baud} baud) on "
                       f"{server.url}; Ctrl-C to stop", err=True)
            if setup is not None:
                typer.echo(f"spec: {spec.name or spec.side} ({setup.platform(side).spec_source}) from {config}",
                           err=True)
            deadline = time.monotonic() + duration if duration > 0 else None
            player = None
            if script is not None:
                from footpad.sim.faults import FaultPlayer

                player = FaultPlayer(script, firmware=server).start()
                typer.echo(f"playing {len(script.faults)} fault(s) from {faults}", err=True)
            try:
                while deadline is None or time.monotonic() < deadline:
                    time.sleep(0.1 if deadline is None else min(0.1, max(0.0, deadline - time.monotonic())))
            finally:
                if player is not None:
                    player.stop()
                    for pf in player.played:
                        typer.echo(f"fault {pf.fault.kind} at {pf.began - (player.t0 or 0.0):.3f} s"
                                   + (f": {pf.error}" if pf.error else ""), err=True)
                fw = server.firmware  # a fw_wrong_side fault may have flashed (and restored) another build
                s = fw.stats
                typer.echo(f"sent {s.telemetry} telemetry frames, {s.inputs} inputs received, "
                           f"{s.time_replies} time replies, state {fw.state_name}", err=True)
                close = getattr(the_plant, "close", None)
                if close is not None:
                    close()
