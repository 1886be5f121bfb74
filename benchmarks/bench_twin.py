"""Real-time factor of the simulated twin at a 1 kHz control period (issue 3).

    python benchmarks/bench_twin.py [--quick]

One control cycle is what a user loop does on ``sim://``: ``read()`` the
state, ``command_effort()`` a PD hold of the actuated joints around the
workspace centre, ``step()`` one 1 ms period in lockstep.  The passive roll
and yaw joints hang under gravity (they end on their stops, as on the real
prototype), the foot rests on the pedal with a constant 5 N push.

Rows: the raw :class:`~footpad.sim.twin.Twin` (apply + step, the physics
floor), one platform without the safety supervisor
(``footpad.open(url, supervise=False)``), one supervised platform (the
``footpad.open`` default), and a left/right pair without and with the
supervisor.  Columns: median and p99 wall time per cycle (each cycle timed
on its own), the real-time factor ``simulated time / wall time`` over the
whole run, the same over this process's CPU time (what the machine would
give without the other processes sharing it), period / median cycle, the
goal, and wall RTF / goal (>= 1 meets the goal).  Goals (issue 3):
>= 20x for one twin, >= 10x for a pair; rows without a goal show "-".
"""

from __future__ import annotations

import argparse
import gc
import platform
import sys
import time
from typing import Callable

import numpy as np

DT = 0.001


def _run(cycle: Callable[[], None], n: int, warmup: int = 200) -> tuple[np.ndarray, float, float]:
    """Per-cycle wall times, total wall time and total CPU time of this process."""
    for _ in range(warmup):
        cycle()
    out = np.empty(n)
    clock = time.perf_counter
    gc_was = gc.isenabled()
    gc.disable()
    try:
        cpu0 = time.process_time()
        start = clock()
        for i in range(n):
            t0 = clock()
            cycle()
            out[i] = clock() - t0
        total = clock() - start
        cpu = time.process_time() - cpu0
    finally:
        if gc_was:
            gc.enable()
    return out, total, cpu


_KP = np.array([200.0, 200.0, 2.0, 0.0, 0.0])  # N/m, N/m, Nm/rad; passive joints 0


def _pd(centre: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The benchmark's controller: a proportional hold around the centre (gains precomputed)."""
    return _KP * (centre - q)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 000 cycles per row instead of 20 000")
    args = parser.parse_args(argv)
    n = 2_000 if args.quick else 20_000

    import footpad
    from footpad.sim.twin import Twin

    rows: list[tuple[str, np.ndarray, float, float, float | None]] = []

    # -- the raw twin (physics floor) -----------------------------------------
    twin = Twin(footpad.PlatformSpec.paper("right"), dt=DT)
    twin.foot.push([0.0, 0.0, -5.0])
    centre = np.asarray(twin.spec.center)

    def twin_cycle() -> None:
        twin.apply_effort(_pd(centre, twin.q))
        twin.step()

    rows.append(("Twin: apply_effort + step", *_run(twin_cycle, n), None))
    twin.close()

    # -- one platform -----------------------------------------------------------
    for supervise, goal in ((False, 20.0), (True, None)):
        p = footpad.open("sim://right?homed=1", supervise=supervise)
        p.enable()
        p.foot.push([0.0, 0.0, -5.0])
        sp = np.asarray(p.spec.center)

        def one_cycle(p=p, sp=sp) -> None:  # type: ignore[no-untyped-def]
            s = p.read()
            p.command_effort(_pd(sp, s.q))
            p.step()

        label = "sim://right, supervised" if supervise else "sim://right (read + command + step)"
        rows.append((label, *_run(one_cycle, n), goal))
        p.close()

    # -- a pair -------------------------------------------------------------------
    for supervise, goal in ((False, 10.0), (True, None)):
        pair = footpad.open_pair("sim://left?homed=1", "sim://right?homed=1", supervise=supervise)
        pair.enable()
        for side in pair:
            side.foot.push([0.0, 0.0, -5.0])
        sl, sr = np.asarray(pair.left.spec.center), np.asarray(pair.right.spec.center)

        def pair_cycle(pair=pair, sl=sl, sr=sr) -> None:  # type: ignore[no-untyped-def]
            s = pair.read()
            pair.command_effort(_pd(sl, s.left.q), _pd(sr, s.right.q))
            pair.step()

        label = "pair left+right, supervised" if supervise else "pair left+right (read + command + step)"
        rows.append((label, *_run(pair_cycle, n), goal))
        pair.close()

    print(f"# bench_twin: {n} cycles of {DT * 1e3:g} ms per row, lockstep, "
          f"python {sys.version.split()[0]}, {platform.machine()}, {platform.processor() or platform.system()}")
    head = (f"{'case':<40} {'median':>9} {'p99':>9} {'RTF wall':>9} {'RTF cpu':>8} {'RTF med':>8}"
            f" {'goal':>5} {'wall/goal':>9}")
    print(head)
    print("-" * len(head))
    failed = False
    for label, times, total, cpu, goal in rows:
        rtf, rtf_cpu = n * DT / total, n * DT / cpu
        med, p99 = np.median(times), np.percentile(times, 99)
        g = f"{goal:g}x" if goal else "-"
        ratio = f"{rtf / goal:.2f}" if goal else "-"
        if goal and rtf < goal:
            failed = True
        print(f"{label:<40} {med * 1e6:>6.1f} us {p99 * 1e6:>6.1f} us {rtf:>8.1f}x {rtf_cpu:>7.1f}x"
              f" {DT / med:>7.1f}x {g:>5} {ratio:>9}")
    print("RTF wall = simulated / wall time over the run; RTF cpu = simulated / this process's CPU time")
    print("(immune to other processes on a shared machine); RTF med = period / median cycle.")
    if failed:
        print("a goal was missed on wall time (wall/goal < 1): compare RTF cpu and p99")
    else:
        print("goals met (wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
