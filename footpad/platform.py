"""The :class:`Platform` every backend is: lifecycle, state, and the one write path.

Lifecycle::

    open ──> IDLE (state readable, no effort)
              │ home()            (HOMING: a procedure owns the effort)
              ▼
            IDLE + homed ── enable() ──> ENABLED (effort allowed)
              ▲                              │ disable() / fault
              └──── clear_faults() ── FAULTED <┘
    close() from anywhere ──> CLOSED (zero effort sent first)

**One write path.**  Every effort that reaches a device passes the safety
:class:`~footpad.safety.Supervisor` inside this class, whoever commands it:
the user's :meth:`Platform.command_effort` / :meth:`Platform.command_force`,
a cycle hook (it receives this same platform), a pair, teleoperation, a
procedure (through the :class:`~footpad.procedures.control.ProcedureControl`
it owns).  The supervisor decides once per new sample (:meth:`_cycle`, run
by the backend: every ``step()`` of the twin, every telemetry frame of a
firmware link) and once per command; :meth:`_write_effort` is called from
nowhere else except the zero-effort exit paths.

A backend subclasses :class:`Platform` and implements four hooks:
``_read_device()``, ``_write_effort(tau)``, ``_close_device()`` and, for
host-driven homing, ``_set_axis_origin(axis, position)``; it calls
:meth:`_cycle` whenever a new sample is there.  Backend-specific parts are
plain typed attributes of the backend class (``SimPlatform.twin``,
``Stm32Platform.session``); :attr:`Platform.foot` and :attr:`Platform.twin`
are typed accessors that say clearly when the platform has none.
"""

from __future__ import annotations

import abc
import math
import threading
import time
import weakref
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.errors import CommandError, FaultError, NotHomedError, StateError
from footpad.model import kinematics
from footpad.model.spec import JOINT_NAMES, N_JOINTS, PlatformSpec
from footpad.safety.config import SafetyConfig, resolve_config
from footpad.safety.supervisor import EFFORT_MODES, Decision, Supervisor
from footpad.state import Capabilities, DeviceReading, Fault, FaultCode, Mode, PlatformState

if TYPE_CHECKING:  # pragma: no cover
    from footpad.model.dynamics import Dynamics
    from footpad.procedures.centering import CenteringReport
    from footpad.procedures.homing import HomingReport
    from footpad.sim.foot import Foot
    from footpad.sim.twin import Twin

CycleHook = Callable[["Platform", PlatformState], None]

_PROCEDURE_MODES = (Mode.HOMING, Mode.CENTERING)
_F64 = np.dtype(np.float64)
_ZEROS = (0.0,) * N_JOINTS


class _EmergencyZero:
    """The finalizer's action: a backend-supplied callable; never raises."""

    __slots__ = ("action",)

    def __init__(self) -> None:
        self.action: Callable[[], None] | None = None

    def __call__(self) -> None:
        if self.action is not None:
            try:
                self.action()
            except Exception:  # pragma: no cover - best effort at collection time
                pass


