"""DS-modulated impedance control of a robot arm (Kronander & Billard 2016).

Robot side of the paper's architecture (eq. 6)::

    xd_dot = gain * (Upsilon x_P - x_R)          linear DS, attractor = mapped foot position
    F_u    = D(x) (xd_dot - x_dot) + G(x)          D's first eigenvector along xd_dot

``D = Q diag(l0, l1, l1) Q^T``: the first column of ``Q`` is
``xd_dot / |xd_dot|``, the others are completed by Gram-Schmidt against the
previous basis — exactly the construction of the reference implementation
``epfl-lasa/passive-ds-control`` (``DSController::ComputeDamping``): when
``|xd_dot|`` is at or below ``min_speed`` (1e-6) the previous basis is kept.
``l0`` [N s/m] damps along the task direction, ``l1`` [N s/m] in the
orthogonal plane (selective rigidity against disturbances).

Written as the reference does, ``F = -D v + l0 f`` (equal to ``D (f - v)``
because ``D f = l0 f``).  The passive variant (:class:`EnergyTank`) splits the
DS into a conservative part ``f_c`` and a non-conservative part ``f_nc``
(default: all of it non-conservative, as the reference's ``UpdatePassive``)::

    z      = v . f_nc
    F      = -D v + l0 f_c + l0 beta_r(z, s) f_nc
    ds/dt  = alpha(s) v^T D v - beta_s(z, s) l0 z,     0 <= s <= s_max

so energy the controller injects through ``f_nc`` is first taken from the
tank ``s`` [J], which is filled by what the damping dissipates.  Smooth
switching functions as in the reference's ``SmoothTruncation.hpp``;
``alpha(s)`` is zero only near ``s_max`` (Kronander & Billard: ``alpha = 0``
for ``s >= s_max``), so an empty tank is refilled by the damping.

Orientation: PD on the axis-angle of ``R_d R^T`` (paper), torque
``K_o e - D_o w`` in the world frame.

Units: positions m, velocities m/s, forces N, torques Nm, energy J; all
vectors in the robot world frame.

The per-cycle path (:meth:`DSImpedanceController.update`) works on the
3-vectors as plain floats (no small numpy temporaries); it computes the same
law, equal to the matrix form up to floating-point rounding
(``tests/test_teleop.py`` compares it with a numpy transcription).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError

MIN_SPEED = 1e-6
"""Below this ``|xd_dot|`` [m/s] the damping basis is not recomputed (reference value)."""

GravityModel = Callable[[NDArray[np.float64]], NDArray[np.float64]]

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def _floats3(value: ArrayLike, what: str) -> Vec3:
    """``value`` (a 3-vector) as three floats, or a CommandError for another shape."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise CommandError(f"{what}: expected a 3-vector, got shape {arr.shape}")
    x, y, z = arr.tolist()
    return x, y, z


def _rows3(value: ArrayLike, what: str) -> Mat3:
    """``value`` (a 3x3 matrix) as three row tuples of floats, or a CommandError."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3, 3):
        raise CommandError(f"{what}: expected a 3x3 matrix, got shape {arr.shape}")
    r0, r1, r2 = arr.tolist()
    return (r0[0], r0[1], r0[2]), (r1[0], r1[1], r1[2]), (r2[0], r2[1], r2[2])


# ---------------------------------------------------------------------------
# damping matrix
# ---------------------------------------------------------------------------


def orthonormalize(basis: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gram-Schmidt on the columns of a square ``basis`` (in place and returned):
    column 0 is normalised, each next column is made orthogonal to the previous
    ones and normalised (the reference's ``orthonormalize``).  Differences
    from the reference, for robustness only: each projection pass runs twice,
    and a column that becomes (nearly) parallel to the previous ones (norm
    below 1e-6 after projection) is replaced by the unit axis least aligned
    with them — the reference would divide by ~0 there."""
    n = basis.shape[0]
    if n == 3 and _orthonormalize3(basis):
        return basis
    basis[:, 0] /= np.linalg.norm(basis[:, 0])
    for i in range(1, n):
        for _ in range(2):  # twice: classical Gram-Schmidt loses orthogonality on near-parallel columns
            for j in range(i):
                basis[:, i] -= basis[:, j].dot(basis[:, i]) * basis[:, j]
        norm = np.linalg.norm(basis[:, i])
        if norm < 1e-6:
            # degenerate: the new direction is (anti)parallel to an old column;
            # replace it by the unit vector least aligned with the columns so far
            cand = np.eye(n)[np.argmin(np.abs(basis[:, :i]).sum(axis=1))]
            for j in range(i):
                cand = cand - basis[:, j].dot(cand) * basis[:, j]
            basis[:, i] = cand
            norm = np.linalg.norm(cand)
        basis[:, i] /= norm
    return basis


