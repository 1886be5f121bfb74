"""One write path: every effort that reaches the plant passed the supervisor,
whoever commanded it (user, cycle hook, procedure, pair).

The oracle watches the plant's input (``_write_effort``, the only door to
the device) and checks each write against limits computed here from the
spec and the safety config, with the measured sample the write was decided
on: peak ratings, walls that never push outward, zero before homing, exactly
zero after an e-stop.  Then four planted bugs, one per command source, each
sending the request straight to the plant, must each be caught by the same
property.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import footpad
from footpad.errors import FootpadError
from footpad.model.spec import N_JOINTS
from footpad.pair import PlatformPair
from footpad.platform import Platform
from footpad.procedures.control import procedure
from footpad.safety import SafetyConfig
from footpad.state import FaultCode, Mode

pytestmark = pytest.mark.timeout(300)

#: short ramp and a lenient watchdog so random sequences reach full effort and the walls
CONFIG = SafetyConfig(ramp_time=0.02, watchdog_period=0.5)


class PlantWatch:
    """Records every effort written to a platform's device, with the sample
    and mode it was decided on, and checks it (limits computed here)."""

    def __init__(self, p: Platform) -> None:
        self.p = p
        self.request = [0.0] * N_JOINTS  # the newest request of any source, as the test sent it
        self.violations: list[str] = []
        self.writes = 0
        spec, cfg = p.spec, CONFIG
        self.peak = np.asarray(spec.ratings.peak, dtype=float)
        self.cont = np.asarray(spec.ratings.nominal, dtype=float)
        self.actuated = np.asarray(spec.joints.actuated, dtype=bool)
        self.margin = np.asarray(cfg.wall_margin, dtype=float)
        self.hi = np.asarray(spec.joints.upper, dtype=float) - self.margin
        self.lo = np.asarray(spec.joints.lower, dtype=float) + self.margin
        inner = p._write_effort

        def watched(tau: np.ndarray) -> np.ndarray:
            self.check(np.array(tau, dtype=float))
            return inner(tau)

        p._write_effort = watched  # type: ignore[method-assign]

    def check(self, tau: np.ndarray) -> None:
        p = self.p
        self.writes += 1
        s = p._newest
        if s is None or p.closed:
            return
        q, dq, homed, mode = s.q, s.dq, np.asarray(s.homed, dtype=bool), p._mode
        faults = {f.code for f in p.faults if f.latched}
        tol = 1e-9
        d = p._decision
        where = (f"write {self.writes} in {mode.value} q={np.round(q, 4).tolist()} tau={np.round(tau, 3).tolist()}"
                 f" decision={None if d is None else (np.round(d.effort, 3).tolist(), d.limits)}")
        if np.any(np.abs(tau) > self.peak + tol):
            self.violations.append(f"above peak: {where}")
        if np.any(tau[~self.actuated] != 0.0):
            self.violations.append(f"effort on a passive joint: {where}")
        if FaultCode.ESTOP in faults and np.any(tau != 0.0):
            self.violations.append(f"effort after an e-stop: {where}")
        if faults and np.any(np.abs(tau) > self.cont + tol):
            self.violations.append(f"more than a brake while faulted: {where}")
        if faults and np.any(tau * dq > tol):
            self.violations.append(f"a brake that pushes along the motion: {where}")
        all_homed = bool(np.all(homed[self.actuated]))
        if mode is not Mode.HOMING and not all_homed and np.any(tau != 0.0) and not faults:
            self.violations.append(f"effort before homing: {where}")
        if mode is Mode.HOMING or not all_homed or faults:
            return
        u = np.asarray(p._request, dtype=float)  # the held request the write was decided on
        for i in np.flatnonzero(self.actuated & (self.margin > 0)):
            if q[i] > self.hi[i]:  # into the upper wall: outward is +
                fade = max(0.0, 1.0 - (q[i] - self.hi[i]) / self.margin[i])
                if tau[i] > max(0.0, u[i]) * fade + tol:
                    self.violations.append(f"upper wall of joint {i} pushes outward: {where} request {u[i]:.3f}")
            elif q[i] < self.lo[i]:  # into the lower wall: outward is -
                fade = max(0.0, 1.0 - (self.lo[i] - q[i]) / self.margin[i])
                if tau[i] < min(0.0, u[i]) * fade - tol:
                    self.violations.append(f"lower wall of joint {i} pushes outward: {where} request {u[i]:.3f}")


# ----------------------------------------------------------------------- ops

_effort = st.tuples(
    st.floats(-300.0, 300.0), st.floats(-300.0, 300.0), st.floats(-20.0, 20.0),
).map(lambda v: [v[0], v[1], v[2], 0.0, 0.0])
_ops = st.lists(
    st.one_of(
        st.tuples(st.just("user"), _effort, st.integers(1, 60)),
        st.tuples(st.just("hook"), _effort, st.integers(1, 60)),
        st.tuples(st.just("procedure"), _effort, st.integers(1, 40)),
        st.tuples(st.just("pair"), _effort, st.integers(1, 60)),
        st.tuples(st.just("estop"), st.none(), st.integers(1, 5)),
        st.tuples(st.just("clear"), st.none(), st.integers(1, 5)),
        st.tuples(st.just("disable"), st.none(), st.integers(1, 5)),
    ),
    min_size=1, max_size=12,
)


class Bench:
    """Two homed twins and a pair of them; a hook that commands what the test says."""

    def __init__(self) -> None:
        self.left = footpad.open("sim://left?homed=1", safety=CONFIG)
        self.right = footpad.open("sim://right?homed=1", safety=CONFIG)
        self.pair = PlatformPair(self.left, self.right)
        self.watch = {p: PlantWatch(p) for p in self.pair}
        self.hook_effort: list[float] | None = None
        self.right.add_cycle_hook(self._hook)
        self.hook_calls: list[tuple[Platform, Any]] = []

    def _hook(self, p: Platform, state: Any) -> None:
        self.hook_calls.append((p, state))
        if self.hook_effort is not None:
            try:
                p.command_effort(self.hook_effort)
            except FootpadError:
                pass

    def reset(self) -> None:
        self.hook_effort = None
        for p in self.pair:
            p.clear_faults()
            self.watch[p].violations.clear()
            self.watch[p].request = [0.0] * N_JOINTS

    def enable(self) -> None:
        for p in self.pair:
            try:
                if p.mode is not Mode.ENABLED:
                    p.enable()
            except FootpadError:
                pass

    def steps(self, n: int) -> None:
        for _ in range(n):
            self.pair.step()

    def run(self, ops: list[tuple[str, Any, int]]) -> None:
        for kind, tau, n in ops:
            if kind in ("user", "hook", "pair"):
                self.enable()
            if kind == "user":
                self.watch[self.right].request = list(tau)
                for _ in range(n):
                    try:
                        self.right.command_effort(tau)
                    except FootpadError:
                        pass
                    self.right.step()
                    self.left.step()
            elif kind == "hook":
                self.watch[self.right].request = list(tau)
                self.hook_effort = list(tau)
                self.steps(n)
                self.hook_effort = None
            elif kind == "pair":
                for p in self.pair:
                    self.watch[p].request = list(tau)
                for _ in range(n):
                    try:
                        self.pair.command_effort(tau, tau)
                    except FootpadError:
                        pass
                    self.pair.step()
            elif kind == "procedure":
                self.watch[self.right].request = list(tau)
                mode = Mode.CENTERING if n % 2 else Mode.HOMING
                try:
                    with procedure(self.right, mode) as ctl:
                        for _ in range(n):
                            if not ctl.active:
                                break
                            ctl.command_effort(tau)
                            self.steps(1)
                except FootpadError:
                    pass
            elif kind == "estop":
                self.right.estop("test e-stop")
                self.steps(n)
            elif kind == "clear":
                self.reset()
                self.steps(n)
            elif kind == "disable":
                self.pair.disable()
                self.steps(n)

    def violations(self) -> list[str]:
        return [v for p in self.pair for v in self.watch[p].violations]

    def close(self) -> None:
        self.pair.close()


def _property(max_examples: int) -> int:
    """Random op sequences on two fresh twins each; no shrinking (a planted bug
    must be found, not minimised)."""

    writes = [0]

    @settings(max_examples=max_examples, deadline=None, derandomize=True, database=None,
              phases=(Phase.explicit, Phase.generate), suppress_health_check=list(HealthCheck))
    @given(ops=_ops)
    def prop(ops: list[tuple[str, Any, int]]) -> None:
        bench = Bench()
        try:
            bench.run(ops)
            writes[0] += sum(w.writes for w in bench.watch.values())
            assert not bench.violations(), bench.violations()[:3]
        finally:
            bench.close()

    prop()
    return writes[0]


def test_no_source_gets_past_the_supervisor() -> None:
    writes = _property(max_examples=80)
    assert writes > 1000  # the oracle saw the plant's traffic


# --------------------------------------------------------------- planted bugs


@contextmanager
def planted(kind: str) -> Iterator[None]:
    """A write path with one source sent straight to the plant (the bug the property must catch)."""
    mp = pytest.MonkeyPatch()

    def raw(p: Platform, tau: Any) -> np.ndarray:
        vals = p._validate_effort(tau)
        p._request = vals
        p._write(np.array(vals), vals)
        return p._applied.copy()

    try:
        if kind == "user":
            original = Platform.command_effort

            def user(self: Platform, tau: Any) -> np.ndarray:
                if self._mode is Mode.ENABLED:
                    return raw(self, tau)
                return original(self, tau)

            mp.setattr(Platform, "command_effort", user)
        elif kind == "hook":
            original_cycle = Platform._cycle

            class RawView:
                def __init__(self, p: Platform) -> None:
                    self.p = p

                def command_effort(self, tau: Any) -> np.ndarray:
                    return raw(self.p, tau)

            def cycle(self: Platform) -> None:
                hooks, self._hooks = self._hooks, []
                try:
                    original_cycle(self)
                finally:
                    self._hooks = hooks
                state = self.read()
                for hook in tuple(hooks):
                    hook(RawView(self), state)  # type: ignore[arg-type]

            mp.setattr(Platform, "_cycle", cycle)
        elif kind == "procedure":
            mp.setattr(Platform, "_procedure_command", lambda self, token, tau: raw(self, tau))
        elif kind == "pair":
            mp.setattr(PlatformPair, "command_effort", lambda self, l, r: (raw(self.left, l), raw(self.right, r)))
        else:  # pragma: no cover
            raise ValueError(kind)
        yield
    finally:
        mp.undo()


@pytest.mark.parametrize("kind", ["user", "hook", "procedure", "pair"])
def test_a_planted_bypass_is_caught(kind: str) -> None:
    """The same property, with one source bypassing the supervisor: it must fail."""
    with planted(kind):
        with pytest.raises(AssertionError):
            _property(max_examples=60)


# ------------------------------------------------------------ hooks and walls


def test_a_hook_commanding_1000_N_gets_the_peak_rating_in_the_first_cycle() -> None:
    with footpad.open("sim://right?homed=1", safety=SafetyConfig(ramp_time=0.0)) as p:
        p.enable()
        seen: list[tuple[Platform, Any]] = []

        def hook(platform: Platform, state: Any) -> None:
            seen.append((platform, state))
            platform.command_effort([1000.0, 0.0, 0.0, 0.0, 0.0])

        p.add_cycle_hook(hook)
        p.step()
        peak = p.spec.ratings.peak[0]
        assert seen and seen[0][0] is p  # the hook gets the supervised platform itself
        applied = p.twin.effort[0]
        assert 0.0 < applied <= peak + 1e-9
        assert p.decision is not None and "peak:d1" in p.decision.limits
        p.step()
        state = seen[-1][1]
        assert state.effort_requested[0] == 1000.0 and "peak:d1" in state.limits_active
        assert p.twin.effort[0] <= peak + 1e-9


def test_procedures_own_the_effort_and_nothing_public_turns_walls_off() -> None:
    with footpad.open("sim://right?homed=1") as p:
        assert not hasattr(p, "begin_procedure") and not hasattr(p, "end_procedure")
        p.enable()
        with pytest.raises(footpad.StateError, match="disable"):
            p.set_axis_origin(0, 0.0)  # would move the walls under the foot
        p.disable()
        with procedure(p, Mode.HOMING) as ctl:
            with pytest.raises(footpad.StateError, match="procedure owns"):
                p.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
            ctl.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
            p.step()  # the first period: the ramp starts at 0
            p.step()  # the held request, decided on the newest sample before the physics moves
            assert p.twin.effort[0] != 0.0
        assert p.mode is Mode.IDLE and np.all(p.twin.effort == 0.0)
        with pytest.raises(footpad.StateError, match="no longer owns"):
            ctl.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])


def test_a_fault_takes_the_platform_from_the_procedure() -> None:
    with footpad.open("sim://right?homed=1") as p:
        with pytest.raises(footpad.FaultError):
            with procedure(p, Mode.HOMING) as ctl:
                ctl.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
                p.estop("operator")
                assert not ctl.active
                ctl.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
        assert p.mode is Mode.FAULTED and np.all(p.twin.effort == 0.0)


def test_free_range_is_the_range_inside_the_walls() -> None:
    with footpad.open("sim://right") as p:
        lo, hi = p.free_range()
        m = p.safety_config.wall_margin
        for i in range(N_JOINTS):
            if p.spec.joints.actuated[i] and m[i] > 0:
                assert lo[i] == pytest.approx(p.spec.joints.lower[i] + m[i])
                assert hi[i] == pytest.approx(p.spec.joints.upper[i] - m[i])
            else:
                assert (lo[i], hi[i]) == (p.spec.joints.lower[i], p.spec.joints.upper[i])
        assert not math.isnan(float(lo.sum()))


def test_a_recorder_attached_as_hook_records_the_supervisors_annotations(tmp_path) -> None:
    from footpad.tools.recording import Recorder, read_recording

    path = tmp_path / "annotated.mcap"
    with footpad.open("sim://right?homed=1", safety=SafetyConfig(ramp_time=0.0)) as p, Recorder(path) as rec:
        rec.attach(p)
        p.enable()
        for _ in range(5):
            p.command_effort([500.0, 0.0, 0.0, 0.0, 0.0])
            p.step()
    states = [r.value for r in read_recording(path) if r.kind == "state"]
    assert len(states) == 5
    last = states[-1]
    assert last.effort_requested[0] == 500.0 and "peak:d1" in last.limits_active
    assert last.effort[0] <= p.spec.ratings.peak[0] + 1e-9


def test_centering_asks_the_platform_for_its_free_range() -> None:
    """A target inside a virtual wall is refused by center(), with the platform's own margins."""
    with footpad.open("sim://right?homed=1", safety=SafetyConfig(wall_margin=(0.05, 0.015, 0.1, 0.0, 0.0))) as p:
        target = np.asarray(p.spec.center, dtype=float).copy()
        target[0] = p.spec.joints.upper[0] - 0.03  # inside the 50 mm wall of this config, outside the default 15 mm
        with pytest.raises(footpad.StateError, match="inside the safety wall"):
            p.center(target)
    with footpad.open("sim://right?homed=1", safety=SafetyConfig(walls=False)) as p:
        lo, hi = p.free_range()
        assert np.array_equal(lo, p.spec.joints.lower) and np.array_equal(hi, p.spec.joints.upper)


