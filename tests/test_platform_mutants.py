"""Tests written against the surviving mutants of ``footpad/platform.py``
(``python tools/mutation.py --module platform``; docs/testing.md lists each
survivor with the test that kills it or why it is equivalent).

Expected values are worked out here: the Jacobian by central differences of
the tip position (not ``kinematics.jacobian``), gravity from the platform's
own model only where the test is about *whether* it is added, and every error
message written out as a user reads it."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from conftest import LENIENT, numeric_jacobian
from footpad.errors import CommandError, FaultError, StateError
from footpad.model import kinematics
from footpad.model.spec import PlatformSpec
from footpad.platform import Platform
from footpad.procedures.control import procedure
from footpad.state import DeviceReading, FaultCode, Mode

pytestmark = pytest.mark.timeout(60)

RIGHT = PlatformSpec.paper("right")
Q = np.array([0.03, -0.02, 0.4, 0.1, -0.3])


class Recorder(Platform):
    """A device that records every effort written and reads a fixed q."""

    def __init__(self, spec: PlatformSpec = RIGHT, q: np.ndarray = Q) -> None:
        super().__init__(spec, "test://recorder", safety=LENIENT)
        self.q = np.array(q, dtype=float)
        self.writes: list[list[float]] = []
        self.reads = 0

    def _read_device(self) -> DeviceReading:
        self.reads += 1
        return DeviceReading(t=0.0, q=self.q.copy(), dq=np.zeros(5), homed=np.ones(5, dtype=bool))

    def _write_effort(self, tau):
        self.writes.append(tau.tolist())
        return np.array(tau, dtype=float)

    def _close_device(self) -> None:
        pass


def actuated_only(tau: np.ndarray, spec: PlatformSpec) -> np.ndarray:
    out = np.array(tau, dtype=float)
    out[~np.array(spec.joints.actuated)] = 0.0
    return out


# ----------------------------------------------------------- force_to_effort / command_force

def test_force_to_effort_adds_gravity_by_default_to_the_jacobian_transpose() -> None:
    p = Recorder()
    F = np.array([3.0, -2.0, 5.0])
    g = p.dynamics.gravity(Q)
    assert np.any(np.abs(actuated_only(g, RIGHT)) > 1e-3)  # there is gravity to add at this q
    expected = actuated_only(numeric_jacobian(Q, RIGHT).T @ F + g, RIGHT)
    np.testing.assert_allclose(p.force_to_effort(F), expected, atol=1e-5)  # default: gravity on
    np.testing.assert_allclose(p.force_to_effort(F, gravity=False),
                               actuated_only(numeric_jacobian(Q, RIGHT).T @ F, RIGHT), atol=1e-5)


def test_force_to_effort_reads_a_first_sample_itself() -> None:
    p = Recorder()
    assert p.reads == 0
    tau = p.force_to_effort([1.0, 0.0, 0.0], gravity=False)
    assert p.reads >= 1
    np.testing.assert_allclose(tau, actuated_only(numeric_jacobian(Q, RIGHT).T @ [1.0, 0.0, 0.0], RIGHT), atol=1e-5)


def test_force_to_effort_maps_through_the_platforms_own_geometry() -> None:
    """A platform whose geometry is not the paper's maps through its own (not the default spec)."""
    geo = dataclasses.replace(RIGHT.geometry, **{f.name: getattr(RIGHT.geometry, f.name) * 1.5
                                                 for f in dataclasses.fields(RIGHT.geometry)
                                                 if isinstance(getattr(RIGHT.geometry, f.name), float)})
    spec = RIGHT.replace(geometry=geo)
    p = Recorder(spec)
    F = np.array([1.0, 2.0, 3.0])
    mine = numeric_jacobian(Q, spec).T @ F
    assert np.abs(mine - numeric_jacobian(Q, RIGHT).T @ F).max() > 1e-3  # the geometries do differ here
    np.testing.assert_allclose(p.force_to_effort(F, gravity=False), actuated_only(mine, spec), atol=1e-5)


