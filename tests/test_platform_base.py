"""The Platform base class: validation, lifecycle gating, faults, zero effort
on every exit path, Cartesian force mapping.  A small recording backend
shows exactly what reaches the device; the twin checks the physics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import footpad
from conftest import LENIENT, numeric_jacobian
from footpad.procedures.control import procedure
from footpad.errors import CommandError, FaultError, NotHomedError, StateError
from footpad.platform import Platform
from footpad.model.spec import PlatformSpec
from footpad.state import DeviceReading, Fault, FaultCode, Mode

pytestmark = pytest.mark.timeout(60)

RIGHT = PlatformSpec.paper("right")


class Recorder(Platform):
    """A device that records every effort written and reads fixed state."""

    def __init__(self, homed: bool = True, fail_write: bool = False) -> None:
        super().__init__(RIGHT, "test://recorder", safety=LENIENT)
        self.writes: list[list[float]] = []
        self.closed_device = 0
        self.homed = np.array([homed] * 3 + [True, True])
        self.q = np.array(RIGHT.center)
        self.device_faults: tuple[Fault, ...] = ()
        self.fail_write = fail_write

    def _read_device(self) -> DeviceReading:
        return DeviceReading(t=0.0, q=self.q.copy(), dq=np.zeros(5), homed=self.homed.copy(), faults=self.device_faults)

    def _write_effort(self, tau):
        if self.fail_write:
            raise OSError("link gone")
        self.writes.append(tau.tolist())
        return np.clip(tau, -10, 10)

    def _close_device(self) -> None:
        self.closed_device += 1


def test_lifecycle_gates_effort():
    p = Recorder(homed=False)
    with pytest.raises(StateError, match="enable"):
        p.command_effort([1, 0, 0, 0, 0])
    assert p.writes == []
    with pytest.raises(NotHomedError, match="d1, d2, theta"):
        p.enable()
    p.homed[:] = True
    p.enable()
    assert p.mode is Mode.ENABLED
    assert p.command_effort([20, 0, 0, 0, 0]).tolist() == [10, 0, 0, 0, 0]
    p.disable()
    assert p.writes[-1] == [0.0] * 5 and p.mode is Mode.IDLE


@settings(max_examples=40, deadline=None)
@given(
    st.one_of(
        st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=5, max_size=5).filter(
            lambda v: not all(np.isfinite(v))
        ),
        st.lists(st.floats(-1, 1), min_size=0, max_size=8).filter(lambda v: len(v) != 5),
    )
)
def test_invalid_vectors_never_reach_the_device(bad):
    p = Recorder()
    p.enable()
    with pytest.raises(CommandError):
        p.command_effort(bad)
    assert p.writes == []


def test_passive_effort_never_reaches_the_device():
    p = Recorder()
    p.enable()
    with pytest.raises(CommandError, match="phi, psi"):
        p.command_effort([0, 0, 0, 0.1, -0.1])
    assert p.writes == []


def test_latched_fault_zeroes_and_blocks_until_cleared():
    p = Recorder()
    p.enable()
    p.command_effort([1, 1, 0.1, 0, 0])
    p.estop("test")
    assert p.mode is Mode.FAULTED and p.writes[-1] == [0.0] * 5
    with pytest.raises(FaultError):
        p.command_effort([1, 0, 0, 0, 0])
    with pytest.raises(FaultError):
        p.enable()
    p.clear_faults()
    assert p.mode is Mode.IDLE
    p.enable()


def test_device_fault_in_reading_latches():
    p = Recorder()
    p.enable()
    p.device_faults = (Fault(FaultCode.DEVICE, "amplifier not ready", 0.0, axis=1),)
    state = p.read()
    assert state.mode is Mode.FAULTED and p.writes[-1] == [0.0] * 5
    assert any(f.code is FaultCode.DEVICE for f in state.faults)


def test_close_is_idempotent_and_zeroes_even_if_the_link_died():
    p = Recorder()
    p.enable()
    p.command_effort([1, 0, 0, 0, 0])
    p.close()
    p.close()
    assert p.writes[-1] == [0.0] * 5 and p.closed_device == 1
    with pytest.raises(StateError):
        p.read()
    dead = Recorder(fail_write=True)
    dead.close()  # no exception although writing zero failed
    assert dead.closed and dead.closed_device == 1


def test_context_manager_closes_on_exception():
    with pytest.raises(KeyError):
        with Recorder() as p:
            p.enable()
            p.command_effort([2, 0, 0, 0, 0])
            raise KeyError("boom")
    assert p.closed and p.writes[-1] == [0.0] * 5


def test_procedure_modes_allow_effort_before_homing():
    p = Recorder(homed=False)
    with procedure(p, Mode.HOMING) as ctl:
        ctl.command_effort([1, 0, 0, 0, 0])
        assert p.writes[-1] == [1.0, 0, 0, 0, 0]
    assert p.mode is Mode.IDLE and p.writes[-1] == [0.0] * 5
    with pytest.raises(NotHomedError):
        with procedure(p, Mode.CENTERING):
            pass
    with pytest.raises(StateError):
        with procedure(p, Mode.ENABLED):
            pass


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-20, 20), min_size=3, max_size=3), st.floats(-0.5, 0.5))
def test_force_to_effort_is_jacobian_transpose(F, theta_torque):
    p = Recorder()
    q = np.array([0.03, -0.02, 0.4, 0.1, -0.3])
    F = np.array(F)
    tau = p.force_to_effort(F, torque=[theta_torque, 0, 0], gravity=False, q=q)
    expected = numeric_jacobian(q, RIGHT).T @ F
    expected[2] += theta_torque
    expected[3:] = 0.0  # passive joints get nothing
    assert np.allclose(tau, expected, atol=1e-5)


def test_force_to_effort_uses_the_sample_not_a_state_the_user_changed():
    """A state's arrays are the user's: changing one in place must not move
    the configuration command_force maps through."""
    with footpad.open("sim://right?homed=1", safety=LENIENT) as p:
        state = p.read()  # the first read takes the sample itself
        before = p.force_to_effort([1.0, 2.0, 3.0], gravity=True)
        expected = p.force_to_effort([1.0, 2.0, 3.0], gravity=True, q=state.q.copy())
        state.q[:] = [0.1, -0.1, 0.5, 0.2, 0.2]  # the user's own edit of the state they read
        after = p.force_to_effort([1.0, 2.0, 3.0], gravity=True)
        assert np.array_equal(before, expected) and np.array_equal(after, before)


def test_force_to_effort_before_any_read_takes_and_decides_the_first_sample():
    """On a platform that has seen no sample yet, ``force_to_effort`` without ``q`` reads the
    device (the configuration it maps through is the device's) and decides on it at once,
    as a first :meth:`read` does; a closed platform refuses."""
    p = Recorder()
    p.q = np.array([0.01, -0.02, 0.3, 0.1, -0.1])
    assert p.decision is None and p.last_state is None
    tau = p.force_to_effort([1.0, 2.0, 3.0], gravity=False)
    np.testing.assert_allclose(tau, p.force_to_effort([1.0, 2.0, 3.0], gravity=False, q=p.q))
    assert p.decision is not None  # decided at once (zero while idle)
    p.close()
    with pytest.raises(StateError, match="closed"):
        p.force_to_effort([1.0, 2.0, 3.0])


def test_command_force_gravity_holds_the_five_dof_pedal():
    """command_force(0) = gravity compensation: on an all-motorised twin the
    pedal stays still (1e-4) for 0.5 s; the physics, not the formula, is checked."""
    j = dataclasses.replace(RIGHT.joints, actuated=(True,) * 5)
    r = RIGHT.ratings
    spec = RIGHT.replace(
        joints=j,
        ratings=dataclasses.replace(r, nominal=r.nominal[:3] + (0.6, 0.6), peak=r.peak[:3] + (1.9, 1.9)),
    )
    q0 = np.array([0.02, -0.02, 0.3, 0.2, -0.2])
    with footpad.open("sim://right?homed=1&velocity=true", spec=spec, safety=LENIENT, q0=q0) as p:
        p.enable()
        for _ in range(500):
            p.read()
            p.command_force([0.0, 0.0, 0.0], gravity=True, q=p.twin.q)
            p.step()
        assert np.abs(p.twin.q - q0).max() < 1e-4


def test_garbage_collected_platform_zeroes_the_twin():
    """A platform dropped without close() still leaves zero effort (finalizer)."""
    import gc

    import footpad as fp

    p = fp.open("sim://right?homed=1", safety=LENIENT)
    twin = p.twin
    p.enable()
    p.command_effort([3.0, 0.0, 0.0, 0.0, 0.0])
    assert twin.effort[0] == 3.0
    del p
    gc.collect()
    assert np.all(twin.effort == 0.0)
