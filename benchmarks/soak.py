#!/usr/bin/env python
"""Soak run: two supervised twins, the direct platform (emulated stack) and the STM32 link for N minutes with random faults.

    python benchmarks/soak.py --minutes 3 [--seed 0] [--mean-gap 8] [--transport modbus-tcp|canopen]
                              [--stm32 1,2|1|2|none] [--fw-mean-gap 20]

What runs, in one process, interleaved cycle by cycle:

* a bipedal pair of twins (``sim://left?homed=1``, ``sim://right?homed=1``,
  lockstep, shipped safety config) commanded with slowly varying Cartesian
  forces, the scripted feet of the twins pushing back; random software
  e-stops and watchdog starvations (the loop stops commanding one side for
  150 ms of platform time) are injected;
* the direct platform on its emulated stack (lockstep; Modbus TCP or CANopen
  I/O node, Net F/T box streaming in real time) with a random
  :class:`footpad.sim.faults.FaultScript` (every Net F/T and I/O kind, stalls
  50 ms - 5 s) played over the real channels;
* the ``stm32:`` backend on the virtual firmware of each generation in
  ``--stm32`` (gen1 230400 baud, gen2 921600 baud, a pty each with a
  ``link`` symlink, a light numpy plant, rosserial timers x 0.2, telemetry
  timeout and supervisor stale / watchdog periods 0.5 s), each
  driven by its own 1 kHz wall-clock loop thread (a firmware link runs on
  the wall clock, not in lockstep) with a spring-damper teleoperation law,
  and a random :class:`~footpad.sim.faults.FaultScript` of the ``fw_*``
  kinds (stalls 50 ms - 5 s, corrupted bursts, lost frames, resets,
  unplug / replug, time-sync starvation, wrong-side firmware, gen2's own
  emergency).  Recovery there is what a user does: ``clear_faults()`` (with
  ``reset=True`` when the gen2 firmware's emergency is sticky), ``home()``
  when the firmware lost its reference, ``enable()``; retried every 0.3 s.

Whenever a platform latches a fault the loop records it, waits until its
cause is gone, calls ``clear_faults()`` + ``enable()`` and checks the
recovery ramps (the first three efforts after enabling stay within the
ramp's envelope, ``|applied| <= |requested| x elapsed / ramp_time`` per
joint, ``elapsed`` since the first command, a joint at a virtual wall
exempt; no jump).  Per minute it prints RSS, tracemalloc's traced memory,
threads, open file descriptors, cycle-time percentiles of each platform and
the faults raised; at the end the growth over the run, the ratio of the
last minute's cycle-time p99 to the first's (over all cycles, and for the
direct stack and the links also over the "quiet" cycles outside their
injected device faults and 3 s after each: a fault's own stall is not a
drift of the loop) and every fault.
Bounded: it stops itself after ``--minutes`` (and a hard deadline 2 minutes
later).  With tracemalloc on (the default) RSS does not measure a leak:
tracemalloc slows Python down (about 4x here), its own table of traces
(the ``tm MB`` column) and the transient snapshot taken after minute 1 stay
in RSS (RSS +31 MB from minute 1 to 2, of which ``tm MB`` +6 MB, against
+0.7 MB with ``--no-tracemalloc``).  Measure memory growth with
``--no-tracemalloc``; use tracemalloc to see where Python memory went.  The
minute-1 snapshot is kept on disk, not in memory.
"""

from __future__ import annotations

import argparse
import collections
import gc
import math
import os
import sys
import threading
import time
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, run_header  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAB = ROOT / "examples" / "direct_lab.toml"


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


class CycleTimes:
    """One minute of cycle durations [s] of one platform, as a fixed
    log-spaced histogram (1 µs .. 100 s, bins 0.5 % wide) plus the exact
    maximum: constant memory whatever the cycle rate.  (A list of floats per
    minute held up to 10^6 objects per lockstep twin: RSS at minute 1 was
    13 MB lower with the histogram in a tracemalloc run of the same seed.)
    Percentiles are the geometric centre of their bin (within 0.25 %)."""

    LO = 1e-6
    LOG_RATIO = math.log(1.005)
    N = int(math.log(1e8) / math.log(1.005)) + 1

    def __init__(self) -> None:
        self.counts = [0] * self.N
        self.n = 0
        self.max = 0.0

    def add(self, dt: float) -> None:
        i = int(math.log(dt / self.LO) / self.LOG_RATIO) if dt > self.LO else 0
        self.counts[min(i, self.N - 1)] += 1
        self.n += 1
        if dt > self.max:
            self.max = dt

    def __len__(self) -> int:
        return self.n

    def percentile(self, q: float) -> float:
        """The ``q`` % percentile [s] (nan when empty)."""
        if not self.n:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(np.asarray(self.counts, dtype=np.int64)), q / 100.0 * self.n))
        return min(self.LO * math.exp((i + 0.5) * self.LOG_RATIO), self.max)


