"""Run the task headless: both twins, both arms, the scripted operator, the log."""

from __future__ import annotations

import copy

import time
from typing import Any, Callable

from footpad.teleop.ds_impedance import DSImpedanceConfig
from footpad.teleop.mapping import Telefunctioning, Upsilon, paper_preset
from footpad.teleop.session import BipedalSession, TeleopSide
from footpad.teleop.task.config import PHASES, TaskConfig
from footpad.teleop.task.log import TaskLog, TaskResult
from footpad.teleop.task.metrics import compute_metrics
from footpad.teleop.task.operator import SoleHold, intent_scripts
from footpad.teleop.task.scene import TaskWorld


Progress = Callable[[float, str], None]


def run_task(config: TaskConfig | None = None, *, progress: Progress | None = None,
             phases: tuple[str, ...] | None = None, observer: Any = None) -> TaskResult:
    """Run the task headless and return the log and metrics.

    ``progress(fraction, phase)`` is called every ~1 % of the run.
    ``phases``: run only up to the last phase named (e.g. ``("a", ..., "e")``
    to stop after the disturbances; default all).  ``observer`` (e.g. a
    :class:`footpad.tools.live_view.TaskFeed`): ``observer.start(world, platforms)``
    once the world and the platforms exist, ``observer.cycle(t, samples)`` after
    every cycle (in the control loop: keep it cheap)."""
    import footpad

    c = config if config is not None else TaskConfig()
    scripts, windows, loads, hammers = intent_scripts(c)
    last = PHASES.index(phases[-1]) if phases else len(PHASES) - 1
    t_end = windows[PHASES[last]][1]
    world = TaskWorld(c)
    platforms: dict[str, Any] = {}
    try:
        for side in ("left", "right"):
            p = footpad.open(twin_url(c, side), **twin_options(c, side))
            platforms[side] = p
            p.enable()
        sides = []
        for side in ("left", "right"):
            p = platforms[side]
            origin = p.read().tip
            tf = task_telefunctioning(c, side, origin)
            sc = scripts[side]
            t_offset = p.clock()
            up = tf.upsilon
            p.foot.track(lambda t, sc=sc, up=up, t_offset=t_offset: up.inverse(sc(t - t_offset)))
            arm = RobotFT(world.arms[side], c.robot_ft) if c.robot_ft.enabled else world.arms[side]
            sides.append(TeleopSide(p, arm, tf, controller=_fresh(c.controller), rendering=c.rendering,
                                    orientation=world.orientation[side], pre_platform_step=SoleHold(p)))
        pending_loads = list(loads)
        for th in hammers:
            world.hammer(world.world.t + th, c.hammer_duration)
        session = BipedalSession(sides, period=c.period)
        if observer is not None:
            observer.start(world, platforms)
        n = int(round(t_end / c.period))
        log = TaskLog(n)
        every = max(1, n // 100)
        t_wall = time.perf_counter()
        for k in range(n):
            t = session.t
            while pending_loads and t >= pending_loads[0]:
                world.add_load(c.load[len(loads) - len(pending_loads)])
                pending_loads.pop(0)
            ph = _phase_at(windows, t)
            samples = session.cycle()
            if observer is not None:
                observer.cycle(t, samples)
            log.add(k, ph, samples, world.box_position(), world.box_mass)
            if progress is not None and (k % every == 0 or k == n - 1):
                progress((k + 1) / n, PHASES[ph])
        wall = time.perf_counter() - t_wall
    finally:
        for p in platforms.values():
            p.close()
        world.close()
    arrays = log.arrays()
    metrics = compute_metrics(arrays, windows, c, wall)
    return TaskResult(log=arrays, windows=windows, metrics=metrics, config=c)


def twin_url(c: TaskConfig, side: str) -> str:
    """The URL of ``side``'s twin in the task (homed; F/T noise and its seed from ``c``)."""
    return f"sim://{side}?homed=1&seed={c.seed + (side == 'left')}&noise={c.ft_noise}"


def twin_options(c: TaskConfig, side: str) -> dict[str, Any]:
    """The ``footpad.open`` options of ``side``'s twin: the foot, and what ``c`` sets for
    that side (``spec``, ``safety``, ``model``; absent ones are not passed: the defaults)."""
    options: dict[str, Any] = {"foot": c.foot}
    model = c.model_for(side)
    if model:
        options["model"] = model
    if side in c.specs:
        options["spec"] = c.specs[side]
    if side in c.safety:
        options["safety"] = c.safety[side]
    return options


def task_telefunctioning(c: TaskConfig, side: str, platform_origin: Any) -> Telefunctioning:
    """The maps of ``side``: ``c.telefunctioning[side]`` (a
    :class:`~footpad.tools.setup_file.TelefunctioningConfig`), with the origins it
    leaves unset anchored at the task's poses -- ``platform_origin`` (the pedal tip
    at the start [m], Sigma_0) maps to the arm's ready pose; without one the paper
    preset so anchored."""
    robot_origin = TaskWorld.READY[side]
    cfg = c.telefunctioning.get(side)
    if cfg is None:
        return paper_preset(side, platform_origin=platform_origin, robot_origin=robot_origin)  # type: ignore[arg-type]
    from dataclasses import replace

    import numpy as np

    tf = cfg.build()
    up = tf.upsilon
    up = Upsilon(rotation=up.rotation, scale=up.scale,
                 platform_origin=(np.asarray(cfg.platform_origin, float) if cfg.platform_origin is not None
                                  else np.asarray(platform_origin, float)),
                 robot_origin=(np.asarray(cfg.robot_origin, float) if cfg.robot_origin is not None
                               else np.asarray(robot_origin, float)))
    return replace(tf, upsilon=up)


class RobotFT:
    """An arm whose measured wrench passes the robot-side F/T pipeline
    (:class:`~footpad.teleop.task.config.RobotFTConfig`): sampled at its rate,
    held, low-passed.  Everything else is the arm's."""

    def __init__(self, arm: Any, config: Any) -> None:
        import math

        self._arm = arm
        self.config = config
        self._next = -1.0
        self._held = None
        self._x1 = self._x2 = self._y1 = self._y2 = None
        fc = config.cutoff
        if fc is not None:
            w = math.tan(math.pi * fc / config.rate)
            k, r2 = w * w, math.sqrt(2.0)
            a0 = 1 + r2 * w + k
            self._b = (k / a0, 2 * k / a0, k / a0)
            self._a = (2 * (k - 1) / a0, (1 - r2 * w + k) / a0)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._arm, name)

    def read(self) -> Any:
        import numpy as np

        a = self._arm.read()
        if self._held is None or a.t >= self._next - 1e-9:
            x = np.array(a.wrench, dtype=float)
            if self.config.cutoff is not None and np.all(np.isfinite(x)):
                if self._x1 is None:
                    self._x1 = self._x2 = self._y1 = self._y2 = x
                b0, b1, b2 = self._b
                a1, a2 = self._a
                y = b0 * x + b1 * self._x1 + b2 * self._x2 - a1 * self._y1 - a2 * self._y2
                self._x2, self._x1, self._y2, self._y1 = self._x1, x, self._y1, y
                x = y
            self._held = x
            self._next = (a.t if self._next < 0 else self._next) + 1.0 / self.config.rate
        out = copy.copy(a)  # the arm's state, with the pipeline's wrench (the arm's own object untouched)
        out.wrench = self._held.copy()
        return out


def _fresh(cfg: DSImpedanceConfig) -> DSImpedanceConfig:
    from dataclasses import replace

    return replace(cfg, tank=replace(cfg.tank))


def _phase_at(windows: dict[str, tuple[float, float]], t: float) -> int:
    for i, p in enumerate(PHASES):
        if t < windows[p][1]:
            return i
    return len(PHASES) - 1


__all__ = ["Progress", "run_task", "task_telefunctioning", "twin_options", "twin_url"]
