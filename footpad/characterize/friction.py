"""Friction per actuated axis from constant-velocity sweeps in both directions.

For each speed ``v`` of the config the axis tracks a trapezoidal velocity
profile (closed loop: PD on the ramp reference + the model's gravity and
``M_ii a_ref``) across a segment centred in its free range, forward then
back; the other actuated axes hold still.  On the middle of the segment,
where both directions pass the same positions after ``settle`` seconds of
constant velocity, the mean applied effort minus the model gravity and the
measured velocity (slope of q over the window) give one point ``(v, F)``.
The points of all speeds and both directions are fitted by least squares::

    F = F_c sgn(v) + b v + c0                  (Coulomb + viscous)
    F = (F_c + F_s exp(-(v/v_s)^2)) sgn(v) + b v + c0   (with Stribeck)

``c0`` takes up what does not change sign with v (a gravity-model error,
an amplifier offset).  The Stribeck model is kept only when the data
resolve it, decided by a nested-model F-test at 5 %: with ``v_s``
profiled (a log grid over [v_min / 3, v_max], refined around the best
point; ``F_s >= 0``, static friction above Coulomb, so a ``v_s`` where the
free fit wants ``F_s < 0`` counts as the plain model), the Stribeck model
has two parameters more (``F_s``, ``v_s``), and
``F = ((SSE_0 - SSE_1) / 2) / s_1^2`` is compared with the 95 % quantile of
F(2, n - 5), ``s_1^2`` the Stribeck fit's residual variance (floored, see
below); besides, ``F_s``'s 95 % interval (at the best ``v_s``) must lie
above 0.  ``v_s``'s interval is the profile-likelihood one: the ``v_s``
whose SSE exceeds the minimum by at most ``s_1^2 F_0.95(1, n - 5)``.  Needs
>= 8 points and >= 4 speeds (else "not tested").  Intervals are 95 %,
t-based, from the residuals of the fit, with a floor on the residual
standard deviation: the largest standard error of a window's mean effort
(a noise-free simulation otherwise claims zero-width intervals and finds
any sub-noise misfit "significant").

Rotations (theta): one more slow pass each way over 80 % of the range; the
mean of both directions (friction cancels) is the gravity torque, regressed
against the model's (slope, with an offset): the gravity correction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from footpad.characterize.common import MOVE_SPEED, CharacterizeConfig, Loop, Record, axis_index, linear, travel
from footpad.characterize.stats import ols
from footpad.model.spec import N_JOINTS
from footpad.sim.identified import FrictionTerms, ScaleTerm


@dataclass
class FrictionPoint:
    """One window: measured velocity [m/s or rad/s], mean effort minus model gravity [N or Nm],
    its standard error, samples."""

    velocity: float
    effort: float
    stderr: float
    n: int


@dataclass
class AxisFriction:
    """The friction identified on one axis (``terms``) and the points it came from;
    ``gravity``: the gravity correction (theta only); ``stribeck_sse_ratio``:
    the Stribeck fit's SSE / the plain fit's; ``stribeck_F`` /
    ``stribeck_F_crit``: the test's statistic and critical value (nan: not tested)."""

    axis: str
    terms: FrictionTerms
    offset: float
    offset_ci: tuple[float, float]
    points: list[FrictionPoint]
    sigma: float
    gravity: ScaleTerm | None = None
    gravity_points: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
    stribeck_sse_ratio: float = float("nan")
    stribeck_F: float = float("nan")  #: the F statistic of the Stribeck test (nan: not tested)
    stribeck_F_crit: float = float("nan")  #: its 95 % critical value, F_0.95(2, n - 5)
    window_time: float = 0.0
    notes: list[str] = field(default_factory=list)


def _profile(x0: float, x1: float, v: float, a: float) -> tuple[float, Callable[[float], tuple[float, float, float]]]:
    """Trapezoidal profile from x0 to x1 at speed v, acceleration a: (duration, f(t) -> x, v, a)."""
    L = abs(x1 - x0)
    s = 1.0 if x1 >= x0 else -1.0
    ta = v / a
    if a * ta * ta > L:  # triangle
        ta = math.sqrt(L / a)
        v = a * ta
    tc = (L - a * ta * ta) / v
    T = 2 * ta + tc

    def f(t: float) -> tuple[float, float, float]:
        if t <= 0:
            return x0, 0.0, 0.0
        if t < ta:
            return x0 + s * 0.5 * a * t * t, s * a * t, s * a
        if t < ta + tc:
            return x0 + s * (0.5 * a * ta * ta + v * (t - ta)), s * v, 0.0
        if t < T:
            r = T - t
            return x1 - s * 0.5 * a * r * r, s * a * r, -s * a
        return x1, 0.0, 0.0

    return T, f


