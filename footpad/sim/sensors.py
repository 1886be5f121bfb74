"""Sensor models of the simulated twin: what the real platform can *measure*.

Every model takes the true physical quantity (SI) from the physics and gives
what the hardware would report, in SI again (counts exist only inside):

* :class:`IncrementalEncoder` -- x4 quadrature counter of an actuated joint
  (LS7366R on the real platform).  It counts edges since power-up, so before
  it is referenced it reads the displacement since power-up plus an arbitrary
  offset; :meth:`~IncrementalEncoder.reference` makes it read a known
  position from now on (what the homing switch does).  Quantised to
  ``spec.sensing.scale`` per count, counting in the direction ``spec.sensing.sign``.
* :class:`Potentiometer` -- absolute membrane potentiometer of a passive joint
  read by a ``spec.sensing.adc_bits`` ADC; always referenced.
* :class:`VelocityEstimator` -- the firmware's velocity: finite difference of
  the quantised position over one sample, then a first-order low-pass
  ``v += alpha (diff - v)`` (alpha 0.05 at 1 ms in the first-generation
  firmware).
* :class:`ForceTorqueSensor` -- 6-axis F/T sensor (ATI Mini40): true wrench +
  bias + Gaussian noise from a seeded generator, quantised to the counts
  resolution and clipped at the calibration full scale.

All randomness comes from a ``numpy.random.Generator`` passed in, so a twin
with a given seed is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError
from footpad.model.spec import N_JOINTS, PlatformSpec


@dataclass
class IncrementalEncoder:
    """Quadrature encoder of one joint.

    ``scale`` joint units per count [m or rad], ``sign`` +1/-1 count
    direction, ``power_up_position`` the true joint position when the
    counter started, ``power_up_counts`` the counter value then (arbitrary)."""

    scale: float
    sign: float = 1.0
    power_up_position: float = 0.0
    power_up_counts: int = 0
    _ref_counts: int | None = field(default=None, repr=False)
    _ref_position: float = field(default=0.0, repr=False)

    def counts(self, q: float) -> int:
        """Raw counter value for the true joint position ``q`` (edges counted
        since power-up, direction ``sign``; floor quantisation)."""
        return self.power_up_counts + int(math.floor(self.sign * (q - self.power_up_position) / self.scale + 1e-9))

    @property
    def referenced(self) -> bool:
        """True once :meth:`reference` was called (the joint is homed)."""
        return self._ref_counts is not None

    def reference(self, q: float, position: float) -> None:
        """Reference the counter at the true position ``q``: it reads
        ``position`` [m or rad] now (the firmware clears the counter at the
        switch and sets the axis offset)."""
        self._ref_counts = self.counts(q)
        self._ref_position = float(position)

    def read(self, q: float) -> float:
        """Measured joint position [m or rad] for the true position ``q``.

        Referenced: ``position + (counts - counts_at_reference) * scale * sign``.
        Not yet referenced: ``counts * scale * sign`` -- the displacement
        since power-up plus the arbitrary power-up counter value."""
        c = self.counts(q)
        if self._ref_counts is None:
            return c * self.scale * self.sign
        return self._ref_position + (c - self._ref_counts) * self.scale * self.sign


@dataclass
class Potentiometer:
    """Absolute potentiometer of a passive joint on an ``bits``-bit ADC.

    The potentiometer span, ``scale * 2**bits``, is centred on ``center``
    [rad]; readings outside the span clip to the ADC end codes."""

    scale: float
    bits: int = 12
    center: float = 0.0

    @property
    def low(self) -> float:
        """Joint position of ADC code 0 [rad]."""
        return self.center - 0.5 * self.scale * (1 << self.bits)

    def code(self, q: float) -> int:
        """ADC code for true position ``q`` (rounded, clipped to 0 .. 2**bits - 1)."""
        raw = math.floor((q - self.low) / self.scale + 0.5)  # round half up
        return min(max(raw, 0), (1 << self.bits) - 1)

    def read(self, q: float) -> float:
        """Measured position [rad] for the true position ``q``."""
        return self.low + self.code(q) * self.scale


@dataclass
class VelocityEstimator:
    """Finite difference of a measured position plus first-order low-pass.

    ``v_k = v_{k-1} + alpha ((x_k - x_{k-1}) / dt - v_{k-1})``.  Reset when the
    position jumps because an encoder was referenced."""

    dt: float
    alpha: float = 0.05
    _x: NDArray[np.float64] | None = field(default=None, repr=False)
    _v: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_JOINTS), repr=False)

    def update(self, x: NDArray[np.float64], n: int = 1) -> NDArray[np.float64]:
        """Feed the position sampled ``n`` periods after the previous one;
        returns the estimated velocity (copy)."""
        if self._x is None:
            self._x = np.array(x, dtype=float)
            return self._v.copy()
        diff = (x - self._x) / (self.dt * max(n, 1))
        self._x = np.array(x, dtype=float)
        self._v += self.alpha * (diff - self._v)
        return self._v.copy()

    def rebase(self, x: NDArray[np.float64]) -> None:
        """Continue from position ``x`` without a velocity spike (after re-referencing)."""
        self._x = np.array(x, dtype=float)

    @property
    def value(self) -> NDArray[np.float64]:
        """The current velocity estimate (5,) [m/s, rad/s] (copy)."""
        return self._v.copy()


class ForceTorqueSensor:
    """6-axis F/T sensor model: ``reading = clip(quantise(true + bias + noise))``.

    ``bias`` (6,) [N, Nm] is a constant offset (sensor drift, preload; may be
    reassigned at any time), ``noise_std`` (6,) the standard deviation of
    white Gaussian noise [N, Nm], ``resolution`` (6,) the counts resolution
    (0 = no quantisation), ``full_scale`` (6,) the calibration range
    (readings clip there and :attr:`saturated` is set).  Frame: whatever
    frame ``true`` is in (the twin uses Sigma_0 at the pedal tip).
    ``version`` counts bias changes (lets callers cache noise-free readings)."""

    def __init__(
        self,
        rng: np.random.Generator,
        bias: ArrayLike | None = None,
        noise_std: ArrayLike | None = None,
        resolution: ArrayLike | None = None,
        full_scale: ArrayLike | None = None,
    ) -> None:
        self.rng = rng
        self._bias = np.zeros(6) if bias is None else _vec6(bias, "bias")
        self.noise_std = np.zeros(6) if noise_std is None else _vec6(noise_std, "noise_std")
        self.resolution = np.zeros(6) if resolution is None else _vec6(resolution, "resolution")
        self.full_scale = np.full(6, np.inf) if full_scale is None else np.asarray(full_scale, dtype=float).reshape(6)
        self.saturated = False  #: the last reading was clipped at full scale
        self.version = 0
        if np.any(self.noise_std < 0) or np.any(self.resolution < 0):
            raise CommandError("F/T noise_std and resolution must be >= 0")
        self._noisy = bool(np.any(self.noise_std > 0))
        self._res_l = self.resolution.tolist()
        self._inv_l = [1.0 / r if r > 0 else 0.0 for r in self._res_l]
        self._fs_l = self.full_scale.tolist()
        self._bias_l = self._bias.tolist()
        self._channels = self._plan_channels()

    def _plan_channels(self) -> list[tuple[float, float, float, float]]:
        """Per channel ``(bias, resolution, 1 / resolution or 0, full scale)``, for :meth:`measure`."""
        return list(zip(self._bias_l, self._res_l, self._inv_l, self._fs_l))

    @property
    def bias(self) -> NDArray[np.float64]:
        """Constant offset added to every reading (6,) [N, Nm] (copy)."""
        return self._bias.copy()

    @bias.setter
    def bias(self, value: ArrayLike) -> None:
        self._bias = _vec6(value, "bias")
        self._bias_l = self._bias.tolist()
        self._channels = self._plan_channels()
        self.version += 1

    @property
    def noisy(self) -> bool:
        """True when readings carry random noise (a new sample per reading)."""
        return self._noisy

    def measure(self, true: ArrayLike) -> NDArray[np.float64]:
        """One reading for the true wrench ``true`` (6,) [N, Nm] (numpy half-to-even
        rounding to the resolution; plain-float arithmetic, it runs every period)."""
        vals = true if type(true) is tuple or type(true) is list else np.asarray(true, dtype=float).ravel().tolist()
        if len(vals) != 6:
            raise CommandError(f"F/T measure: expected a wrench of 6 numbers, got {len(vals)}")
        noise = (self.rng.standard_normal(6) * self.noise_std).tolist() if self._noisy else _ZEROS6
        out = []
        sat = False
        for x, e, (b, r, inv, fs) in zip(vals, noise, self._channels):
            y = x + b + e
            if r > 0.0:
                y = round(y * inv) * r
            if y > fs:
                y, sat = fs, True
            elif y < -fs:
                y, sat = -fs, True
            out.append(y)
        self.saturated = sat
        return np.array(out)

    @classmethod
    def from_spec(
        cls,
        spec: PlatformSpec,
        rng: np.random.Generator,
        *,
        noise: float | ArrayLike = 0.0,
        bias: ArrayLike | None = None,
    ) -> "ForceTorqueSensor":
        """Sensor with the spec's resolution and full scale.  ``noise`` is a
        force std [N] (torques get ``noise / 20`` Nm, the Mini40's
        force/torque range ratio) or a (6,) vector."""
        fs = spec.force_sensor
        if np.ndim(noise) == 0:
            n = float(noise)  # type: ignore[arg-type]
            std = np.array([n, n, n, n / 20.0, n / 20.0, n / 20.0])
        else:
            std = _vec6(noise, "noise")
        return cls(
            rng=rng,
            bias=np.zeros(6) if bias is None else _vec6(bias, "bias"),
            noise_std=std,
            resolution=np.asarray(fs.resolution, dtype=float),
            full_scale=np.asarray(fs.full_scale, dtype=float),
        )


_ZEROS6 = (0.0,) * 6


def _vec6(value: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        arr = np.full(6, float(arr))
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise CommandError(f"F/T {what}: expected 6 finite numbers (Fx Fy Fz [N] Tx Ty Tz [Nm]), got {value!r}")
    return arr


class JointSensors:
    """The joint sensing of one platform: an :class:`IncrementalEncoder` on
    every actuated joint, a :class:`Potentiometer` (centred on the joint
    range) on every passive one, and the firmware-style velocity estimate.

    ``q_power_up`` (5,) true joint positions at power-up, ``dt`` sample
    period [s], ``power_up_counts`` the encoder counters' values at power-up
    (0 like the LS7366R after reset; any integers to model a warm restart).

    :meth:`sample` is the per-period fast path (one pass in plain Python
    over the five joints, the same formulas as the sensor classes, which
    the tests check); :meth:`read` is the stateless reading."""

    def __init__(
        self,
        spec: PlatformSpec,
        q_power_up: ArrayLike,
        dt: float,
        power_up_counts: tuple[int, ...] = (0, 0, 0, 0, 0),
        velocity_alpha: float = 0.05,
    ) -> None:
        self.spec = spec
        s = spec.sensing
        q0 = np.asarray(q_power_up, dtype=float).reshape(N_JOINTS)
        self.encoders: list[IncrementalEncoder | None] = []
        self.pots: list[Potentiometer | None] = []
        for i in range(N_JOINTS):
            if spec.joints.actuated[i]:
                self.encoders.append(IncrementalEncoder(s.scale[i], s.sign[i], float(q0[i]), int(power_up_counts[i])))
                self.pots.append(None)
            else:
                self.encoders.append(None)
                self.pots.append(Potentiometer(s.scale[i], s.adc_bits, spec.center[i]))
        self.dt = float(dt)
        self.alpha = float(velocity_alpha)
        self._inv_dt = 1.0 / self.dt
        self.version = 0  #: +1 whenever :meth:`measured`, :meth:`velocity` or :meth:`homed` may change
        self._x: list[float] = self.read(q0).tolist()
        self._v: list[float] = [0.0] * N_JOINTS
        self._plan: list[tuple[float, ...]] = []
        self._replan()

    def _replan(self) -> None:
        """Per joint, the constants of its reading: encoders not referenced
        (``kind`` 0) and referenced (``kind`` 2), potentiometers (``kind`` 1,
        ``offset`` = top ADC code)."""
        plan = []
        for enc, pot in zip(self.encoders, self.pots):
            if enc is not None:
                step = enc.scale * enc.sign
                if enc._ref_counts is None:  # reading = counts * step
                    plan.append((0.0, enc.sign, enc.scale, enc.power_up_position, 0.0, enc.power_up_counts, step))
                else:  # reading = ref_position + (counts - ref_counts) * step (integers exact)
                    offset = enc.power_up_counts - enc._ref_counts
                    plan.append((2.0, enc.sign, enc.scale, enc.power_up_position, enc._ref_position, offset, step))
            else:
                assert pot is not None
                plan.append((1.0, 1.0, pot.scale, pot.low, 0.0, (1 << pot.bits) - 1, pot.scale))
        self._plan = plan
        self._homed = np.array([enc.referenced if enc is not None else True for enc in self.encoders], dtype=bool)

    def read(self, q: ArrayLike) -> NDArray[np.float64]:
        """Measured joint positions (5,) [m, rad] for true positions ``q`` (no state change)."""
        qs = np.asarray(q, dtype=float).tolist()
        out = []
        for i in range(N_JOINTS):
            enc = self.encoders[i]
            out.append(enc.read(qs[i]) if enc is not None else self.pots[i].read(qs[i]))  # type: ignore[union-attr]
        return np.array(out)

    def sample(self, q: list[float] | tuple[float, ...], n: int = 1) -> None:
        """Take the sample of this period from true positions ``q`` (plain
        floats), ``n`` periods after the previous one: updates
        :meth:`measured` and the velocity estimate
        ``v += alpha ((x - x_prev) / (n dt) - v)``."""
        floor = math.floor
        x_prev, v = self._x, self._v
        alpha = self.alpha
        inv = self._inv_dt / max(n, 1)
        x = []
        for i, ((kind, sign, scale, q0, ref, offset, step), qi) in enumerate(zip(self._plan, q)):
            if kind == 0.0:
                xi = (offset + floor(sign * (qi - q0) / scale + 1e-9)) * step
            elif kind == 2.0:
                xi = ref + (offset + floor(sign * (qi - q0) / scale + 1e-9)) * step
            else:
                code = floor((qi - q0) / scale + 0.5)  # round half up
                xi = q0 + (0 if code < 0 else offset if code > offset else code) * step
            v[i] += alpha * ((xi - x_prev[i]) * inv - v[i])
            x.append(xi)
        self._x = x
        self.version += 1

    def measured(self) -> NDArray[np.float64]:
        """Measured joint positions (5,) of the last :meth:`sample` [m, rad]."""
        return np.array(self._x)

    def velocity(self) -> NDArray[np.float64]:
        """Estimated joint velocities (5,) of the last :meth:`sample` [m/s, rad/s]."""
        return np.array(self._v)

    def homed(self) -> NDArray[np.bool_]:
        """Per joint: encoder referenced (actuated) or absolute (passive) (copy)."""
        return self._homed.copy()

    def reference(self, axis: int, q_true: float, position: float) -> None:
        """Reference the encoder of ``axis`` at true position ``q_true`` so it
        reads ``position`` [m or rad] there.  The measured position jumps; the
        velocity estimate continues from the new value without a spike."""
        enc = self.encoders[axis]
        if enc is None:
            raise CommandError(
                f"joint {axis} has an absolute potentiometer and needs no referencing; "
                f"reference one of the actuated joints {[i for i, e in enumerate(self.encoders) if e is not None]}"
            )
        enc.reference(q_true, position)
        self.version += 1
        self._replan()
        self._x[axis] = enc.read(q_true)