def validate_vector(value: ArrayLike, n: int, what: str) -> NDArray[np.float64]:
    """``value`` as a finite float vector of length ``n`` (a new array) or a CommandError."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CommandError(f"{what}: expected {n} numbers, got {value!r}") from exc
    if arr.shape != (n,):
        raise CommandError(f"{what}: expected shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise CommandError(f"{what}: contains NaN or inf: {arr.tolist()}")
    return arr


class Platform(abc.ABC):
    """A foot platform: read its state, command effort, home, enable, close.

    Units SI, joint order ``d1, d2, theta, phi, psi``.  Use as a context
    manager; ``close()`` is idempotent and always leaves zero effort.
    ``safety`` (a :class:`~footpad.safety.SafetyConfig`, a dict of its
    fields, a TOML path, or None for the spec's defaults) is fixed for the
    platform's life."""

    #: what this backend supports (override in subclasses)
    capabilities: Capabilities = Capabilities()
    #: True for a backend whose plant moves only inside its own ``step()``
    #: (the lockstep twin) and whose readings report no device fault: the
    #: reading and the decision of a new sample may wait for the first
    #: read or command on it or, if none comes, for :meth:`_decide_pending`,
    #: which the backend calls before its plant moves again
    _defers_ticks: bool = False

    def __init__(self, spec: PlatformSpec, url: str = "", *, period: float = 0.001,
                 safety: SafetyConfig | dict[str, Any] | str | None = None) -> None:
        if not period > 0:
            raise CommandError(f"period must be positive, got {period!r} s")
        self.spec = spec
        self.url = url
        self.period = float(period)  #: nominal control period [s] used by step()
        self._supervisor = Supervisor(spec, resolve_config(safety))
        self._lock = threading.RLock()
        self._mode = Mode.IDLE
        self._conditions: tuple[Fault, ...] = ()  # non-latched faults the device reports now
        self._seq = 0
        self._last: PlatformState | None = None
        self._newest: DeviceReading | None = None  # the newest device sample the supervisor saw
        self._newest_lists: tuple[list[float], list[float], list[bool]] = ([], [], [])
        self._request: list[float] = list(_ZEROS)  # the held request (user, hook or procedure)
        self._applied = np.zeros(N_JOINTS)  # what the device applies (its _write_effort answer)
        self._written: list[float] = list(_ZEROS)  # the last effort written, as floats
        self._decision: Decision | None = None
        self._undecided = False  # a sample was ingested and its decision waits (see _defers_ticks)
        self._sample_waiting = False  # a deferred cycle's sample is not read yet (see _cycle)
        self._procedure: object | None = None  # the running procedure's token
        self._actuated_idx = tuple(i for i in range(N_JOINTS) if spec.joints.actuated[i])
        self._passive_idx = tuple(i for i in range(N_JOINTS) if not spec.joints.actuated[i])
        self._passive = ~np.asarray(spec.joints.actuated, dtype=bool)
        self._hooks: list[CycleHook] = []
        self._dynamics: Dynamics | None = None
        self._next_tick: float | None = None
        # Zero effort even if the user forgets close(): at garbage collection and at
        # interpreter exit the finalizer runs the backend's emergency action, a
        # callable that holds the link but not the platform (see _set_emergency_zero).
        self._emergency = _EmergencyZero()
        self._finalizer = weakref.finalize(self, self._emergency)

    # ------------------------------------------------------------------ hooks

    @abc.abstractmethod
    def _read_device(self) -> DeviceReading:
        """Latest raw sample from the device (SI units, q order)."""

    @abc.abstractmethod
    def _write_effort(self, tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """Send joint efforts; return the effort the device will apply
        (after the device's own saturation).  Passive entries are 0.  Only
        the write path of this class calls it."""

    @abc.abstractmethod
    def _close_device(self) -> None:
        """Release the link.  Called once, after zero effort was written."""

    def _set_axis_origin(self, axis: int, position: float) -> None:
        """Reference the encoder of ``axis`` so it reads ``position`` now."""
        raise StateError(f"{type(self).__name__} does not support host-driven homing")

    # ------------------------------------------------------- typed accessors

    @property
    def twin(self) -> "Twin":
        """The physics twin (``sim://`` platforms only; :class:`StateError` elsewhere)."""
        raise StateError(f"{self.url or type(self).__name__} is not the simulated twin: it has no .twin")

    @property
    def foot(self) -> "Foot":
        """The simulated operator foot (``sim://`` platforms only; :class:`StateError` elsewhere)."""
        raise StateError(f"{self.url or type(self).__name__} is not the simulated twin: it has no simulated foot")

    # ------------------------------------------------------------- lifecycle

    @property
    def mode(self) -> Mode:
        """The lifecycle mode (see the module docstring)."""
        return self._mode

    @property
    def closed(self) -> bool:
        """True after :meth:`close` (mode ``CLOSED``)."""
        return self._mode is Mode.CLOSED

    @property
    def faults(self) -> tuple[Fault, ...]:
        """Active faults: the latched ones (oldest first) until
        :meth:`clear_faults`, then the conditions the device reports now."""
        return self._supervisor.faults + self._conditions

    @property
    def safety_config(self) -> SafetyConfig:
        """The supervisor's configuration (fixed when the platform was opened)."""
        return self._supervisor.config

    @property
    def decision(self) -> Decision | None:
        """The supervisor's most recent decision (applied effort, limits, faults)."""
        return self._decision

    def free_range(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lower, upper)`` joint range [m, rad] inside the supervisor's
        virtual walls: where a target can be held without a wall pushing it away."""
        lo, hi = self._supervisor.free_range()
        return np.array(lo), np.array(hi)

    def safety_status(self) -> dict[str, Any]:
        """A snapshot for dashboards: latched faults, thermal budget used per
        joint (0..1), the current thermal effort bound, active limits, applied effort."""
        with self._lock:
            d = self._decision
            return {
                "faults": self._supervisor.faults,
                "thermal": self._supervisor.thermal,
                "effort_bound": self._supervisor.effort_bound(),
                "limits": d.limits if d is not None else (),
                "applied": np.array(self._written),
            }

    def clock(self) -> float:
        """The platform clock [s] (wall-clock monotonic; simulated time for a lockstep twin)."""
        return time.monotonic()

    def enable(self) -> None:
        """Allow effort (every actuated joint homed, no latched fault); the
        supervisor ramps effort in over ``safety_config.ramp_time``."""
        with self._lock:
            self._check_open()
            if self._procedure is not None:
                raise StateError(f"a {self._mode.value} procedure owns the platform; enable() after it ends")
            state = self.read()  # first: a fault this very sample reports (a held e-stop) must count
            latched = self._supervisor.faults
            if latched:
                raise FaultError("cannot enable with latched faults: " + "; ".join(map(str, latched)))
            missing = [JOINT_NAMES[i] for i in self._actuated_idx if not state.homed[i]]
            if missing:
                raise NotHomedError(f"home the platform first: joints {', '.join(missing)} are not homed")
            self._mode = Mode.ENABLED

    def disable(self) -> None:
        """Stop effort (zero is written) and return to IDLE."""
        with self._lock:
            if self.closed:
                return
            self._request = list(_ZEROS)
            if self._mode is not Mode.FAULTED:
                self._mode = Mode.IDLE
            self._procedure = None
            self._decide(None, force_write=True)

    def clear_faults(self) -> None:
        """Clear latched faults; back to IDLE (``enable()`` again: effort ramps back in)."""
        with self._lock:
            self._check_open()
            self._request = list(_ZEROS)
            self._supervisor.clear_faults(self.clock())
            if self._mode is Mode.FAULTED:
                self._mode = Mode.IDLE
            self._decide(None)

    def estop(self, reason: str = "software e-stop") -> None:
        """Latch an e-stop: exactly zero effort until ``clear_faults()``."""
        self.raise_fault(FaultCode.ESTOP, reason)

    def raise_fault(self, code: FaultCode, cause: str, axis: int | None = None, latched: bool = True) -> None:
        """Record a fault.  A latched one forces zero effort and FAULTED until
        :meth:`clear_faults`; a non-latched one shows until the next read."""
        with self._lock:
            if self.closed:
                return
            if not latched:
                f = Fault(code=code, cause=cause, t=self.clock(), axis=axis, latched=False)
                self._conditions = self._conditions + (f,)
                return
            self._supervisor.latch(code, cause, self.clock(), axis)
            self._enter_fault()
            self._decide(None)

    def close(self) -> None:
        """Zero the effort, release the link.  Idempotent; never raises for a
        link that is already gone."""
        with self._lock:
            if self.closed:
                return
            try:
                self._request = list(_ZEROS)
                self._write_zero()
            finally:
                self._mode = Mode.CLOSED
                self._procedure = None
                try:
                    self._close_device()
                finally:
                    self._finalizer.detach()

    def __enter__(self) -> "Platform":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _set_emergency_zero(self, action: Callable[[], None]) -> None:
        """Register what zeroes the device if this platform is garbage
        collected (or the interpreter exits) without ``close()``.  ``action``
        must not reference the platform itself (or it would never be collected)."""
        self._emergency.action = action

    def _check_open(self) -> None:
        if self.closed:
            raise StateError(f"platform {self.url or type(self).__name__} is closed")

    def _enter_fault(self) -> None:
        """A latch is set: FAULTED, the procedure (if any) loses the platform,
        the request is dropped and zero is written at once (a brake, if the
        fault calls for one, follows with the next decision)."""
        if self._mode is Mode.CLOSED:
            return
        self._mode = Mode.FAULTED
        self._procedure = None
        self._request = list(_ZEROS)
        self._write_zero()

    # ------------------------------------------------------------- procedures

    def home(self, **options: Any) -> "HomingReport":
        """Home the platform (see :func:`footpad.procedures.homing.home`)."""
        from footpad.procedures import homing

        return homing.home(self, **options)

    def center(self, target: ArrayLike | None = None, **options: Any) -> "CenteringReport":
        """Move to ``target`` (default the workspace centre), see :func:`footpad.procedures.centering.center`."""
        from footpad.procedures import centering

        return centering.center(self, target, **options)

    def set_axis_origin(self, axis: int, position: float) -> None:
        """Reference joint ``axis`` by hand: its encoder reads ``position``
        [m or rad] from now on and the joint is marked homed.  Host-homing
        backends only; refused while effort may flow (ENABLED, or a
        procedure running): the virtual walls would move under the foot."""
        if not 0 <= axis < N_JOINTS:
            raise CommandError(f"axis must be 0..4, got {axis}")
        with self._lock:
            self._check_open()
            if self._mode in EFFORT_MODES:
                raise StateError(f"set_axis_origin refused in mode {self._mode.value}: disable() first "
                                 "(re-referencing moves the walls)")
            self._set_axis_origin(axis, float(position))

    def request_device_state(self, state: str) -> None:
        """Ask a self-homing device for ``"homing"``, ``"centering"`` or ``"normal"``."""
        raise StateError(f"{type(self).__name__} has no device-side state machine")

    def _begin_procedure(self, mode: Mode) -> object:
        """Enter HOMING or CENTERING for a procedure; returns the token its
        :class:`~footpad.procedures.control.ProcedureControl` commands with.
        The user's request is zeroed: the procedure starts from zero."""
        if mode not in _PROCEDURE_MODES:
            raise StateError(f"a procedure runs in HOMING or CENTERING, not {mode}")
        with self._lock:
            self._check_open()
            latched = self._supervisor.faults
            if latched:
                raise FaultError(f"clear faults before {mode.value}: " + "; ".join(map(str, latched)))
            if self._procedure is not None:
                raise StateError(f"a {self._mode.value} procedure is already running")
            if mode is Mode.CENTERING:
                state = self.read()
                if not all(state.homed[i] for i in self._actuated_idx):
                    raise NotHomedError("centering needs a homed platform: home() first")
            token = object()
            self._request = list(_ZEROS)
            self._procedure = token
            self._mode = mode
            self._decide(None, force_write=True)
            return token

    def _end_procedure(self, token: object, enable: bool = False) -> None:
        """Leave the procedure of ``token``: zero effort, then IDLE; or, with
        ``enable``, a bumpless hand-over to ENABLED: the procedure's last
        request stays held (no zero, no new ramp) until the user's first
        command, which must come within the watchdog period."""
        with self._lock:
            if self._procedure is not token:
                return  # a fault or close() already ended it
            self._procedure = None
            if self.closed or self._mode is Mode.FAULTED:
                return
            if enable:
                self._ensure_sample()
                missing = [JOINT_NAMES[i] for i in self._actuated_idx if not self._newest_lists[2][i]]
                if not missing and not self._supervisor.faults:
                    self._mode = Mode.ENABLED
                    self._decide(None)
                    return
            self._request = list(_ZEROS)
            self._mode = Mode.IDLE
            self._decide(None, force_write=True)
            if enable:
                self.enable()  # raises NotHomedError naming the joints

    def _procedure_command(self, token: object, tau: ArrayLike) -> NDArray[np.float64]:
        """A procedure's effort request: the same supervisor as every other source."""
        vals = self._validate_effort(tau)
        with self._lock:
            self._check_open()
            if self._procedure is not token:
                if self._supervisor.faults:
                    raise FaultError("platform faulted: " + "; ".join(map(str, self._supervisor.faults)))
                raise StateError("this procedure no longer owns the platform")
            return self._submit(vals)

    def _procedure_set_origin(self, token: object, axis: int, position: float) -> None:
        """Reference an encoder during the homing procedure of ``token``."""
        if not 0 <= axis < N_JOINTS:
            raise CommandError(f"axis must be 0..4, got {axis}")
        with self._lock:
            self._check_open()
            if self._procedure is not token or self._mode is not Mode.HOMING:
                raise StateError("set_axis_origin: only the running homing procedure references encoders")
            self._set_axis_origin(axis, float(position))

    # ------------------------------------------------------------------ read

    def read(self) -> PlatformState:
        """The latest state (see :class:`PlatformState`): what the device
        measured, with the supervisor's view (``effort_requested``, the
        limits that shaped the effort, latched faults).  A sample no cycle
        has decided on yet is decided on here."""
        with self._lock:
            self._check_open()
            return self._read_locked()

    def _read_locked(self) -> PlatformState:
        dev = self._read_device()
        if dev.fresh or self._newest is None:
            self._take_sample(dev)
        else:
            self._take_faults(dev)  # a repeated sample can still carry a fault (a link that just failed)
            if self._undecided:
                self._check_pending()
        return self._make_state(dev)

    def _check_pending(self) -> None:
        """The latching checks on a sample whose decision waits: its faults
        show in the state read now; a fault decides (zero, or the brake) at once."""
        q, dq, homed = self._newest_lists
        if self._supervisor.check(self.clock(), self._mode, self._seq, q, dq, homed):
            self._decide(None)

    def _ingest(self, dev: DeviceReading) -> None:
        """Take a new device sample: the sample counter, its faults."""
        self._sample_waiting = False
        self._seq += 1
        self._newest = dev
        # the supervisor's inputs as plain lists, converted once per sample
        homed = dev.homed
        self._newest_lists = (dev.q.tolist(), dev.dq.tolist(),
                              homed.tolist() if type(homed) is np.ndarray else [bool(h) for h in homed])
        self._take_faults(dev)

    def _take_faults(self, dev: DeviceReading) -> None:
        """The faults a reading reports: latched ones latch (zero effort at
        once), the others are the current conditions."""
        conditions = []
        for f in dev.faults:
            if f.latched:
                if not any(g.code == f.code and g.axis == f.axis for g in self._supervisor.faults):
                    self._supervisor.latch(f.code, f.cause, f.t, f.axis)
                    self._enter_fault()
            else:
                conditions.append(f)
        self._conditions = tuple(conditions)

    def _make_state(self, dev: DeviceReading) -> PlatformState:
        q = dev.q
        if type(q) is np.ndarray and q.shape == (N_JOINTS,) and q.dtype == _F64:
            tip = np.array(kinematics.tip_position_scalar(q.tolist(), self.spec.geometry))
        else:
            tip = kinematics.tip_position(q, self.spec)
        d = self._decision
        limits = dev.limits_active
        if d is not None and d.limits:
            limits = tuple(limits) + tuple(x for x in d.limits if x not in limits)
        state = PlatformState(
            t=dev.t, seq=self._seq, q=q, dq=dev.dq, tip=tip, wrench=dev.wrench, effort=dev.effort,
            effort_requested=np.array(self._request), limit_switches=dev.limit_switches, homed=dev.homed,
            mode=self._mode, faults=self.faults, limits_active=tuple(limits), device_state=dev.device_state,
        )
        self._last = state
        return state

    @property
    def last_state(self) -> PlatformState | None:
        """The state returned by the most recent :meth:`read` (None before the first)."""
        return self._last

    # --------------------------------------------------------------- command

    def command_effort(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Request joint efforts ``(5,)``: N for d1/d2, Nm for the rotations.

        The supervisor decides what is applied (returned, after the
        device's own saturation).  Raises :class:`CommandError` (nothing
        applied) for NaN/inf, a wrong shape or effort on a passive joint,
        :class:`StateError` when not enabled or while a procedure owns the
        platform, :class:`FaultError` while faulted.  An all-zero command
        is accepted in every open mode."""
        vals = self._validate_effort(tau)
        with self._lock:
            self._check_open()
            mode = self._mode
            nonzero = any(vals)  # floats: 0.0 and -0.0 are false (NaN was refused above)
            if mode is not Mode.ENABLED:
                if not nonzero:
                    if self._procedure is None:  # a zero outside ENABLED: hold zero
                        self._request = list(_ZEROS)
                        self._decide(None)
                    return self._applied.copy()
                if mode is Mode.FAULTED:
                    raise FaultError("platform faulted: " + "; ".join(map(str, self._supervisor.faults)))
                if mode in _PROCEDURE_MODES:
                    raise StateError(f"a {mode.value} procedure owns the platform: wait for it to end")
                raise StateError(f"effort refused in mode {mode.value}: call enable() (after home())")
            return self._submit(vals)

    def command_force(
        self,
        force: ArrayLike,
        torque: ArrayLike | None = None,
        *,
        gravity: bool = True,
        q: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Command a Cartesian force ``(3,)`` [N] at the pedal tip, base frame.

        Joint effort ``tau = J_p(q)^T F + [0, 0, torque] + g(q)`` where
        ``torque`` ``(3,)`` [Nm] adds to theta, phi, psi (passive entries must
        be 0) and ``g(q)`` is gravity compensation (``gravity=False`` to drop
        it).  Components on passive joints are dropped.  ``q`` defaults to the
        newest sample.  Returns the applied joint effort."""
        tau = self.force_to_effort(force, torque, gravity=gravity, q=q)
        return self.command_effort(tau)

    def force_to_effort(
        self,
        force: ArrayLike,
        torque: ArrayLike | None = None,
        *,
        gravity: bool = True,
        q: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """The joint effort :meth:`command_force` would request (nothing sent)."""
        F = validate_vector(force, 3, "force")
        if q is None:
            with self._lock:
                self._check_open()
                self._ensure_sample()
                qv = np.array(self._newest_lists[0])  # the supervisor's copy: a state's q the user changed is not it
        else:
            qv = validate_vector(q, N_JOINTS, "q")
        tau = kinematics.jacobian(qv, self.spec).T @ F
        if torque is not None:
            T = validate_vector(torque, 3, "torque")
            if np.any(T[self._passive[2:]] != 0.0):
                raise CommandError("torque on a passive rotation refused; they have no actuator")
            tau[2:] += T
        if gravity:
            tau += self.dynamics.gravity(qv)
        tau[self._passive] = 0.0
        return tau  # type: ignore[no-any-return]

    @property
    def dynamics(self) -> "Dynamics":
        """The rigid-body model of this platform (built on first use)."""
        if self._dynamics is None:
            from footpad.model.dynamics import Dynamics

            self._dynamics = Dynamics(self.spec)
        return self._dynamics

    def _validate_effort(self, tau: ArrayLike) -> list[float]:
        """``tau`` as 5 finite floats with zero passive entries, else :class:`CommandError`."""
        if type(tau) is np.ndarray and tau.dtype == _F64 and tau.shape == (N_JOINTS,):
            vals = tau.tolist()
        else:
            vals = validate_vector(tau, N_JOINTS, "effort").tolist()
        if not all(map(math.isfinite, vals)):
            raise CommandError(f"effort: contains NaN or inf: {vals}")
        for i in self._passive_idx:
            if vals[i] != 0.0:
                bad = [JOINT_NAMES[j] for j in self._passive_idx if vals[j] != 0.0]
                raise CommandError(f"effort on passive joint(s) {', '.join(bad)} refused; they have no actuator")
        return vals

    # -------------------------------------------------------- the write path

    def _submit(self, vals: list[float]) -> NDArray[np.float64]:
        """A new request (validated): decide, write, return what is applied."""
        self._request = vals
        self._decide(vals, force_write=True)
        return self._applied.copy()

    def _decide(self, req: list[float] | None, force_write: bool = False) -> None:
        """Run the supervisor on the newest sample (``req`` None: hold the
        request) and write its effort: always for a new request or a brake,
        otherwise when the effort changed."""
        if self.closed:
            return
        self._undecided = False
        if self._sample_waiting or self._newest is None:
            self._ingest(self._read_device())
        q, dq, homed = self._newest_lists
        d = self._supervisor.decide(self.clock(), self._mode, self._seq, q, dq, homed, (), req)
        self._decision = d
        if d.new_faults or (d.faults and self._mode is not Mode.FAULTED):
            self._enter_fault()
        out = d.effort.tolist()
        if force_write or d.braking or out != self._written:
            self._write(d.effort, out)

    def _write(self, tau: NDArray[np.float64], as_list: list[float]) -> None:
        self._written = as_list
        self._applied = np.asarray(self._write_effort(tau), dtype=float)

    def _write_zero(self) -> None:
        """Write zero effort on an exit path (never raises for a dead link)."""
        self._written = list(_ZEROS)
        try:
            self._applied = np.asarray(self._write_effort(np.zeros(N_JOINTS)), dtype=float)
        except Exception:  # a dead link cannot apply effort either
            self._applied = np.zeros(N_JOINTS)

    # ------------------------------------------------------------ time / loop

    def add_cycle_hook(self, hook: CycleHook) -> None:
        """Run ``hook(platform, state)`` once per control cycle (the backend's
        cadence: every :meth:`step` of the twin, every telemetry frame of a
        firmware link), after the supervisor decided on the new sample.  The
        hook gets this platform (every effort it commands is supervised) and
        the annotated state."""
        self._hooks.append(hook)

    def remove_cycle_hook(self, hook: CycleHook) -> None:
        """Stop running ``hook`` (no error if it was not added)."""
        if hook in self._hooks:
            self._hooks.remove(hook)

    def _cycle(self) -> None:
        """A new sample is there (the backend calls this): the supervisor
        decides on it (watchdog, stale telemetry, walls, thermal, velocity)
        even when the user's loop has stopped, then the cycle hooks run.

        On a backend that :attr:`_defers_ticks` (its plant moves only in its
        own ``step()``) and has no hooks, the decision waits: the first
        command on the sample makes it, or else :meth:`_decide_pending`
        before the plant moves again -- one decision per cycle instead of
        two, and the plant integrates exactly the effort it would otherwise.
        The sample itself waits too: it is read from the device once, by
        whichever needs it first (a :meth:`read`, a command, the decision
        before the next step), not twice.  A :meth:`read` in between runs the
        sample's latching checks, so the state it returns shows the sample's faults."""
        with self._lock:
            if self.closed:
                return
            if self._defers_ticks and not self._hooks:
                self._sample_waiting = True
                return
            dev = self._read_device()
            self._ingest(dev)
            self._decide(None)
            if not self._hooks:
                return
            state = self._make_state(dev)
            for hook in tuple(self._hooks):
                hook(self, state)

    def _decide_pending(self) -> None:
        """Make the decision a deferred sample still waits for (a backend
        that :attr:`_defers_ticks` calls this, under the lock, before its
        plant moves)."""
        if self._undecided or self._sample_waiting:
            self._decide(None)

    def _ensure_sample(self) -> None:
        """The newest sample ingested, under the lock, before anything reads
        :attr:`_newest` (as :meth:`read` takes it, see :meth:`_take_sample`)."""
        if self._sample_waiting or self._newest is None:
            self._take_sample(self._read_device())

    def _take_sample(self, dev: DeviceReading) -> None:
        """Ingest a new reading: a deferred cycle's waiting sample keeps its
        decision waiting (its latching checks run now, see :meth:`_cycle`);
        any other new sample is decided on at once."""
        waiting = self._sample_waiting
        self._ingest(dev)
        if waiting:
            self._undecided = True
            self._check_pending()
        else:
            self._decide(None)

    def step(self) -> None:
        """Wait for the next control period (wall clock).  Lockstep backends
        (the twin) override this to advance simulated time instead, so the same
        loop ``read / command / step`` runs on every backend."""
        now = time.monotonic()
        if self._next_tick is None or now - self._next_tick > 10 * self.period:
            self._next_tick = now
        self._next_tick += self.period
        delay = self._next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.url or self.spec.side} mode={self._mode.value}>"