def test_force_to_effort_names_the_bad_argument() -> None:
    p = Recorder()
    with pytest.raises(CommandError, match=r"^force: expected shape \(3,\), got \(2,\)$"):
        p.force_to_effort([1.0, 2.0])
    with pytest.raises(CommandError, match=r"^q: expected shape \(5,\), got \(3,\)$"):
        p.force_to_effort([1.0, 2.0, 3.0], q=[0.0, 0.0, 0.0])
    with pytest.raises(CommandError, match=r"^torque: expected shape \(3,\), got \(1,\)$"):
        p.force_to_effort([1.0, 2.0, 3.0], torque=[1.0])
    with pytest.raises(CommandError, match=r"^torque on a passive rotation refused; they have no actuator$"):
        p.force_to_effort([1.0, 2.0, 3.0], torque=[0.0, 0.5, 0.0])


def test_command_force_passes_gravity_and_q_on() -> None:
    p = Recorder()
    p.enable()
    F = np.array([2.0, 1.0, -1.0])
    q_other = np.array([0.0, 0.01, 0.2, 0.0, 0.0])
    J, g = numeric_jacobian(Q, RIGHT), p.dynamics.gravity(Q)
    p.command_force(F)  # default: gravity on, the sample's q
    np.testing.assert_allclose(p.writes[-1], actuated_only(J.T @ F + g, RIGHT), atol=1e-5)
    p.command_force(F, gravity=False)
    np.testing.assert_allclose(p.writes[-1], actuated_only(J.T @ F, RIGHT), atol=1e-5)
    p.command_force(F, gravity=False, q=q_other)
    np.testing.assert_allclose(p.writes[-1], actuated_only(numeric_jacobian(q_other, RIGHT).T @ F, RIGHT),
                               atol=1e-5)


# ----------------------------------------------------------- set_axis_origin / procedures

class Referencing(Recorder):
    def __init__(self) -> None:
        super().__init__()
        self.origins: list[tuple[int, float]] = []

    def _set_axis_origin(self, axis: int, position: float) -> None:
        self.origins.append((axis, position))


def test_set_axis_origin_bounds_and_message() -> None:
    p = Referencing()
    p.set_axis_origin(4, 0.1)  # the last joint is an axis
    assert p.origins == [(4, 0.1)]
    for bad in (5, -1):
        with pytest.raises(CommandError, match=rf"^axis must be 0\.\.4, got {bad}$"):
            p.set_axis_origin(bad, 0.0)
    p.enable()
    with pytest.raises(StateError, match=re.escape("set_axis_origin refused in mode enabled: disable() first "
                                                   "(re-referencing moves the walls)")):
        p.set_axis_origin(0, 0.0)
    assert p.origins == [(4, 0.1)]


def test_procedure_errors_say_what_happened() -> None:
    p = Recorder()
    with pytest.raises(StateError, match=r"^a procedure runs in HOMING or CENTERING, not Mode\.ENABLED$"):
        p._begin_procedure(Mode.ENABLED)
    with procedure(p, Mode.HOMING) as ctl:
        pass
    with pytest.raises(StateError, match=r"^this procedure no longer owns the platform$"):
        ctl.command_effort([1.0, 0, 0, 0, 0])
    with procedure(p, Mode.HOMING) as ctl:
        p.raise_fault(FaultCode.SENSOR, "first", axis=0)
        p.raise_fault(FaultCode.DEVICE, "second")
        with pytest.raises(FaultError) as err:
            ctl.command_effort([1.0, 0, 0, 0, 0])
    faults = p.faults
    assert str(err.value) == "platform faulted: " + "; ".join(map(str, faults)) and len(faults) == 2


def test_center_passes_its_options_on() -> None:
    """``Platform.center(target, **options)`` hands the options to the procedure."""
    import footpad

    with footpad.open("sim://right?homed=1", safety=LENIENT) as p:
        with pytest.raises(StateError, match=re.escape("speed_scale must be within (0, 1], got -1.0")):
            p.center(speed_scale=-1.0)


class Unhomed(Recorder):
    """Joint ``d2`` not referenced."""

    def _read_device(self) -> DeviceReading:
        self.reads += 1
        return DeviceReading(t=0.0, q=self.q.copy(), dq=np.zeros(5),
                             homed=np.array([True, False, True, True, True]))


