"""The seated operator's foot on the pedal (a light model for the twin).

The foot/shank is a point mass ``m`` at ``position`` (Sigma_0) joined to the
pedal tip by the sole's spring-damper (``contact_stiffness``,
``contact_damping``).  The force the foot applies to the pedal is

    F = k_c (x_foot - x_tip) + c_c (v_foot - v_tip)      [N, Sigma_0]

and it is what the twin's F/T sensor measures (sign: force *on the pedal*).
The leg drives the mass in one of three modes:

* ``"off"``   -- foot lifted: no force on the pedal.
* ``"force"`` -- :meth:`Foot.push`: the leg pushes with a scripted force
  ``f(t)`` [N] through its own damping, ``F_leg = f(t) - C v`` (a leg is
  not a free mass); at rest the pedal feels ``F = f``.
* ``"track"`` -- :meth:`Foot.track`: the leg follows a scripted tip target
  ``x_d(t)`` [m] through a muscle impedance (``leg_stiffness``,
  ``leg_damping``): ``F_leg = K (x_d - x) + C (v_d - v)``.

The mass integrates ``m a = F_leg - F`` by semi-implicit Euler at the twin's
physics step.  Gravity on the foot is left out: the seated operator carries
the weight of the leg (add a constant downward ``f`` to model resting
weight).  When a mode starts from ``"off"`` the foot is placed on the tip
with zero spring stretch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CommandError

Script = Union[ArrayLike, Callable[[float], ArrayLike]]
"""A constant (3,) vector or a function of simulated time ``t`` [s] returning one."""


@dataclass(frozen=True)
class FootParams:
    """Mass and impedances of the foot model (SI)."""

    mass: float = 1.0  #: foot + shank mass moving with the pedal [kg]
    contact_stiffness: float = 2000.0  #: sole / shoe stiffness [N/m]
    contact_damping: float = 10.0  #: sole damping [N s/m]
    leg_stiffness: float = 400.0  #: muscle stiffness when tracking [N/m]
    leg_damping: float = 40.0  #: muscle damping (both modes) [N s/m]

    def __post_init__(self) -> None:
        for name in ("mass", "contact_stiffness", "contact_damping", "leg_stiffness", "leg_damping"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0) or (name == "mass" and v <= 0):
                raise CommandError(f"FootParams.{name} must be a finite number >= 0 (mass > 0), got {v!r}")


def _script(value: Script, what: str) -> Callable[[float], NDArray[np.float64]]:
    if callable(value):
        fn = value

        def call(t: float) -> NDArray[np.float64]:
            out = np.asarray(fn(t), dtype=float)
            if out.shape != (3,) or not np.all(np.isfinite(out)):
                raise CommandError(f"foot {what} script returned {out!r} at t={t:.4f} s; expected 3 finite numbers")
            return out

        return call
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise CommandError(f"foot {what}: expected 3 finite numbers (x, y, z in Sigma_0), got {value!r}")
    const = arr.copy()
    return lambda t: const


class Foot:
    """The operator's foot; owned and stepped by one :class:`~footpad.sim.twin.Twin`.

    Scripts use the twin's simulated time.  Read :attr:`force` for the force
    the foot applied to the pedal during the last physics step."""

    def __init__(self, params: FootParams | None = None) -> None:
        self.params = params if params is not None else FootParams()
        self._mode = "off"
        self._script: Callable[[float], NDArray[np.float64]] | None = None
        self._place = False
        self._x = np.zeros(3)
        self._v = np.zeros(3)
        self._force = np.zeros(3)
        self._prev_target: NDArray[np.float64] | None = None

    # ---------------------------------------------------------------- control

    @property
    def mode(self) -> str:
        """``"off"``, ``"force"`` or ``"track"``."""
        return self._mode

    @property
    def active(self) -> bool:
        return self._mode != "off"

    def push(self, force: Script) -> None:
        """Push the pedal with ``force`` (3,) [N, Sigma_0] or ``force(t)``."""
        self._start("force", _script(force, "force"))

    def track(self, target: Script) -> None:
        """Drive the pedal tip toward ``target`` (3,) [m, Sigma_0] or ``target(t)``."""
        self._start("track", _script(target, "target"))

    def release(self) -> None:
        """Lift the foot: no more force on the pedal."""
        self._mode = "off"
        self._script = None
        self._force = np.zeros(3)

    def _start(self, mode: str, script: Callable[[float], NDArray[np.float64]]) -> None:
        if self._mode == "off":
            self._place = True
        self._mode = mode
        self._script = script
        self._prev_target = None

    # ------------------------------------------------------------------ state

    @property
    def position(self) -> NDArray[np.float64]:
        """Foot mass position in Sigma_0 [m] (meaningful while active)."""
        return self._x.copy()

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Foot mass velocity in Sigma_0 [m/s]."""
        return self._v.copy()

    @property
    def force(self) -> NDArray[np.float64]:
        """Force the foot applied to the pedal tip in the last step [N, Sigma_0]."""
        return self._force.copy()

    # ------------------------------------------------------------ integration

    def contact_force(self, tip: NDArray[np.float64], tip_velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        """Force on the pedal [N, Sigma_0] for the current foot state and the
        given tip position [m] / velocity [m/s]; places the foot on the tip
        first when a mode just started."""
        if self._mode == "off":
            return np.zeros(3)
        if self._place:
            self._x = np.array(tip, dtype=float)
            self._v = np.array(tip_velocity, dtype=float)
            self._place = False
        p = self.params
        self._force = p.contact_stiffness * (self._x - tip) + p.contact_damping * (self._v - tip_velocity)
        return self._force

    def advance(self, t: float, h: float) -> None:
        """Integrate the foot mass over one physics step ``h`` [s] ending at
        time ``t + h``, with the contact force from :meth:`contact_force`."""
        if self._mode == "off" or self._script is None:
            return
        p = self.params
        if self._mode == "force":
            leg = self._script(t) - p.leg_damping * self._v
        else:
            target = self._script(t)
            v_target = np.zeros(3) if self._prev_target is None else (target - self._prev_target) / h
            self._prev_target = target
            leg = p.leg_stiffness * (target - self._x) + p.leg_damping * (v_target - self._v)
        self._v = self._v + (leg - self._force) * (h / p.mass)
        self._x = self._x + self._v * h
