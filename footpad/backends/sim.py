"""``sim://`` -- the simulated twin as a :class:`~footpad.platform.Platform`.

URL: ``sim://right`` or ``sim://left`` with optional query parameters

=============  =========  ======================================================
parameter      default    meaning
=============  =========  ======================================================
``gui``        0          1 opens a pybullet window (one per process)
``realtime``   0          1 paces :meth:`SimPlatform.step` to the wall clock;
                          0 is lockstep: as fast as possible, deterministic
``dt``         0.001      control period [s] advanced by one ``step()``
``substeps``   1          physics steps per control period
``seed``       0          seed of the F/T noise
``homed``      0          1 starts with every encoder referenced (q reads true)
``noise``      0          F/T force noise std [N] (torques: noise/20 Nm)
``bias``       0          F/T bias, one number or 6 comma-separated [N, Nm]
``q0``         centre     initial joints, 5 comma-separated numbers [m, rad]
``velocity``   filtered   ``filtered``: firmware-style low-passed finite
                          difference of the measured q; ``true``: the
                          physics' joint velocity
``model``      none       path of an ``identified.toml`` (``footpad
                          characterize``): the twin's plant takes its
                          friction and inertia corrections
                          (:mod:`footpad.sim.identified`); relative paths
                          from the working directory
=============  =========  ======================================================

Keyword options of :func:`open_sim` (through ``footpad.open(url, **options)``):
``q0`` (array), ``foot`` (:class:`~footpad.sim.foot.FootParams`),
``ft_bias`` (6,), ``power_up_counts`` (5 ints; the encoder counters' values at
power-up, default 0 like the LS7366R), ``model`` (an
:class:`~footpad.sim.identified.IdentifiedModel`, or a path; overrides the
URL's ``model``).

What the platform reports is *measured*: q from the encoders (actuated
joints: incremental, displacement since power-up until referenced by
:meth:`~footpad.platform.Platform.set_axis_origin`) and the potentiometers
(passive joints: absolute, ADC-quantised); wrench from the F/T model; effort
as the twin applies it after saturation.  The true physics is
``platform.twin`` (:class:`~footpad.sim.twin.Twin`); the operator's foot is
``platform.foot``.
"""

from __future__ import annotations

import functools
import os

import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError, SpecError, URLError
from footpad.platform import Platform
from footpad.registry import ParsedURL
from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec
from footpad.state import Capabilities, DeviceReading, Mode
from footpad.sim.foot import Foot, FootParams
from footpad.sim.sensors import JointSensors
from footpad.sim.identified import IdentifiedModel
from footpad.sim.twin import Twin

SIDES = ("right", "left")
_OPTIONS = ("q0", "foot", "ft_bias", "power_up_counts", "model")


