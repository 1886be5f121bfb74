"""Driver call times: LS7366R reads, ESCON set values, direct-platform cycle (issue 8).

    python benchmarks/bench_drivers.py [--quick]

Rows:

* ``LS7366R.read_count`` on the emulated chip (one 5-byte ``xfer2``): the
  driver + emulator cost; a real spidev transfer adds the kernel / SPI time.
* ``EsconChannel.set_current`` over Modbus TCP on loopback (one
  write-register request to the in-process pymodbus server with the ESCON
  models), and ``EsconGroup.set_currents`` for three amplifiers (one
  write-registers request).
* the same set value over CANopen on python-can's virtual bus (one RPDO;
  no reply is awaited, so this is the send cost).
* the direct platform's cycle in emulated mode: ``read()`` (three counter
  reads, ready / switch / monitor / potentiometer inputs, Net F/T latest
  sample) plus ``command_effort()`` to all three amplifiers; the plant
  (twin) step is excluded (lockstep ``step()`` runs outside the timed
  part).  Goal: < 1 ms median.

Columns: median and p99 of per-call wall times [us], the goal, goal / median
(>= 1 meets it).  The machine is shared: figures vary with the load.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform as _platform
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _time(fn: Callable[[], object], n: int, warmup: int = 50, between: Callable[[], object] | None = None) -> np.ndarray:
    for _ in range(warmup):
        fn()
        if between is not None:
            between()
    out = np.empty(n)
    clock = time.perf_counter
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for i in range(n):
            t0 = clock()
            fn()
            out[i] = clock() - t0
            if between is not None:
                between()
    finally:
        if gc_was:
            gc.enable()
    return out


def _lab(transport: str) -> str:
    text = (ROOT / "examples" / "direct_lab.toml").read_text()
    text = text.replace("lockstep = false", "lockstep = true")
    if transport == "canopen":
        text = text.replace('transport = "modbus-tcp"   #', 'transport = "canopen"   #')
    fd, path = tempfile.mkstemp(suffix=".toml", prefix="bench_direct_")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls per row")
    args = parser.parse_args(argv)
    n_fast = 5_000 if args.quick else 50_000
    n_io = 1_000 if args.quick else 10_000
    n_cycle = 1_000 if args.quick else 10_000

    import logging

    logging.getLogger("pymodbus").setLevel(logging.ERROR)
    import footpad
    from footpad.drivers.escon import EsconChannel, EsconGroup
    from footpad.drivers.io import ChannelMap
    from footpad.drivers.io_canopen import CanopenIO
    from footpad.drivers.io_modbus import ModbusIO
    from footpad.drivers.ls7366 import LS7366R
    from footpad.sim.io_node import CanopenIONode, EmulatedIOModule, ModbusIONode, default_amplifiers
    from footpad.sim.ls7366_chip import EmulatedLS7366R
    from footpad.state import Mode

    rows: list[tuple[str, np.ndarray, float | None]] = []

    chip = EmulatedLS7366R()
    ctr = LS7366R(chip)
    ctr.initialize()
    chip.set_position(123_456)
    rows.append(("LS7366R.read_count (emulated chip)", _time(ctr.read_count, n_fast), None))
    rows.append(("LS7366R.read_status (emulated chip)", _time(ctr.read_status, n_fast), None))

    cm = ChannelMap()
    amps = default_amplifiers(cm)
    module = EmulatedIOModule(cm, amps)
    with ModbusIONode(module) as node:
        io = ModbusIO.tcp("127.0.0.1", node.port)
        ch = EsconChannel(io, amps[0])
        ch.enable()
        k = [0]

        def one() -> None:
            k[0] += 1
            ch.set_current(1.0 if k[0] & 1 else -1.0)

        rows.append(("EsconChannel.set_current, Modbus TCP loopback", _time(one, n_io), None))
        group = EsconGroup(io, {j: EsconChannel(io, c) for j, c in amps.items()})
        group.enable()
        rows.append(("EsconGroup.set_currents x3, Modbus TCP loopback",
                     _time(lambda: group.set_currents({0: 1.0, 1: -1.0, 2: 0.5}), n_io), None))
        rows.append(("EsconGroup.status x3 (2 reads), Modbus TCP", _time(group.status, n_io), None))
        group.disable()
        io.close()

    module = EmulatedIOModule(cm, amps)
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    cnode = CanopenIONode(module, channel).start()
    cio = CanopenIO.open(channel, "virtual")
    try:
        ch = EsconChannel(cio, amps[0])
        ch.enable()
        rows.append(("EsconChannel.set_current, CANopen RPDO (virtual bus)", _time(lambda: ch.set_current(1.0), n_io), None))
        rows.append(("CanopenIO.refresh (SYNC -> TPDOs), virtual bus", _time(cio.refresh, n_io), None))
        ch.disable()
    finally:
        cio.close()
        cnode.stop()

    for transport in ("modbus-tcp", "canopen"):
        path = _lab(transport)
        try:
            p = footpad.open(f"direct:{path}", supervise=False)
        finally:
            os.unlink(path)
        try:
            p.begin_procedure(Mode.HOMING)  # effort allowed; no homing needed for timing
            tau = np.array([0.5, -0.5, 0.01, 0.0, 0.0])

            def cycle(p=p, tau=tau) -> None:  # type: ignore[no-untyped-def]
                p.read()
                p.command_effort(tau)

            rows.append((f"direct cycle read + command x3 ({transport}, emulated)",
                         _time(cycle, n_cycle, between=p.step), 1e-3))
            p.end_procedure()
        finally:
            p.close()

    print(f"footpad driver benchmark ({'quick' if args.quick else 'full'}), Python {sys.version.split()[0]}, "
          f"{_platform.machine()}, {os.cpu_count()} CPUs")
    print(f"{'row':58s} {'median us':>10s} {'p99 us':>9s} {'goal us':>8s} {'goal/median':>12s}")
    for label, t, goal in rows:
        med, p99 = float(np.median(t)) * 1e6, float(np.percentile(t, 99)) * 1e6
        g = f"{goal * 1e6:8.0f}" if goal else f"{'-':>8s}"
        r = f"{goal * 1e6 / med:12.2f}" if goal else f"{'-':>12s}"
        print(f"{label:58s} {med:10.1f} {p99:9.1f} {g} {r}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
