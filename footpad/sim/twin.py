"""The pybullet twin of one foot platform: the physical plant.

:class:`Twin` is the *true* physics (joint state, efforts, forces) with the
hardware's non-idealities that live in the plant: amplifier saturation, hard
stops, viscous joint friction, limit switches, the operator's foot and a
6-axis F/T sensor at the pedal.  It knows nothing of homing, lifecycles or
encoders' referencing: :class:`footpad.backends.sim.SimPlatform` wraps it as
a :class:`~footpad.platform.Platform`, and the device emulators (virtual
firmware, direct drivers) use it as their plant directly.

Units SI, joint order ``d1, d2, theta, phi, psi``, base frame Sigma_0 (z up).

Model, precisely:

* Bodies and geometry: the URDF of :func:`footpad.model.urdf.urdf_string`
  (``pybullet=True, compact=True``: the same joints, masses and tip link as
  Pinocchio's, constant DH transforms folded into the joint origins),
  inertias from the file, fixed base.  The pedal-tip link ``sigma_7`` is at
  :func:`footpad.model.kinematics.tip_position` (tested to 1e-6 m).
* Gravity ``spec.inertia.gravity`` on every moving link.
* Actuators: :meth:`Twin.apply_effort` saturates each actuated joint at
  ``spec.max_effort()`` (``I_max k_t`` x transmission); passive joints get 0.
  The effort is held until changed (zero-order hold), like the amplifier's
  set value.
* Friction: viscous ``-spec.joints.passive_friction[i] * dq_i`` on every
  joint, evaluated at the start of each physics step.  pybullet's own joint
  damping, link damping and default velocity motors are switched off.  With
  an identified model (``model=``, :mod:`footpad.sim.identified`) the joints
  it names get smooth Coulomb + viscous (+ Stribeck) friction instead,
  ``-(F_c + F_s exp(-(v/v_s)^2)) tanh(v/v_eps) - b v`` (explicit, like the
  viscous term), and its inertia scales change the plant's link masses
  (:func:`footpad.sim.identified.plant_spec`; ``spec`` stays the nominal one).
* Hard stops: pybullet's joint-limit constraints at ``spec.joints.lower /
  upper`` (solved as unilateral constraints each step; a joint pushed into a
  stop rests on it, it does not sink through).  Verified by the tests.
* Limit switches (:meth:`Twin.limit_switches`): the switch of joint ``i``
  (``spec.homing.has_switch``) is closed when
  ``direction_i * (q_i - switch_position_i) >= -SWITCH_TOLERANCE``, i.e. from
  its switch position all the way to the stop in the seek direction
  ``spec.homing.direction`` (the lever stays pressed; the paper's switches sit
  at the stops, within ``pretravel``).
* The foot (:attr:`Twin.foot`, :class:`footpad.sim.foot.Foot`) applies its
  force at the tip in the world frame every physics step, and its ankle's
  roll/yaw hold (:meth:`~footpad.sim.foot.Foot.ankle_torque`) as generalised
  forces on phi and psi -- a pure couple on the pedal
  (:meth:`Twin.ankle_couple`) that does not load the pitch drive.
* F/T sensor (:meth:`Twin.wrench`): the force and the ankle couple the foot
  applies to the pedal, as a wrench at the sensor origin in Sigma_0, plus
  bias and seeded Gaussian noise, quantised and clipped by
  :class:`footpad.sim.sensors.ForceTorqueSensor`.

Every :class:`Twin` owns its own pybullet physics client
(``pybullet.connect(DIRECT)``): two twins in one process share nothing.
pybullet's banners (build time on import, ``argv[0]=`` on connect) are kept
off the terminal by :mod:`footpad.sim.quiet`.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.debug import CHECK_CACHES, check_cache
from footpad.errors import CommandError, StateError
from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec
from footpad.model.urdf import TIP_LINK, urdf_string
from footpad.sim.foot import Foot, FootParams
from footpad.sim.identified import IdentifiedModel, plant_spec
from footpad.sim.quiet import connect, import_pybullet
from footpad.sim.sensors import ForceTorqueSensor

RESET_TOLERANCE = 1e-3
"""How far [m or rad] beyond a hard stop :meth:`Twin.reset` accepts a joint (a stop under load)."""

_ZERO_WRENCH = (0.0,) * 6

SWITCH_TOLERANCE = 1e-6
"""A limit switch closes this close [m or rad] to its nominal position (numerical slack of the stop)."""


class Twin:
    """pybullet simulation of one platform (the plant).

    ``spec``: the platform (default: the paper's right platform).
    ``dt``: control period [s]; :meth:`step` advances this much per call.
    ``substeps``: physics steps per control period (physics step ``dt / substeps``).
    ``gui``: open a pybullet window (one per process) instead of DIRECT.
    ``seed``: seeds :attr:`rng` (F/T noise; the backend draws encoder power-up offsets from it).
    ``q0``: initial joint positions (5,) [m, rad]; default the middle of every range.
    ``ft_noise``: F/T force noise std [N] (torques get 1/20 of it in Nm) or a (6,) vector.
    ``ft_bias``: constant F/T bias (6,) [N, Nm].
    ``foot``: parameters of the operator's foot model.
    ``model``: an :class:`~footpad.sim.identified.IdentifiedModel` (friction
    and inertia corrections of a measured platform); None: the spec's plant.

    Not thread-safe: drive one twin from one thread (its owner, e.g. the
    virtual firmware's loop or :class:`~footpad.backends.sim.SimPlatform`,
    which holds the platform lock around it).
    """

    def __init__(
        self,
        spec: PlatformSpec | None = None,
        *,
        dt: float = 0.001,
        substeps: int = 1,
        gui: bool = False,
        seed: int = 0,
        q0: ArrayLike | None = None,
        ft_noise: float | ArrayLike = 0.0,
        ft_bias: ArrayLike | None = None,
        foot: FootParams | None = None,
        model: "IdentifiedModel | None" = None,
    ) -> None:
        pybullet = import_pybullet()  # without its build-time banner on stderr

        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise CommandError(f"dt must be a positive number of seconds, got {dt!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise CommandError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.spec = spec if spec is not None else PlatformSpec.paper("right")
        self.dt = float(dt)
        self.substeps = substeps
        self.h = self.dt / substeps  #: physics step [s]
        self.rng = np.random.default_rng(seed)
        self.foot = Foot(foot)
        self.has_ft = bool(self.spec.force_sensor.present)
        self.ft = ForceTorqueSensor.from_spec(self.spec, self.rng, noise=ft_noise, bias=ft_bias)
        self._pb = pybullet
        self._cid = -1
        self._pre_step: list[Callable[["Twin"], None]] = []
        self._t = 0.0
        self._steps = 0
        self._version = 0

        s = self.spec
        self._max = np.asarray(s.max_effort(), dtype=float)
        self._act = np.asarray(s.joints.actuated, dtype=bool)
        self._max[~self._act] = 0.0
        self.model = model  #: the identified model the plant follows (None: the spec's)
        if model is not None:
            model.check_joints(s)
        self.plant_spec = plant_spec(s, model)  #: the spec the physics bodies are built from
        self._friction = np.asarray(s.joints.passive_friction, dtype=float)
        self._coulomb_l: list[tuple[float, float, float, float]] | None = None
        if model is not None and model.friction:
            coul, visc, fs, vs, eps = model.friction_lists(s)
            self._friction = np.asarray(visc, dtype=float)
            self._coulomb_l = list(zip(coul, fs, vs, eps))
        hm = s.homing
        self._sw_has = np.asarray(hm.has_switch, dtype=bool)
        self._sw_dir = np.asarray(hm.direction, dtype=float)
        self._sw_pos = np.asarray(hm.switch_position, dtype=float)
        self._ft_offset = np.asarray(s.force_sensor.offset, dtype=float)
        self._has_ft_offset = bool(np.any(self._ft_offset))
        self._ft_offset_l = tuple(self._ft_offset.tolist())

        self._max_l: list[float] = self._max.tolist()
        self._friction_l: list[float] = self._friction.tolist()
        self._sw_l = [
            (bool(a), float(d), float(p)) for a, d, p in zip(self._sw_has, self._sw_dir, self._sw_pos)
        ]
        self._applied_l: list[float] = [0.0] * N_JOINTS
        self._saturated_l: list[bool] = [False] * N_JOINTS
        self._ql: list[float] = [0.0] * N_JOINTS
        self._dq_l: list[float] = [0.0] * N_JOINTS
        self._foot_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._ankle_l: tuple[float, float] = (0.0, 0.0)
        self._foot_quat: Any = (0.0, 0.0, 0.0, 1.0)
        self._true_cache: tuple[int, NDArray[np.float64]] | None = None
        self._wrench_active = False
        self._wrench_version = 0
        self._wrench_cache: tuple[int, int, NDArray[np.float64]] | None = None
        self._switch_cache: tuple[list[float], NDArray[np.bool_]] | None = None

        pb = pybullet
        headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        if gui and sys.platform.startswith("linux") and headless:
            # pybullet would print "cannot connect to X server" and exit the whole process
            raise StateError("gui=1 needs a display but DISPLAY is not set; run without gui (gui=0) or set DISPLAY")
        self._cid = connect(pb.GUI if gui else pb.DIRECT)  # fd-level quiet (footpad.sim.quiet)
        if self._cid < 0:
            hint = " (only one GUI per process)" if gui else ""
            raise StateError("pybullet could not open a physics client" + hint)
        try:
            self._load(q0)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ setup

    def _load(self, q0: ArrayLike | None) -> None:
        pb, cid, s = self._pb, self._cid, self.spec
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix=f"footpad_{s.side}_")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(urdf_string(self.plant_spec, pybullet=True, compact=True))
            self.body = pb.loadURDF(path, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        finally:
            os.unlink(path)
        names: dict[str, int] = {}
        links: dict[str, int] = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=cid)):
            info = pb.getJointInfo(self.body, j, physicsClientId=cid)
            names[info[1].decode()] = j
            links[info[12].decode()] = j
            pb.changeDynamics(
                self.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=cid
            )
        self.joint_indices: list[int] = [names[n] for n in JOINT_NAMES]  #: pybullet joint index per q entry
        self.tip_link: int = links[TIP_LINK]  #: pybullet link index of the pedal tip Sigma_7
        pb.setGravity(*s.inertia.gravity, physicsClientId=cid)
        pb.setTimeStep(self.h, physicsClientId=cid)
        # Disable the default velocity motors (they would act as brakes).
        pb.setJointMotorControlArray(
            self.body, self.joint_indices, pb.VELOCITY_CONTROL, forces=[0.0] * N_JOINTS, physicsClientId=cid
        )
        self.reset(q0)

    # ------------------------------------------------------------- properties

    @property
    def pybullet(self) -> Any:
        """The pybullet module (call it with ``physicsClientId=twin.client``)."""
        return self._pb

    def add_pre_step(self, hook: Callable[["Twin"], None]) -> None:
        """Call ``hook(twin)`` before every physics step, after the foot's
        force was applied: the place for extra external forces
        (``twin.pybullet.applyExternalForce(twin.body, twin.tip_link, ...,
        physicsClientId=twin.client)``), which pybullet clears after each step."""
        self._pre_step.append(hook)

    def remove_pre_step(self, hook: Callable[["Twin"], None]) -> None:
        """Stop calling ``hook`` (no error if it was not added)."""
        if hook in self._pre_step:
            self._pre_step.remove(hook)

    @property
    def client(self) -> int:
        """The pybullet physics client id of this twin (for debugging / GUI extras)."""
        return self._cid

    @property
    def closed(self) -> bool:
        """True after :meth:`close` (the physics client is gone)."""
        return self._cid < 0

    @property
    def t(self) -> float:
        """Simulated time [s] since the twin was created (never goes back)."""
        return self._t

    @property
    def steps(self) -> int:
        """Number of control periods simulated so far."""
        return self._steps

    @property
    def version(self) -> int:
        """A counter that changes whenever what the twin reports may have
        changed (:meth:`step`, :meth:`apply_effort`, :meth:`reset`,
        :meth:`close`): equal values mean equal readings (lets callers cache)."""
        return self._version

    @property
    def q(self) -> NDArray[np.float64]:
        """True joint positions (5,) [m, m, rad, rad, rad] (copy)."""
        return np.array(self._ql)

    def joint_positions(self) -> list[float]:
        """True joint positions as a plain list (the cheap form for per-step sensor models)."""
        return list(self._ql)

    @property
    def dq(self) -> NDArray[np.float64]:
        """True joint velocities (5,) [m/s, rad/s] (copy)."""
        return np.array(self._dq_l)

    @property
    def effort(self) -> NDArray[np.float64]:
        """Effort the actuators apply now (5,) [N, Nm], after saturation (copy)."""
        return np.array(self._applied_l)

    @property
    def saturated(self) -> NDArray[np.bool_]:
        """Per joint: the last :meth:`apply_effort` was clipped at ``spec.max_effort()``."""
        return np.array(self._saturated_l, dtype=bool)

    @property
    def any_saturated(self) -> bool:
        """True when the last :meth:`apply_effort` clipped some joint (cheap check)."""
        return any(self._saturated_l)

    @property
    def max_effort(self) -> NDArray[np.float64]:
        """Saturation effort per joint (5,) [N, Nm]; 0 on passive joints."""
        return self._max.copy()

    # ---------------------------------------------------------------- command

    def apply_effort(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Set the actuator efforts (5,) [N for d1/d2, Nm for rotations].

        Each actuated entry is clipped to ``+-spec.max_effort()``; passive
        entries are ignored (no actuator: applied 0).  The effort is held
        until the next call.  Returns the applied effort.  Raises
        :class:`~footpad.errors.CommandError` (and changes nothing) for a
        wrong shape or a NaN/inf entry."""
        if self._cid < 0:
            raise StateError("this twin is closed")
        arr = np.asarray(tau, dtype=float)
        if arr.shape != (N_JOINTS,):
            raise CommandError(f"effort: expected shape (5,) in order d1, d2, theta, phi, psi, got {arr.shape}")
        values = arr.tolist()
        out = []
        sat = []
        isfinite = math.isfinite
        for v, m in zip(values, self._max_l):
            if not isfinite(v):
                raise CommandError(f"effort contains NaN or inf: {values}")
            if v > m:
                out.append(m)
                sat.append(m > 0.0)
            elif v < -m:
                out.append(-m)
                sat.append(m > 0.0)
            else:
                out.append(v if m > 0.0 else 0.0)
                sat.append(False)
        self._applied_l = out
        self._saturated_l = sat
        self._version += 1
        return np.array(out)

    # ------------------------------------------------------------------- time

    def step(self, n: int = 1) -> None:
        """Advance ``n`` control periods (``n * dt`` of simulated time)."""
        if self._cid < 0:
            raise StateError("this twin is closed")
        pb, cid, body, idx = self._pb, self._cid, self.body, self.joint_indices
        torque = pb.TORQUE_CONTROL
        tip = self.tip_link
        foot = self.foot
        friction = self._friction_l
        h = self.h
        set_motors = pb.setJointMotorControlArray
        sim = pb.stepSimulation
        get_states = pb.getJointStates
        applied = self._applied_l
        q = self._ql
        dq = self._dq_l
        pre_step = self._pre_step
        coulomb = self._coulomb_l
        tanh, exp = math.tanh, math.exp
        states: Any = None
        for _ in range(n * self.substeps):
            forces = [a - b * v for a, b, v in zip(applied, friction, dq)]
            if coulomb is not None:
                for i, (fc, fs, vs, eps) in enumerate(coulomb):
                    v = dq[i]
                    if fc or fs:
                        level = fc + fs * exp(-(v / vs) ** 2) if fs else fc
                        forces[i] -= level * tanh(v / eps)
            if foot.active:
                ls = pb.getLinkState(body, tip, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=cid)
                f = foot.contact_force(ls[4], ls[6])
                pb.applyExternalForce(body, tip, f, ls[4], pb.WORLD_FRAME, physicsClientId=cid)
                # the ankle's couple on the pedal: generalised forces on phi and psi only
                ankle = foot.ankle_torque(q[3], q[4], dq[3], dq[4])
                forces[3] += ankle[0]
                forces[4] += ankle[1]
                self._foot_force = f
                self._foot_quat = ls[5]
                self._ankle_l = ankle
                self._wrench_active = True
                self._wrench_version += 1
            elif self._wrench_active:
                self._foot_force = (0.0, 0.0, 0.0)
                self._ankle_l = (0.0, 0.0)
                self._wrench_active = False
                self._wrench_version += 1
            set_motors(body, idx, torque, forces=forces, physicsClientId=cid)
            if pre_step:
                for hook in pre_step:
                    hook(self)
            sim(physicsClientId=cid)
            foot.advance(self._t, h)
            self._t += h
            states = get_states(body, idx, physicsClientId=cid)
            q = [st[0] for st in states]
            dq = [st[1] for st in states]
        if states is not None:
            self._ql = q
            self._dq_l = dq
        self._steps += n
        self._version += 1

    def _true(self) -> NDArray[np.float64]:
        """The true wrench (6,) at the sensor origin, built when asked (cached per physics step)."""
        cache = self._true_cache
        if cache is not None and cache[0] == self._wrench_version:
            if CHECK_CACHES:
                check_cache("Twin._true", cache[1], self._true_now())
            return cache[1]
        w = self._true_now()
        self._true_cache = (self._wrench_version, w)
        return w

    def _true_now(self) -> NDArray[np.float64]:
        """The true wrench (6,) computed from the last physics step (no cache)."""
        return np.array(self._true_values())

    def _true_values(self) -> tuple[float, ...]:
        """The true wrench as 6 floats ``(Fx, Fy, Fz, Tx, Ty, Tz)`` [N, Nm] at
        the sensor origin, Sigma_0, from the last physics step: the foot's force
        ``f`` at the tip and the ankle's couple, plus ``r x f`` with ``r`` from the
        sensor origin to the tip (``-R o``, ``o`` the sensor offset in Sigma_7)."""
        if not self._wrench_active:
            return _ZERO_WRENCH
        tx, ty, tz = self.ankle_couple()
        fx, fy, fz = self._foot_force
        if not self._has_ft_offset:
            return (fx, fy, fz, tx, ty, tz)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._pb.getMatrixFromQuaternion(self._foot_quat)
        ox, oy, oz = self._ft_offset_l
        rx = -(r00 * ox + r01 * oy + r02 * oz)
        ry = -(r10 * ox + r11 * oy + r12 * oz)
        rz = -(r20 * ox + r21 * oy + r22 * oz)
        return (fx, fy, fz, tx + ry * fz - rz * fy, ty + rz * fx - rx * fz, tz + rx * fy - ry * fx)

    def ankle_couple(self) -> tuple[float, float, float]:
        """The couple T [Nm, Sigma_0] the foot's ankle applied to the pedal in
        the last physics step: the world torque whose generalised forces are
        ``(0, 0, 0, tau_phi, tau_psi)`` (:meth:`footpad.sim.foot.Foot.ankle_torque`),
        i.e. ``A^T T = (0, tau_phi, tau_psi)`` with ``A`` the rotation axes of
        theta, phi, psi in Sigma_0: ``(-1, 0, 0)``, ``(0, c_theta, -s_theta)``,
        ``(s_phi, c_phi s_theta, c_phi c_theta)`` (the chain of Table 1)."""
        t_phi, t_psi = self._ankle_l
        if t_phi == 0.0 and t_psi == 0.0:
            return (0.0, 0.0, 0.0)
        theta, phi = self._ql[2], self._ql[3]
        c, s = math.cos(theta), math.sin(theta)
        v = t_psi / math.cos(phi)  # |phi| < 90 deg inside every range the spec accepts
        return (0.0, c * t_phi + s * v, -s * t_phi + c * v)

    # ---------------------------------------------------------------- sensing

    def limit_switches(self) -> NDArray[np.bool_]:
        """Limit-switch states (5,) bool: closed when ``direction * (q - switch_position)
        >= -SWITCH_TOLERANCE`` on a joint with a switch (see the module docstring)."""
        cache = self._switch_cache
        if cache is None or cache[0] is not self._ql:
            cache = self._switch_cache = (self._ql, self._switches_now())
        elif CHECK_CACHES:
            check_cache("Twin.limit_switches", cache[1], self._switches_now())
        return cache[1].copy()

    def _switches_now(self) -> NDArray[np.bool_]:
        tol = -SWITCH_TOLERANCE
        return np.array([has and d * (q - p) >= tol for (has, d, p), q in zip(self._sw_l, self._ql)], dtype=bool)

    def true_wrench(self) -> NDArray[np.float64]:
        """The exact wrench the foot applies to the pedal (6,) [N, Nm] at the
        sensor origin in Sigma_0, during the last physics step (no sensor effects)."""
        return self._true().copy()

    def wrench(self) -> NDArray[np.float64]:
        """F/T sensor reading (6,) [N, Nm], Sigma_0: :meth:`true_wrench` plus
        bias and noise, quantised and clipped (:attr:`ft`).  One noise sample
        per control period (repeated calls in one period agree).  All NaN
        when the spec has no force sensor."""
        if not self.has_ft:
            return np.full(6, np.nan)
        cache = self._wrench_cache
        # a new noise sample each period; without noise, only when the true wrench changed
        key = self._steps if self.ft.noisy else -1
        version = self._wrench_version + (self.ft.version << 32)
        if cache is None or cache[0] != key or cache[1] != version:
            cache = (key, version, self.ft.measure(self._true_values()))
            self._wrench_cache = cache
        elif CHECK_CACHES and not self.ft.noisy:  # a noisy reading draws a new sample: nothing to compare
            check_cache("Twin.wrench", cache[2], self.ft.measure(self._true_now()))
        return cache[2].copy()

    def tip_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Pedal-tip frame Sigma_7 from pybullet: position (3,) [m] and
        rotation matrix (3, 3), Sigma_0."""
        self._check_open()
        ls = self._pb.getLinkState(self.body, self.tip_link, computeForwardKinematics=1, physicsClientId=self._cid)
        R = np.array(self._pb.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
        return np.array(ls[4]), R

    @property
    def tip(self) -> NDArray[np.float64]:
        """Pedal-tip position in Sigma_0 [m] (from pybullet's forward kinematics)."""
        return self.tip_pose()[0]

    # -------------------------------------------------------------- lifecycle

    def reset(self, q0: ArrayLike | None = None, dq0: ArrayLike | None = None) -> None:
        """Put the joints at ``q0`` (default the range middles) with velocity
        ``dq0`` (default 0); zero the effort and lift the foot.  Simulated
        time keeps running (it never goes back).  ``q0`` must lie within the
        hard stops (:data:`RESET_TOLERANCE`), else :class:`CommandError`."""
        self._check_open()
        q = np.asarray(self.spec.center if q0 is None else q0, dtype=float)
        dq = np.zeros(N_JOINTS) if dq0 is None else np.asarray(dq0, dtype=float)
        for name, v in (("q0", q), ("dq0", dq)):
            if v.shape != (N_JOINTS,) or not np.all(np.isfinite(v)):
                raise CommandError(f"{name}: expected 5 finite numbers in order d1, d2, theta, phi, psi, got {v!r}")
        lo, hi = np.asarray(self.spec.lower), np.asarray(self.spec.upper)
        outside = (q < lo - RESET_TOLERANCE) | (q > hi + RESET_TOLERANCE)
        if outside.any():
            bad = ", ".join(
                f"{JOINT_NAMES[i]}={q[i]:.4g} not in [{lo[i]:.4g}, {hi[i]:.4g}]" for i in np.flatnonzero(outside)
            )
            raise CommandError(f"q0 beyond the hard stops: {bad}")
        for k, j in enumerate(self.joint_indices):
            self._pb.resetJointState(self.body, j, float(q[k]), float(dq[k]), physicsClientId=self._cid)
        self._ql = q.tolist()
        self._dq_l = dq.tolist()
        self._applied_l = [0.0] * N_JOINTS
        self._saturated_l = [False] * N_JOINTS
        self.foot.release()
        self._foot_force = (0.0, 0.0, 0.0)
        self._ankle_l = (0.0, 0.0)
        self._wrench_active = False
        self._wrench_version += 1
        self._version += 1

    def close(self) -> None:
        """Zero the effort and disconnect the physics client.  Idempotent."""
        self._applied_l = [0.0] * N_JOINTS
        self._version = getattr(self, "_version", 0) + 1
        if self._cid >= 0:
            cid, self._cid = self._cid, -1
            try:
                self._pb.disconnect(physicsClientId=cid)
            except Exception:  # pragma: no cover - already gone
                pass

    def _check_open(self) -> None:
        if self._cid < 0:
            raise StateError("this twin is closed")

    def __enter__(self) -> "Twin":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - garbage collection
        try:
            self.close()
        except Exception:
            pass

    def __repr__(self) -> str:
        state = "closed" if self.closed else f"t={self._t:.3f}s"
        return f"<Twin {self.spec.side} dt={self.dt} {state}>"