def _orthonormalize3(basis: NDArray[np.float64]) -> bool:
    """Gram-Schmidt of a 3x3 basis in plain floats (fast path; same result as
    the general loop).  Returns False (nothing changed) for a degenerate case."""
    (ax, bx, cx), (ay, by, cy), (az, bz, cz) = basis.tolist()
    cols = _gram_schmidt3((ax, ay, az), (bx, by, bz), (cx, cy, cz))
    if cols is None:
        return False
    basis[:, 0], basis[:, 1], basis[:, 2] = cols
    return True


def _gram_schmidt3(a: Vec3, b: Vec3, c: Vec3) -> Mat3 | None:
    """The columns ``a, b, c`` of a 3x3 basis orthonormalised as :func:`orthonormalize`
    does (each projection pass twice); None when ``b`` or ``c`` degenerates
    (norm below 1e-6 after projection: the general loop handles that)."""
    ax, ay, az = a
    bx, by, bz = b
    cx, cy, cz = c
    n = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / n, ay / n, az / n
    for _ in range(2):
        d = ax * bx + ay * by + az * bz
        bx, by, bz = bx - d * ax, by - d * ay, bz - d * az
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    if nb < 1e-6:
        return None
    bx, by, bz = bx / nb, by / nb, bz / nb
    for _ in range(2):
        d = ax * cx + ay * cy + az * cz
        cx, cy, cz = cx - d * ax, cy - d * ay, cz - d * az
        d = bx * cx + by * cy + bz * cz
        cx, cy, cz = cx - d * bx, cy - d * by, cz - d * bz
    nc = math.sqrt(cx * cx + cy * cy + cz * cz)
    if nc < 1e-6:
        return None
    return (ax, ay, az), (bx, by, bz), (cx / nc, cy / nc, cz / nc)


