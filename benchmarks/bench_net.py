"""footpad on the network, loopback: latency, loss, CPU, a frozen subscriber, the split demo.

The platform (a held twin, ``sim://right?homed=1`` with the task's foot and sole) is served by a
:class:`footpad.net.Server` in this process at 1 kHz real time; its network process is the
Server's own child.  A client process subscribes to ``joint_states`` (RELIABLE) and publishes
``force_cmd`` at 1 kHz; a second subscriber process is frozen (SIGSTOP) for a while.

Reported (median, p99, ratio to the goal):

* one-way latency state -> remote reader: the sample's header stamp (taken in the device loop)
  to its arrival in the client (same host clock); goal p99 < 2 ms;
* force_cmd -> applied: the command's stamp (client) to its supervised write (``command_effort``)
  in the device loop, which applies a command when it arrives (cycle start, cycle hook or the
  pacing wait); goal p99 < 2 ms.  Also reported: to the start of the twin step that integrates
  it (the twin samples its effort once per 1 ms step);
* loss: published states (stamps recorded by the server) within the client's receive window
  that did not arrive; goal 0 (RELIABLE);
* CPU of the serving processes (device loop, network process): share of one core;
* device-loop cycle work (poll + step, without the pacing sleep) p99 with one subscriber frozen
  for 5 s against the same before the freeze; goal ratio <= 1.2;
* the split demo's real-time factor (``footpad demo --split``: feet and arms in two processes
  over DDS, pipelined) against the in-process demo, same configuration, same run; goal >= 0.8.

The client sends ``force_cmd`` on its own clock, 0.2 % faster than the device loop's, so the
commands' arrival sweeps every phase of the device period (a client phase-locked to the loop
would report whatever fixed phase it happened to lock at).  Every process waits blocking (a
DDS waitset, ``select`` on a pipe): nothing polls.

Per hop (the "per hop" table): the state's device stamp -> the network process took it from the
shared ring -> ``joint_states`` written (with ``wrench`` and ``tip_pose``) -> the reader; the
command's client stamp -> the network process's listener -> the device loop took it from the
ring -> the supervised write (``command_effort``: applied), and for the twin the start of the
step that integrates it (the twin's plant samples its effort once per 1 ms step).

The split demo runs twice: pipelined (the default: the arms see the feet one 2 ms session
period late, and both processes compute at the same time) and strict lockstep (no delay).

``--priority N`` (opt-in, root or CAP_SYS_NICE): ``SCHED_FIFO``, the usual setting of a real-time
control computer: the device loop at N and its network process at N - 1 (``ServeOptions(priority=N)``,
``footpad serve --priority N``), the two clients at N - 2 (every thread); the demos (and the split
demo's processes) at N.  Off by default; report
figures with and without it.

``--network-nice N`` (default 5, :class:`~footpad.net.ServeOptions`' default): the served platform's
network process runs N nicer than the device loop; 0 for the same priority (the split demo's feet
process always uses the default).

Usage: ``python benchmarks/bench_net.py [--quick] [--seconds S] [--priority N] [--network-nice N]`` (default 60 s;
--quick: 5 s, a 2 s freeze, the demo's first two phases at --duration 0.5).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np

from _common import median, p99, print_table, run_header, stdout_lines

CLIENT = r'''
import json, sys, time
import numpy as np
from footpad.net.client import PlatformClient
from footpad.net.dds import NetworkConfig
from footpad.net import msgs, cdr
domain, seconds, role = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
c = PlatformClient("/footpad/right", NetworkConfig(domain=domain), reliable_state=True)
c.js.reader  # RELIABLE, depth 64
print("ready", flush=True)
if role == "idle":  # a subscriber that only takes what arrives (the bench freezes it); blocks in between
    while True:
        c.waitset.wait(1_000_000_000)
        c.js.take(256)
assert c.wait_joint_state(30)
lat, stamps = [], []
t_end = time.time() + seconds
period = 0.001 / 1.002  # 0.2 % faster than the device loop: the arrival phase sweeps the period
next_cmd = time.perf_counter()
while time.time() < t_end:
    # blocks until a state arrives or the next command is due: no polling
    c.waitset.wait(max(0, int((next_cmd - time.perf_counter()) * 1e9)))
    for data, _ in c.js.take(256):
        now = time.time()
        m = cdr.decode(msgs.JointState, data)
        s = msgs.seconds(m.header.stamp)
        lat.append(now - s)
        stamps.append(s)
    now_p = time.perf_counter()
    if now_p >= next_cmd:  # the client's own 1 kHz clock, unsynchronised with the device loop
        c.send_force([0.0, 0.2, 0.0])
        next_cmd = max(next_cmd + period, now_p)
print(json.dumps({"lat": lat, "stamps": stamps}), flush=True)
'''


def cpu_seconds(pid: int) -> float:
    """utime + stime [s] of ``pid`` from /proc."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def set_fifo(pid: int, priority: int) -> None:
    """Every thread of ``pid`` to SCHED_FIFO ``priority`` (threads exist already: per thread)."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
        except (ProcessLookupError, PermissionError):
            pass


def serve_run(seconds: float, freeze: float, priority: int | None = None, network_nice: int = 5) -> dict:
    import footpad
    from footpad.net import NetworkConfig, ServeOptions, Server
    from footpad.sim.foot import FootParams
    from footpad.teleop.task.operator import SoleHold

    domain = random.randint(150, 230)
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    p = footpad.open("sim://right?homed=1", foot=FootParams(leg_stiffness=2000.0, leg_damping=200.0))
    x0 = p.read().tip.copy()
    p.foot.track(lambda t: x0)
    server = Server(p, network=NetworkConfig(domain=domain),
                    options=ServeOptions(record_stamps=True, priority=priority, network_nice=network_nice),
                    pre_step={"/footpad/right": SoleHold(p)})
    server.start()
    p.enable()
    idle = subprocess.Popen([sys.executable, "-c", CLIENT, str(domain), "0", "idle"], stdout=subprocess.PIPE,
                            text=True, env=env)
    client = subprocess.Popen([sys.executable, "-c", CLIENT, str(domain), str(seconds + freeze + 1.0), "measure"],
                              stdout=subprocess.PIPE, text=True, env=env)
    if priority is not None:  # the device loop highest, its network process one less (ServeOptions), clients
        for proc in (idle, client):
            set_fifo(proc.pid, max(1, priority - 2))
    qi, qc = stdout_lines(idle), stdout_lines(client)
    try:
        t_ready = time.monotonic() + 30
        while time.monotonic() < t_ready and (qi.empty() or qc.empty()):
            server.step()
        for _ in range(1000):  # 1 s of discovery and warm-up
            server.step()
        c0 = server._cycles
        cpu0 = (cpu_seconds(os.getpid()), cpu_seconds(server.child_pid), time.monotonic())
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            server.step()
        cpu1 = (cpu_seconds(os.getpid()), cpu_seconds(server.child_pid), time.monotonic())
        c1 = server._cycles
        idle.send_signal(signal.SIGSTOP)
        end = time.monotonic() + freeze
        while time.monotonic() < end:
            server.step()
        c2 = server._cycles
        idle.send_signal(signal.SIGCONT)
        out = None
        t_out = time.monotonic() + 30
        while out is None and time.monotonic() < t_out:
            server.step()
            if not qc.empty():
                line = qc.get()
                if line.startswith("{"):
                    out = json.loads(line)
        work = server.cycle_work()
        stats = server.stats()[0]
        trace = server.trace()[0]
        stamps = np.array(server._served[0].stamps)
    finally:
        for proc in (idle, client):
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
        server.close()
        p.close()
    assert out is not None, "the client did not report"
    got = np.array(out["stamps"])
    window = stamps[(stamps >= got.min()) & (stamps <= got.max())]
    n_window = len(window)
    received = len(np.unique(got))
    wall = cpu1[2] - cpu0[2]
    base = len(work) - server._cycles  # cycle_work() holds the most recent cycles
    a = work[max(0, c0 + base):c1 + base]
    b = work[max(0, c1 + base):c2 + base]
    force = np.array(stats["latency_force"])
    took = np.array(stats["latency_received"])
    picked = np.array(stats["latency_picked"])
    applied_at, starts = np.array(stats["applied_at"]), np.array(stats["step_starts"])
    nxt = np.searchsorted(starts, applied_at)  # the first twin step after the write integrates the effort
    ok = nxt < len(starts)
    to_plant = force[ok] + (starts[nxt[ok]] - applied_at[ok])
    hops = {"force: client -> network process": force - took, "force: -> device loop took it": picked,
            "force: -> applied (supervised write)": took - picked}
    return {"latency": np.array(out["lat"]), "force": force, "trace": trace, "hops": hops, "to_plant": to_plant,
            "loss": n_window - received, "published": n_window,
            "cpu_loop": (cpu1[0] - cpu0[0]) / wall, "cpu_net": (cpu1[1] - cpu0[1]) / wall,
            "work_a": a, "work_b": b, "cycles": c1 - c0, "seconds": wall}


def trace_ms(trace: dict, key: str) -> tuple[str, str]:
    """Median and p99 [ms] of one hop of the network process's trace."""
    if key not in trace:
        return "-", "-"
    return f"{trace[key][0] * 1e3:.3f}", f"{trace[key][1] * 1e3:.3f}"


