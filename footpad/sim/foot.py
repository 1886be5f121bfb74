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

The ankle.  A foot on the pedal is not a point: the sole lies on the plate
and the ankle resists the plate's roll and yaw.  While the foot is on the
pedal (either mode) it holds the platform's passive joints phi (roll) and
psi (yaw) at the angles they had when it was placed, with a rotational
spring-damper per axis

    tau_phi = k_roll (phi_0 - phi) - c_roll dphi      [Nm]
    tau_psi = k_yaw  (psi_0 - psi) - c_yaw  dpsi

(:meth:`Foot.ankle_torque`).  The twin applies it as a pure couple on the
pedal that loads roll and yaw and not the pitch drive, so a force the user
renders at the tip is not changed by it; the F/T sensor measures that couple
in its torque channels.  Defaults: 30 Nm/rad and 1 Nm s/rad on both axes --
the order of magnitude of a relaxed seated ankle in inversion-eversion (tens
of Nm/rad; e.g. Lee et al., J. Biomech. 44:1901, 2011), rounded, not a
measurement.  ``FootParams(ankle_stiffness=(0, 0), ankle_damping=(0, 0))``
is the point foot of earlier versions, on which the passive joints move
freely (the platform's self-motion, see docs/simulation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError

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
    ankle_stiffness: tuple[float, float] = (30.0, 30.0)  #: ankle hold on (phi roll, psi yaw) [Nm/rad]
    ankle_damping: tuple[float, float] = (1.0, 1.0)  #: ankle damping on (phi roll, psi yaw) [Nm s/rad]

    def __post_init__(self) -> None:
        for name in ("mass", "contact_stiffness", "contact_damping", "leg_stiffness", "leg_damping"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0) or (name == "mass" and v <= 0):
                raise CommandError(f"FootParams.{name} must be a finite number >= 0 (mass > 0), got {v!r}")
        for name in ("ankle_stiffness", "ankle_damping"):
            v = getattr(self, name)
            try:
                pair = tuple(float(x) for x in v)
            except (TypeError, ValueError):
                pair = ()
            if len(pair) != 2 or not all(np.isfinite(x) and x >= 0 for x in pair):
                raise CommandError(f"FootParams.{name} must be two finite numbers >= 0 (phi roll, psi yaw), "
                                   f"got {v!r}")
            object.__setattr__(self, name, pair)


Vec = tuple[float, float, float]
_F64 = np.dtype(np.float64)


def _script(value: Script, what: str) -> Callable[[float], Vec]:
    """A validated script returning plain float triples."""
    isfinite = math.isfinite
    if callable(value):
        fn = value

        def call(t: float) -> Vec:
            try:
                r = fn(t)
                if type(r) is np.ndarray and r.shape == (3,) and r.dtype == _F64:  # the usual: no conversion
                    x, y, z = r.tolist()
                else:
                    x, y, z = (float(v) for v in np.asarray(r, dtype=float).reshape(3))
            except (TypeError, ValueError):
                raise CommandError(f"foot {what} script at t={t:.4f} s did not return 3 numbers") from None
            if not (isfinite(x) and isfinite(y) and isfinite(z)):
                raise CommandError(f"foot {what} script returned {(x, y, z)} at t={t:.4f} s; expected finite numbers")
            return (x, y, z)

        return call
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise CommandError(f"foot {what}: expected 3 finite numbers (x, y, z in Sigma_0), got {value!r}")
    const: Vec = tuple(float(v) for v in arr)  # type: ignore[assignment]
    return lambda t: const


_ZERO: Vec = (0.0, 0.0, 0.0)


class Foot:
    """The operator's foot; owned and stepped by one :class:`~footpad.sim.twin.Twin`.

    Scripts use the twin's simulated time.  Read :attr:`force` for the force
    the foot applied to the pedal during the last physics step.  (Internally
    plain floats: this runs once per physics step.)"""

    def __init__(self, params: FootParams | None = None) -> None:
        self.params = params if params is not None else FootParams()
        self._mode = "off"
        self._script: Callable[[float], Vec] | None = None
        self._place = False
        self._x: Vec = _ZERO
        self._v: Vec = _ZERO
        self._force: Vec = _ZERO
        self._prev_target: Vec | None = None
        self._ankle_ref: tuple[float, float] | None = None
        self._ankle: tuple[float, float] = (0.0, 0.0)
        kr, ky = self.params.ankle_stiffness
        cr, cy = self.params.ankle_damping
        self._ankle_gains = (kr, ky, cr, cy)
        self._has_ankle = any(self._ankle_gains)

    # ---------------------------------------------------------------- control

    @property
    def mode(self) -> str:
        """``"off"``, ``"force"`` or ``"track"``."""
        return self._mode

    @property
    def active(self) -> bool:
        """True while the foot is on the pedal (``"force"`` or ``"track"``)."""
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
        self._force = _ZERO
        self._ankle_ref = None
        self._ankle = (0.0, 0.0)

    def _start(self, mode: str, script: Callable[[float], Vec]) -> None:
        if self._mode == "off":
            self._place = True
            self._ankle_ref = None
        self._mode = mode
        self._script = script
        self._prev_target = None

    # ------------------------------------------------------------------ state

    @property
    def position(self) -> NDArray[np.float64]:
        """Foot mass position in Sigma_0 [m] (meaningful while active)."""
        return np.array(self._x)

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Foot mass velocity in Sigma_0 [m/s]."""
        return np.array(self._v)

    @property
    def force(self) -> NDArray[np.float64]:
        """Force the foot applied to the pedal tip in the last step [N, Sigma_0]."""
        return np.array(self._force)

    @property
    def ankle_reference(self) -> NDArray[np.float64] | None:
        """The (phi, psi) angles [rad] the ankle holds (those at placement), None while lifted."""
        return None if self._ankle_ref is None else np.array(self._ankle_ref)

    @property
    def ankle_torques(self) -> NDArray[np.float64]:
        """Ankle torques (tau_phi, tau_psi) [Nm] on the passive joints in the last physics step."""
        return np.array(self._ankle)

    # ------------------------------------------------------------ integration

    def ankle_torque(self, phi: float, psi: float, dphi: float, dpsi: float) -> tuple[float, float]:
        """The ankle's torques (tau_phi, tau_psi) [Nm] on the passive roll and
        yaw joints for their angles [rad] and rates [rad/s]; (0, 0) while the
        foot is lifted.  The first call after placement takes the angles as
        the ones to hold."""
        if self._mode == "off" or not self._has_ankle:
            self._ankle = (0.0, 0.0)
            return self._ankle
        ref = self._ankle_ref
        if ref is None:
            ref = self._ankle_ref = (float(phi), float(psi))
        kr, ky, cr, cy = self._ankle_gains
        self._ankle = (kr * (ref[0] - phi) - cr * dphi, ky * (ref[1] - psi) - cy * dpsi)
        return self._ankle


    def contact_force(self, tip: Sequence[float], tip_velocity: Sequence[float]) -> Vec:
        """Force on the pedal [N, Sigma_0] for the current foot state and the
        given tip position [m] / velocity [m/s]; places the foot on the tip
        first when a mode just started."""
        if self._mode == "off":
            return _ZERO
        if self._place:
            self._x = (float(tip[0]), float(tip[1]), float(tip[2]))
            self._v = (float(tip_velocity[0]), float(tip_velocity[1]), float(tip_velocity[2]))
            self._place = False
        p = self.params
        k, c = p.contact_stiffness, p.contact_damping
        x, v = self._x, self._v
        self._force = (
            k * (x[0] - tip[0]) + c * (v[0] - tip_velocity[0]),
            k * (x[1] - tip[1]) + c * (v[1] - tip_velocity[1]),
            k * (x[2] - tip[2]) + c * (v[2] - tip_velocity[2]),
        )
        return self._force

    def advance(self, t: float, h: float) -> None:
        """Integrate the foot mass over one physics step ``h`` [s] starting at
        time ``t``, with the contact force from :meth:`contact_force`."""
        if self._mode == "off" or self._script is None:
            return
        p = self.params
        x, v, f = self._x, self._v, self._force
        C = p.leg_damping
        if self._mode == "force":
            u = self._script(t)
            leg = (u[0] - C * v[0], u[1] - C * v[1], u[2] - C * v[2])
        else:
            target = self._script(t)
            prev = self._prev_target
            if prev is None:
                vt: Vec = _ZERO
            else:
                vt = ((target[0] - prev[0]) / h, (target[1] - prev[1]) / h, (target[2] - prev[2]) / h)
            self._prev_target = target
            K = p.leg_stiffness
            leg = (
                K * (target[0] - x[0]) + C * (vt[0] - v[0]),
                K * (target[1] - x[1]) + C * (vt[1] - v[1]),
                K * (target[2] - x[2]) + C * (vt[2] - v[2]),
            )
        g = h / p.mass
        v = (v[0] + (leg[0] - f[0]) * g, v[1] + (leg[1] - f[1]) * g, v[2] + (leg[2] - f[2]) * g)
        self._v = v
        self._x = (x[0] + v[0] * h, x[1] + v[1] * h, x[2] + v[2] * h)