def test_a_procedure_starts_and_ends_with_a_written_zero_and_a_zero_request() -> None:
    """Begin and end each write zero even when zero was the last thing written (a device
    that lost it gets it again), and the request the state reports is zero throughout."""
    p = Recorder()
    p.read()
    n = len(p.writes)
    token = p._begin_procedure(Mode.HOMING)
    assert len(p.writes) == n + 1 and p.writes[-1] == [0.0] * 5
    assert p.read().effort_requested.tolist() == [0.0] * 5
    p._end_procedure(token)  # the default: not enabled afterwards
    assert p.mode is Mode.IDLE
    assert len(p.writes) == n + 2 and p.writes[-1] == [0.0] * 5
    assert p.read().effort_requested.tolist() == [0.0] * 5


def test_finish_enabled_is_bumpless_when_homed() -> None:
    p = Recorder()
    with procedure(p, Mode.HOMING) as ctl:
        ctl.command_effort([2.0, -1.0, 0.0, 0.0, 0.0])
        n = len(p.writes)
        ctl.finish(enable=True)
    assert p.mode is Mode.ENABLED
    assert [w for w in p.writes[n:] if w == [0.0] * 5] == []  # no zero between the procedure and the user
    assert p.writes[-1] == [2.0, -1.0, 0.0, 0.0, 0.0]


def test_finish_enabled_refuses_an_unhomed_joint_and_leaves_zero() -> None:
    from footpad.errors import NotHomedError

    p = Unhomed()
    with pytest.raises(NotHomedError, match="d2"):
        with procedure(p, Mode.HOMING) as ctl:
            ctl.command_effort([2.0, 0.0, 0.0, 0.0, 0.0])
            ctl.finish(enable=True)
    assert p.mode is Mode.IDLE and p.writes[-1] == [0.0] * 5


def test_centering_unhomed_says_so() -> None:
    from footpad.errors import NotHomedError

    with pytest.raises(NotHomedError, match=r"^centering needs a homed platform: home\(\) first$"):
        Unhomed()._begin_procedure(Mode.CENTERING)


# ----------------------------------------------------------- construction, messages, repr

class Bare(Platform):
    """The smallest backend: Platform's own defaults (url, period) untouched."""

    def __init__(self, **kw) -> None:
        super().__init__(RIGHT, **kw)

    def _read_device(self) -> DeviceReading:
        return DeviceReading(t=0.0, q=Q.copy(), dq=np.zeros(5), homed=np.ones(5, dtype=bool), device_state="idle-ish")

    def _write_effort(self, tau):
        return np.array(tau, dtype=float)

    def _close_device(self) -> None:
        pass


def test_defaults_and_messages_of_a_bare_platform() -> None:
    p = Bare()
    assert p.url == "" and p.period == 0.001
    assert repr(p) == "<Bare right mode=idle>"
    st = p.read()
    assert st.seq == 1 and st.effort_requested.tolist() == [0.0] * 5 and st.device_state == "idle-ish"
    assert p.last_state is st
    with pytest.raises(StateError, match=r"^Bare has no device-side state machine$"):
        p.request_device_state("homing")
    with pytest.raises(StateError, match=r"^Bare does not support host-driven homing$"):
        p.set_axis_origin(0, 0.0)
    p.close()
    with pytest.raises(StateError, match=r"^platform Bare is closed$"):
        p.read()
    for bad in (0.0, -0.001):
        with pytest.raises(CommandError, match=rf"^period must be positive, got {bad!r} s$"):
            Bare(period=bad)
    r = Recorder()
    assert r.url == "test://recorder" and repr(r) == "<Recorder test://recorder mode=idle>"
    r.close()
    with pytest.raises(StateError, match=r"^platform test://recorder is closed$"):
        r.read()