def demo_run(quick: bool) -> tuple[object, object, object]:
    """The in-process demo, the split demo pipelined (default) and in strict lockstep."""
    from footpad.net.split_task import run_split
    from footpad.teleop.task.config import TaskConfig
    from footpad.teleop.task.run import run_task

    scale, phases = (0.5, ("a", "b")) if quick else (0.5, None)
    inproc = run_task(TaskConfig(duration_scale=scale), phases=phases)
    split = run_split(TaskConfig(duration_scale=scale), phases=phases)
    strict = run_split(TaskConfig(duration_scale=scale), phases=phases, pipeline=False)
    return inproc, split, strict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--priority", type=int, default=None, metavar="N",
                    help="opt-in: SCHED_FIFO priority N (3..99) for this benchmark and its processes")
    ap.add_argument("--network-nice", type=int, default=5, metavar="N",
                    help="the served platform's ServeOptions.network_nice (default 5, the default; 0 for the "
                         "network process at the device loop's priority)")
    args = ap.parse_args()
    extra = f"network process nice +{args.network_nice}"
    if args.priority is not None:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))  # inherited by the children
        extra += f", SCHED_FIFO {args.priority}"
    seconds = args.seconds if args.seconds is not None else (5.0 if args.quick else 60.0)
    freeze = 2.0 if args.quick else 5.0
    print(run_header("footpad network benchmark (loopback)", args.quick, extra))
    r = serve_run(seconds, freeze, args.priority, args.network_nice)
    ms = 1e3
    lat, force = r["latency"] * ms, r["force"] * ms
    wa, wb = p99(r["work_a"]) * 1e6, p99(r["work_b"]) * 1e6
    print(f"served sim://right at 1 kHz for {r['seconds']:.1f} s ({r['cycles']} cycles), then {freeze:g} s with a "
          "subscriber frozen")
    rows = [
        ("state -> remote reader [ms]", f"{median(lat):.3f}", f"{p99(lat):.3f}", "p99 < 2", f"{p99(lat) / 2.0:.2f}"),
        ("force_cmd -> applied [ms]", f"{median(force):.3f}", f"{p99(force):.3f}", "p99 < 2",
         f"{p99(force) / 2.0:.2f}"),
        ("states lost (RELIABLE)", f"{r['loss']}", f"of {r['published']}", "0", "-"),
        ("CPU device loop / network [core]", f"{r['cpu_loop']:.2f}", f"{r['cpu_net']:.2f}", "-", "-"),
        ("cycle work, no freeze [us]", f"{median(r['work_a']) * 1e6:.0f}", f"{wa:.0f}", "-", "-"),
        ("cycle work, subscriber frozen [us]", f"{median(r['work_b']) * 1e6:.0f}", f"{wb:.0f}",
         "p99 ratio <= 1.2", f"{wb / wa:.2f}"),
    ]
    per_hop = [("state: stamp -> network process took it", *trace_ms(r["trace"], "picked")),
               ("state: -> joint_states written", *trace_ms(r["trace"], "written")),
               ("  (wrench and tip_pose written too)", *trace_ms(r["trace"], "all_written")),
               ("state: -> remote reader (total)", f"{median(lat):.3f}", f"{p99(lat):.3f}")]
    per_hop += [(k, f"{median(v) * ms:.3f}", f"{p99(v) * ms:.3f}") for k, v in r["hops"].items()]
    per_hop.append(("force: total (= force_cmd -> applied)", f"{median(force):.3f}", f"{p99(force):.3f}"))
    tp = r["to_plant"] * ms
    per_hop.append(("force: -> start of the twin step using it", f"{median(tp):.3f}", f"{p99(tp):.3f}"))
    print("per hop, cumulative for the state, each hop alone for force_cmd [ms]:")
    print_table(("hop", "median", "p99"), per_hop, (44, 9, 9))
    inproc, split, strict = demo_run(args.quick)
    rt_in, rt_split, rt_strict = (x.metrics.real_time_factor for x in (inproc, split, strict))  # type: ignore[attr-defined]
    rows.append(("demo real-time factor in / split", f"{rt_in:.2f}", f"{rt_split:.2f}", "split/in >= 0.8",
                 f"{rt_split / rt_in:.2f}"))
    rows.append(("  same, split in strict lockstep", f"{rt_in:.2f}", f"{rt_strict:.2f}", "(no delay)",
                 f"{rt_strict / rt_in:.2f}"))
    print_table(("metric", "median", "p99", "goal", "ratio"), rows, (36, 9, 9, 17, 6))
    print("ratio: p99 / goal for latencies; frozen / unfrozen p99 for the cycle; split / in-process for the demo.")
    rmse = [tuple(round(v * 1e3, 2) for v in x.metrics.free_rmse) for x in (inproc, split, strict)]  # type: ignore[attr-defined]
    print("demo: " + ("phases a-b" if args.quick else "all phases") + " at --duration 0.5, same configuration; "
          f"free-motion RMSE x, y, z [mm]: in-process {rmse[0]}, split pipelined (2 ms delay) {rmse[1]}, "
          f"strict lockstep {rmse[2]}.")
    print(f"machine load average now: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (shared machine: judge "
          "ratios, not absolutes)")


if __name__ == "__main__":
    main()
