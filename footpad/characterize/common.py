"""What every identification shares: its limits, its safety configuration and its control loop.

Every test commands through a :class:`~footpad.procedures.control.ProcedureControl`
in ``CENTERING`` mode (walls on, peak / thermal limits, watchdog, faults: the
platform's supervisor decides on every effort) and through the conservative
:class:`~footpad.safety.SafetyConfig` of :func:`characterize_safety`, which
the CLI prints before it starts.  Units SI; joint order ``d1, d2, theta, phi, psi``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec
from footpad.procedures.control import ProcedureControl
from footpad.safety import SafetyConfig


MOVE_SPEED: tuple[float, ...] = (0.2, 0.2, 1.0, 1.0, 1.0)
"""Speed of the moves between measurements [m/s, rad/s] (the cosine move's peak
velocity is about this): a third of :func:`characterize_safety`'s linear velocity
threshold, a fifth of its rotational one."""


class Interrupted(Exception):
    """The run was stopped (Ctrl-C or ``should_stop``); what was measured is kept."""


@dataclass(frozen=True)
class CharacterizeConfig:
    """Parameters of a characterization run (SI units; per-joint tuples in q order).

    Friction: ``linear_speeds`` [m/s] / ``angular_speeds`` [rad/s] of the
    constant-velocity sweeps (each in both directions), ``settle`` [s] of
    constant velocity before the ``window`` [s] that is averaged,
    ``accel`` (linear [m/s^2], angular [rad/s^2]) of the velocity profile.
    Tracking: ``bandwidth`` [rad/s] and ``damping_ratio`` of the PD that
    tracks every reference (gains ``M_ii w^2``, ``2 zeta M_ii w``).
    Inertia: ``chirp`` (f0, f1) [Hz] over ``chirp_duration`` [s] with an
    acceleration amplitude of ``chirp_effort`` x the continuous rating / M_ii.
    Z-width: ``zwidth_rates`` are control-rate divisors (1 = the platform's
    loop, 4 = a quarter of it), ``zwidth_offset`` (linear [m], angular [rad])
    the initial penetration, ``zwidth_damping`` the wall dampings B as
    multiples of the axis' physical damping b, ``zwidth_growth_tol`` [1/s]
    the decay rate above which an oscillation counts as sustained,
    ``zwidth_abort`` the penetration (x offset) that stops a trial at once,
    ``zwidth_refine`` bisection steps after the first unstable trial,
    ``zwidth_settled``: a trial whose oscillation amplitude (half the
    peak-to-peak over a whole period) falls below this x the offset has
    decayed: stable, ended early.
    Transparency: ``transparency_freqs`` [Hz] of the multisine,
    ``transparency_amplitude`` [N] per tone, ``transparency_period`` [s].
    ``quick``: the short version (for tests and benchmarks)."""

    axes: tuple[str, ...] = ("d1", "d2", "theta")
    linear_speeds: tuple[float, ...] = (0.03, 0.06, 0.1, 0.16, 0.24)
    angular_speeds: tuple[float, ...] = (0.15, 0.3, 0.5, 0.8, 1.2)
    settle: float = 0.35
    window: float = 0.4
    accel: tuple[float, float] = (2.0, 10.0)
    bandwidth: float = 25.0
    damping_ratio: float = 0.8
    chirp: tuple[float, float] = (0.7, 4.0)
    chirp_duration: float = 4.0
    chirp_effort: float = 0.35
    zwidth_rates: tuple[int, ...] = (1, 4)
    zwidth_offset: tuple[float, float] = (0.001, 0.008)
    zwidth_damping: tuple[float, ...] = (0.0, 0.5, 1.0)
    zwidth_growth_tol: float = 0.01
    zwidth_abort: float = 1.6
    zwidth_refine: int = 4
    zwidth_cycles: float = 10.0
    zwidth_settled: float = 0.1
    transparency_axes: tuple[str, ...] = ("x", "y", "z")
    transparency_freqs: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0)
    transparency_amplitude: tuple[float, float] = (0.5, 0.15)  # linear tip axes, z [N per tone]
    transparency_period: float = 2.0
    quick: bool = False

    @classmethod
    def quick_config(cls, **changes: Any) -> "CharacterizeConfig":
        """A short run (a few seconds per test on the twin)."""
        base = dict(linear_speeds=(0.04, 0.1, 0.2), angular_speeds=(0.2, 0.5, 1.0), settle=0.3, window=0.25,
                    chirp_duration=2.5, zwidth_damping=(0.0, 0.5), zwidth_refine=3, zwidth_cycles=8.0,
                    transparency_axes=("x",), transparency_freqs=(1.0, 3.0, 7.0, 15.0), transparency_period=1.0,
                    quick=True)
        base.update(changes)
        return cls(**base)  # type: ignore[arg-type]


def characterize_safety(spec: PlatformSpec, config: CharacterizeConfig | None = None) -> SafetyConfig:
    """The supervisor settings a characterization runs under: explicit and
    conservative.  ``peak`` = the continuous rating (a third of the peak
    rating on the paper's platforms), ``continuous`` = 0.8 x it, the
    velocity threshold 2 x ``spec.joints.velocity_limit`` on the linear
    joints (the fastest sweep stays below it; the supervisor's default is
    3 x) and the default 3 x on the rotations (an unpowered pedal falling
    onto its pitch stop reaches ~2.4 rad/s), a 50 ms watchdog, walls on."""
    nominal = np.asarray(spec.ratings.nominal, dtype=float)
    vlim = np.asarray(spec.joints.velocity_limit, dtype=float)
    act = np.asarray(spec.joints.actuated, dtype=bool)
    vthr = np.where(act & (np.arange(len(vlim)) < 2), 2.0 * vlim, 3.0 * vlim)
    return SafetyConfig(
        peak=tuple(float(v) for v in nominal),  # type: ignore[arg-type]
        continuous=tuple(float(0.8 * v) for v in nominal),  # type: ignore[arg-type]
        velocity_threshold=tuple(float(v) for v in vthr),  # type: ignore[arg-type]
        watchdog_period=0.05,
        walls=True,
    )


def effort_limit(platform: Any) -> NDArray[np.float64]:
    """The smaller of the supervisor's peak and the spec's ratings per joint [N, Nm]."""
    cfg = platform.safety_config
    rating = np.asarray(platform.spec.ratings.peak, dtype=float)
    peak = np.asarray(cfg.peak if cfg.peak is not None else rating, dtype=float)
    return np.minimum(peak, rating)


def axis_index(name: str) -> int:
    """Joint index of ``name`` (``d1``, ``d2``, ``theta``, ...)."""
    return JOINT_NAMES.index(name)


def linear(index: int) -> bool:
    """Joint ``index`` is prismatic (d1, d2)."""
    return index < 2


@dataclass
class Record:
    """One recorded run: per sample ``t`` [s], ``q`` (N, 5), velocity estimate
    ``dq`` (N, 5), applied effort ``tau`` (N, 5) held over the following
    period, the model gravity ``g`` (N, 5), ``wrench`` (N, 6), and any
    ``extra`` columns the law returned."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    tau: NDArray[np.float64]
    g: NDArray[np.float64]
    wrench: NDArray[np.float64]
    extra: dict[str, NDArray[np.float64]] = field(default_factory=dict)


Law = Callable[[float, Any, NDArray[np.float64]], "NDArray[np.float64] | tuple[NDArray[np.float64], dict[str, float]]"]


class Loop:
    """The read / command / step loop of a procedure, with a velocity
    estimate of its own (backward difference of the measured q, first-order
    low-pass ``velocity_tau`` [s]) so it does not depend on each backend's
    filter.  ``should_stop()`` is polled every step (raises :class:`Interrupted`)."""

    def __init__(self, platform: Any, ctl: ProcedureControl, config: CharacterizeConfig,
                 should_stop: Callable[[], bool] | None = None, velocity_tau: float = 0.003,
                 on_step: Callable[[], None] | None = None) -> None:
        self.platform = platform
        self.ctl = ctl
        self.config = config
        self.should_stop = should_stop
        self.on_step = on_step
        self.spec: PlatformSpec = platform.spec
        self.dyn = platform.dynamics
        self.act = np.flatnonzero(np.asarray(self.spec.joints.actuated, dtype=bool))
        self.limit = effort_limit(platform)
        self.velocity_tau = velocity_tau
        s = platform.read()
        self._q_prev = np.array(s.q)
        self._t_prev = float(s.t)
        self.v = np.zeros(N_JOINTS)
        self.state = s
        M = self.dyn.mass_matrix(np.asarray(s.q))
        self.m_diag = np.array([M[i, i] for i in range(N_JOINTS)])
        w, z = config.bandwidth, config.damping_ratio
        self.kp = self.m_diag * w * w
        self.kd = 2.0 * z * self.m_diag * w
        self._passive = np.ones(N_JOINTS, dtype=bool)
        self._passive[self.act] = False
        self._g_state: Any = None
        self._g: NDArray[np.float64] = np.zeros(N_JOINTS)

    def gravity(self, s: Any) -> NDArray[np.float64]:
        """The model gravity ``g(q)`` of state ``s`` [N, Nm] (computed once per state: the
        law, the PD and the record share it; do not modify the array)."""
        if s is not self._g_state:
            self._g = np.asarray(self.dyn.gravity(np.asarray(s.q)), dtype=float)
            self._g_state = s
        return self._g

    def _update_velocity(self, s: Any) -> None:
        dt = float(s.t) - self._t_prev
        if dt > 0:
            raw = (np.asarray(s.q) - self._q_prev) / dt
            a = dt / (dt + self.velocity_tau)
            self.v = self.v + a * (raw - self.v)
            self._q_prev = np.array(s.q)
            self._t_prev = float(s.t)

    def pd(self, s: Any, q_ref: NDArray[np.float64], dq_ref: NDArray[np.float64] | None = None,
           ddq_ref: NDArray[np.float64] | None = None, axes: Any = None) -> NDArray[np.float64]:
        """``g(q) + M_ii ddq_ref + kp (q_ref - q) + kd (dq_ref - v)`` on the actuated joints
        (``axes``: only those indices get the PD; the others only gravity)."""
        q = np.asarray(s.q)
        tau = self.gravity(s).copy()
        fb = self.kp * (q_ref - q) - self.kd * self.v
        if dq_ref is not None:
            fb += self.kd * dq_ref
        if ddq_ref is not None:
            fb += self.m_diag * ddq_ref
        idx = self.act if axes is None else np.asarray(axes)
        tau[idx] += fb[idx]
        tau[self._passive] = 0.0
        return tau

    def run(self, duration: float, law: Law) -> Record:
        """Run ``law(t_rel, state, v)`` -> effort (5,) (or ``(effort, extras)``)
        for ``duration`` [s]; each effort is clipped to :func:`effort_limit`
        before the supervisor sees it.  Returns the :class:`Record`."""
        p = self.platform
        n = max(1, int(round(duration / p.period)))
        t = np.empty(n)
        Q = np.empty((n, N_JOINTS))
        V = np.empty((n, N_JOINTS))
        T = np.empty((n, N_JOINTS))
        G = np.empty((n, N_JOINTS))
        W = np.empty((n, 6))
        extra: dict[str, list[float]] = {}
        s = p.read()
        self._update_velocity(s)
        t0 = float(s.t)
        lim = self.limit
        for k in range(n):
            if self.should_stop is not None and self.should_stop():
                raise Interrupted("stopped")
            out = law(float(s.t) - t0, s, self.v)
            if isinstance(out, tuple):
                req, ex = out
                for key, val in ex.items():
                    extra.setdefault(key, []).append(float(val))
            else:
                req = out
            req = np.clip(np.asarray(req, dtype=float), -lim, lim)
            applied = self.ctl.command_effort(req)
            t[k] = float(s.t) - t0
            Q[k] = s.q
            V[k] = self.v
            T[k] = applied
            G[k] = self.gravity(s)
            W[k] = s.wrench
            p.step()
            if self.on_step is not None:
                self.on_step()
            s = p.read()
            self._update_velocity(s)
            self.state = s
        ex_arr = {k: np.asarray(v) for k, v in extra.items() if len(v) == n}
        return Record(t=t, q=Q, dq=V, tau=T, g=G, wrench=W, extra=ex_arr)

    def hold(self, q_ref: NDArray[np.float64], duration: float) -> Record:
        """Hold ``q_ref`` (actuated joints) for ``duration`` [s]."""
        return self.run(duration, lambda t, s, v: self.pd(s, q_ref))

    def move(self, q_from: NDArray[np.float64], q_to: NDArray[np.float64],
             speed: NDArray[np.float64] | tuple[float, ...] | float, settle: float = 0.2) -> None:
        """A smooth (cosine) move between two joint vectors at about ``speed``, then hold ``settle`` [s]."""
        dq = np.asarray(q_to) - np.asarray(q_from)
        sp = np.broadcast_to(np.asarray(speed, dtype=float), dq.shape)
        dur = float(np.max(np.where(sp > 0, np.abs(dq) / np.maximum(sp, 1e-12), 0.0)[self.act])) * 1.6 + 1e-3
        dur = max(dur, 0.2)

        def law(t: float, s: Any, v: NDArray[np.float64]) -> NDArray[np.float64]:
            r = min(t / dur, 1.0)
            phase = 0.5 - 0.5 * math.cos(math.pi * r)
            dphase = 0.5 * math.pi / dur * math.sin(math.pi * r) if r < 1 else 0.0
            return self.pd(s, q_from + phase * dq, dphase * dq)

        self.run(dur, law)
        if settle > 0:
            self.hold(np.asarray(q_to), settle)


def safe_center(platform: Any, margin: float = 0.0) -> NDArray[np.float64]:
    """The middle of the free range inside the supervisor's walls (5,) [m, rad]."""
    lo, hi = platform.free_range()
    return 0.5 * (np.asarray(lo) + np.asarray(hi))


def travel(platform: Any, index: int, margin: float) -> tuple[float, float]:
    """The usable range of joint ``index`` inside the walls, shrunk by ``margin`` [m or rad]."""
    lo, hi = platform.free_range()
    return float(lo[index]) + margin, float(hi[index]) - margin


__all__ = ["MOVE_SPEED", "CharacterizeConfig", "Interrupted", "Loop", "Record", "axis_index", "characterize_safety",
           "effort_limit", "linear", "safe_center", "travel"]