def in_fault_window(player, now: float, after: float = 3.0) -> bool:  # type: ignore[no-untyped-def]
    """Whether ``now`` (``time.monotonic()``) lies within an injected fault of
    ``player`` or ``after`` s after its end.  Faults of a script never
    overlap, so the last two played are enough (this runs every cycle)."""
    for pf in player.played[-2:]:
        end = pf.ended if pf.ended is not None else now
        if pf.began - 0.05 <= now <= end + after:
            return True
    return False


def ramp_excess(p, want: np.ndarray, applied: np.ndarray, elapsed: float) -> bool:  # type: ignore[no-untyped-def]
    """Whether an effort ``applied`` right after a recovery lies above the
    ramp's envelope ``|applied| <= |want| * elapsed / ramp_time`` on some
    joint, ``elapsed`` [s] of the platform's clock since the first command
    after ``enable()`` (the first command itself: 0, so it must apply zero).
    A joint at a virtual wall is exempt (the wall pushes inward, beyond the
    request: not a jump), and so is a decision that latched a fault (its
    effort is zero or the velocity brake: the fault's response, not the
    ramp's)."""
    from footpad.model.spec import JOINT_NAMES

    frac = min(1.0, elapsed / p.safety_config.ramp_time)
    d = p.decision
    if d is not None and "fault" in d.limits:
        return False
    walls = [f"wall:{n}" in d.limits for n in JOINT_NAMES] if d is not None else [False] * 5
    return any(abs(applied[i]) > abs(want[i]) * frac + 1e-9 and not walls[i] for i in range(5))


@dataclass
class Side:
    """One platform of the soak with its bookkeeping."""

    name: str
    p: object
    target: object  # callable(platform, state) -> effort
    cycles: CycleTimes = field(default_factory=CycleTimes)
    player: object | None = None  #: the fault player of this platform's devices (None: no injected device faults)
    quiet_cycles: CycleTimes = field(default_factory=CycleTimes)  #: the cycles outside its fault windows
    faults: collections.Counter = field(default_factory=collections.Counter)
    fault_log: list[str] = field(default_factory=list)
    recoveries: int = 0
    jumps: int = 0
    starve_until: float = -1.0
    waiting_since: float | None = None
    ramp_check: int = 3  #: commands after the last recovery checked against the ramp so far (3: done)
    t_first: float = 0.0  #: the platform's clock at the first command after the last recovery [s]