class SimPlatform(Platform):
    """A :class:`~footpad.platform.Platform` on the pybullet :class:`~footpad.sim.twin.Twin`.

    ``step()`` advances one control period: in lockstep mode (default) as
    fast as the machine allows, in realtime mode paced to the wall clock.
    :meth:`clock` is the simulated time in both modes.

    The plant moves only inside :meth:`step`, so the supervisor's decision
    on a new sample waits for the first command on it or for the next
    ``step()`` (see :meth:`~footpad.platform.Platform._cycle`); step the
    platform, not ``platform.twin``, or the twin integrates an effort
    decided on the sample before."""

    _defers_ticks = True

    def __init__(
        self,
        spec: PlatformSpec,
        url: str = "",
        *,
        dt: float = 0.001,
        substeps: int = 1,
        gui: bool = False,
        realtime: bool = False,
        seed: int = 0,
        homed: bool = False,
        noise: float | ArrayLike = 0.0,
        ft_bias: ArrayLike | None = None,
        q0: ArrayLike | None = None,
        velocity: str = "filtered",
        foot: FootParams | None = None,
        power_up_counts: ArrayLike | None = None,
        safety: Any = None,
        model: IdentifiedModel | None = None,
    ) -> None:
        super().__init__(spec, url or f"sim://{spec.side}", period=dt, safety=safety)
        if velocity not in ("filtered", "true"):
            raise CommandError(f"velocity must be 'filtered' or 'true', got {velocity!r}")
        self.capabilities = Capabilities(
            host_homing=True, wrench_sensor=bool(spec.force_sensor.present), lockstep=not realtime
        )
        self.realtime = bool(realtime)
        self._true_velocity = velocity == "true"
        try:
            self._twin = Twin(
                spec, dt=dt, substeps=substeps, gui=gui, seed=seed, q0=q0, ft_noise=noise, ft_bias=ft_bias, foot=foot,
                model=model,
            )
        except BaseException:
            self._mode = Mode.CLOSED  # nothing to zero: no plant was created
            self._finalizer.detach()
            raise
        self._set_emergency_zero(functools.partial(self._twin.apply_effort, np.zeros(N_JOINTS)))
        counts = (0,) * N_JOINTS
        try:
            if power_up_counts is not None:
                try:
                    counts = tuple(int(c) for c in np.asarray(power_up_counts).reshape(N_JOINTS))
                except (TypeError, ValueError):
                    raise CommandError(
                        f"power_up_counts: expected 5 integers (d1, d2, theta, phi, psi), got {power_up_counts!r}"
                    ) from None
            self.sensors = JointSensors(spec, self.twin.q, dt, counts)
        except BaseException:
            self.twin.close()  # the plant exists but no platform will own it
            self._mode = Mode.CLOSED
            self._finalizer.detach()
            raise
        if homed:
            q = self.twin.q
            for i in range(N_JOINTS):
                if spec.joints.actuated[i]:
                    self.sensors.reference(i, q[i], q[i])
        self._read_steps = -1
        self._wall0: float | None = None
        self._sat_names = tuple(f"saturation:{n}" for n in JOINT_NAMES)
        self._limits: tuple[str, ...] = ()

    @property
    def twin(self) -> Twin:
        """The physics twin: true joint state, the plant's effort, the simulated F/T sensor."""
        return self._twin

    @property
    def foot(self) -> Foot:
        """The simulated operator foot on the pedal (``push``, ``track``, ``release``)."""
        return self.twin.foot

    # ------------------------------------------------------------------ hooks

    def _read_device(self) -> DeviceReading:
        twin = self.twin
        fresh = twin.steps != self._read_steps
        self._read_steps = twin.steps
        return DeviceReading(
            t=twin.t,
            q=self.sensors.measured(),
            dq=twin.dq if self._true_velocity else self.sensors.velocity(),
            wrench=twin.wrench(),
            effort=twin.effort,
            limit_switches=twin.limit_switches(),
            homed=self.sensors.homed(),
            limits_active=self._limits,
            device_state="realtime" if self.realtime else "lockstep",
            fresh=fresh,
        )

    def _write_effort(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        twin = self.twin
        applied = twin.apply_effort(tau)
        if twin.any_saturated:
            self._limits = tuple(name for name, sat in zip(self._sat_names, twin.saturated.tolist()) if sat)
        else:
            self._limits = ()
        return applied

    def _close_device(self) -> None:
        self.twin.close()

    def _set_axis_origin(self, axis: int, position: float) -> None:
        self.sensors.reference(axis, float(self.twin.q[axis]), position)

    # ------------------------------------------------------------ time / loop

    def clock(self) -> float:
        """Simulated time [s] (also in realtime mode, where it tracks the wall clock)."""
        return self.twin.t

    def step(self) -> None:
        """Advance one control period, then run the cycle (the supervisor
        decides on the new sample; the cycle hooks run).

        Lockstep: returns as soon as the physics is done.  Realtime: sleeps
        until the wall clock catches up with simulated time (restarting the
        pacing if more than 10 periods behind)."""
        with self._lock:
            self._check_open()
            self._decide_pending()  # the effort the physics integrates is decided on the newest sample
            twin = self.twin
            twin.step()
            self.sensors.sample(twin.joint_positions())
            self._cycle()
        if self.realtime:
            self._pace()

    def _pace(self) -> None:
        now = time.monotonic()
        t = self.twin.t
        if self._wall0 is None or (now - self._wall0) - t > 10 * self.period:
            self._wall0 = now - t
        delay = self._wall0 + t - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def _floats(parsed: ParsedURL, key: str, n: tuple[int, ...]) -> NDArray[np.float64] | None:
    raw = parsed.take(key)
    if raw is None:
        return None
    try:
        vals = np.array([float(v) for v in raw.split(",")])
    except ValueError:
        raise URLError(f"{parsed.raw}: parameter {key}={raw!r} must be comma-separated numbers") from None
    if len(vals) not in n or not np.all(np.isfinite(vals)):
        counts = " or ".join(str(c) for c in n)
        raise URLError(f"{parsed.raw}: parameter {key}={raw!r} must be {counts} finite comma-separated numbers")
    return vals


def open_sim(parsed: ParsedURL, *, spec: PlatformSpec | None = None, safety: Any = None,
             **options: Any) -> SimPlatform:
    """Factory of the ``sim`` scheme (see the module docstring for the URL)."""
    side = parsed.target.strip("/")
    if side not in SIDES:
        raise URLError(f"{parsed.raw}: unknown twin {side!r}; accepted: sim://right, sim://left")
    if spec is not None and spec.side != side:
        raise URLError(f"{parsed.raw}: the spec given is for the {spec.side} platform, the URL names {side}")
    gui = parsed.take_bool("gui", False)
    realtime = parsed.take_bool("realtime", False)
    dt = parsed.take_float("dt", 0.001, minimum=1e-5)
    if dt > 0.1:
        raise URLError(f"{parsed.raw}: parameter dt={dt!r} s is too long for a control period; use 1e-5 .. 0.1")
    substeps = parsed.take_int("substeps", 1, minimum=1)
    seed = parsed.take_int("seed", 0, minimum=0)
    homed = parsed.take_bool("homed", False)
    noise = parsed.take_float("noise", 0.0, minimum=0.0)
    bias = _floats(parsed, "bias", (1, 6))
    q0 = _floats(parsed, "q0", (5,))
    velocity = parsed.take("velocity", "filtered", choices=("filtered", "true"))
    model_path = parsed.take("model")
    parsed.finish()
    unknown = sorted(set(options) - set(_OPTIONS))
    if unknown:
        raise CommandError(f"open sim: unknown option(s) {', '.join(unknown)}; accepted: {', '.join(_OPTIONS)}")
    if "q0" in options and options["q0"] is not None:
        q0 = np.asarray(options["q0"], dtype=float)
    model = options.get("model")
    if model is None and model_path:
        model = model_path
    if isinstance(model, (str, os.PathLike)):
        try:
            model = IdentifiedModel.load(model)
        except SpecError as exc:
            raise URLError(f"{parsed.raw}: parameter model: {exc}") from None
    if model is not None and not isinstance(model, IdentifiedModel):
        raise CommandError(f"open sim: model must be an IdentifiedModel or a path, got {type(model).__name__}")
    ft_bias = options.get("ft_bias")
    if ft_bias is None and bias is not None:
        ft_bias = np.full(6, bias[0]) if bias.size == 1 else bias
    return SimPlatform(
        spec if spec is not None else PlatformSpec.paper(side),  # type: ignore[arg-type]
        parsed.raw,
        safety=safety,
        dt=dt,
        substeps=substeps,
        gui=gui,
        realtime=realtime,
        seed=seed,
        homed=homed,
        noise=noise,
        ft_bias=ft_bias,
        q0=q0,
        velocity=velocity or "filtered",
        foot=options.get("foot"),
        power_up_counts=options.get("power_up_counts"),
        model=model,
    )