def sweep_axis(loop: Loop, axis: str, config: CharacterizeConfig,
               progress: Callable[[str], None] | None = None) -> tuple[list[FrictionPoint], list[Record], float, list[tuple[float, Record, float, float]]]:
    """Run the sweeps of one axis; returns the points, the records, the
    window time used [s], and per pass (speed, record, start, end)."""
    i = axis_index(axis)
    lin = linear(i)
    speeds = config.linear_speeds if lin else config.angular_speeds
    acc = config.accel[0] if lin else config.accel[1]
    margin = 0.01 if lin else 0.05
    lo, hi = travel(loop.platform, i, margin)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    home = np.array(loop.state.q, dtype=float)
    lo_all, hi_all = loop.platform.free_range()
    home[loop.act] = 0.5 * (np.asarray(lo_all) + np.asarray(hi_all))[loop.act]
    points: list[FrictionPoint] = []
    records: list[Record] = []
    passes: list[tuple[float, Record, float, float]] = []
    window_used = config.window
    for v in speeds:
        da = v * v / (2 * acc)
        need = da + v * (config.settle + 0.5 * config.window)
        scale = min(1.0, max(0.0, (half - da)) / max(v * (config.settle + 0.5 * config.window), 1e-12))
        window = config.window * scale  # settle shrinks by the same scale (the segment is what limits it)
        window_used = min(window_used, window)
        H = min(half, need)
        start, end = mid - H, mid + H
        q_start = home.copy()
        q_start[i] = start
        # no settle of its own: each pass has `settle` s of constant velocity before its window
        loop.move(np.array(loop.state.q), q_start, MOVE_SPEED, settle=0.05)
        for x0, x1 in ((start, end), (end, start)):
            T, prof = _profile(x0, x1, v, acc)

            def law(t: float, s: Any, vel: NDArray[np.float64], prof: Any = prof) -> NDArray[np.float64]:
                x, xd, xdd = prof(t)
                q_ref = home.copy()
                q_ref[i] = x
                dq_ref = np.zeros(N_JOINTS)
                dq_ref[i] = xd
                ddq = np.zeros(N_JOINTS)
                ddq[i] = xdd
                return loop.pd(s, q_ref, dq_ref, ddq)

            rec = loop.run(T + 0.05, law)
            records.append(rec)
            sgn = 1.0 if x1 > x0 else -1.0
            passes.append((sgn * v, rec, x0, x1))
            w = 0.5 * v * window
            sel = (np.abs(rec.q[:, i] - mid) <= w) & (np.sign(rec.dq[:, i]) == sgn)
            if sel.sum() >= 5:
                tt, qq = rec.t[sel], rec.q[sel, i]
                A = np.stack([tt, np.ones_like(tt)], axis=1)
                slope = float(np.linalg.lstsq(A, qq, rcond=None)[0][0])
                eff = rec.tau[sel, i] - rec.g[sel, i]
                n = int(sel.sum())
                points.append(FrictionPoint(slope, float(eff.mean()), float(eff.std(ddof=1) / math.sqrt(n)), n))
            if progress is not None:
                progress(f"friction {axis}: {sgn * v:+.3g} {'m/s' if lin else 'rad/s'}")
    loop.move(np.array(loop.state.q), home, MOVE_SPEED, settle=0.1)
    return points, records, window_used, passes


def fit_friction(axis: str, points: list[FrictionPoint]) -> AxisFriction:
    """Least-squares fit of the points (see the module docstring)."""
    v = np.array([p.velocity for p in points])
    F = np.array([p.effort for p in points])
    floor = max([p.stderr for p in points] + [0.0])
    X = np.stack([np.sign(v), v, np.ones_like(v)], axis=1)
    fit = ols(X, F, sigma_floor=floor)
    fc, b, c0 = fit.beta
    terms = FrictionTerms(coulomb=max(float(fc), 0.0), viscous=max(float(b), 0.0),
                          coulomb_ci=(float(fit.ci[0, 0]), float(fit.ci[0, 1])),
                          viscous_ci=(float(fit.ci[1, 0]), float(fit.ci[1, 1])))
    out = AxisFriction(axis=axis, terms=terms, offset=float(c0), offset_ci=(float(fit.ci[2, 0]), float(fit.ci[2, 1])),
                       points=points, sigma=fit.sigma)
    speeds = np.unique(np.round(np.abs(v), 6))
    if len(v) >= 8 and len(speeds) >= 4:
        _stribeck(out, v, F, fit, floor)
    else:
        out.notes.append("Stribeck not tested (needs >= 4 speeds per direction)")
    return out


