"""Real-time factor of the simulated twin at a 1 kHz control period (issue 3).

    python benchmarks/bench_twin.py [--quick]

One control cycle is what a user loop does on ``sim://``: ``read()`` the
state, ``command_effort()`` a PD hold of the actuated joints around the
workspace centre, ``step()`` one 1 ms period in lockstep.  The passive roll
and yaw joints hang under gravity (they end on their stops, as on the real
prototype), the foot rests on the pedal with a constant 5 N push.

Rows: the raw :class:`~footpad.sim.twin.Twin` (apply + step: the physics
floor, the baseline of the ratio column); two reference rows that split
what lies above it: the raw twin plus one :class:`~footpad.state.PlatformState`
built from its plain lists per cycle (the least any Python ``read()`` must
do: no sensing model, no supervisor), and the simulated device (the twin
with its encoders, velocity estimate, F/T model and limit switches, no
platform layer); then one platform (every platform is supervised:
``footpad.open``'s only kind) and a left/right pair (against two raw twins).  Columns: median and p99 wall time per cycle (each cycle
timed on its own), the real-time factor ``simulated time / wall time`` over
the whole run, the same over this process's CPU time (what the machine
would give without the other processes sharing it), period / median cycle,
the ratio of the median cycle to the raw physics' median (goal <= 1.3), the
real-time goal and wall RTF / goal (>= 1 meets it).  Goals (issue 11):
>= 25x for one supervised twin, >= 15x for the supervised pair.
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

    # -- the same twin + a PlatformState built from its lists: what any Python ------------
    # implementation of read() must at least do (no sensing model, no supervisor)
    from footpad.model.kinematics import tip_position_scalar
    from footpad.state import Mode, PlatformState

    geometry = twin.spec.geometry
    no_switches = [False] * 5

    def floor_cycle() -> None:
        q = twin.joint_positions()
        s = PlatformState(t=twin.t, seq=twin.steps, q=np.array(q), dq=twin.dq,
                          tip=np.array(tip_position_scalar(q, geometry)), wrench=np.zeros(6),
                          effort=twin.effort, effort_requested=np.zeros(5),
                          limit_switches=np.array(no_switches), homed=np.ones(5, dtype=bool), mode=Mode.ENABLED)
        twin.apply_effort(_pd(centre, s.q))
        twin.step()

    rows.append(("floor: Twin + a PlatformState per cycle", *_run(floor_cycle, n), None))
    twin.close()

    # -- the simulated device: the twin with its sensing, no platform layer -------------
    from footpad.sim.sensors import JointSensors

    dev = Twin(footpad.PlatformSpec.paper("right"), dt=DT)
    dev.foot.push([0.0, 0.0, -5.0])
    sensors = JointSensors(dev.spec, dev.q, DT)

    def device_cycle() -> None:
        q = sensors.measured()
        sensors.velocity()
        dev.wrench()
        dev.limit_switches()
        dev.apply_effort(_pd(centre, q))
        dev.step()
        sensors.sample(dev.joint_positions())

    rows.append(("Twin + encoders, velocity, F/T, switches", *_run(device_cycle, n), None))
    dev.close()

    # -- one platform (supervised) -------------------------------------------------
    p = footpad.open("sim://right?homed=1")
    p.enable()
    p.foot.push([0.0, 0.0, -5.0])
    sp = np.asarray(p.spec.center)

    def one_cycle() -> None:
        s = p.read()
        p.command_effort(_pd(sp, s.q))
        p.step()

    rows.append(("sim://right, supervised", *_run(one_cycle, n), 25.0))
    p.close()

    # -- a pair (supervised) ----------------------------------------------------------
    pair = footpad.open_pair("sim://left?homed=1", "sim://right?homed=1")
    pair.enable()
    for side in pair:
        side.foot.push([0.0, 0.0, -5.0])
    sl, sr = np.asarray(pair.left.spec.center), np.asarray(pair.right.spec.center)

    def pair_cycle() -> None:
        s = pair.read()
        pair.command_effort(_pd(sl, s.left.q), _pd(sr, s.right.q))
        pair.step()

    rows.append(("pair left+right, supervised", *_run(pair_cycle, n), 15.0))
    pair.close()

    print(f"# bench_twin: {n} cycles of {DT * 1e3:g} ms per row, lockstep, "
          f"python {sys.version.split()[0]}, {platform.machine()}, {platform.processor() or platform.system()}")
    head = (f"{'case':<40} {'median':>9} {'p99':>9} {'RTF wall':>9} {'RTF cpu':>8} {'RTF med':>8}"
            f" {'/physics':>8} {'goal':>5} {'wall/goal':>9}")
    print(head)
    print("-" * len(head))
    failed = False
    physics = float(np.median(rows[0][1]))
    for k, (label, times, total, cpu, goal) in enumerate(rows):
        rtf, rtf_cpu = n * DT / total, n * DT / cpu
        med, p99 = np.median(times), np.percentile(times, 99)
        g = f"{goal:g}x" if goal else "-"
        ratio = f"{rtf / goal:.2f}" if goal else "-"
        if goal and rtf < goal:
            failed = True
        twins = 2 if label.startswith("pair") else 1
        vs = med / (twins * physics)
        if goal and vs > 1.3:  # the supervised rows (the reference rows have no goal)
            failed = True
        print(f"{label:<40} {med * 1e6:>6.1f} us {p99 * 1e6:>6.1f} us {rtf:>8.1f}x {rtf_cpu:>7.1f}x"
              f" {DT / med:>7.1f}x {vs:>7.2f}x {g:>5} {ratio:>9}")
    print("RTF wall = simulated / wall time over the run; RTF cpu = simulated / this process's CPU time")
    print("(immune to other processes on a shared machine); RTF med = period / median cycle;")
    print("/physics = median cycle / (number of twins x the raw twin's median), goal <= 1.3.")
    if failed:
        print("a goal was missed (wall/goal < 1 or /physics > 1.3): compare RTF cpu and p99")
    else:
        print("goals met (wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