def _compose3(cols: Mat3, eigenvalues: Vec3) -> NDArray[np.float64]:
    """``Q diag(e) Q^T`` (3, 3) for the columns ``cols`` of ``Q``:
    ``D_ij = sum_k (Q_ik e_k) Q_jk``."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = cols
    e0, e1, e2 = eigenvalues
    rows = ((a0, b0, c0), (a1, b1, c1), (a2, b2, c2))  # Q's rows
    return np.array([[(qi0 * e0) * qj0 + (qi1 * e1) * qj1 + (qi2 * e2) * qj2 for qj0, qj1, qj2 in rows]
                     for qi0, qi1, qi2 in rows])


class ModulatedDamping:
    """The state-dependent damping ``D = Q diag(l0, l1, ..., l1) Q^T``.

    ``l0`` [N s/m] is the eigenvalue along the reference velocity, ``l1``
    [N s/m] the one of the orthogonal directions.  The basis ``Q`` starts as
    the identity and follows the reference velocity while its norm is above
    ``min_speed``; below it the previous basis is kept."""

    def __init__(self, l0: float, l1: float, *, dim: int = 3, min_speed: float = MIN_SPEED) -> None:
        if not (l0 > 0 and l1 > 0 and math.isfinite(l0) and math.isfinite(l1)):
            raise CommandError(f"damping eigenvalues must be positive and finite, got l0={l0}, l1={l1} N s/m")
        if not min_speed >= 0:
            raise CommandError(f"min_speed must be >= 0, got {min_speed}")
        self.l0 = float(l0)
        self.l1 = float(l1)
        self.min_speed = float(min_speed)
        self.eigenvalues = np.array([self.l0] + [self.l1] * (dim - 1))
        self.basis = np.eye(dim)
        self.matrix = self._compose()

    def _compose(self) -> NDArray[np.float64]:
        Q = self.basis
        return (Q * self.eigenvalues) @ Q.T

    def update(self, ref_vel: ArrayLike) -> NDArray[np.float64]:
        """Recompute ``D`` for the reference velocity [m/s] and return it (a copy is not made)."""
        f = np.asarray(ref_vel, dtype=float)
        if f.shape == (3,) and self.basis.shape == (3, 3):
            fx, fy, fz = f.tolist()
            return self.update3(fx, fy, fz)
        if float(np.linalg.norm(f)) > self.min_speed:
            self.basis[:, 0] = f
            orthonormalize(self.basis)
            self.matrix = self._compose()
        return self.matrix

    def update3(self, fx: float, fy: float, fz: float) -> NDArray[np.float64]:
        """:meth:`update` of a 3-D damping for the reference velocity ``(fx, fy, fz)``
        [m/s] given as floats (the controller's per-cycle path)."""
        if math.sqrt(fx * fx + fy * fy + fz * fz) > self.min_speed:
            Q = self.basis
            (_, bx, cx), (_, by, cy), (_, bz, cz) = Q.tolist()
            cols = _gram_schmidt3((fx, fy, fz), (bx, by, bz), (cx, cy, cz))
            if cols is None:  # degenerate: the general loop picks a new axis
                Q[:, 0] = (fx, fy, fz)
                orthonormalize(Q)
                self.matrix = self._compose()
            else:
                Q[:, 0], Q[:, 1], Q[:, 2] = cols
                e0, e1, e2 = self.eigenvalues.tolist()
                self.matrix = _compose3(cols, (e0, e1, e2))
        return self.matrix

    def reset(self) -> None:
        """Back to the identity basis."""
        self.basis = np.eye(self.basis.shape[0])
        self.matrix = self._compose()


# ---------------------------------------------------------------------------
# energy tank (smooth switching functions of the reference)
# ---------------------------------------------------------------------------


def smooth_rise(val: float, lo: float, hi: float) -> float:
    """0 below ``lo``, 1 from ``hi`` on, a half sine in between."""
    if val >= hi:
        return 1.0
    if val < lo:
        return 0.0
    return 0.5 + 0.5 * math.sin(math.pi * (val - lo) / (hi - lo) - 0.5 * math.pi)


def smooth_fall(val: float, hi: float, lo: float) -> float:
    """1 below ``hi``, 0 from ``lo`` on (``lo >= hi``), a half sine in between
    (the mirror image of :func:`smooth_rise` over the same interval)."""
    return 1.0 - smooth_rise(val, hi, lo)


@dataclass
class EnergyTank:
    """Energy storage of the passive controller.

    ``s_max`` [J] caps the tank (lab value 10 J), ``ds`` [J] is the width of
    the smooth transitions near empty/full, ``dz`` [W/(N s/m)] the width in
    the power variable ``z = v . f_nc``.  ``s`` starts full."""

    s_max: float = 10.0
    ds: float = 0.1
    dz: float = 0.01
    s: float = field(default=float("nan"))

    def __post_init__(self) -> None:
        if not (self.s_max > 0 and 0 < self.ds <= 0.5 * self.s_max and self.dz > 0):
            raise CommandError(f"energy tank needs s_max > 0, 0 < ds <= s_max/2, dz > 0; got {self.s_max}, {self.ds}, {self.dz}")
        if not math.isfinite(self.s):
            self.s = self.s_max

    def alpha(self) -> float:
        """Fraction of dissipated power stored: 1 up to ``s_max - ds``, 0 when full.

        Kronander & Billard: ``alpha(s) = 0`` for ``s >= s_max``, nothing else;
        in particular an empty tank is refilled by the damping's dissipation."""
        return smooth_fall(self.s, self.s_max - self.ds, self.s_max)

    def beta_r(self, z: float) -> float:
        """Gain on the non-conservative drive: 0 when it would inject power (z > 0) from an empty tank."""
        return 1.0 - smooth_rise(z, 0.0, self.dz) * smooth_fall(self.s, 0.0, self.ds)

    def beta_s(self, z: float) -> float:
        """Gain on the tank's exchange: 0 injecting from an empty tank or extracting into a full one."""
        h1 = smooth_rise(z, -self.dz, 0.0) * smooth_fall(self.s, 0.0, self.ds)
        h2 = smooth_fall(z, 0.0, self.dz) * smooth_rise(self.s, self.s_max - self.ds, self.s_max)
        return 1.0 - h1 - h2

    def reset(self) -> None:
        """Fill the tank (``s = s_max`` [J])."""
        self.s = self.s_max


# ---------------------------------------------------------------------------
# the controller
# ---------------------------------------------------------------------------


@dataclass
class DSImpedanceConfig:
    """Gains of :class:`DSImpedanceController`.

    ``l0`` / ``l1`` [N s/m]: damping along the task direction / orthogonal
    to it.  ``ds_gain`` [1/s]: the linear DS ``xd_dot = ds_gain (x* - x)``
    (the paper's gain is 1).  ``max_speed`` [m/s]: ``|xd_dot|`` is clipped
    to it (None: no clip).  ``max_force`` [N]: ``|F_u|`` clip (None: none).
    ``orientation_stiffness`` [Nm/rad] / ``orientation_damping`` [Nm s/rad]:
    the orientation PD.  ``passive``: use the energy tank; ``tank`` its
    parameters.  ``min_speed`` [m/s]: basis hold threshold (1e-6)."""

    l0: float = 150.0
    l1: float = 150.0
    ds_gain: float = 1.0
    max_speed: float | None = None
    max_force: float | None = None
    orientation_stiffness: float = 5.0
    orientation_damping: float = 0.5
    passive: bool = False
    tank: EnergyTank = field(default_factory=EnergyTank)
    min_speed: float = MIN_SPEED


@dataclass
class ControlOutput:
    """One controller update: ``force`` [N] / ``torque`` [Nm] to command,
    the reference velocity ``xd_dot`` [m/s], the damping ``D`` [N s/m], the
    tank level [J] (NaN without a tank) and the power the controller puts
    into the arm ``F . v`` [W]."""

    force: NDArray[np.float64]
    torque: NDArray[np.float64]
    xd_dot: NDArray[np.float64]
    damping: NDArray[np.float64]
    tank: float
    power: float


def rotation_error(R_desired: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Axis-angle vector [rad] of ``R_d R^T`` (world frame): the rotation
    that takes the measured orientation to the desired one."""
    return np.array(_rotation_error3(_rows3(R_desired, "R_desired"), _rows3(R, "R")))


def _rotation_error3(Rd: Mat3, R: Mat3) -> Vec3:
    """:func:`rotation_error` on rows of floats.

    With ``E = R_d R^T = cos a I + sin a [u]x + (1 - cos a) u u^T``: the
    antisymmetric part ``v = 2 sin a u`` and the trace ``1 + 2 cos a`` give the
    angle by ``atan2`` (well conditioned at 0 and at pi, where ``acos`` of the
    trace loses half the digits) and, away from pi, the axis; near pi, where
    ``v`` vanishes, the axis comes from the symmetric part
    ``(E + E^T)/4 + I/2 = u u^T + O((pi - a)^2)`` and its sign from ``v``."""
    # E = R_d R^T: E_ij = row i of R_d . row j of R
    E = [[a0 * b0 + a1 * b1 + a2 * b2 for b0, b1, b2 in R] for a0, a1, a2 in Rd]
    vx, vy, vz = E[2][1] - E[1][2], E[0][2] - E[2][0], E[1][0] - E[0][1]
    sin = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)
    cos = 0.5 * ((E[0][0] + E[1][1] + E[2][2]) - 1.0)
    angle = math.atan2(sin, cos)
    if sin >= 1e-6:
        k = angle / (2.0 * sin)
        return k * vx, k * vy, k * vz
    if cos > 0.0:  # angle below 1e-6: a u = v / 2 to within a^3 / 6
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    Ea = np.array(E)
    B = 0.25 * (Ea + Ea.T) + 0.5 * np.eye(3)
    diag = np.sqrt(np.clip(np.diag(B), 0.0, None))
    i = int(np.argmax(diag))
    axis = B[:, i] / max(diag[i], 1e-12)
    axis /= np.linalg.norm(axis)
    if axis[0] * vx + axis[1] * vy + axis[2] * vz < 0.0:
        axis = -axis
    ex, ey, ez = (angle * axis).tolist()
    return ex, ey, ez


class DSImpedanceController:
    """DS-modulated impedance controller for one arm (see the module docstring).

    Call :meth:`update` once per control cycle with the arm state and the
    attractor ``target`` [m] (usually ``Upsilon(x_P)``); command the returned
    force/torque through the arm backend.  ``gravity`` is an optional model
    ``G(x)`` [N] added to the force (leave None when the backend compensates
    gravity itself, as footpad's arm backends do)."""

    def __init__(self, config: DSImpedanceConfig | None = None, *, gravity: GravityModel | None = None) -> None:
        self.config = config if config is not None else DSImpedanceConfig()
        c = self.config
        self.damping = ModulatedDamping(c.l0, c.l1, min_speed=c.min_speed)
        self.gravity = gravity
        # a copy: two controllers built from one config never share a tank
        self.tank: EnergyTank | None = dataclasses.replace(c.tank) if c.passive else None

    def reference_velocity(self, x: ArrayLike, target: ArrayLike) -> NDArray[np.float64]:
        """``xd_dot = ds_gain (target - x)`` [m/s], clipped to ``max_speed``."""
        return np.array(self._reference_velocity3(_floats3(x, "x"), _floats3(target, "target")))

    def _reference_velocity3(self, x: Vec3, target: Vec3) -> Vec3:
        """:meth:`reference_velocity` on floats."""
        g = self.config.ds_gain
        fx, fy, fz = g * (target[0] - x[0]), g * (target[1] - x[1]), g * (target[2] - x[2])
        vmax = self.config.max_speed
        if vmax is not None:
            n = math.sqrt(fx * fx + fy * fy + fz * fz)
            if n > vmax:
                k = vmax / n
                fx, fy, fz = fx * k, fy * k, fz * k
        return fx, fy, fz

    def update(
        self,
        x: ArrayLike,
        v: ArrayLike,
        target: ArrayLike,
        *,
        dt: float,
        R: ArrayLike | None = None,
        w: ArrayLike | None = None,
        R_desired: ArrayLike | None = None,
        f_conservative: ArrayLike | None = None,
    ) -> ControlOutput:
        """One cycle.  ``x`` [m], ``v`` [m/s] end-effector position/velocity;
        ``target`` [m] the DS attractor; ``dt`` [s] the cycle period (tank
        integration).  With ``R``, ``w`` [rad/s] and ``R_desired`` the
        orientation PD is added.  ``f_conservative`` [m/s]: the part of the
        DS that is conservative (passive variant only; default none)."""
        c = self.config
        xv = _floats3(x, "x")
        v0, v1, v2 = _floats3(v, "v")
        f0, f1, f2 = self._reference_velocity3(xv, _floats3(target, "target"))
        D = self.damping.update3(f0, f1, f2)
        (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = D.tolist()
        l0 = self.damping.l0
        # F = -D v + l0 f (the reference's form of D (f - v))
        F0 = -(d00 * v0 + d01 * v1 + d02 * v2)
        F1 = -(d10 * v0 + d11 * v1 + d12 * v2)
        F2 = -(d20 * v0 + d21 * v1 + d22 * v2)
        tank = self.tank
        if tank is None:
            F0, F1, F2 = F0 + l0 * f0, F1 + l0 * f1, F2 + l0 * f2
        else:
            c0, c1, c2 = (0.0, 0.0, 0.0) if f_conservative is None else _floats3(f_conservative, "f_conservative")
            n0, n1, n2 = f0 - c0, f1 - c1, f2 - c2  # f_nc
            z = v0 * n0 + v1 * n1 + v2 * n2
            k = l0 * tank.beta_r(z)
            F0, F1, F2 = F0 + (l0 * c0 + k * n0), F1 + (l0 * c1 + k * n1), F2 + (l0 * c2 + k * n2)
            vDv = (v0 * d00 + v1 * d10 + v2 * d20) * v0 + (v0 * d01 + v1 * d11 + v2 * d21) * v1 \
                + (v0 * d02 + v1 * d12 + v2 * d22) * v2
            sdot = tank.alpha() * vDv - tank.beta_s(z) * l0 * z
            tank.s = min(tank.s_max, max(0.0, tank.s + sdot * dt))
        if self.gravity is not None:
            g0, g1, g2 = _floats3(self.gravity(np.array(xv)), "gravity(x)")
            F0, F1, F2 = F0 + g0, F1 + g1, F2 + g2
        if c.max_force is not None:
            n = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
            if n > c.max_force:
                k = c.max_force / n
                F0, F1, F2 = F0 * k, F1 * k, F2 * k
        if R is not None and R_desired is not None:
            e0, e1, e2 = _rotation_error3(_rows3(R_desired, "R_desired"), _rows3(R, "R"))
            ko = c.orientation_stiffness
            T0, T1, T2 = ko * e0, ko * e1, ko * e2
            if w is not None:
                w0, w1, w2 = _floats3(w, "w")
                do = c.orientation_damping
                T0, T1, T2 = T0 - do * w0, T1 - do * w1, T2 - do * w2
            torque = np.array((T0, T1, T2))
        else:
            torque = np.zeros(3)
        return ControlOutput(force=np.array((F0, F1, F2)), torque=torque, xd_dot=np.array((f0, f1, f2)),
                             damping=D.copy(), tank=tank.s if tank is not None else float("nan"),
                             power=F0 * v0 + F1 * v1 + F2 * v2)

    def reset(self) -> None:
        """Identity basis, full tank."""
        self.damping.reset()
        if self.tank is not None:
            self.tank.reset()
