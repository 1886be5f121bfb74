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

from conftest import LENIENT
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


def numeric_jacobian(q: np.ndarray, spec: PlatformSpec) -> np.ndarray:
    """Central differences of the tip position: independent of kinematics.jacobian."""
    J = np.zeros((3, 5))
    h = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = h
        J[:, i] = (kinematics.tip_position(q + dq, spec) - kinematics.tip_position(q - dq, spec)) / (2 * h)
    return J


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
