"""Inertia per actuated axis from a chirp, against the model's ``mass_matrix(q)``.

Each axis tracks a chirp about the middle of its free range (frequency
``config.chirp`` f0 -> f1 over ``chirp_duration``, constant acceleration
amplitude ``chirp_effort x continuous rating / M_ii``, 0.3 s fade in and
out) with the PD of :class:`~footpad.characterize.common.Loop` plus the
model's ``M_ii a_ref``; the other actuated axes hold still.  Offline, q is
differentiated twice with a centred Savitzky-Golay filter (cubic, 41
samples at 1 kHz: flat to about 10 Hz) and the applied effort is smoothed
by the same filter, so both see the same delay.  Then, per axis ``i``::

    tau_i - s_g g_i(q) - f_i(v) = s (M(q) q_ddot)_i + c

by least squares over the samples with ``|v| > 3 v_eps`` (where the
friction ``f_i`` -- identified by the friction test, else fitted here
jointly as ``F_c sgn v + b v`` -- is outside its smooth transition).
``s`` (identified / model) and its 95 % interval is the inertia
correction.  ``s_g`` is the gravity correction of the friction test
(1 without one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from footpad.characterize.common import MOVE_SPEED, CharacterizeConfig, Loop, Record, axis_index, linear, travel
from footpad.characterize.friction import AxisFriction
from footpad.characterize.stats import ols
from footpad.model.spec import N_JOINTS
from footpad.sim.identified import DEFAULT_V_EPS, ScaleTerm


@dataclass
class AxisInertia:
    """The inertia correction of one axis: ``scale`` with its interval, the
    model's diagonal ``M_ii`` at the chirp's centre, residual std, the
    offset ``c`` and the samples used (for the figure: predicted vs measured)."""

    axis: str
    scale: ScaleTerm
    model_inertia: float
    sigma: float
    offset: float
    predicted: NDArray[np.float64]
    measured: NDArray[np.float64]
    n: int


def savgol(n_half: int, order: int, deriv: int, dt: float) -> NDArray[np.float64]:
    """Savitzky-Golay convolution kernel (centred, ``2 n_half + 1`` samples) of
    derivative ``deriv`` for sample period ``dt`` [s]; apply with ``np.convolve(x, k[::-1], 'same')``."""
    x = np.arange(-n_half, n_half + 1, dtype=float)
    A = np.vander(x, order + 1, increasing=True)
    pinv = np.linalg.pinv(A)
    return pinv[deriv] * math.factorial(deriv) / dt**deriv


def _filt(x: NDArray[np.float64], k: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.convolve(x, k[::-1], mode="same")


def chirp_axis(loop: Loop, axis: str, config: CharacterizeConfig) -> Record:
    """Run the chirp of one axis (see the module docstring); returns its record."""
    i = axis_index(axis)
    lin = linear(i)
    lo, hi = travel(loop.platform, i, 0.01 if lin else 0.05)
    mid = 0.5 * (lo + hi)
    amp_max = 0.4 * (hi - lo)
    home = np.array(loop.state.q, dtype=float)
    lo_all, hi_all = loop.platform.free_range()
    home[loop.act] = 0.5 * (np.asarray(lo_all) + np.asarray(hi_all))[loop.act]
    home[i] = mid
    loop.move(np.array(loop.state.q), home, MOVE_SPEED, settle=0.3)
    cont = float(loop.platform.safety_config.continuous[i]) if loop.platform.safety_config.continuous else \
        float(loop.spec.ratings.nominal[i])
    a0 = config.chirp_effort * cont / loop.m_diag[i]
    f0, f1 = config.chirp
    T = config.chirp_duration
    fade = 0.3

    def law(t: float, s: Any, v: NDArray[np.float64]) -> NDArray[np.float64]:
        tt = min(t, T)
        f = f0 + (f1 - f0) * tt / T
        phase = 2 * math.pi * (f0 * tt + 0.5 * (f1 - f0) * tt * tt / T)
        w = 2 * math.pi * f
        env = min(1.0, tt / fade, max(0.0, (T - tt) / fade))
        amp = min(a0 / (w * w), amp_max) * env
        q_ref = home.copy()
        q_ref[i] = mid + amp * math.sin(phase)
        dq_ref = np.zeros(N_JOINTS)
        dq_ref[i] = amp * w * math.cos(phase)
        ddq = np.zeros(N_JOINTS)
        ddq[i] = -amp * w * w * math.sin(phase)
        return loop.pd(s, q_ref, dq_ref, ddq)

    rec = loop.run(T + 0.2, law)
    loop.hold(home, 0.1)
    return rec


def fit_inertia(loop: Loop, axis: str, rec: Record, friction: AxisFriction | None,
                gravity_scale: float = 1.0, half: int = 20) -> AxisInertia | None:
    """The regression of the module docstring on one chirp record."""
    i = axis_index(axis)
    dt = float(np.median(np.diff(rec.t))) if len(rec.t) > 2 else loop.platform.period
    k0, k1, k2 = savgol(half, 3, 0, dt), savgol(half, 3, 1, dt), savgol(half, 3, 2, dt)
    Q = np.stack([_filt(rec.q[:, j], k0) for j in range(N_JOINTS)], axis=1)
    V = np.stack([_filt(rec.q[:, j], k1) for j in range(N_JOINTS)], axis=1)
    A = np.stack([_filt(rec.q[:, j], k2) for j in range(N_JOINTS)], axis=1)
    tau = _filt(rec.tau[:, i], k0)
    g = _filt(rec.g[:, i], k0)
    sl = slice(half + 1, len(rec.t) - half - 1)
    idx = np.arange(len(rec.t))[sl][::2]
    v_eps = DEFAULT_V_EPS[i]
    idx = idx[np.abs(V[idx, i]) > 3 * v_eps]
    if idx.size < 50:
        return None
    Ma = np.array([(loop.dyn.mass_matrix(Q[k]) @ A[k])[i] for k in idx])
    y = tau[idx] - gravity_scale * g[idx]
    v = V[idx, i]
    if friction is not None:
        t = friction.terms
        y = y - np.array([t.coulomb * math.copysign(1.0, x) + t.viscous * x
                          + t.stribeck_force * math.exp(-(x / t.stribeck_velocity) ** 2) * math.copysign(1.0, x)
                          if t.stribeck_force else t.coulomb * math.copysign(1.0, x) + t.viscous * x for x in v])
        X = np.stack([Ma, np.ones_like(Ma)], axis=1)
    else:
        X = np.stack([Ma, np.sign(v), v, np.ones_like(Ma)], axis=1)
    fit = ols(X, y)
    s = float(fit.beta[0])
    M0 = loop.dyn.mass_matrix(np.median(Q[idx], axis=0))[i, i]
    pred = X @ fit.beta
    return AxisInertia(axis=axis, scale=ScaleTerm(s, (float(fit.ci[0, 0]), float(fit.ci[0, 1]))),
                       model_inertia=float(M0), sigma=fit.sigma, offset=float(fit.beta[-1]),
                       predicted=pred, measured=y, n=int(idx.size))


def identify_inertia(loop: Loop, config: CharacterizeConfig, friction: dict[str, AxisFriction] | None = None,
                     progress: Callable[[str], None] | None = None,
                     out: dict[str, AxisInertia] | None = None) -> dict[str, AxisInertia]:
    """Chirp and fit every axis of ``config.axes``; a dict by joint name (filled into ``out`` as it goes)."""
    out = {} if out is None else out
    friction = friction or {}
    for axis in config.axes:
        if progress is not None:
            progress(f"inertia {axis}: chirp {config.chirp[0]:g}-{config.chirp[1]:g} Hz")
        rec = chirp_axis(loop, axis, config)
        fr = friction.get(axis)
        gs = fr.gravity.scale if fr is not None and fr.gravity is not None else 1.0
        res = fit_inertia(loop, axis, rec, fr, gs)
        if res is not None:
            out[axis] = res
    return out


__all__ = ["AxisInertia", "chirp_axis", "fit_inertia", "identify_inertia", "savgol"]