def _sse_profile(v: NDArray[np.float64], F: NDArray[np.float64], vs: NDArray[np.float64],
                 sse0: float) -> NDArray[np.float64]:
    """SSE of the Stribeck model's least-squares fit at each Stribeck velocity in
    ``vs``, under ``F_s >= 0`` (where the free fit wants ``F_s < 0`` the constrained
    optimum is ``F_s = 0``: the plain model's ``sse0``)."""
    sgn = np.sign(v)
    E = sgn[None, :] * np.exp(-(v[None, :] / vs[:, None]) ** 2)  # (G, n)
    X = np.stack([np.broadcast_to(sgn, E.shape), E, np.broadcast_to(v, E.shape), np.ones_like(E)], axis=2)
    beta = np.stack([np.linalg.lstsq(X[g], F, rcond=None)[0] for g in range(len(vs))])  # robust if E ~ 0
    r = F[None, :] - np.einsum("gnk,gk->gn", X, beta)
    sse = np.einsum("gn,gn->g", r, r)
    return np.where(beta[:, 1] > 0, np.minimum(sse, sse0), sse0)


def _stribeck(out: AxisFriction, v: NDArray[np.float64], F: NDArray[np.float64], fit0: Any, floor: float) -> None:
    """The Stribeck test of :func:`fit_friction` (see the module docstring); updates ``out``."""
    from footpad.characterize.stats import f2_quantile, t_quantile

    speeds = np.abs(v)
    grid = np.geomspace(max(speeds.min() / 3, 1e-4), speeds.max(), 40)
    sse = _sse_profile(v, F, grid, fit0.sse)
    k = int(np.argmin(sse))
    fine = np.geomspace(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)], 41)
    sse_f = _sse_profile(v, F, fine, fit0.sse)
    vs = float(fine[int(np.argmin(sse_f))])
    sgn = np.sign(v)
    Xs = np.stack([sgn, sgn * np.exp(-(v / vs) ** 2), v, np.ones_like(v)], axis=1)
    n = len(v)
    dof = n - 5  # F_c, F_s, v_s, b, c0
    fs = ols(Xs, F, sigma_floor=floor)
    sse1 = float(sse_f.min())  # under F_s >= 0: the plain model's SSE when no v_s gives F_s > 0
    s2 = max(sse1 / dof, floor**2) if dof > 0 else float("inf")
    stat = ((fit0.sse - sse1) / 2.0) / s2 if s2 > 0 else float("inf")
    crit = f2_quantile(0.95, dof)
    out.stribeck_sse_ratio = sse1 / fit0.sse if fit0.sse > 0 else float("nan")
    out.stribeck_F, out.stribeck_F_crit = float(stat), float(crit)
    # profile interval of v_s over both grids
    all_vs = np.concatenate([grid, fine])
    all_sse = np.concatenate([sse, sse_f])
    inside = all_vs[all_sse <= sse1 + s2 * t_quantile(0.975, dof) ** 2] if dof > 0 else all_vs
    vs_ci = (float(inside.min()), float(inside.max())) if inside.size else (vs, vs)
    ci_fs = (float(fs.ci[1, 0]), float(fs.ci[1, 1]))
    if stat > crit and fs.beta[1] > 0 and ci_fs[0] > 0:
        out.terms = FrictionTerms(
            coulomb=max(float(fs.beta[0]), 0.0), viscous=max(float(fs.beta[2]), 0.0),
            stribeck_force=float(fs.beta[1]), stribeck_velocity=vs,
            coulomb_ci=(float(fs.ci[0, 0]), float(fs.ci[0, 1])), viscous_ci=(float(fs.ci[2, 0]), float(fs.ci[2, 1])),
            stribeck_force_ci=ci_fs, stribeck_velocity_ci=vs_ci)
        out.offset = float(fs.beta[3])
        out.offset_ci = (float(fs.ci[3, 0]), float(fs.ci[3, 1]))
        out.sigma = fs.sigma
        edge = " (interval reaches the grid's end: v_s poorly bounded)" if (
            vs_ci[0] <= grid[0] or vs_ci[1] >= grid[-1]) else ""
        out.notes.append(f"Stribeck resolved: F-test {stat:.3g} > F_0.95(2, {dof}) = {crit:.3g}; "
                         f"v_s = {vs:.3g} [{vs_ci[0]:.3g}, {vs_ci[1]:.3g}]{edge}")
    else:
        out.notes.append(f"Stribeck not resolved: F-test {stat:.3g} vs F_0.95(2, {dof}) = {crit:.3g}, "
                         f"F_s = {fs.beta[1]:.3g} [{ci_fs[0]:.3g}, {ci_fs[1]:.3g}] at v_s = {vs:.3g}")


