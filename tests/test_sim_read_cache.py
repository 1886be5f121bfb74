"""The read caches: ``SimPlatform.read()`` right after ``step()`` reuses the
state read for the cycle hooks, ``SupervisedPlatform.read()`` reuses the
cycle hook's decision.  Both must give exactly what an uncached read / a
new supervisor tick gives, whatever happened since the step.

The oracle is independent of the caching logic: the base class'
``Platform.read`` (which always reads the device) and a deep copy of the
supervisor ticking on the same state."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import footpad
from footpad.backends.sim import SimPlatform
from footpad.platform import Platform
from footpad.state import FaultCode, Mode, PlatformState

pytestmark = pytest.mark.timeout(120)


def assert_same_state(a: PlatformState, b: PlatformState) -> None:
    assert (a.t, a.seq, a.mode, a.faults, tuple(a.limits_active), a.device_state) == (
        b.t, b.seq, b.mode, b.faults, tuple(b.limits_active), b.device_state)
    for name in ("q", "dq", "tip", "wrench", "effort", "effort_requested", "limit_switches", "homed"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _hold(p):
    """Gravity-compensating effort on the actuated joints (keeps the twin still)."""
    g = p.dynamics.gravity(p.twin.q)
    g[~np.asarray(p.spec.joints.actuated)] = 0.0
    return g


# the operations that may change what a read gives, applied between step() and read()
SIM_OPS = {
    "nothing": lambda p: None,
    "set_axis_origin": lambda p: p.set_axis_origin(0, 0.0123),
    "foot_push": lambda p: p.foot.push([0.0, 0.0, -30.0]),
    "foot_release": lambda p: p.foot.release(),
    "twin_reset": lambda p: p.twin.reset(),
    "twin_apply_effort": lambda p: p.twin.apply_effort([0.3, -0.2, 0.01, 0.0, 0.0]),
    "ft_bias": lambda p: setattr(p.twin.ft, "bias", [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]),
    "enable": lambda p: p.enable() if p.mode.value == "idle" and not any(f.latched for f in p.faults) else None,
    "disable": lambda p: p.disable(),
    "estop": lambda p: p.estop(),
    "clear_faults": lambda p: p.clear_faults(),
    "command": lambda p: p.command_effort(_hold(p)) if p.mode.value == "enabled" else None,
    "command_saturating": lambda p: (p.command_effort(_hold(p) + np.array([500.0, 0, 0, 0, 0]))
                                     if p.mode.value == "enabled" else None),
    "fault_unlatched": lambda p: p.raise_fault(FaultCode.SENSOR, "test condition", latched=False),
    "step_no_hook_read": lambda p: p.twin.step(),
}


@settings(max_examples=12, deadline=None)
@given(st.lists(st.sampled_from(sorted(SIM_OPS)), min_size=4, max_size=12))
def test_sim_read_after_step_equals_an_uncached_read(ops):
    p = footpad.open("sim://right?homed=1&noise=0.5", supervise=False)
    assert isinstance(p, SimPlatform)
    try:
        p.add_cycle_hook(lambda plat, state: None)
        for op in ops:
            p.step()
            SIM_OPS[op](p)
            cached = p.read()
            assert_same_state(cached, Platform.read(p))
    finally:
        p.close()


def test_sim_cache_is_used_and_used_once():
    with footpad.open("sim://right?homed=1", supervise=False) as p:
        kept = []
        p.add_cycle_hook(lambda plat, state: kept.append(state))
        calls = []
        device = p._read_device
        p._read_device = lambda: (calls.append(1), device())[1]  # type: ignore[method-assign]
        p.step()
        assert len(calls) == 1  # the hooks' read
        a = p.read()
        assert len(calls) == 1  # reused, not read again
        assert a is not kept[-1]  # a copy: the hooks' object is theirs
        a.q[:] = 99.0  # the caller may change it ...
        b = p.read()  # ... the next read is a real one
        assert len(calls) == 2 and not np.any(b.q == 99.0)


def test_hook_that_changes_its_state_does_not_leak_into_read():
    with footpad.open("sim://right?homed=1", supervise=False) as p:
        def scribble(plat, state):
            state.q[:] = -1.0
            state.limits_active = ("scribbled",)

        p.add_cycle_hook(scribble)
        p.step()
        s = p.read()
        assert not np.any(s.q == -1.0) and "scribbled" not in s.limits_active
        assert_same_state(s, Platform.read(p))


# --------------------------------------------------------------- supervised

SUP_OPS = {
    "nothing": lambda p: None,
    "command": lambda p: p.command_effort(_hold(p)) if p.mode.value == "enabled" else None,
    "command_push": lambda p: (p.command_effort(_hold(p) + np.array([2.0, -2.0, 0.05, 0, 0]))
                               if p.mode.value == "enabled" else None),
    "enable": lambda p: p.enable() if not p.supervisor.faults and p.mode.value == "idle" else None,
    "disable": lambda p: p.disable(),
    "estop": lambda p: p.estop(),
    "clear_faults": lambda p: p.clear_faults(),
    "set_axis_origin": lambda p: p.set_axis_origin(1, float(p.twin.q[1]) + 0.004),
    # the measured d2 jumps into the virtual wall: the wall must act at once
    "set_axis_origin_wall": lambda p: p.set_axis_origin(1, p.spec.joints.upper[1] - 0.004),
    "foot_push": lambda p: p.foot.push([0.0, 0.0, -40.0]),
    "twin_reset": lambda p: p.twin.reset(),
    "inner_fault": lambda p: p.inner.raise_fault(FaultCode.DEVICE, "device says no"),
    "inner_fault_unlatched": lambda p: p.inner.raise_fault(FaultCode.SENSOR, "condition", latched=False),
}


@settings(max_examples=12, deadline=None)
@given(st.lists(st.sampled_from(sorted(SUP_OPS)), min_size=4, max_size=12))
def test_supervised_read_decides_like_a_new_tick(ops):
    p = footpad.open("sim://right?homed=1", safety={"ramp_time": 0.002})
    try:
        p.enable()
        p.command_effort(_hold(p))
        poked = False  # twin.reset() zeroes the plant's effort behind the platform's back
        for op in ["nothing", *ops]:
            p.step()
            SUP_OPS[op](p)
            poked = op == "twin_reset" or (poked and not op.startswith("command"))
            oracle = copy.deepcopy(p.supervisor)
            t = p.clock()
            s = p.read()
            d = p.decision
            ref = oracle.tick(t, s)
            assert d is not None
            np.testing.assert_array_equal(d.effort, ref.effort)
            assert (d.limits, d.faults, d.braking, d.ramp) == (ref.limits, ref.faults, ref.braking, ref.ramp)
            # and the backend applies what was decided (twin saturation aside)
            if not poked:
                np.testing.assert_allclose(p.twin.effort, np.clip(d.effort, -p.twin.max_effort, p.twin.max_effort),
                                           atol=1e-12)
    finally:
        p.close()


def test_supervised_read_reuses_the_hook_decision_only_when_nothing_changed():
    with footpad.open("sim://right?homed=1", safety={"ramp_time": 0.0}) as p:
        p.enable()
        p.command_effort(_hold(p))
        sup = p.supervisor
        ticks = []
        tick = sup.tick
        sup.tick = lambda t, state: (ticks.append(t), tick(t, state))[1]  # type: ignore[method-assign]
        p.step()
        assert len(ticks) == 1  # the cycle hook
        p.read()
        assert len(ticks) == 1  # reused
        p.read()
        assert len(ticks) == 1  # still the same sample, clock and supervisor epoch
        p.step()
        p.estop()  # changes the supervisor: the decision must be new
        s = p.read()
        assert "fault" in p.decision.limits and np.all(s.effort == 0.0) and np.all(p.twin.effort == 0.0)


def test_command_after_a_fault_was_replaced_sees_the_current_faults():
    """The supervisor's view of the backend's faults is refreshed when they
    changed, not only when their number did: a cleared e-stop replaced by a
    device fault must not be latched again."""
    with footpad.open("sim://right?homed=1") as p:
        p.enable()
        p.step()
        p.estop()
        p.read()  # the last state shows the e-stop
        p.clear_faults()
        p.inner.raise_fault(FaultCode.DEVICE, "amplifier fault")  # the backend's own latch
        p.command_effort(np.zeros(5))
        assert [f.code for f in p.supervisor.faults] == [FaultCode.DEVICE]


@pytest.mark.parametrize("supervised", [False, True])
def test_procedure_entered_from_enabled_starts_from_zero_effort(supervised):
    """begin_procedure() while ENABLED: the user's last command must not keep
    acting under the procedure (nor be re-applied by the supervisor's cycle)."""
    with footpad.open("sim://right?homed=1", supervise=supervised, safety={"ramp_time": 0.0}) as p:
        p.enable()
        p.command_effort([1.5, -1.0, 0.0, 0.0, 0.0])
        p.step()
        assert p.twin.effort[0] == pytest.approx(1.5)
        p.begin_procedure(Mode.CENTERING)
        assert np.all(p.twin.effort == 0.0)
        p.step()  # the supervisor's cycle hook runs here
        p.step()
        assert np.all(p.twin.effort == 0.0) and np.all(p.read().effort == 0.0)
        p.end_procedure()


def test_refused_clear_faults_keeps_the_supervisor_latched(monkeypatch):
    from footpad.errors import LinkError

    with footpad.open("sim://right?homed=1") as p:
        p.enable()
        p.estop()

        def refuse():
            raise LinkError("link still down")

        monkeypatch.setattr(p.inner, "clear_faults", refuse)
        with pytest.raises(LinkError):
            p.clear_faults()
        assert [f.code for f in p.supervisor.faults] == [FaultCode.ESTOP]
        monkeypatch.undo()
        p.clear_faults()
        assert not p.supervisor.faults and not p.faults
