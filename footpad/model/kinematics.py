"""Kinematics of the 5-DoF foot platform (paper Table 1 and eq. 4).

Joint vector ``q = (d1, d2, theta, phi, psi)`` in m, m, rad, rad, rad.
Positions are in the platform base frame Sigma_0 (z up); the pedal tip is
frame Sigma_7.

Every DH row is ``T = Rz(beta) Tz(d) Rx(alpha) Tx(a)`` (the paper's eq. 1),
with supplementary fixed frames 2*, 4*.  Frames, in chain order::

    Sigma_0, 1, 2, 2*, 3, 4, 4*, 5, 6, 7

The joints act on rows ``1T2`` (d1 along z_1), ``2T2*`` (d2 along z_2),
``3T4`` (theta about z_3), ``4T4*`` (phi about z_4) and ``5T6`` (psi about z_5).

:func:`tip_position` uses the closed form of eq. (4) and accepts ``(5,)`` or
``(N, 5)``; :func:`dh_frames` gives every frame from the DH product; the two
agree to machine precision (see the property tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError
from footpad.model.spec import N_JOINTS, Geometry, PlatformSpec

FRAME_NAMES: tuple[str, ...] = ("0", "1", "2", "2*", "3", "4", "4*", "5", "6", "7")
"""Names of the frames returned by :func:`dh_frames`, in order."""


class DHRow(NamedTuple):
    """One row of Table 1: ``beta`` [rad], ``d`` [m], ``alpha`` [rad], ``a`` [m].

    ``joint`` is the index in q of the joint acting on this row (or -1) and
    ``kind`` is ``"revolute"`` (q adds to beta), ``"prismatic"`` (q adds to d)
    or ``"fixed"``."""

    parent: str
    child: str
    beta: float
    d: float
    alpha: float
    a: float
    joint: int
    kind: str


_PI = math.pi
_HALF_PI = math.pi / 2

_DEFAULT_SPECS: dict[str, PlatformSpec] = {}


def _spec(spec: PlatformSpec | None) -> PlatformSpec:
    if spec is None:
        cached = _DEFAULT_SPECS.get("right")
        if cached is None:
            # Geometry is the same for both sides of the paper; immutable, so caching is safe.
            cached = _DEFAULT_SPECS.setdefault("right", PlatformSpec.paper("right"))
        return cached
    return spec


def dh_table(spec: PlatformSpec | None = None) -> tuple[DHRow, ...]:
    """The DH rows of Table 1 with the spec's geometry (q = 0 offsets)."""
    g = _spec(spec).geometry
    return (
        DHRow("0", "1", 0.0, 0.0, -_HALF_PI, 0.0, -1, "fixed"),
        DHRow("1", "2", -_HALF_PI, 0.0, -_HALF_PI, 0.0, 0, "prismatic"),  # d1
        DHRow("2", "2*", 0.0, 0.0, 0.0, 0.0, 1, "prismatic"),  # d2
        DHRow("2*", "3", 0.0, g.d2s, _PI, g.a2s, -1, "fixed"),
        DHRow("3", "4", 0.0, g.d3, -_HALF_PI, -g.a3, 2, "revolute"),  # theta
        DHRow("4", "4*", 0.0, 0.0, -_HALF_PI, g.a4, 3, "revolute"),  # phi
        DHRow("4*", "5", _HALF_PI, 0.0, _HALF_PI, 0.0, -1, "fixed"),
        DHRow("5", "6", _PI, g.d5, 0.0, 0.0, 4, "revolute"),  # pi + psi
        DHRow("6", "7", 0.0, 0.0, 0.0, g.a6, -1, "fixed"),
    )


