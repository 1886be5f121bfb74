"""The task's configuration and phases (see :mod:`footpad.teleop.task`).

Rates: one control cycle every ``period`` (default 2 ms, 500 Hz): both
platforms step their 1 ms period twice, the arm world steps its 1 ms
physics twice.  The lab's host loop ran at 200 Hz; 500 Hz keeps the
contact-rich arm simulation stable and still finishes the demo fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from footpad.sim.foot import FootParams
from footpad.teleop.ds_impedance import DSImpedanceConfig
from footpad.teleop.rendering import RenderingConfig

if TYPE_CHECKING:  # pragma: no cover
    from footpad.model.spec import PlatformSpec
    from footpad.safety.config import SafetyConfig
    from footpad.tools.setup_file import TelefunctioningConfig


@dataclass
class RobotFTConfig:
    """The robot-side F/T pipeline that measures ``F_R`` (as the lab's wrist
    sensor and its filter did; the paper gives neither, these defaults are
    assumptions): the arm's contact wrench sampled at ``rate`` [Hz] (held
    between samples) and low-passed by a second-order Butterworth at
    ``cutoff`` [Hz] (discretised at ``rate``; ``None``: no filter).
    ``enabled=False`` renders pybullet's raw contact force (earlier demos)."""

    enabled: bool = True
    rate: float = 200.0
    cutoff: float | None = 10.0


PHASES = ("a", "b", "c", "d", "e", "f")
PHASE_NAMES = {"a": "idle", "b": "fetch", "c": "grasp and lift", "d": "load", "e": "hammer", "f": "retreat"}
FREE_PHASES = ("a", "b", "f")
CONTACT_PHASES = ("c", "d", "e")


@dataclass
class TaskConfig:
    """The simulated task.  Lengths m, masses kg, forces N, times s.

    ``duration_scale`` stretches every phase (1.0: 26 s of simulated time).
    ``grasp_force``: the squeeze the script aims at (robot side), which sets
    how far past the box wall the feet push; the resulting force depends on
    the foot's yielding and the arms' impedance.  ``hammer_force`` /
    ``hammer_duration`` / ``hammer_count``: the impulses of phase e.
    ``load``: masses added in phase d.

    What a lab's setup file gives (``footpad demo --config``,
    :func:`footpad.teleop.task.setup.apply_setup`), per side (keys ``"left"``,
    ``"right"``; a side absent from a dict keeps the default):

    * ``specs``: the :class:`~footpad.model.spec.PlatformSpec` the side's twin
      is opened with (default: the twin's paper spec of that side);
    * ``safety``: the :class:`~footpad.safety.SafetyConfig` of the side's
      supervisor, passed as ``footpad.open(url, safety=...)`` (default: the
      spec-derived defaults);
    * ``telefunctioning``: a
      :class:`~footpad.tools.setup_file.TelefunctioningConfig` (preset, scale,
      gain, rotation, origins); origins it leaves unset are anchored at the
      task's poses (the platform's tip at the start -> the arm's ready pose),
      as the default paper preset is;
    * ``models``: an ``identified.toml`` path for the side's twin
      (``sim://<side>?model=...``).  ``model`` (older, the right twin's) is
      kept: it is used for the right side when ``models`` has no ``"right"``.
    """

    period: float = 0.002
    duration_scale: float = 1.0
    box_half: tuple[float, float, float] = (0.08, 0.10, 0.07)
    box_mass: float = 0.4
    box_friction: float = 1.0
    pad_friction: float = 1.2
    table_top: float = 0.15
    box_x: float = 0.55
    load: tuple[float, ...] = (0.3, 0.3)
    lift: float = 0.12
    grasp_force: float = 12.0
    hammer_force: float = 12.0
    hammer_duration: float = 0.015
    hammer_count: int = 5
    controller: DSImpedanceConfig = field(default_factory=lambda: DSImpedanceConfig(
        l0=150.0, l1=300.0, max_speed=0.4, max_force=40.0, orientation_stiffness=15.0, orientation_damping=0.6))
    rendering: RenderingConfig = field(default_factory=RenderingConfig)
    foot: FootParams = field(default_factory=lambda: FootParams(leg_stiffness=2000.0, leg_damping=200.0))
    seed: int = 0
    ft_noise: float = 0.0
    robot_ft: RobotFTConfig = field(default_factory=RobotFTConfig)
    metric_cutoff: float = 10.0  #: low-pass [Hz] of the filtered force RMSE (both signals, 2nd-order Butterworth)
    model: str | None = None  #: an identified.toml for the right twin (``sim://right?model=...``)
    specs: "dict[str, PlatformSpec]" = field(default_factory=dict)  #: per side: the twin's spec
    safety: "dict[str, SafetyConfig]" = field(default_factory=dict)  #: per side: supervisor settings
    telefunctioning: "dict[str, TelefunctioningConfig]" = field(default_factory=dict)  #: per side: the maps
    models: dict[str, str] = field(default_factory=dict)  #: per side: an identified.toml for the twin

    def model_for(self, side: str) -> str | None:
        """The identified.toml of ``side``'s twin (``models``, then ``model`` for the right; None: none)."""
        if side in self.models:
            return self.models[side]
        return self.model if side == "right" else None

    @property
    def phase_durations(self) -> dict[str, float]:
        """Duration [s] of each phase a..f (2, 4, 6, 4, 4.5, 5.5 s times ``duration_scale``)."""
        base = {"a": 2.0, "b": 4.0, "c": 6.0, "d": 4.0, "e": 4.5, "f": 5.5}
        return {k: v * self.duration_scale for k, v in base.items()}

    @property
    def duration(self) -> float:
        """Total simulated time of the task [s] (26 s at ``duration_scale = 1``)."""
        return sum(self.phase_durations.values())


__all__ = ["CONTACT_PHASES", "FREE_PHASES", "PHASES", "PHASE_NAMES", "RobotFTConfig", "TaskConfig"]