def make_lab(transport: str, tmp: Path) -> Path:
    text = LAB.read_text()
    text = text.replace('transport = "modbus-tcp"   #', f'transport = "{transport}"   #')
    text = text.replace("timeout = 0.5\n", "timeout = 0.1\n").replace("heartbeat_timeout = 0.25",
                                                                       "heartbeat_timeout = 0.5")
    text = text.replace("lockstep = false", "lockstep = true")
    path = tmp / f"soak-{transport}.toml"
    path.write_text(text)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mean-gap", type=float, default=8.0, help="mean time between injected faults [s]")
    ap.add_argument("--transport", choices=("modbus-tcp", "canopen"), default="modbus-tcp")
    ap.add_argument("--no-tracemalloc", action="store_true")
    ap.add_argument("--stm32", default="1,2", help="firmware generations on the STM32 link: 1,2 / 1 / 2 / none")
    ap.add_argument("--fw-mean-gap", type=float, default=20.0, help="mean time between firmware faults [s]")
    args = ap.parse_args()
    gens = [] if args.stm32 == "none" else sorted({int(g) for g in args.stm32.split(",")})
    if any(g not in (1, 2) for g in gens):
        ap.error("--stm32: generations 1 and / or 2, or none")

    import tempfile

    import footpad
    from footpad.errors import FootpadError
    from footpad.safety import SafetyConfig
    from footpad.sim.faults import FaultPlayer, FaultScript
    from footpad.state import Mode

    length = args.minutes * 60.0
    print(run_header("soak", False, f"{args.minutes:g} min, seed {args.seed}, {args.transport}, stm32 "
                     f"{'+'.join(f'gen{g}' for g in gens) or 'none'}, "
                     f"tracemalloc {'off' if args.no_tracemalloc else 'on'}"), flush=True)
    rng = np.random.default_rng(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="footpad-soak-"))
    safety = SafetyConfig()  # as shipped: watchdog 0.1 s, stale 0.1 s, ramp 0.5 s

    def twin_target(p, s, phase):  # type: ignore[no-untyped-def]
        t = p.clock()
        f = [3.0 * math.sin(0.7 * t + phase), 3.0 * math.cos(0.5 * t + phase), 0.0]
        return p.force_to_effort(f, q=s.q)

    def direct_target(p, s):  # type: ignore[no-untyped-def]
        tau = p.force_to_effort([0.0, 0.0, 0.0], q=s.q)
        tau[0] += 2.0 * math.sin(0.9 * p.clock())
        return tau

    left = footpad.open("sim://left?homed=1", safety=safety)
    right = footpad.open("sim://right?homed=1", safety=safety)
    direct = footpad.open(f"direct:{make_lab(args.transport, tmp)}", safety=safety)
    for j in direct.counters:  # type: ignore[attr-defined]
        direct.set_axis_origin(j, float(direct.emulation.twin.q[j]))  # type: ignore[attr-defined]
    sides = [Side("twin left", left, lambda p, s: twin_target(p, s, 0.0)),
             Side("twin right", right, lambda p, s: twin_target(p, s, 1.3)),
             Side(f"direct {args.transport}", direct, direct_target)]
    for sd in sides:
        sd.p.enable()  # type: ignore[attr-defined]

    io_kind = "modbus" if args.transport == "modbus-tcp" else "canopen"
    script = FaultScript.random(args.seed, length, mean_gap=args.mean_gap).for_devices(netft=True, io=io_kind)
    stack = direct.emulation  # type: ignore[attr-defined]
    player = FaultPlayer(script, box=stack.box, io_node=stack.server)
    sides[2].player = player
    twin_events = sorted(float(x) for x in rng.uniform(5.0, max(6.0, length), int(length / (2 * args.mean_gap))))

    gc.collect()  # before the links start: a full collection holds the GIL long enough to starve their readers
    links = [StmLink.start(g, tmp, safety, args.seed, length, args.fw_mean_gap) for g in gens]
    sides += [lk.side for lk in links]
    if not args.no_tracemalloc:
        tracemalloc.start(1)
    t_start = time.monotonic()
    hard_deadline = t_start + length + 120.0
    minute_rows = []
    all_p99: dict[str, list[float]] = collections.defaultdict(list)  #: per side, per minute [ms]
    quiet_p99: dict[str, list[float]] = collections.defaultdict(list)  #: the same outside its fault windows
    base = {"rss": rss_mb(), "traced": tracemalloc.get_traced_memory()[0] if tracemalloc.is_tracing() else 0,
            "threads": threading.active_count(), "fds": open_fds()}
    player.start()
    for lk in links:
        lk.run(t_start)
    next_minute = t_start + 60.0
    minute = 1
    snap1: Path | None = None  # tracemalloc snapshot after the first minute (warm-up excluded from the growth)

    def step_side(sd: Side, now: float) -> None:
        p = sd.p
        t0 = time.perf_counter()
        try:
            s = p.read()  # type: ignore[attr-defined]
            if p.mode is Mode.FAULTED:  # type: ignore[attr-defined]
                if sd.waiting_since is None:
                    sd.waiting_since = now
                    for f in p.faults:  # type: ignore[attr-defined]
                        if f.latched:
                            sd.faults[f.code.value] += 1
                            sd.fault_log.append(f"{now - t_start:8.2f} s {sd.name}: {f.code.value}: {f.cause[:90]}")
                # retry after the cause had time to go away (stalls up to 5 s)
                if now - sd.waiting_since > 0.3:
                    p.clear_faults()  # type: ignore[attr-defined]
                    try:
                        p.enable()  # type: ignore[attr-defined]
                    except FootpadError:
                        pass
                    if p.mode is Mode.ENABLED:  # type: ignore[attr-defined]
                        sd.recoveries += 1
                        sd.waiting_since = None
                        sd.ramp_check = 0
            elif p.mode is Mode.ENABLED and now >= sd.starve_until:  # type: ignore[attr-defined]
                want = np.asarray(sd.target(p, s), dtype=np.float64)  # type: ignore[operator]
                if sd.ramp_check == 0:
                    sd.t_first = p.clock()  # type: ignore[attr-defined]
                applied = p.command_effort(want)  # type: ignore[attr-defined]
                if sd.ramp_check < 3:
                    sd.ramp_check += 1
                    if ramp_excess(p, want, applied, p.clock() - sd.t_first):  # type: ignore[attr-defined]
                        sd.jumps += 1  # an effort above the ramp envelope right after a recovery
                        sd.fault_log.append(f"{now - t_start:8.2f} s {sd.name}: JUMP applied "
                                            f"{np.round(np.asarray(applied), 4).tolist()} requested "
                                            f"{np.round(want, 4).tolist()} "
                                            f"{p.clock() - sd.t_first:.4f} s after the first command")  # type: ignore[attr-defined]
        except FootpadError:
            pass
        try:
            p.step()  # type: ignore[attr-defined]
        except FootpadError:  # a write that failed in the cycle (latched LINK_LOSS): the loop goes on
            pass
        dt = time.perf_counter() - t0
        sd.cycles.add(dt)
        if sd.player is not None and not in_fault_window(sd.player, now):
            sd.quiet_cycles.add(dt)

    def minute_row(label: str) -> None:
        tracing = tracemalloc.is_tracing()
        row = [label, f"{rss_mb():.1f}",
               f"{(tracemalloc.get_traced_memory()[0] / 1e6) if tracing else float('nan'):.2f}",
               f"{(tracemalloc.get_tracemalloc_memory() / 1e6) if tracing else 0.0:.1f}",
               f"{threading.active_count()}", f"{open_fds()}"]
        for sd in sides:
            c, sd.cycles = sd.cycles, CycleTimes()  # (a link thread adds to the new one)
            row += [f"{c.percentile(50) * 1e3:.2f}/{c.percentile(99) * 1e3:.2f}/{c.max * 1e3:.1f}" if len(c) else "-"]
            if sd.player is not None:
                qc, sd.quiet_cycles = sd.quiet_cycles, CycleTimes()
                quiet_p99[sd.name].append(qc.percentile(99) * 1e3)
            all_p99[sd.name].append(c.percentile(99) * 1e3)
        row.append(str(sum(sum(sd.faults.values()) for sd in sides)))
        minute_rows.append(row)
        print("  minute " + " | ".join(row), flush=True)

    try:
        while True:
            now = time.monotonic()
            if now - t_start >= length or now > hard_deadline:
                if any(len(sd.cycles) for sd in sides):
                    minute_row(f"{minute}")  # the last (possibly partial) minute
                break
            rel = now - t_start
            while twin_events and twin_events[0] <= rel:
                twin_events.pop(0)
                sd = sides[int(rng.integers(0, 2))]
                if rng.random() < 0.5:
                    sd.p.estop("soak: scripted software e-stop")  # type: ignore[attr-defined]
                else:
                    sd.starve_until = now + 0.15 * 20  # lockstep twins run ~20x faster than 1 kHz wall
            for sd in sides[:3]:  # the STM32 links run in their own threads
                step_side(sd, now)
            if now >= next_minute:
                minute_row(f"{minute}")
                if minute == 1 and tracemalloc.is_tracing():
                    # kept on disk, not in memory: a snapshot of every trace is tens of MB of Python
                    # objects, which the RSS column would count as growth
                    snap1 = tmp / "minute1.tracemalloc"
                    tracemalloc.take_snapshot().dump(str(snap1))
                minute += 1
                next_minute += 60.0
    finally:
        snap2 = tracemalloc.take_snapshot() if tracemalloc.is_tracing() and snap1 is not None else None
        player.stop()
        for lk in links:
            lk.stop()
        for sd in sides:
            # closed in a helper thread with a bound: a platform whose lock is stuck (a deadlock is a
            # finding) must not keep the soak from printing its table
            closer = threading.Thread(target=_close_quietly, args=(sd.p,), daemon=True)
            closer.start()
            closer.join(timeout=15.0)
            if closer.is_alive():
                print(f"{sd.name}: close() did not return within 15 s (stuck: a deadlock?)", flush=True)
        for lk in links:
            lk.srv.stop()
    end = {"rss": rss_mb(), "traced": tracemalloc.get_traced_memory()[0] if tracemalloc.is_tracing() else 0,
           "threads": threading.active_count(), "fds": open_fds()}
    print()
    print_table(["min", "RSS MB", "traced MB", "tm MB", "thr", "fds"] + [f"{sd.name} ms p50/p99/max" for sd in sides]
                + ["faults"], minute_rows, [4, 7, 9, 6, 4, 4, 26, 26, 30] + [26] * len(links) + [6])
    print("(tm MB: tracemalloc's own memory, inside RSS; with tracemalloc on, RSS grows with it)")
    print()
    print(f"run {time.monotonic() - t_start:.1f} s; growth over the run: RSS {end['rss'] - base['rss']:+.1f} MB, "
          f"traced {(end['traced'] - base['traced']) / 1e6:+.2f} MB, threads {end['threads'] - base['threads']:+d} "
          "(after close), fds "
          f"{end['fds'] - base['fds']:+d} (after close)")
    if len(minute_rows) >= 2:
        first, last = minute_rows[0], minute_rows[-1]
        d_rss, d_tm = float(last[1]) - float(first[1]), float(last[3]) - float(first[3])
        print(f"growth minute 1 -> {len(minute_rows)}: RSS {d_rss:+.1f} MB, traced {float(last[2]) - float(first[2]):+.2f} MB"
              + (f", tracemalloc's own {d_tm:+.1f} MB: RSS net of it {d_rss - d_tm:+.1f} MB" if tracemalloc.is_tracing() else ""))
    if snap1 is not None and snap2 is not None:
        print("largest traced growth after minute 1 (file:line, KB):")
        for st in snap2.compare_to(tracemalloc.Snapshot.load(str(snap1)), "lineno")[:6]:
            frame = st.traceback[0]
            print(f"  {Path(frame.filename).name}:{frame.lineno}  {st.size_diff / 1024:+.1f} KB ({st.count_diff:+d} blocks)")
    print("cycle-time p99, last minute / first minute (goal <= 1.2); 'quiet': the cycles outside the platform's "
          "injected device faults and 3 s after each:")
    for sd in sides:
        a, q = all_p99.get(sd.name, []), quiet_p99.get(sd.name, [])
        line = f"  {sd.name}: all cycles {a[-1] / a[0]:.2f}" if len(a) >= 2 and a[0] > 0 else f"  {sd.name}: -"
        if len(q) >= 2 and q[0] > 0:
            line += f"; quiet {q[-1] / q[0]:.2f} (p99 per minute {min(q):.2f}-{max(q):.2f} ms)"
        print(line)
    played = collections.Counter(pf.fault.kind for pf in player.played if not pf.error)
    refused = [pf for pf in player.played if pf.error]
    print(f"faults injected into the direct stack: {dict(played)}" + (f"; refused {len(refused)}" if refused else ""))
    for lk in links:
        fw_played = collections.Counter(pf.fault.kind for pf in lk.player.played if not pf.error)
        print(f"faults injected into the gen{lk.gen} firmware: {dict(fw_played)}; link: {lk.report()}")
        print("  " + ", ".join(f"{pf.began - t_start:.1f} s {pf.fault.kind}"
                               + (f" {pf.fault.duration:.2f} s" if pf.fault.duration else "")
                               for pf in lk.player.played))
    for sd in sides:
        print(f"{sd.name}: faults latched {dict(sd.faults)}, recoveries {sd.recoveries}, "
              f"jumps on recovery {sd.jumps} (an effort above the enable ramp's envelope in the first 3 commands)")
    for lk in links:
        for line in lk.unexpected:
            print(f"  not within 3 s of a firmware fault: {line}")
    print("every latched fault:")
    for sd in sides:
        for line in sd.fault_log:
            print("  " + line)
    return 1 if any(sd.jumps for sd in sides) else 0


