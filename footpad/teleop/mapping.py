"""Telefunctioning: the maps between a foot platform and a robot arm.

The paper (section "Robot Control") names two 3x3 matrices:

* ``Upsilon`` maps the pedal-tip position ``x_P`` (platform base frame
  Sigma_0, m) to the robot workspace (robot world frame, m):
  ``x_R* = Upsilon x_P``.  Here :class:`Upsilon` is the affine version
  ``x_R* = M (x_P - p0) + r0`` with ``M = R diag(s)`` — a rotation ``R``
  (platform axes to robot axes), a per-axis scaling ``s`` and the two origins
  (``p0``: the platform point that maps to the robot point ``r0``).
* ``Omega`` maps the robot's interaction force ``F_R`` (force the environment
  exerts on the end effector, robot world frame, N) to the force rendered at
  the foot ``F_P = Omega F_R`` (platform base frame, N).  :class:`Omega` is
  ``Omega = diag(k) R^T``: rotate back into the platform frame, then scale per
  platform axis.

:func:`paper_preset` gives the experiment's calibration: position x5 on every
axis; the reflected force in z (gravity axis) scaled by 1/5, x and y unchanged.
Frames of the preset (see docs/teleop.md): the platform's x (d2, lateral) is
the robot's grasp direction ``-y``, the platform's y (d1, forward along the
pedal) is the robot's ``+x``, z is up in both: ``R = Rz(-90 deg)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError

Side = Literal["left", "right"]

#: rotation of the preset: platform axes (x lateral, y forward, z up) -> robot world axes
#: (x forward, y left, z up): platform x -> robot -y, platform y -> robot +x.
PLATFORM_TO_ROBOT = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _vec3(value: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise CommandError(f"{what}: expected 3 finite numbers (or one scalar), got {value!r}")
    return arr


def _rotation(value: ArrayLike, what: str) -> NDArray[np.float64]:
    R = np.asarray(value, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise CommandError(f"{what}: expected a finite 3x3 rotation matrix, got shape {R.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or not np.isclose(np.linalg.det(R), 1.0, atol=1e-6):
        raise CommandError(f"{what}: not a proper rotation (R R^T = I and det R = +1 required)")
    return R


def _dot3(a: list[float], b: list[float]) -> float:
    """``a . b`` for two 3-lists of floats."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _solve3(m: list[list[float]], b: list[float]) -> list[float]:
    """``x`` with ``m x = b`` for a 3x3 ``m`` (rows) by Cramer's rule; ``m`` must be invertible
    (an Upsilon's ``R diag(s)`` is: a rotation and non-zero scales)."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = m
    k0 = b1 * c2 - b2 * c1
    k1 = b2 * c0 - b0 * c2
    k2 = b0 * c1 - b1 * c0
    det = a0 * k0 + a1 * k1 + a2 * k2
    x0, x1, x2 = b
    # the columns of m replaced by b, one at a time
    d0 = x0 * k0 + a1 * (b2 * x2 - x1 * c2) + a2 * (x1 * c1 - b1 * x2)
    d1 = a0 * (x1 * c2 - b2 * x2) + x0 * k1 + a2 * (b0 * x2 - x1 * c0)
    d2 = a0 * (b1 * x2 - x1 * c1) + a1 * (x1 * c0 - b0 * x2) + x0 * k2
    return [d0 / det, d1 / det, d2 / det]


def _rows(rotation: NDArray[np.float64], scale: NDArray[np.float64]) -> list[list[float]]:
    """Rows of ``R diag(scale)`` as float lists (``M_ij = R_ij s_j``)."""
    s = scale.tolist()
    return [[r * k for r, k in zip(row, s)] for row in rotation.tolist()]


@dataclass(frozen=True)
class Upsilon:
    """Platform workspace -> robot workspace: ``x_R* = R diag(scale) (x_P - platform_origin) + robot_origin``.

    ``rotation`` (3, 3) takes platform axes to robot axes; ``scale`` (3,) is
    per platform axis (dimensionless); origins in m (platform Sigma_0 and
    robot world frame)."""

    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    scale: NDArray[np.float64] = field(default_factory=lambda: np.ones(3))
    platform_origin: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    robot_origin: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", _rotation(self.rotation, "Upsilon.rotation"))
        object.__setattr__(self, "scale", _vec3(self.scale, "Upsilon.scale"))
        object.__setattr__(self, "platform_origin", _vec3(self.platform_origin, "Upsilon.platform_origin"))
        object.__setattr__(self, "robot_origin", _vec3(self.robot_origin, "Upsilon.robot_origin"))
        if np.any(self.scale == 0.0):
            raise CommandError("Upsilon.scale: a zero scale makes the map non-invertible; use a non-zero factor")

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The linear part ``M = R diag(scale)`` (3, 3) — the paper's Upsilon."""
        return self.rotation * self.scale[None, :]

    def __call__(self, x_platform: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame target [m] for a pedal-tip position [m] (shape (3,) or (N, 3))."""
        x = np.asarray(x_platform, dtype=float)
        if x.shape == (3,):  # one point: plain floats, sum_j M_ij (x - p0)_j + r0_i
            d = [a - b for a, b in zip(x.tolist(), self.platform_origin.tolist())]
            return np.array([_dot3(row, d) + r for row, r in zip(_rows(self.rotation, self.scale), self.robot_origin.tolist())])
        return (x - self.platform_origin) @ self.matrix.T + self.robot_origin

    def velocity(self, v_platform: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame velocity [m/s] for a pedal-tip velocity [m/s]."""
        return np.asarray(v_platform, dtype=float) @ self.matrix.T

    def inverse(self, x_robot: ArrayLike) -> NDArray[np.float64]:
        """Pedal-tip position [m] that maps to the robot point ``x_robot`` [m] ((3,) or (N, 3))."""
        x = np.asarray(x_robot, dtype=float)
        if x.shape == (3,):  # one point (the scripted foot's per-step path): Cramer's rule on plain floats
            d = [a - b for a, b in zip(x.tolist(), self.robot_origin.tolist())]
            u = _solve3(_rows(self.rotation, self.scale), d)
            return np.array([a + b for a, b in zip(u, self.platform_origin.tolist())])
        return (x - self.robot_origin) @ np.linalg.inv(self.matrix).T + self.platform_origin


@dataclass(frozen=True)
class Omega:
    """Robot force -> foot force: ``F_P = diag(gain) R^T F_R``.

    ``rotation`` is the same platform->robot rotation as :class:`Upsilon`'s
    (its transpose brings a robot-frame force into the platform frame);
    ``gain`` (3,) scales per *platform* axis (dimensionless)."""

    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    gain: NDArray[np.float64] = field(default_factory=lambda: np.ones(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation", _rotation(self.rotation, "Omega.rotation"))
        object.__setattr__(self, "gain", _vec3(self.gain, "Omega.gain"))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 matrix ``diag(gain) R^T`` — the paper's Omega."""
        return self.gain[:, None] * self.rotation.T

    def __call__(self, force_robot: ArrayLike) -> NDArray[np.float64]:
        """Foot force in the platform frame [N] for a robot-frame force [N] ((3,) or (N, 3))."""
        F = np.asarray(force_robot, dtype=float)
        if F.shape == (3,):  # one force: plain floats, sum_j (k_i R_ji) F_j
            f = F.tolist()
            return np.array([_dot3([k * r for r in col], f) for k, col in zip(self.gain.tolist(), self.rotation.T.tolist())])
        return F @ self.matrix.T


@dataclass(frozen=True)
class Telefunctioning:
    """The pair of maps for one side (one platform driving one arm)."""

    upsilon: Upsilon
    omega: Omega
    side: Side = "right"


def paper_preset(
    side: Side = "right",
    *,
    platform_origin: ArrayLike = (0.0, 0.0, 0.0),
    robot_origin: ArrayLike = (0.0, 0.0, 0.0),
    rotation: ArrayLike = PLATFORM_TO_ROBOT,
) -> Telefunctioning:
    """The experiment's calibration (paper, "Experimental Validation"):
    platform position amplified x5 on every axis into the robot workspace;
    reflected force scaled 1/5 in z (gravity axis), x and y unchanged.

    ``platform_origin`` / ``robot_origin`` [m] pin the map (the platform's
    centre pose usually maps to the arm's home); ``rotation`` defaults to
    :data:`PLATFORM_TO_ROBOT`."""
    if side not in ("left", "right"):
        raise CommandError(f"side: expected 'left' or 'right', got {side!r}")
    R = np.asarray(rotation, dtype=float)
    return Telefunctioning(
        upsilon=Upsilon(rotation=R, scale=np.full(3, 5.0), platform_origin=np.asarray(platform_origin, float),
                        robot_origin=np.asarray(robot_origin, float)),
        omega=Omega(rotation=R, gain=np.array([1.0, 1.0, 0.2])),
        side=side,
    )
