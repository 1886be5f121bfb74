"""Z-width: the stable stiffness-damping region of a virtual wall per axis.

The wall is rendered on one axis as a spring-damper held in contact (the
axis starts ``zwidth_offset`` inside it, at rest)::

    tau_i = g_i(q) - K (q_i - q_w) - B (q_i[k] - q_i[k-1]) / T

computed every ``T = rate x platform.period`` from the encoder position
(backward difference, as in Colgate and Schenkel's analysis) and held for
``T`` (zero-order hold); the other actuated axes hold still.  A trial runs
``zwidth_cycles`` periods of ``sqrt(K / M_ii)`` (at least 1 s) and is
**unstable** at the first sign of it: the penetration exceeds
``zwidth_abort`` x the initial offset or the effort its bound (the trial
stops at once, effort back to the hold), or the decay rate sigma of the
oscillation (:func:`decay_rate`: log of each half cycle's RMS vs time) is
above ``-zwidth_growth_tol`` (energy growth or a sustained oscillation).
It is **stable** otherwise; it ends early, stable, once the penetration's
peak-to-peak over a whole oscillation period is below 2 x ``zwidth_settled``
x the offset (the oscillation has decayed by that factor about wherever it
rests, which the decay rate over the full trial would call stable too:
friction stopped it, or strong damping).

The search per (axis, rate, B): K from a quarter of the ratings' bound
``K_cap`` (the largest K whose spring force at the abort penetration stays
within the effort limit), doubling until the first unstable trial (never
above ``K_cap``; halving instead if the first is unstable), then ``zwidth_refine`` steps of regula falsi on sigma(K)
inside the bracket.  K_max is the largest stable K tried.

Reference bounds for the report and the tests (:func:`colgate_bound`,
:func:`discrete_bound`):

* Colgate and Schenkel's passivity condition ``b > K T / 2 + |B|``, i.e.
  ``K < 2 (b - |B|) / T``, with the physical damping b (the identified
  viscous term, else the spec's);
* the exact stability bound of the sampled loop with the axis' mass
  ``m = M_ii``: the spectral radius of the one-period map of
  ``m dv/dt = u - b v`` (integrated as the twin does: semi-implicit Euler
  at the physics step h, friction explicit) under the law above.  For
  ``B = 0`` both give ``2 b / T`` to first order; for ``B > 0`` the
  stability bound grows (about ``2 (b + B) / T``) while the passivity bound
  shrinks: a search that detects *instability* follows the former.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from footpad.characterize.common import CharacterizeConfig, Loop, axis_index, linear


@dataclass
class Trial:
    """One wall trial: stiffness K [N/m or Nm/rad], damping B [N s/m or Nm s/rad],
    decay rate sigma [1/s] (> 0: growth), stable, why it stopped, peak effort [N or Nm]."""

    K: float
    B: float
    sigma: float
    stable: bool
    reason: str
    peak_effort: float
    peak_penetration: float


@dataclass
class ZWidthLine:
    """The search at one (axis, rate divisor, B): K_max [N/m or Nm/rad] (largest
    stable K tried), the first unstable K (None if none up to K_cap), the
    bounds of Colgate and Schenkel and of the discrete loop, the trials."""

    axis: str
    rate: int
    period: float
    B: float
    b: float
    mass: float
    K_max: float
    K_unstable: float | None
    K_cap: float
    colgate: float
    discrete: float
    trials: list[Trial] = field(default_factory=list)


def colgate_bound(b: float, B: float, T: float) -> float:
    """Largest K with ``b > K T / 2 + |B|`` (0 if none) [N/m or Nm/rad]."""
    return max(0.0, 2.0 * (b - abs(B)) / T)


def _spectral_radius(K: float, B: float, m: float, b: float, T: float, h: float) -> float:
    n = max(1, int(round(T / h)))
    h = T / n
    # state z = (x, v, x_prev); at a sample u = U z = -K x - B (x - x_prev) / T and x_prev <- x,
    # then n physics steps of semi-implicit Euler with the friction explicit:
    # v <- (1 - h b / m) v + h u / m,  x <- x + h v
    U = np.array([-K - B / T, 0.0, B / T])
    step = np.array([[1.0, h * (1 - h * b / m)], [0.0, 1 - h * b / m]])
    gu = np.array([h * h / m, h / m])
    Phi = np.eye(2)
    Gam = np.zeros(2)
    for _ in range(n):
        Phi = step @ Phi
        Gam = step @ Gam + gu
    A = np.zeros((3, 3))
    A[:2, :2] = Phi
    A[:2, :] += np.outer(Gam, U)
    A[2, 0] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def discrete_bound(m: float, b: float, B: float, T: float, h: float | None = None, K_hi: float | None = None) -> float:
    """Largest K for which the sampled loop (see the module docstring) is
    asymptotically stable, by bisection [N/m or Nm/rad]; ``h`` the physics
    step (default T: plant and loop at one rate)."""
    h = T if h is None else h
    hi = K_hi if K_hi is not None else 50.0 * (b + abs(B) + 1e-9) / T
    while _spectral_radius(hi, B, m, b, T, h) < 1.0 and hi < 1e9:
        hi *= 2
    lo = 0.0
    if _spectral_radius(1e-9, B, m, b, T, h) >= 1.0:
        return 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _spectral_radius(mid, B, m, b, T, h) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


def decay_rate(t: NDArray[np.float64], e: NDArray[np.float64], resolution: float) -> tuple[float, int]:
    """Decay rate sigma [1/s] of an oscillation (> 0: growing): the slope of
    log(RMS of each half cycle) vs time, least squares.  The RMS over a half
    cycle averages the encoder's quantization (hundreds of samples), so the
    rate resolves changes well below one count.  Half cycles are the spans
    between zero crossings of ``e - mean(e)`` (the first is the release and is
    skipped); those with an RMS below 2 x ``resolution`` are ignored.
    (nan, n) with fewer than 4 half cycles."""
    x = e - np.mean(e[len(e) // 4:]) if len(e) > 8 else e
    sgn = np.sign(x)
    cross = np.flatnonzero((sgn[:-1] < 0) & (sgn[1:] >= 0) | (sgn[:-1] > 0) & (sgn[1:] <= 0)) + 1
    tt, la = [], []
    for a, b in zip(cross[:-1], cross[1:]):
        if b - a < 3:
            continue
        rms = float(np.sqrt(np.mean(x[a:b] ** 2)))
        if rms > 2 * resolution:
            tt.append(0.5 * (t[a] + t[b - 1]))
            la.append(math.log(rms))
    if len(tt) < 4:
        return float("nan"), len(tt)
    A = np.stack([np.array(tt), np.ones(len(tt))], axis=1)
    return float(np.linalg.lstsq(A, np.array(la), rcond=None)[0][0]), len(tt)


def wall_trial(loop: Loop, axis: str, K: float, B: float, rate: int, config: CharacterizeConfig,
               q_wall: NDArray[np.float64], mass: float) -> Trial:
    """One trial (see the module docstring).  It ends early, stable, once the
    penetration's peak-to-peak over a whole period ``2 pi sqrt(M_ii / K)``
    (consecutive blocks from the start) is below 2 x ``zwidth_settled`` x the
    offset: the oscillation, about wherever it rests (friction, a gravity
    error), has decayed by that factor -- a decay the full trial would
    classify as stable too.  After an abort
    the axis holds the wall position for 0.3 s; otherwise the next move
    starts at once."""
    i = axis_index(axis)
    lin = linear(i)
    x0 = config.zwidth_offset[0] if lin else config.zwidth_offset[1]
    start = q_wall.copy()
    start[i] = q_wall[i] + x0
    loop.move(np.array(loop.state.q), start, np.array([0.05, 0.05, 0.3, 0.3, 0.3]), settle=0.25)
    T = rate * loop.platform.period
    w = math.sqrt(max(K, 1e-9) / mass)
    duration = max(1.0, config.zwidth_cycles * 2 * math.pi / w)
    lim = float(loop.limit[i])
    state: dict[str, Any] = {"u": 0.0, "x_prev": float(loop.state.q[i]), "k": 0, "abort": "", "peak_u": 0.0,
                             "peak_e": 0.0, "t_block": 0.0, "lo": x0, "hi": x0}
    abort_e = config.zwidth_abort * x0
    settled_e = config.zwidth_settled * x0
    period = 2 * math.pi / w
    qw = float(q_wall[i])
    ts: list[float] = []
    es: list[float] = []

    def law(t: float, s: Any, v: NDArray[np.float64]) -> NDArray[np.float64]:
        tau = loop.pd(s, q_wall)
        x = float(s.q[i])
        e = x - qw
        if state["k"] % rate == 0:
            state["u"] = -K * e - B * (x - state["x_prev"]) / T
            state["x_prev"] = x
        state["k"] += 1
        u = state["u"]
        ae = abs(e)
        state["peak_e"] = max(state["peak_e"], ae)
        total = float(loop.gravity(s)[i]) + u
        if ae > abort_e or abs(total) > lim:
            state["abort"] = "penetration" if ae > abort_e else "effort"
            raise _Abort()
        if t - state["t_block"] >= period:  # one whole period: its peak-to-peak
            if state["hi"] - state["lo"] < 2.0 * settled_e:
                raise _Settled()
            state["t_block"], state["lo"], state["hi"] = t, e, e
        elif e < state["lo"]:
            state["lo"] = e
        elif e > state["hi"]:
            state["hi"] = e
        ts.append(t)
        es.append(e)
        tau[i] = total
        state["peak_u"] = max(state["peak_u"], abs(total))
        return tau

    res = loop.spec.sensing.scale[i]
    try:
        rec = loop.run(duration, law)
    except _Abort:
        loop.hold(q_wall, 0.3)
        return Trial(K, B, float("inf"), False, state["abort"], state["peak_u"], state["peak_e"])
    except _Settled:
        sigma, _ = decay_rate(np.asarray(ts), np.asarray(es), res)
        return Trial(K, B, sigma, True, f"settled (amplitude < {config.zwidth_settled:g} x offset over "
                     f"{state['t_block']:.2f}-{state['t_block'] + period:.2f} s)", state["peak_u"], state["peak_e"])
    sigma, npk = decay_rate(rec.t, rec.q[:, i] - q_wall[i], res)
    if not math.isfinite(sigma):
        # too few peaks: overdamped or decayed below the resolution -> stable
        return Trial(K, B, float("nan"), True, f"decayed ({npk} peaks)", state["peak_u"], state["peak_e"])
    stable = sigma < -config.zwidth_growth_tol
    return Trial(K, B, sigma, stable, "decaying" if stable else ("growing" if sigma > 0 else "sustained"),
                 state["peak_u"], state["peak_e"])


class _Abort(Exception):
    pass


class _Settled(Exception):
    pass


def physics_step(platform: Any) -> float:
    """The plant's integration step [s]: the twin's physics step, else (hardware, a
    continuous plant) 1/100 of the control period."""
    twin = getattr(platform, "_twin", None)
    h = getattr(twin, "h", None)
    return float(h) if isinstance(h, float) else platform.period / 100.0


def search_line(loop: Loop, axis: str, B: float, rate: int, b: float, config: CharacterizeConfig,
                progress: Callable[[str], None] | None = None, mass_scale: float = 1.0) -> ZWidthLine:
    """The bounded search at one (axis, rate, B) (see the module docstring)."""
    i = axis_index(axis)
    lin = linear(i)
    lo_all, hi_all = loop.platform.free_range()
    q_wall = np.array(loop.state.q, dtype=float)
    q_wall[loop.act] = 0.5 * (np.asarray(lo_all) + np.asarray(hi_all))[loop.act]
    mass = float(loop.dyn.mass_matrix(q_wall)[i, i]) * mass_scale
    x0 = config.zwidth_offset[0] if lin else config.zwidth_offset[1]
    T = rate * loop.platform.period
    g_i = abs(float(loop.dyn.gravity(q_wall)[i]))
    K_cap = max(0.0, float(loop.limit[i]) - g_i) / (config.zwidth_abort * x0) * 0.95
    line = ZWidthLine(axis=axis, rate=rate, period=T, B=B, b=b, mass=mass, K_max=0.0, K_unstable=None, K_cap=K_cap,
                      colgate=colgate_bound(b, B, T), discrete=discrete_bound(mass, b, B, T, physics_step(loop.platform)))
    K = K_cap / 4
    stable_k: list[Trial] = []
    unstable: Trial | None = None
    while True:
        tr = wall_trial(loop, axis, K, B, rate, config, q_wall, mass)
        line.trials.append(tr)
        if progress is not None:
            progress(f"z-width {axis} T={T * 1e3:g} ms B={B:.3g}: K={K:.4g} {'stable' if tr.stable else tr.reason}")
        if not tr.stable:
            unstable = tr
            break
        stable_k.append(tr)
        if K >= K_cap:
            break
        K = min(2 * K, K_cap)
    if unstable is not None:
        lo = stable_k[-1] if stable_k else None
        hi = unstable
        halvings = 0
        while lo is None and halvings < 6:  # bracket from below first (does not count as refinement)
            halvings += 1
            tr = wall_trial(loop, axis, hi.K / 2, B, rate, config, q_wall, mass)
            line.trials.append(tr)
            if progress is not None:
                progress(f"z-width {axis} T={T * 1e3:g} ms B={B:.3g}: K={tr.K:.4g} {'stable' if tr.stable else tr.reason}")
            if tr.stable:
                lo = tr
            else:
                hi = tr
        for _ in range(config.zwidth_refine if lo is not None else 0):
            if math.isfinite(lo.sigma) and math.isfinite(hi.sigma) and hi.sigma > lo.sigma:
                target = -config.zwidth_growth_tol
                K = lo.K + (target - lo.sigma) * (hi.K - lo.K) / (hi.sigma - lo.sigma)
                K = min(max(K, lo.K + 0.1 * (hi.K - lo.K)), hi.K - 0.1 * (hi.K - lo.K))
            else:
                K = 0.5 * (lo.K + hi.K)
            tr = wall_trial(loop, axis, K, B, rate, config, q_wall, mass)
            line.trials.append(tr)
            if progress is not None:
                progress(f"z-width {axis} T={T * 1e3:g} ms B={B:.3g}: K={K:.4g} {'stable' if tr.stable else tr.reason}")
            if tr.stable:
                lo = tr
            else:
                hi = tr
        line.K_unstable = hi.K
        line.K_max = lo.K if lo is not None else 0.0
    else:
        line.K_max = stable_k[-1].K if stable_k else 0.0
    return line


def identify_zwidth(loop: Loop, config: CharacterizeConfig, damping: dict[str, float],
                    progress: Callable[[str], None] | None = None,
                    mass_scale: dict[str, float] | None = None,
                    out: list[ZWidthLine] | None = None) -> list[ZWidthLine]:
    """Every (axis, rate, B) of the config; ``damping``: the physical b per axis;
    ``mass_scale``: identified inertia corrections (for the reference bound)."""
    out = [] if out is None else out
    for axis in config.axes:
        b = damping[axis]
        for rate in config.zwidth_rates:
            for f in config.zwidth_damping:
                out.append(search_line(loop, axis, f * b, rate, b, config, progress,
                                       (mass_scale or {}).get(axis, 1.0)))
    return out


__all__ = ["Trial", "ZWidthLine", "colgate_bound", "decay_rate", "discrete_bound", "identify_zwidth",
           "search_line", "wall_trial"]
