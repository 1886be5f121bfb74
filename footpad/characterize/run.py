"""A characterization run on any platform: :func:`characterize`.

Opens nothing itself: give it an open platform (``footpad.open(url,
safety=characterize_safety(spec))``).  It homes and centres if needed, then
runs the tests in order friction -> inertia -> zwidth -> transparency (each
uses what the ones before identified), all inside one
:func:`~footpad.procedures.control.procedure` in ``CENTERING`` mode.  An
interruption (Ctrl-C, :class:`~footpad.characterize.common.Interrupted`, a
fault) ends the procedure -- effort zero -- and returns what was measured
so far (``result.interrupted`` says why).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from footpad.characterize.common import MOVE_SPEED, CharacterizeConfig, Interrupted, Loop, safe_center
from footpad.characterize.friction import AxisFriction, identify_friction
from footpad.characterize.inertia import AxisInertia, identify_inertia
from footpad.characterize.transparency import AxisTransparency, identify_transparency
from footpad.characterize.zwidth import ZWidthLine, identify_zwidth
from footpad.errors import FootpadError
from footpad.model.spec import JOINT_NAMES
from footpad.sim.identified import IdentifiedModel
from footpad.state import Mode

TESTS = ("friction", "inertia", "zwidth", "transparency")


@dataclass
class CharacterizeResult:
    """What a run measured (each part None or empty when not run)."""

    url: str
    tests: tuple[str, ...]
    config: CharacterizeConfig
    safety: dict[str, Any]
    friction: dict[str, AxisFriction] = field(default_factory=dict)
    inertia: dict[str, AxisInertia] = field(default_factory=dict)
    zwidth: list[ZWidthLine] = field(default_factory=list)
    transparency: dict[str, AxisTransparency] = field(default_factory=dict)
    interrupted: str | None = None
    skipped: list[str] = field(default_factory=list)
    sim_time: float = 0.0
    wall_time: float = 0.0
    date: str = ""

    def identified(self) -> IdentifiedModel:
        """The :class:`~footpad.sim.identified.IdentifiedModel` of what was identified."""
        from footpad import __version__

        gravity = {a: r.gravity for a, r in self.friction.items() if r.gravity is not None}
        return IdentifiedModel(
            friction={a: r.terms for a, r in self.friction.items()},
            inertia={a: r.scale for a, r in self.inertia.items()},
            gravity=gravity,  # type: ignore[arg-type]
            meta={"url": self.url, "date": self.date, "footpad_version": __version__,
                  "tests": list(self.tests), "complete": self.interrupted is None},
        )


Progress = Callable[[str, float], None]


def characterize(platform: Any, tests: tuple[str, ...] = TESTS, config: CharacterizeConfig | None = None, *,
                 progress: Progress | None = None, should_stop: Callable[[], bool] | None = None,
                 home: bool = True) -> CharacterizeResult:
    """Run ``tests`` on ``platform`` (see the module docstring).

    ``progress(message, fraction)``: called as the run goes.  ``home``:
    home (if not homed) and centre first."""
    import time

    cfg = config if config is not None else CharacterizeConfig()
    unknown = [t for t in tests if t not in TESTS]
    if unknown:
        raise FootpadError(f"unknown test(s) {', '.join(unknown)}; accepted: {', '.join(TESTS)}")
    order = tuple(t for t in TESTS if t in tests)
    res = CharacterizeResult(url=platform.url, tests=order, config=cfg, safety=platform.safety_config.to_dict(),
                             date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    t_wall = time.perf_counter()
    t_sim0 = platform.clock()
    done = [0]
    total = max(1, len(order))

    def say(msg: str) -> None:
        if progress is not None:
            progress(msg, done[0] / total)

    def stop() -> bool:
        return bool(should_stop and should_stop())

    try:
        if home:
            s = platform.read()
            act = [i for i, a in enumerate(platform.spec.joints.actuated) if a]
            if not all(s.homed[i] for i in act):
                say("homing")
                platform.home()
            say("centering")
            platform.center(enable=False)
        from footpad.procedures.control import procedure

        with procedure(platform, Mode.CENTERING) as ctl:
            loop = Loop(platform, ctl, cfg, should_stop=stop)
            loop.hold(np.array(platform.read().q), 0.4)  # through the supervisor's ramp
            if "friction" in order:
                identify_friction(loop, cfg, say, res.friction)
                done[0] += 1
            if "inertia" in order:
                identify_inertia(loop, cfg, res.friction, say, res.inertia)
                done[0] += 1
            if "zwidth" in order:
                damping = {}
                for a in cfg.axes:
                    fr = res.friction.get(a)
                    damping[a] = fr.terms.viscous if fr is not None else float(
                        platform.spec.joints.passive_friction[JOINT_NAMES.index(a)])
                scale = {a: r.scale.scale for a, r in res.inertia.items()}
                identify_zwidth(loop, cfg, damping, say, scale, res.zwidth)
                done[0] += 1
            if "transparency" in order:
                if not platform.capabilities.wrench_sensor:
                    res.skipped.append("transparency: the platform has no F/T sensor")
                else:
                    foot = getattr(platform, "foot", None)
                    center = safe_center(platform)
                    center[3:] = np.asarray(platform.read().q)[3:]
                    loop.move(np.array(platform.read().q), center, MOVE_SPEED, 0.3)
                    if foot is not None and hasattr(foot, "track"):
                        foot.track(platform.read().tip)  # the twin's foot holds its place on the pedal
                        loop.hold(center, 0.5)
                    identify_transparency(loop, cfg, say, res.transparency)
                    if foot is not None and hasattr(foot, "release"):
                        foot.release()
                done[0] += 1
    except (KeyboardInterrupt, Interrupted) as exc:
        res.interrupted = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else str(exc)
    except FootpadError as exc:
        res.interrupted = f"{type(exc).__name__}: {exc}"
    res.sim_time = platform.clock() - t_sim0
    res.wall_time = time.perf_counter() - t_wall
    say("done")
    return res


def fmt_ci(value: float, ci: tuple[float, float] | None, digits: int = 3) -> str:
    """``value [lo, hi]`` with ``digits`` significant digits."""
    if ci is None or not all(math.isfinite(c) for c in ci):
        return f"{value:.{digits}g}"
    return f"{value:.{digits}g} [{ci[0]:.{digits}g}, {ci[1]:.{digits}g}]"


__all__ = ["CharacterizeResult", "TESTS", "characterize", "fmt_ci"]