def test_vector_and_effort_messages() -> None:
    p = Recorder()
    p.enable()
    with pytest.raises(CommandError, match=r"^force: expected 3 numbers, got 'abc'$"):
        p.force_to_effort("abc")
    with pytest.raises(CommandError, match=r"^force: contains NaN or inf: \[nan, 0\.0, 0\.0\]$"):
        p.force_to_effort([float("nan"), 0.0, 0.0])
    np.testing.assert_array_equal(p.force_to_effort(["1", "2", "3"], gravity=False),
                                  p.force_to_effort([1.0, 2.0, 3.0], gravity=False))  # numbers as text: floats
    with pytest.raises(CommandError, match=r"^effort: expected shape \(5,\), got \(4,\)$"):
        p.command_effort([0.0] * 4)
    with pytest.raises(CommandError, match=r"^effort: expected shape \(5,\), got \(4,\)$"):
        p.command_effort(np.zeros(4))  # a float64 array of the wrong shape too
    with pytest.raises(CommandError, match=r"^effort: contains NaN or inf: \[0\.0, inf, 0\.0, 0\.0, 0\.0\]$"):
        p.command_effort(np.array([0.0, np.inf, 0.0, 0.0, 0.0]))
    with pytest.raises(CommandError, match=r"^effort on passive joint\(s\) phi, psi refused; they have no actuator$"):
        p.command_effort([0.0, 0.0, 0.0, 0.5, 1.0])


def test_fault_messages_list_every_fault() -> None:
    p = Recorder()
    p.raise_fault(FaultCode.SENSOR, "first", axis=0)
    p.raise_fault(FaultCode.DEVICE, "second")
    joined = "; ".join(map(str, p.faults))
    assert len(p.faults) == 2
    with pytest.raises(FaultError) as err:
        p.command_effort([1.0, 0, 0, 0, 0])
    assert str(err.value) == "platform faulted: " + joined
    with pytest.raises(FaultError) as err:
        p.enable()
    assert str(err.value) == "cannot enable with latched faults: " + joined
    with pytest.raises(FaultError) as err:
        p._begin_procedure(Mode.HOMING)
    assert str(err.value) == "clear faults before homing: " + joined
    p.clear_faults()
    assert p.read().effort_requested.tolist() == [0.0] * 5
    with procedure(p, Mode.HOMING):
        with pytest.raises(StateError, match=r"^a homing procedure owns the platform; enable\(\) after it ends$"):
            p.enable()
        with pytest.raises(StateError, match=r"^a homing procedure is already running$"):
            p._begin_procedure(Mode.HOMING)


# ----------------------------------------------------------- faults: what is recorded

def test_raise_fault_records_code_cause_time_and_axis() -> None:
    p = Recorder()
    t_before = p.clock()
    p.raise_fault(FaultCode.SENSOR, "noisy", axis=2, latched=False)  # before any read
    p.raise_fault(FaultCode.DEVICE, "warm", latched=False)
    a, b = p.faults
    assert (a.code, a.cause, a.axis, a.latched) == (FaultCode.SENSOR, "noisy", 2, False)
    assert t_before <= a.t <= p.clock()  # stamped with the platform clock
    assert (b.code, b.cause, b.axis, b.latched) == (FaultCode.DEVICE, "warm", None, False)
    assert p.mode is Mode.IDLE  # conditions do not latch
    p.raise_fault(FaultCode.SENSOR, "broken", axis=1)
    f = p.faults[0]
    assert (f.code, f.cause, f.axis, f.latched) == (FaultCode.SENSOR, "broken", 1, True) and p.mode is Mode.FAULTED
    assert p.read().effort_requested.tolist() == [0.0] * 5
    p.clear_faults()
    p.estop()
    p.estop("pedal released")
    assert [f.cause for f in p.faults] == ["software e-stop"]  # one e-stop latched: the first cause
    p.clear_faults()
    p.estop("pedal released")
    assert [f.cause for f in p.faults] == ["pedal released"]


class Reporting(Recorder):
    """The device reports faults with every sample."""

    def __init__(self) -> None:
        super().__init__()
        from footpad.state import Fault

        self.report: tuple = ()
        self.Fault = Fault

    def _read_device(self) -> DeviceReading:
        return DeviceReading(t=0.0, q=self.q.copy(), dq=np.zeros(5), homed=(True,) * 5, faults=self.report)