def dh_transform(beta: float, d: float, alpha: float, a: float) -> NDArray[np.float64]:
    """Homogeneous transform of one DH row: ``Rz(beta) Tz(d) Rx(alpha) Tx(a)``."""
    cb, sb = math.cos(beta), math.sin(beta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [cb, -sb * ca, sb * sa, a * cb],
            [sb, cb * ca, -cb * sa, a * sb],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


_F64 = np.dtype(np.float64)


def _as_q(q: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(q, dtype=float)
    if arr.shape[-1:] != (N_JOINTS,) or arr.ndim > 2:
        raise CommandError(f"q must have shape (5,) or (N, 5) in order d1, d2, theta, phi, psi; got {arr.shape}")
    return arr


def dh_frames(q: ArrayLike, spec: PlatformSpec | None = None) -> dict[str, NDArray[np.float64]]:
    """Every frame of the chain as a 4x4 pose in Sigma_0, keyed by
    :data:`FRAME_NAMES` (``"0"`` .. ``"7"``), from the DH product (eq. 2)."""
    qv = _as_q(q)
    if qv.ndim != 1:
        raise CommandError("dh_frames takes a single configuration of shape (5,)")
    out = {"0": np.eye(4)}
    pose = out["0"]
    for row in dh_table(spec):
        beta, d = row.beta, row.d
        if row.kind == "revolute":
            beta += qv[row.joint]
        elif row.kind == "prismatic":
            d += qv[row.joint]
        pose = pose @ dh_transform(beta, d, row.alpha, row.a)
        out[row.child] = pose
    return out


def forward(q: ArrayLike, spec: PlatformSpec | None = None) -> NDArray[np.float64]:
    """Pose of the pedal-tip frame Sigma_7 in Sigma_0 (4x4) from the DH product."""
    return dh_frames(q, spec)["7"]


def tip_position(q: ArrayLike, spec: PlatformSpec | None = None) -> NDArray[np.float64]:
    """Pedal-tip position in Sigma_0 [m] by the closed form of eq. (4).

    ``q`` of shape ``(5,)`` gives ``(3,)``; ``(N, 5)`` gives ``(N, 3)``."""
    g = _spec(spec).geometry
    if type(q) is np.ndarray and q.shape == (N_JOINTS,) and q.dtype == _F64:
        return np.array(tip_position_scalar(q.tolist(), g))  # the per-cycle path: one float64 configuration
    qv = _as_q(q)
    if qv.ndim == 1:
        d1, d2, th, ph, ps = (float(v) for v in qv)
        st, ct = math.sin(th), math.cos(th)
        sf, cf = math.sin(ph), math.cos(ph)
        sp, cp = math.sin(ps), math.cos(ps)
        return np.array(_eq4(g.a2s, g.a3, g.d5, g.a6, d1, d2, st, ct, sf, cf, sp, cp))
    if qv.shape[0] == 0:
        return np.empty((0, 3))
    return _tip_position_many(qv, g)


def tip_position_scalar(q: "list[float] | tuple[float, ...]", geometry: Geometry) -> tuple[float, float, float]:
    """The scalar path of :func:`tip_position` on plain floats: ``q`` five
    numbers [m, m, rad, rad, rad] (not validated), ``geometry`` the spec's
    :class:`~footpad.model.spec.Geometry`; returns ``(x, y, z)`` [m] in Sigma_0,
    bit for bit what :func:`tip_position` gives (for per-cycle callers)."""
    d1, d2, th, ph, ps = q
    g = geometry
    sin, cos = math.sin, math.cos
    return _eq4(g.a2s, g.a3, g.d5, g.a6, d1, d2, sin(th), cos(th), sin(ph), cos(ph), sin(ps), cos(ps))


_CHUNK = 16384  # rows per block of the vectorised closed form (temporaries stay in cache)


def _tip_position_many(qv: NDArray[np.float64], g: Geometry) -> NDArray[np.float64]:
    """Eq. (4) for (N, 5) rows, blockwise with preallocated buffers.

    sin and cos come from one ``tan`` of the half angle (``t = tan(a/2)``,
    ``s = 2t/(1+t^2)``, ``c = (1-t^2)/(1+t^2)``): numpy's SIMD ``tan`` is
    several times faster than ``sin`` + ``cos`` and the identities agree with
    ``math.sin``/``math.cos`` to a few 1e-16 (property-tested)."""
    n = qv.shape[0]
    out = np.empty((n, 3))
    m = min(_CHUNK, n)
    qt = np.empty((5, m))
    s = np.empty((3, m))
    c = np.empty((3, m))
    res = np.empty((3, m))
    tmp = np.empty(m)
    k5 = g.d5 + g.a3
    a6, a3, a2s = g.a6, g.a3, g.a2s
    mul, add, sub = np.multiply, np.add, np.subtract
    for i in range(0, n, _CHUNK):
        j = min(i + _CHUNK, n)
        if j - i != m:
            m = j - i
            qt, s, c, res, tmp = qt[:, :m], s[:, :m], c[:, :m], res[:, :m], tmp[:m]
        qt[...] = qv[i:j].T
        _sincos_half_angle(qt[2:], s, c, res)
        st, sf, sp = s
        ct, cf, cp = c
        x, y, z = res
        # x = d2 + (d5 + a3) sf - a6 sp cf
        mul(sf, k5, out=x)
        add(x, qt[1], out=x)
        mul(sp, cf, out=tmp)
        mul(tmp, a6, out=tmp)
        sub(x, tmp, out=x)
        mul(sp, sf, out=sf)  # sf := sp sf
        mul(cf, k5, out=cf)
        sub(cf, a3, out=cf)  # cf := (d5 + a3) cf - a3
        # y = d1 + st ((d5 + a3) cf - a3) + a6 (ct cp + sp sf st)
        mul(ct, cp, out=y)
        mul(sf, st, out=tmp)
        add(y, tmp, out=y)
        mul(y, a6, out=y)
        mul(st, cf, out=tmp)
        add(y, tmp, out=y)
        add(y, qt[0], out=y)
        # z = a2* + ct ((d5 + a3) cf - a3) - a6 (cp st - ct sp sf)
        mul(cp, st, out=z)
        mul(ct, sf, out=tmp)
        sub(z, tmp, out=z)
        mul(z, -a6, out=z)
        mul(ct, cf, out=tmp)
        add(z, tmp, out=z)
        add(z, a2s, out=z)
        out[i:j] = res.T
    return out


def _eq4(a2s, a3, d5, a6, d1, d2, st, ct, sf, cf, sp, cp):  # type: ignore[no-untyped-def]
    x = d2 + (d5 + a3) * sf - a6 * sp * cf
    y = d1 + d5 * cf * st + a6 * (ct * cp + sp * st * sf) + a3 * st * (cf - 1.0)
    z = a2s - a6 * (cp * st - ct * sf * sp) - a3 * ct + d5 * ct * cf + a3 * ct * cf
    return x, y, z


def jacobian(q: ArrayLike, spec: PlatformSpec | None = None, *, full: bool = False) -> NDArray[np.float64]:
    """Jacobian at the pedal tip, base frame Sigma_0.

    By default the analytic translational Jacobian ``J_p`` (3, 5) of eq. (4):
    ``x_dot = J_p q_dot`` [m/s]; its transpose maps a tip force [N] to joint
    efforts [N, N, Nm, Nm, Nm].  With ``full=True`` the geometric Jacobian
    (6, 5): rows ``v_x, v_y, v_z, w_x, w_y, w_z`` (linear then angular
    velocity of Sigma_7), built from the DH frames.  Accepts ``(N, 5)`` and
    returns ``(N, 3, 5)`` (translational only)."""
    g = _spec(spec).geometry
    if not full and type(q) is np.ndarray and q.shape == (N_JOINTS,) and q.dtype == _F64:
        _, _, th, ph, ps = q.tolist()  # the per-cycle path: one float64 configuration
        return _jp_scalar(g.a3, g.d5, g.a6, th, ph, ps)
    qv = _as_q(q)
    if full:
        if qv.ndim != 1:
            raise CommandError("the full (6, 5) Jacobian takes a single configuration")
        return _geometric_jacobian(qv, spec)
    if qv.ndim == 1:
        _, _, th, ph, ps = (float(v) for v in qv)
        return _jp_scalar(g.a3, g.d5, g.a6, th, ph, ps)
    return _jacobian_many(qv, g)


def _sincos_half_angle(angles: NDArray[np.float64], s: NDArray[np.float64], c: NDArray[np.float64],
                       tmp: NDArray[np.float64]) -> None:
    """sin and cos of ``angles`` into ``s`` and ``c`` from one ``tan(a/2)``
    (``tmp`` is scratch of the same shape)."""
    np.multiply(angles, 0.5, out=s)
    np.tan(s, out=s)  # t
    np.multiply(s, s, out=c)  # t^2
    np.add(c, 1.0, out=tmp)
    np.divide(1.0, tmp, out=tmp)  # 1 / (1 + t^2)
    np.multiply(s, tmp, out=s)
    np.multiply(s, 2.0, out=s)  # 2t / (1 + t^2)
    np.subtract(1.0, c, out=c)
    np.multiply(c, tmp, out=c)  # (1 - t^2) / (1 + t^2)


def _jacobian_many(qv: NDArray[np.float64], g: Geometry) -> NDArray[np.float64]:
    """J_p for (N, 5) rows, blockwise (see :func:`_tip_position_many`)."""
    n = qv.shape[0]
    out = np.empty((n, 3, 5))
    if n == 0:
        return out
    m = min(_CHUNK, n)
    ang = np.empty((3, m))
    s = np.empty((3, m))
    c = np.empty((3, m))
    tmp = np.empty((3, m))
    buf = np.zeros((3, 5, m))  # entries that are zero stay zero across blocks
    for i in range(0, n, _CHUNK):
        j = min(i + _CHUNK, n)
        if j - i != m:
            m = j - i
            ang, s, c, tmp, buf = ang[:, :m], s[:, :m], c[:, :m], tmp[:, :m], buf[:, :, :m]
        ang[...] = qv[i:j, 2:].T
        _sincos_half_angle(ang, s, c, tmp)
        _fill_jp(buf, g.a3, g.d5, g.a6, s[0], c[0], s[1], c[1], s[2], c[2])
        out[i:j] = buf.transpose(2, 0, 1)
    return out


def _jp_flat(a3, d5, a6, st, ct, sf, cf, sp, cp):  # type: ignore[no-untyped-def]
    """J_p (3, 5) row-major as a list of 15 entries: the partial derivatives
    of :func:`_eq4`, for floats or (blocks of) arrays alike."""
    return [
        # x = d2 + (d5 + a3) sf - a6 sp cf
        0.0, 1.0, 0.0, (d5 + a3) * cf + a6 * sp * sf, -a6 * cp * cf,
        # y = d1 + d5 cf st + a6 (ct cp + sp st sf) + a3 st (cf - 1)
        1.0, 0.0, d5 * cf * ct + a6 * (-st * cp + sp * ct * sf) + a3 * ct * (cf - 1.0),
        -d5 * sf * st + a6 * sp * st * cf - a3 * st * sf, a6 * (-ct * sp + cp * st * sf),
        # z = a2s - a6 (cp st - ct sf sp) - a3 ct + d5 ct cf + a3 ct cf
        0.0, 0.0, -a6 * (cp * ct + st * sf * sp) + a3 * st - d5 * st * cf - a3 * st * cf,
        a6 * ct * cf * sp - d5 * ct * sf - a3 * ct * sf, a6 * (sp * st + ct * sf * cp),
    ]


def _fill_jp(J, a3, d5, a6, st, ct, sf, cf, sp, cp):  # type: ignore[no-untyped-def]
    """Write J_p into ``J`` of shape (3, 5, N) (a block of configurations)."""
    for k, value in enumerate(_jp_flat(a3, d5, a6, st, ct, sf, cf, sp, cp)):
        J[k // 5, k % 5] = value


def _jp_scalar(a3: float, d5: float, a6: float, th: float, ph: float, ps: float) -> NDArray[np.float64]:
    """J_p (3, 5) of one configuration, built as one array from plain floats."""
    sin, cos = math.sin, math.cos
    flat = _jp_flat(a3, d5, a6, sin(th), cos(th), sin(ph), cos(ph), sin(ps), cos(ps))
    J = np.array(flat)  # a flat list converts faster than nested rows
    J.shape = (3, 5)  # in place: no view object
    return J


def _geometric_jacobian(q: NDArray[np.float64], spec: PlatformSpec | None) -> NDArray[np.float64]:
    frames = dh_frames(q, spec)
    p_tip = frames["7"][:3, 3]
    J = np.zeros((6, N_JOINTS))
    for row in dh_table(spec):
        if row.joint < 0:
            continue
        T = frames[row.parent]
        z = T[:3, 2]
        if row.kind == "prismatic":
            J[:3, row.joint] = z
        else:
            J[:3, row.joint] = np.cross(z, p_tip - T[:3, 3])
            J[3:, row.joint] = z
    return J


@dataclass(frozen=True)
class TipResolution:
    """Worst-case tip displacement of one encoder count per joint [m]."""

    per_joint: tuple[float, float, float, float, float]
    worst: float


def joint_resolution(spec: PlatformSpec | None = None) -> NDArray[np.float64]:
    """Joint-space resolution: one sensor count per joint [m or rad]."""
    return np.asarray(_spec(spec).sensing.scale, dtype=float)


def tip_resolution(q: ArrayLike | None = None, spec: PlatformSpec | None = None) -> TipResolution:
    """Tip displacement of one count of each joint's sensor at ``q`` (default
    the range centre): ``|J_p[:, i]| * scale_i`` [m]."""
    sp = _spec(spec)
    qv = np.asarray(sp.center if q is None else q, dtype=float)
    J = jacobian(qv, sp)
    per = np.linalg.norm(J, axis=0) * joint_resolution(sp)
    return TipResolution(per_joint=tuple(float(v) for v in per), worst=float(per.max()))  # type: ignore[arg-type]


def within_limits(q: ArrayLike, spec: PlatformSpec | None = None) -> NDArray[np.bool_] | bool:
    """True where every joint of ``q`` is inside its range."""
    sp = _spec(spec)
    qv = _as_q(q)
    ok = np.all((qv >= np.asarray(sp.lower)) & (qv <= np.asarray(sp.upper)), axis=-1)
    return bool(ok) if qv.ndim == 1 else ok
