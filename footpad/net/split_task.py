"""The paper's task across two processes that talk only over DDS.

* **feet** (:func:`serve_feet`, ``python -m footpad.net.split_task feet``):
  the two supervised twins with the scripted operator's feet and soles, as
  in :func:`footpad.teleop.task.run.run_task` (the same URLs and
  ``footpad.open`` options: each side's spec, safety and identified model
  from the :class:`~footpad.teleop.task.config.TaskConfig`, its
  telefunctioning for the operator's script), served in lockstep by a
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
Both processes run the one :class:`~footpad.teleop.task.config.TaskConfig`:
:func:`run_split` hands the whole of it to the feet process (pickled into a
private temporary directory that only this user can read, removed after the
run), so whatever a setup file or a script put in it -- specs, safety,
telefunctioning, models, the foot, the controller -- applies on both sides.
Run as two commands (e.g. on two computers), both take the same
``--duration / --seed / --noise`` and ``--config SETUP.toml`` (a lab setup
file, applied as ``footpad demo --config`` does).
"""

from __future__ import annotations

import argparse
import os
import pickle
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from footpad.net.dds import NetworkConfig

Progress = Callable[[float, str], None]


def _config(duration: float, seed: int, noise: float, setup_file: str | None = None) -> Any:
    """The TaskConfig of the command-line form: ``setup_file`` (a lab setup file) applied
    as ``footpad demo --config`` applies it."""
    from footpad.teleop.task.config import TaskConfig

    c = TaskConfig(duration_scale=duration, seed=seed, ft_noise=noise)
    if setup_file:
        from footpad.teleop.task.setup import apply_setup
        from footpad.tools.setup_file import load_setup

        c, _ = apply_setup(c, load_setup(setup_file))
    return c


def _load_task_config(path: str) -> Any:
    """The TaskConfig :func:`run_split` wrote for the feet process."""
    from footpad.teleop.task.config import TaskConfig

    with open(path, "rb") as f:
        c = pickle.load(f)  # written by run_split in a directory only this user can read
    if not isinstance(c, TaskConfig):
        raise TypeError(f"{path}: not a TaskConfig ({type(c).__name__})")
    return c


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
    from footpad.teleop.task.operator import SoleHold, intent_scripts
    from footpad.teleop.task.run import task_telefunctioning, twin_options, twin_url

    scripts, _, _, _ = intent_scripts(c)
    t_end = _t_end(c, phases)
    plats = {}
    try:
        for side in ("left", "right"):
            p = footpad.open(twin_url(c, side), **twin_options(c, side))
            plats[side] = p
            p.enable()
        soles = {}
        for side in ("left", "right"):
            p = plats[side]
            tf = task_telefunctioning(c, side, p.read().tip)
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
    from footpad.teleop.session import TeleopSide
    from footpad.teleop.task.config import PHASES
    from footpad.teleop.task.log import TaskLog, TaskResult
    from footpad.teleop.task.metrics import compute_metrics
    from footpad.teleop.task.operator import intent_scripts
    from footpad.teleop.task.run import RobotFT, _fresh, _phase_at, task_telefunctioning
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
            tf = task_telefunctioning(c, side, p.read().tip)
            arm = RobotFT(world.arms[side], c.robot_ft) if c.robot_ft.enabled else world.arms[side]
            sides.append(TeleopSide(p, arm, tf, controller=_fresh(c.controller), rendering=c.rendering,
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
    """The task split in two processes on loopback: the feet in a child process, the arms here,
    both on ``config`` (the whole TaskConfig: see the module docstring).
    ``domain``: the DDS domain (default: a random one in 150..230, so concurrent runs do not meet);
    ``pipeline``, ``timeline``: see :func:`run_arms`."""
    c = config if config is not None else _config(1.0, 0, 0.0)
    dom = random.randint(150, 230) if domain is None else domain
    net = NetworkConfig(domain=dom)
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    with tempfile.TemporaryDirectory(prefix="footpad-split-") as tmp:  # mode 0700
        task_file = Path(tmp) / "task_config.pickle"
        task_file.write_bytes(pickle.dumps(c))
        args = [sys.executable, "-m", "footpad.net.split_task", "feet", "--task-config", str(task_file),
                "--domain", str(dom)]
        if phases:
            args += ["--phases", "".join(phases)]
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
    """``python -m footpad.net.split_task feet|arms --duration S --seed N --noise N [--config SETUP]
    --domain D`` (give both commands the same task options)."""
    ap = argparse.ArgumentParser(prog="python -m footpad.net.split_task")
    ap.add_argument("role", choices=("feet", "arms"))
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--config", default="", help="a lab setup file, applied as footpad demo --config applies it")
    ap.add_argument("--task-config", default="", help=argparse.SUPPRESS)  # run_split's pickled TaskConfig
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--phases", default="")
    ap.add_argument("--no-pipeline", action="store_true", help="arms: strict lockstep (no one-period delay)")
    a = ap.parse_args(argv)
    if a.task_config and a.config:
        ap.error("--task-config (written by run_split) and --config exclude each other")
    c = _load_task_config(a.task_config) if a.task_config else _config(a.duration, a.seed, a.noise, a.config or None)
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