def test_device_faults_latch_once_per_code_and_axis_and_conditions_show() -> None:
    p = Reporting()
    F = p.Fault
    p.report = (F(code=FaultCode.SENSOR, cause="gauge 1", t=0.0, axis=1, latched=True),)
    for _ in range(3):
        p.read()
    assert [(f.code, f.axis) for f in p.faults] == [(FaultCode.SENSOR, 1)]  # once, with its axis
    p.report += (F(code=FaultCode.SENSOR, cause="gauge 2", t=0.0, axis=2, latched=True),
                 F(code=FaultCode.DEVICE, cause="pin", t=0.0, axis=1, latched=True),
                 F(code=FaultCode.VELOCITY, cause="fast", t=0.0, axis=0, latched=False))
    p.read()
    p.read()
    latched = [(f.code, f.axis) for f in p.faults if f.latched]
    assert latched == [(FaultCode.SENSOR, 1), (FaultCode.SENSOR, 2), (FaultCode.DEVICE, 1)]
    conditions = [f for f in p.faults if not f.latched]
    assert [(f.code, f.cause) for f in conditions] == [(FaultCode.VELOCITY, "fast")]


def test_homed_as_a_tuple_counts() -> None:
    p = Reporting()  # homed reported as a tuple of bools
    p.enable()
    assert p.mode is Mode.ENABLED
    p.command_effort([1.0, 0, 0, 0, 0])  # the supervisor sees the joints homed: the effort flows
    assert p.writes[-1] == [1.0, 0, 0, 0, 0]


class Float32Q(Recorder):
    """A backend that reports q as float32 (not the float64 fast path)."""

    def _read_device(self) -> DeviceReading:
        return DeviceReading(t=0.0, q=self.q.astype(np.float32), dq=np.zeros(5), homed=np.ones(5, dtype=bool))


def test_the_tip_of_a_float32_q_uses_the_platforms_geometry() -> None:
    geo = dataclasses.replace(RIGHT.geometry, **{f.name: getattr(RIGHT.geometry, f.name) * 1.5
                                                 for f in dataclasses.fields(RIGHT.geometry)
                                                 if isinstance(getattr(RIGHT.geometry, f.name), float)})
    spec = RIGHT.replace(geometry=geo)
    tip = Float32Q(spec).read().tip
    np.testing.assert_allclose(tip, kinematics.tip_position(Q.astype(np.float32).astype(float), spec), atol=1e-9)
    assert np.abs(tip - kinematics.tip_position(Q, RIGHT)).max() > 1e-3


# ----------------------------------------------------------- what is written, and when

def test_a_new_request_is_always_written_a_held_one_only_when_it_changes() -> None:
    p = Recorder()
    p.read()
    n = len(p.writes)
    p.disable()  # zero again, even though zero was written last
    assert len(p.writes) == n + 1 and p.read().effort_requested.tolist() == [0.0] * 5
    p.enable()
    n = len(p.writes)
    p.command_effort([1.0, 0, 0, 0, 0])
    p.command_effort([1.0, 0, 0, 0, 0])  # the same request again: written again
    assert p.writes[n:] == [[1.0, 0, 0, 0, 0]] * 2
    n = len(p.writes)
    for _ in range(3):
        p.read()  # new samples, the request held, the effort unchanged: nothing new to write
    assert len(p.writes) == n
    p.raise_fault(FaultCode.DEVICE, "x")
    assert p.writes[n:] == [[0.0] * 5]  # the fault's zero, once
    p.clear_faults()
    assert p.command_effort(np.zeros(5)).tolist() == [0.0] * 5 and p.read().effort_requested.tolist() == [0.0] * 5


def test_a_zero_from_the_user_does_not_cancel_a_running_procedure() -> None:
    p = Recorder()
    with procedure(p, Mode.HOMING) as ctl:
        ctl.command_effort([2.0, 0, 0, 0, 0])
        p.command_effort(np.zeros(5))  # accepted (zero is always accepted) ...
        p.read()
        assert p.writes[-1] == [2.0, 0, 0, 0, 0]  # ... but the procedure's effort stands
        assert p.read().effort_requested.tolist() == [2.0, 0, 0, 0, 0]


