"""Least squares with confidence intervals, without SciPy."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


def t_quantile(p: float, dof: int) -> float:
    """Quantile ``p`` (e.g. 0.975) of Student's t with ``dof`` degrees of
    freedom (Cornish-Fisher expansion about the normal quantile: 0.8 % low
    at dof = 2, better than 1e-3 from dof = 3; dof = 1 exact)."""
    if dof < 1:
        return float("inf")
    if dof == 1:
        return math.tan(math.pi * (p - 0.5))
    z = normal_quantile(p)
    n = float(dof)
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    return z + g1 / n + g2 / n**2 + g3 / n**3 + g4 / n**4


def normal_quantile(p: float) -> float:
    """Quantile of the standard normal (Acklam's rational approximation, ~1e-9)."""
    a = (-3.969683028665376e01, 2.209460984245205e02, -2.759285104469687e02, 1.383577518672690e02,
         -3.066479806614716e01, 2.506628277459239e00)
    b = (-5.447609879822406e01, 1.615858368580409e02, -1.556989798598866e02, 6.680131188771972e01,
         -1.328068155288572e01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e00, -2.549732539343734e00,
         4.374664141464968e00, 2.938163982698783e00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e00, 3.754408661907416e00)
    if p < 0.02425:
        q = math.sqrt(-2 * math.log(p))
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1)
    if p > 1 - 0.02425:
        return -normal_quantile(1 - p)
    q = p - 0.5
    r = q * q
    return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)


def f2_quantile(p: float, dof: int) -> float:
    """Quantile ``p`` of Fisher's F with (2, ``dof``) degrees of freedom (exact:
    the CDF is ``1 - (1 + 2 x / dof)^(-dof / 2)``)."""
    if dof < 1:
        return float("inf")
    return 0.5 * dof * ((1.0 - p) ** (-2.0 / dof) - 1.0)


@dataclass
class Fit:
    """An ordinary least-squares fit ``y = X beta``: estimates, standard
    errors, 95 % intervals, residual standard deviation, degrees of freedom,
    sum of squared residuals."""

    beta: NDArray[np.float64]
    se: NDArray[np.float64]
    ci: NDArray[np.float64]  # (p, 2)
    sigma: float
    dof: int
    sse: float


def ols(X: NDArray[np.float64], y: NDArray[np.float64], level: float = 0.95,
        sigma_floor: float = 0.0) -> Fit:
    """OLS with t-based confidence intervals at ``level``.  ``sigma_floor``:
    a lower bound on the residual standard deviation (e.g. the resolution of
    the measurement), so a noise-free simulation does not claim zero-width
    intervals."""
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ beta
    n, k = X.shape
    dof = max(n - k, 0)
    sse = float(r @ r)
    sigma = math.sqrt(sse / dof) if dof > 0 else float("nan")
    sigma = max(sigma, sigma_floor) if math.isfinite(sigma) else sigma
    cov = sigma**2 * np.linalg.pinv(X.T @ X)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    tq = t_quantile(0.5 + level / 2, dof) if dof > 0 else float("inf")
    ci = np.stack([beta - tq * se, beta + tq * se], axis=1)
    return Fit(beta=beta, se=se, ci=ci, sigma=sigma, dof=dof, sse=sse)


__all__ = ["Fit", "f2_quantile", "normal_quantile", "ols", "t_quantile"]