def _close_quietly(p) -> None:  # type: ignore[no-untyped-def]
    try:
        p.close()
    except Exception:
        pass


class StmLink:
    """One STM32 link of the soak: a virtual firmware on a pty, the ``stm32:`` platform on it, its
    fault player and the wall-clock loop thread that teleoperates and recovers it."""

    K = np.array([40.0, 40.0, 0.1, 0.05, 0.05])  #: teleoperation spring [N/m, N/m, Nm/rad x3]
    D = np.array([12.0, 12.0, 0.05, 0.03, 0.03])  #: damping [N s/m, N s/m, Nm s/rad x3]
    CLIP = np.array([2.0, 2.0, 0.06, 0.04, 0.04])  #: the spring-damper's bound [N, N, Nm x3]
    PUSH = np.array([0.8, 0.8, 0.02, 0.0, 0.0])  #: amplitude of the slowly varying push (below CLIP)

    def __init__(self, gen: int, srv, p, side: Side, player) -> None:  # type: ignore[no-untyped-def]
        self.gen, self.srv, self.p, self.side, self.player = gen, srv, p, side, player
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.t_first = -1.0  #: the platform clock just before the first command after the last recovery [s]
        self.ramp_seen = 0
        self.unexpected: list[str] = []

    @classmethod
    def start(cls, gen: int, tmp: Path, safety, seed: int, length: float, mean_gap: float) -> "StmLink":  # type: ignore[no-untyped-def]
        import footpad
        from footpad.drivers.rosserial import gen1
        from footpad.model.spec import PlatformSpec
        from footpad.sim.faults import FW_KINDS, FaultPlayer, FaultScript
        from footpad.sim.rosserial.plant import SimplePlant
        from footpad.sim.rosserial.serial_port import FirmwareServer

        if gen == 1:
            from footpad.sim.rosserial.firmware import FirmwareConfig, VirtualFirmware

            spec = PlatformSpec.paper("right")
            fw = VirtualFirmware(SimplePlant(spec), spec, config=FirmwareConfig(boot_state=gen1.NORMAL,
                                                                                timer_scale=0.2))
        else:
            from footpad.sim.rosserial.firmware_gen2 import Firmware2Config, VirtualFirmware2

            spec = PlatformSpec.gen2("right")
            fw = VirtualFirmware2(SimplePlant(spec), spec, config=Firmware2Config(homing_scale=0.1, timer_scale=0.2))
        srv = FirmwareServer(fw, "pty", link=tmp / f"footpad-gen{gen}").start()
        # telemetry staleness 0.5 s (the link's and the supervisor's, as in the tests): the firmware emulation shares this
        # loaded process, and the gen2 firmware blocks its loop while it fetches its parameters
        import dataclasses

        # watchdog 0.5 s: a link's loop thread shares the GIL with the lockstep twins, the direct stack
        # and both firmware emulations; the shipped 0.15 s tripped on that starvation in a pilot run
        link_safety = dataclasses.replace(safety, stale_period=0.5, watchdog_period=0.5)
        p = footpad.open(srv.platform_url(generation=gen, timeout=0.5), safety=link_safety, reconnect_interval=0.05)
        script = FaultScript.random(seed + 100 * gen, length, FW_KINDS, mean_gap=mean_gap, start=5.0)
        player = FaultPlayer(script.for_devices(False, None, firmware=gen), firmware=srv)
        link = cls(gen, srv, p, Side(f"stm32 gen{gen}", p, None, player=player), player)
        from footpad.errors import FootpadError

        for attempt in range(10):  # a homing aborted by a telemetry gap of the loaded machine: again
            try:
                link._recover()
                break
            except FootpadError as exc:
                print(f"  stm32 gen{gen} start, attempt {attempt + 1}: {str(exc)[:160]}", flush=True)
                if attempt == 9:
                    raise
                time.sleep(0.5)
        return link

    def run(self, t_start: float) -> None:
        self.t_start = t_start
        self.player.start()
        self._thread = threading.Thread(target=self._loop, name=f"soak-stm32-gen{self.gen}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self.player.stop()

    def close(self) -> None:
        try:
            self.p.close()
        finally:
            self.srv.stop()

    def _want(self, s) -> np.ndarray:  # type: ignore[no-untyped-def]
        t = time.monotonic() - self.t_start
        tau = np.clip(-self.K * s.q - self.D * s.dq, -self.CLIP, self.CLIP)
        tau += self.PUSH * np.array([math.sin(0.9 * t), math.cos(0.7 * t), math.sin(0.5 * t), 0.0, 0.0])
        tau[~np.asarray(self.p.spec.joints.actuated)] = 0.0
        return tau

    def _recover(self) -> None:
        from footpad.errors import FaultError

        p = self.p
        try:
            p.clear_faults()
        except FaultError:
            if self.gen != 2:
                raise
            p.clear_faults(reset=True)  # the gen2 firmware's sticky emergency: an MCU reset
        actuated = np.asarray(p.spec.joints.actuated, dtype=bool)
        if not p.read().homed[actuated].all():
            if self.gen == 2:
                p.home()
            else:  # the gen1 firmware homes on request, then centers and reaches normal by itself
                p.request_device_state("homing")
                deadline = time.monotonic() + 30.0
                while p.read().device_state != "normal" and time.monotonic() < deadline:
                    time.sleep(0.01)
        p.enable()

    def _loop(self) -> None:
        from footpad.errors import FootpadError
        from footpad.state import Mode

        sd, p = self.side, self.p
        while not self._stop.is_set():
            t0 = time.perf_counter()
            now = time.monotonic()
            try:
                s = p.read()
                if p.mode is not Mode.ENABLED:
                    if sd.waiting_since is None:
                        sd.waiting_since = now
                        for f in p.faults:
                            if f.latched:
                                sd.faults[f.code.value] += 1
                                sd.fault_log.append(f"{now - self.t_start:8.2f} s {sd.name}: {f.code.value}: "
                                                    f"{f.cause[:90]}")
                                if not self._explained(now):
                                    self.unexpected.append(f"{sd.fault_log[-1]}\n      {self._firmware_context()}")
                    if now - sd.waiting_since > 0.3:
                        sd.waiting_since = now  # retry every 0.3 s while the cause lasts
                        self._recover()
                        if p.mode is Mode.ENABLED:
                            sd.recoveries += 1
                            sd.waiting_since = None
                            self.ramp_seen = 0
                else:
                    want = self._want(s)
                    checking = self.ramp_seen < 3 and sd.recoveries
                    if checking and self.ramp_seen == 0:
                        self.t_first = p.clock()  # before the decision: its elapsed time is bounded from above
                    applied = p.command_effort(want)
                    if checking:
                        self.ramp_seen += 1
                        elapsed = p.clock() - self.t_first
                        if ramp_excess(p, want, applied, elapsed):
                            sd.jumps += 1  # an effort above the ramp envelope right after enable()
                            frac = min(1.0, elapsed / p.safety_config.ramp_time)
                            sd.fault_log.append(f"{now - self.t_start:8.2f} s {sd.name}: JUMP applied "
                                                f"{np.round(applied, 4).tolist()} requested {np.round(want, 4).tolist()}"
                                                f" ramp fraction {frac:.4f}")
            except FootpadError:
                pass
            p.step()
            dt = time.perf_counter() - t0
            sd.cycles.add(dt)
            if not in_fault_window(self.player, now):
                sd.quiet_cycles.add(dt)

    def _firmware_context(self) -> str:
        """What the firmware did just before a fault nobody injected: its
        counters, its last state transitions and the host's last state
        requests (device-clock seconds before now)."""
        fw = self.srv.firmware
        st = fw.stats
        clock = fw._clock  # noqa: SLF001 (the emulator's device clock, for the ages below)
        from footpad.drivers.rosserial import gen1, gen2

        names = (gen2 if self.gen == 2 else gen1).STATE_NAMES
        trans = [f"-{clock - t:.2f}s {names.get(a, a)}->{names.get(b, b)}" for t, a, b in list(fw.transitions)[-3:]]
        reqs = [f"-{clock - r[0]:.2f}s {names.get(r[1], r[1])}" for r in list(getattr(fw, "state_requests", []))[-3:]]
        counters = ", ".join(f"{k} {getattr(st, k)}" for k in ("sync_losses", "tx_stops", "resets", "time_replies_lost",
                                                               "param_timeouts") if hasattr(st, k))
        return f"firmware: {counters}; transitions {trans}; host state requests {reqs}"

    def _explained(self, now: float) -> bool:
        """A fault is expected while a firmware fault runs or within 3 s after one ended."""
        return in_fault_window(self.player, now)

    def report(self) -> str:
        st = self.p.telemetry_stats()  # type: ignore[attr-defined]
        return (f"negotiations {st['negotiations']}, reconnects {st['reconnects']}, efforts withheld by the "
                f"pacing {self.p.withheld_efforts}, output drops {self.p.session.stats.output_drops}, "  # type: ignore[attr-defined]
                f"faults outside a firmware fault's window: {len(self.unexpected)}")


if __name__ == "__main__":
    sys.exit(main())