class IntWriter(Recorder):
    def _write_effort(self, tau):
        self.writes.append(tau.tolist())
        return [int(round(v)) for v in tau]  # a backend that reports integers (e.g. counts-based)


class DeadLink(Recorder):
    def _write_effort(self, tau):
        raise OSError("link gone")


def test_applied_effort_is_float_and_zero_on_a_dead_link() -> None:
    p = IntWriter()
    p.enable()
    out = p.command_effort([1.2, 0, 0, 0, 0])
    assert out.dtype == np.float64 and out.tolist() == [1.0, 0, 0, 0, 0]
    p.estop()
    assert p.command_effort(np.zeros(5)).dtype == np.float64
    d = DeadLink()
    d.estop()  # the fault's zero cannot be written: applied is zero all the same
    assert d.command_effort(np.zeros(5)).tolist() == [0.0] * 5 and d.safety_status()["applied"].tolist() == [0.0] * 5


def test_safety_status_reports_the_supervisors_view() -> None:
    p = Recorder()
    p.enable()
    p.command_effort([1.0e4, 0, 0, 0, 0])  # far above the peak rating
    s = p.safety_status()
    assert set(s) == {"faults", "thermal", "effort_bound", "limits", "applied"}
    assert s["faults"] == () and s["limits"] == p.decision.limits and any("d1" in x for x in s["limits"])
    np.testing.assert_array_equal(s["applied"], p.writes[-1])
    assert np.all(np.asarray(s["thermal"]) >= 0) and np.asarray(s["effort_bound"]).shape == (5,)
    p.raise_fault(FaultCode.DEVICE, "x")
    assert p.safety_status()["faults"] == p.faults
    assert Recorder().safety_status()["limits"] == ()


# ----------------------------------------------------------- procedure encoders, hooks, home

def test_only_the_running_homing_procedure_references_encoders() -> None:
    p = Referencing()
    msg = r"^set_axis_origin: only the running homing procedure references encoders$"
    with procedure(p, Mode.HOMING) as ctl:
        ctl.set_axis_origin(0, 1)
        ctl.set_axis_origin(4, 0.25)
        for bad in (5, -1):
            with pytest.raises(CommandError, match=rf"^axis must be 0\.\.4, got {bad}$"):
                ctl.set_axis_origin(bad, 0.0)
    assert p.origins == [(0, 1.0), (4, 0.25)] and type(p.origins[0][1]) is float
    with pytest.raises(StateError, match=msg):
        ctl.set_axis_origin(0, 0.0)  # the procedure ended
    with procedure(p, Mode.CENTERING) as ctl2:
        with pytest.raises(StateError, match=msg):
            ctl2.set_axis_origin(0, 0.0)  # centering never references
    assert p.origins == [(0, 1.0), (4, 0.25)]


def test_removed_hooks_stop_and_unknown_ones_are_ignored() -> None:
    p = Recorder()
    calls: list[int] = []

    def hook(platform, state) -> None:
        calls.append(state.seq)

    p.add_cycle_hook(hook)
    p._cycle()
    p.remove_cycle_hook(hook)
    p.remove_cycle_hook(hook)  # not there any more: no error
    p._cycle()
    assert len(calls) == 1


def test_home_passes_the_platform_and_its_options() -> None:
    import footpad

    with footpad.open("sim://right", safety=LENIENT) as p:
        with pytest.raises(Exception, match="seek_speed"):
            p.home(seek_speed=-1.0)


def test_step_paces_to_the_period_and_restarts_after_a_pause() -> None:
    import time

    p = Recorder()
    p.period = 0.02
    t0 = time.monotonic()
    for _ in range(5):
        p.step()
    assert 4 * 0.02 <= time.monotonic() - t0 < 5.0  # paced: never faster than the period
    time.sleep(0.3)  # 15 periods late: no burst of catch-up steps afterwards
    t1 = time.monotonic()
    for _ in range(3):
        p.step()
    assert time.monotonic() - t1 >= 2 * 0.02