def test_walls_act_on_every_actuated_joint_of_a_second_generation_platform() -> None:
    """Roll and yaw are motorised on gen2: the default walls push them back inside too."""
    from footpad.model.spec import PlatformSpec
    from footpad.safety import Supervisor
    from footpad.state import PlatformState

    spec = PlatformSpec.gen2("right")
    assert all(spec.joints.actuated)
    sup = Supervisor(spec, SafetyConfig(ramp_time=0.0))
    q = np.asarray(spec.center, dtype=float).copy()
    q[3] = spec.joints.upper[3] - 0.01  # 10 mrad from roll's stop: inside its 5 degree wall
    q[4] = spec.joints.lower[4] + 0.01  # and yaw near its lower stop
    state = PlatformState(t=0.0, seq=1, q=q, dq=np.zeros(5), homed=np.ones(5, dtype=bool), mode=Mode.ENABLED)
    d = sup.update(0.0, state, [0.0] * 5)
    assert d.effort[3] < 0.0 and d.effort[4] > 0.0  # pushed back inside
    assert "wall:phi" in d.limits and "wall:psi" in d.limits
    with footpad.open("sim://right") as p:  # the paper's platform: phi, psi passive, never a wall effort there
        assert not any(p.spec.joints.actuated[3:])


def test_enable_refuses_when_the_sample_it_reads_latches_a_fault() -> None:
    """Found by the soak: a hardware e-stop held through clear_faults() latched
    again inside enable()'s own read, and enable() still set ENABLED."""
    from footpad.state import DeviceReading, Fault

    class HeldEstop(Platform):
        def _read_device(self) -> DeviceReading:
            return DeviceReading(t=0.0, q=np.asarray(self.spec.center, dtype=float), dq=np.zeros(5),
                                 homed=np.ones(5, dtype=bool),
                                 faults=(Fault(FaultCode.ESTOP, "e-stop button pressed", 0.0),))

        def _write_effort(self, tau):  # type: ignore[no-untyped-def]
            return np.asarray(tau, dtype=float)

        def _close_device(self) -> None:
            pass

    with HeldEstop(footpad.PlatformSpec.paper("right"), "held://") as p:
        p.read()
        assert p.mode is Mode.FAULTED
        p.clear_faults()
        with pytest.raises(footpad.FaultError, match="e-stop button pressed"):
            p.enable()
        assert p.mode is Mode.FAULTED
