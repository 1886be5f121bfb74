"""The paper's task across two processes that talk only over DDS.

* **feet** (:func:`serve_feet`, ``python -m footpad.net.split_task feet``):
  the two supervised twins with the scripted operator's feet and soles, as
  in :func:`footpad.teleop.task.run.run_task`, served in lockstep by a
  :class:`~footpad.net.server.Server` under ``/footpad/left`` and
  ``/footpad/right``;
* **arms** (:func:`run_arms`): the pybullet world (both iiwas, the box),
  the DS-impedance controllers and the force rendering, on
  ``ros2:/footpad/<side>?lockstep=1`` remote platforms; it logs and scores
  exactly like the in-process task.

Lockstep keeps the two timelines one: every session cycle's
``platform.step()`` s become one ``lockstep_cmd`` (the effort, then that
many periods) and the twins run exactly those periods, no more, no less.

**Pipelined** (the default): the arms compute cycle ``k`` from the feet's
state of cycle ``k - 1`` (``ros2:...?lockstep=1&lag=<periods per cycle>``):
a transport delay of one session period (2 ms), as a real network
teleoperation has, in exchange for both processes computing at the same
time instead of waiting on each other across four process hops per
cycle.  ``pipeline=False`` is the strict lockstep (no delay; the feet and
the arms take turns).  Either way the state each cycle reads is exactly
the one stamped ``t0 + (2k - lag) dt`` (``timeline=`` records them; the
test asserts every period is there once).

:func:`run_split` starts the feet process, runs the arms here and returns a
:class:`~footpad.teleop.task.log.TaskResult` (``footpad demo --split``).
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from typing import Any, Callable

from footpad.net.dds import NetworkConfig

Progress = Callable[[float, str], None]


def _config(duration: float, seed: int, noise: float) -> Any:
    from footpad.teleop.task.config import TaskConfig

    return TaskConfig(duration_scale=duration, seed=seed, ft_noise=noise)


def _t_end(c: Any, phases: tuple[str, ...] | None) -> float:
    from footpad.teleop.task.config import PHASES
    from footpad.teleop.task.operator import intent_scripts

    _, windows, _, _ = intent_scripts(c)
    last = PHASES.index(phases[-1]) if phases else len(PHASES) - 1
    return windows[PHASES[last]][1]


def serve_feet(c: Any, network: NetworkConfig, *, phases: tuple[str, ...] | None = None,
               idle_timeout: float = 60.0) -> None:
    """The feet process: open, enable and script both twins as the in-process task does, then
    serve them in lockstep until the task's end time or ``idle_timeout`` [s] without a command
    or a service request."""
    import footpad
    from footpad.net.server import ServeOptions, Server
    from footpad.teleop.mapping import paper_preset
    from footpad.teleop.task.operator import SoleHold, intent_scripts
    from footpad.teleop.task.scene import TaskWorld

    scripts, _, _, _ = intent_scripts(c)
    t_end = _t_end(c, phases)
    plats = {}
    try:
        for side in ("left", "right"):
            p = footpad.open(f"sim://{side}?homed=1&seed={c.seed + (side == 'left')}&noise={c.ft_noise}", foot=c.foot)
            plats[side] = p
            p.enable()
        soles = {}
        for side in ("left", "right"):
            p = plats[side]
            tf = paper_preset(side, platform_origin=p.read().tip, robot_origin=TaskWorld.READY[side])  # type: ignore[arg-type]
            sc, up, t_offset = scripts[side], tf.upsilon, p.clock()
            p.foot.track(lambda t, sc=sc, up=up, t_offset=t_offset: up.inverse(sc(t - t_offset)))
            soles[f"/footpad/{side}"] = SoleHold(p)
        with Server([plats["left"], plats["right"]], options=ServeOptions(lockstep=True), network=network,
                    pre_step=soles) as server:
            server.publish_now()
            t0 = {side: plats[side].clock() for side in plats}
            while any(plats[s].clock() - t0[s] < t_end - 1e-9 for s in plats):
                server.step()
                if server.idle_for() > idle_timeout:
                    raise TimeoutError(f"no lockstep command or request for {idle_timeout:.0f} s: the arms process "
                                       "is gone")
    finally:
        for p in plats.values():
            p.close()


def run_arms(c: Any, network: NetworkConfig, *, progress: Progress | None = None,
             phases: tuple[str, ...] | None = None, timeout: float = 60.0, pipeline: bool = True,
             timeline: list[tuple[float, float, float]] | None = None) -> Any:
    """The arms process: the task's robot side on remote (lockstep) platforms; returns the TaskResult.

    ``pipeline``: read the feet one session period late (see the module docstring).
    ``timeline``: if given, gets ``(session t, left state t, right state t)`` [s] per cycle (the
    states the cycle used), then one row after the last cycle (the feet's final states)."""
    import footpad
    from footpad.teleop.mapping import paper_preset
    from footpad.teleop.session import TeleopSide
    from footpad.teleop.task.config import PHASES
    from footpad.teleop.task.log import TaskLog, TaskResult
    from footpad.teleop.task.metrics import compute_metrics
    from footpad.teleop.task.operator import intent_scripts
    from footpad.teleop.task.run import _fresh, _phase_at
    from footpad.teleop.task.scene import TaskWorld

    _, windows, loads, hammers = intent_scripts(c)
    t_end = _t_end(c, phases)
    _OverlappedSession = _overlapped_session_class()
    world = TaskWorld(c)
    plats: dict[str, Any] = {}
    lag = int(round(c.period / 0.001)) if pipeline else 0  # the twins' period is 1 ms (checked below)
    try:
        for side in ("left", "right"):
            plats[side] = footpad.open(f"ros2:/footpad/{side}?lockstep=1&lag={lag}&timeout={timeout}",
                                       network=network)
            if abs(plats[side].period - 0.001) > 1e-12:
                raise ValueError(f"the split demo expects 1 ms twins, the server reports {plats[side].period} s")
            plats[side].enable()
        sides = []
        for side in ("left", "right"):
            p = plats[side]
            tf = paper_preset(side, platform_origin=p.read().tip, robot_origin=TaskWorld.READY[side])  # type: ignore[arg-type]
            sides.append(TeleopSide(p, world.arms[side], tf, controller=_fresh(c.controller), rendering=c.rendering,
                                    orientation=world.orientation[side]))
        pending = list(loads)
        for th in hammers:
            world.hammer(world.world.t + th, c.hammer_duration)
        session = _OverlappedSession(sides, period=c.period)
        n = int(round(t_end / c.period))
        log = TaskLog(n)
        every = max(1, n // 100)
        t_wall = time.perf_counter()
        for k in range(n):
            t = session.t
            while pending and t >= pending[0]:
                world.add_load(c.load[len(loads) - len(pending)])
                pending.pop(0)
            ph = _phase_at(windows, t)
            samples = session.cycle()
            log.add(k, ph, samples, world.box_position(), world.box_mass)
            if timeline is not None:
                used = [s._state.t for s in sides]  # type: ignore[attr-defined]  # the states this cycle used
                timeline.append((t, used[0], used[1]))
            if progress is not None and (k % every == 0 or k == n - 1):
                progress((k + 1) / n, PHASES[ph])
        for p in plats.values():  # the session's last steps: wait until the feet have run them
            p.sync()
        if timeline is not None:  # and the feet's time then: every period asked for, run once
            timeline.append((session.t, *(plats[side].client.joint_arrays()[0] for side in ("left", "right"))))
        wall = time.perf_counter() - t_wall
    finally:
        for p in plats.values():
            p.close()
        world.close()
    arrays = log.arrays()
    return TaskResult(log=arrays, windows=windows, metrics=compute_metrics(arrays, windows, c, wall), config=c)


def _overlapped_session_class() -> Any:
    from footpad.teleop.session import BipedalSession

    class OverlappedSession(BipedalSession):
        """The session's cycle with the platforms' periods sent *before* the arms' physics step:
        the two worlds are independent within a cycle, so the result is the same, and the feet
        process steps the twins while this one steps the arms."""

        def cycle(self) -> list[Any]:
            for s in self.sides:
                s.sense()
            samples = [s.act(tg, self.t, self.period) for s, tg in zip(self.sides, self.targets())]
            if self.before_step is not None:
                self.before_step(self)
            for s, n in zip(self.sides, self._steps):
                for _ in range(n):
                    s.platform.step()  # type: ignore[attr-defined]
                s.platform.flush()  # type: ignore[attr-defined]
            for s in self.sides:
                s.arm.step()
            self.t += self.period
            self.cycles += 1
            return samples

    return OverlappedSession


def run_split(config: Any = None, *, progress: Progress | None = None, phases: tuple[str, ...] | None = None,
              domain: int | None = None, pipeline: bool = True,
              timeline: list[tuple[float, float, float]] | None = None) -> Any:
    """The task split in two processes on loopback: the feet in a child process, the arms here.
    ``domain``: the DDS domain (default: a random one in 150..230, so concurrent runs do not meet);
    ``pipeline``, ``timeline``: see :func:`run_arms`."""
    c = config if config is not None else _config(1.0, 0, 0.0)
    dom = random.randint(150, 230) if domain is None else domain
    net = NetworkConfig(domain=dom)
    args = [sys.executable, "-m", "footpad.net.split_task", "feet", "--duration", repr(c.duration_scale),
            "--seed", str(c.seed), "--noise", repr(c.ft_noise), "--domain", str(dom)]
    if phases:
        args += ["--phases", "".join(phases)]
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    feet = subprocess.Popen(args, env=env)
    try:
        result = run_arms(c, net, progress=progress, phases=phases, pipeline=pipeline, timeline=timeline)
        feet.wait(timeout=30)
    finally:
        if feet.poll() is None:
            feet.terminate()
            try:
                feet.wait(timeout=5)
            except subprocess.TimeoutExpired:
                feet.kill()
    if feet.returncode not in (0, None):
        from footpad.errors import FootpadError

        raise FootpadError(f"the feet process of the split demo failed (exit {feet.returncode})")
    return result


def main(argv: list[str] | None = None) -> None:
    """``python -m footpad.net.split_task feet|arms --duration S --seed N --noise N --domain D``."""
    ap = argparse.ArgumentParser(prog="python -m footpad.net.split_task")
    ap.add_argument("role", choices=("feet", "arms"))
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--phases", default="")
    ap.add_argument("--no-pipeline", action="store_true", help="arms: strict lockstep (no one-period delay)")
    a = ap.parse_args(argv)
    c = _config(a.duration, a.seed, a.noise)
    phases = tuple(a.phases) or None
    net = NetworkConfig(domain=a.domain)
    if a.role == "feet":
        serve_feet(c, net, phases=phases)
    else:
        r = run_arms(c, net, phases=phases, pipeline=not a.no_pipeline)
        print(r.metrics.table())


if __name__ == "__main__":
    main()


__all__ = ["run_arms", "run_split", "serve_feet"]