def gravity_from_passes(axis_i: int, passes: list[tuple[float, Record, float, float]], bins: int = 12
                        ) -> tuple[ScaleTerm, tuple[NDArray[np.float64], NDArray[np.float64]]] | None:
    """Gravity correction from the slowest forward/backward pair: mean effort
    of both directions per position bin vs the model gravity (slope of a fit
    with offset), 95 % interval."""
    if len(passes) < 2:
        return None
    slow = min(abs(p[0]) for p in passes)
    fwd = [p for p in passes if p[0] == slow]
    bwd = [p for p in passes if p[0] == -slow]
    if not fwd or not bwd:
        return None
    rf, rb = fwd[0][1], bwd[0][1]

    def const(rec: Record) -> NDArray[np.bool_]:
        return np.abs(np.abs(rec.dq[:, axis_i]) - slow) < 0.15 * slow

    mf, mb = const(rf), const(rb)
    if mf.sum() < 20 or mb.sum() < 20:
        return None
    lo = max(rf.q[mf, axis_i].min(), rb.q[mb, axis_i].min())
    hi = min(rf.q[mf, axis_i].max(), rb.q[mb, axis_i].max())
    edges = np.linspace(lo, hi, bins + 1)
    gm, gmod = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sf = mf & (rf.q[:, axis_i] >= a) & (rf.q[:, axis_i] < b)
        sb = mb & (rb.q[:, axis_i] >= a) & (rb.q[:, axis_i] < b)
        if sf.sum() < 3 or sb.sum() < 3:
            continue
        gm.append(0.5 * (rf.tau[sf, axis_i].mean() + rb.tau[sb, axis_i].mean()))
        gmod.append(0.5 * (rf.g[sf, axis_i].mean() + rb.g[sb, axis_i].mean()))
    if len(gm) < 4:
        return None
    gmod_a, gm_a = np.array(gmod), np.array(gm)
    if np.ptp(gmod_a) < 1e-6:
        return None
    fit = ols(np.stack([gmod_a, np.ones_like(gmod_a)], axis=1), gm_a)
    return ScaleTerm(float(fit.beta[0]), (float(fit.ci[0, 0]), float(fit.ci[0, 1]))), (gmod_a, gm_a)


def gravity_sweep(loop: Loop, axis: str, config: CharacterizeConfig,
                  progress: Callable[[str], None] | None = None) -> list[tuple[float, Record, float, float]]:
    """One slow forward/backward pass over 80 % of a rotation's free range (at
    ``max(median angular speed, 0.6 rad/s)``): the gravity torque's variation."""
    i = axis_index(axis)
    lo, hi = travel(loop.platform, i, 0.05)
    mid, half = 0.5 * (lo + hi), 0.4 * (hi - lo)
    v = max(float(np.median(config.angular_speeds)), 0.6)
    acc = config.accel[1]
    home = np.array(loop.state.q, dtype=float)
    lo_all, hi_all = loop.platform.free_range()
    home[loop.act] = 0.5 * (np.asarray(lo_all) + np.asarray(hi_all))[loop.act]
    q_start = home.copy()
    q_start[i] = mid - half
    loop.move(np.array(loop.state.q), q_start, MOVE_SPEED, settle=0.05)  # only the constant-velocity part is used
    passes = []
    for x0, x1 in ((mid - half, mid + half), (mid + half, mid - half)):
        T, prof = _profile(x0, x1, v, acc)

        def law(t: float, s: Any, vel: NDArray[np.float64], prof: Any = prof) -> NDArray[np.float64]:
            x, xd, xdd = prof(t)
            q_ref, dq_ref, ddq = home.copy(), np.zeros(N_JOINTS), np.zeros(N_JOINTS)
            q_ref[i], dq_ref[i], ddq[i] = x, xd, xdd
            return loop.pd(s, q_ref, dq_ref, ddq)

        passes.append(((1.0 if x1 > x0 else -1.0) * v, loop.run(T + 0.05, law), x0, x1))
        if progress is not None:
            progress(f"gravity {axis}: slow pass {passes[-1][0]:+.2g} rad/s")
    loop.move(np.array(loop.state.q), home, MOVE_SPEED, settle=0.1)
    return passes


def identify_friction(loop: Loop, config: CharacterizeConfig,
                      progress: Callable[[str], None] | None = None,
                      out: dict[str, AxisFriction] | None = None) -> dict[str, AxisFriction]:
    """Sweep and fit every axis of ``config.axes``; a dict by joint name,
    filled axis by axis into ``out`` (so an interrupted run keeps the axes done)."""
    out = {} if out is None else out
    for axis in config.axes:
        points, _records, window, passes = sweep_axis(loop, axis, config, progress)
        if len(points) < 4:
            continue
        res = fit_friction(axis, points)
        res.window_time = window
        i = axis_index(axis)
        if not linear(i):
            g = gravity_from_passes(i, gravity_sweep(loop, axis, config, progress))
            if g is not None:
                res.gravity, res.gravity_points = g
        out[axis] = res
    return out


__all__ = ["AxisFriction", "FrictionPoint", "fit_friction", "gravity_from_passes", "identify_friction", "sweep_axis"]
