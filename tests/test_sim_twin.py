"""The pybullet twin (footpad.sim.twin.Twin) against the independent models.

Reference values come from footpad.model.kinematics (closed form of eq. 4) and the
Pinocchio model (footpad.model.dynamics); the twin runs pybullet's Featherstone
solver on the URDF, so agreement is a real check, not a tautology.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from footpad.model import kinematics
from footpad.model.dynamics import Dynamics
from footpad.errors import CommandError, StateError
from footpad.sim.foot import FootParams
from footpad.sim.sensors import ForceTorqueSensor, IncrementalEncoder, Potentiometer, VelocityEstimator
from footpad.sim.twin import SWITCH_TOLERANCE, Twin
from footpad.model.spec import PlatformSpec

pytestmark = pytest.mark.timeout(60)

RIGHT = PlatformSpec.paper("right")
LO = np.array(RIGHT.lower)
HI = np.array(RIGHT.upper)


def zero_gravity(spec: PlatformSpec) -> PlatformSpec:
    return spec.replace(inertia=dataclasses.replace(spec.inertia, gravity=(0.0, 0.0, 0.0)))


def five_dof(spec: PlatformSpec) -> PlatformSpec:
    """All five joints motorised (the 5-DoF design); roll/yaw get the pitch drive."""
    j = dataclasses.replace(spec.joints, actuated=(True,) * 5)
    r = spec.ratings
    nominal = r.nominal[:3] + (r.nominal[2],) * 2
    peak = r.peak[:3] + (r.peak[2],) * 2
    return spec.replace(joints=j, ratings=dataclasses.replace(r, nominal=nominal, peak=peak))


@pytest.fixture
def twin():
    tw = Twin(RIGHT)
    yield tw
    tw.close()


# ---------------------------------------------------------------- kinematics


@pytest.fixture(scope="module")
def shared_twin():
    tw = Twin(RIGHT)
    yield tw
    tw.close()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_tip_pose_matches_kinematics(shared_twin, u):
    q = LO + (HI - LO) * np.array(u)
    shared_twin.reset(q)
    pos, R = shared_twin.tip_pose()
    assert np.allclose(pos, kinematics.tip_position(q, RIGHT), atol=1e-6, rtol=0)
    assert np.allclose(R, kinematics.forward(q, RIGHT)[:3, :3], atol=1e-6, rtol=0)


def test_joint_state_is_what_reset_set(twin):
    q = np.array([0.05, -0.1, 0.4, 0.2, -0.3])
    twin.reset(q, dq0=np.array([0.1, 0, 0, 0, 0]))
    assert np.array_equal(twin.q, q)
    assert twin.dq[0] == 0.1


# ------------------------------------------------------------------ dynamics


@pytest.mark.parametrize("gravity", [False, True])
def test_d2_force_accelerates_as_mass_matrix_says(gravity):
    """a = M(q)^-1 (tau - g(q)) from Pinocchio against the twin.

    First physics step from rest (semi-implicit Euler: dq_1 = a(q_0) dt, no
    friction at rest): agreement to 1e-5 relative.  Over 20 ms: the twin
    against an independent fine-step integration of the Pinocchio model
    (with the same viscous friction): joint velocities within 2 % of the
    largest (the twin's 1 ms step is first order)."""
    spec = RIGHT if gravity else zero_gravity(RIGHT)
    dyn = Dynamics(spec)
    q = np.array([0.02, -0.03, 0.3, 0.1, -0.2])
    tau = np.array([0.0, 8.0, 0.0, 0.0, 0.0])
    expected = np.linalg.solve(dyn.mass_matrix(q), tau - dyn.gravity(q))
    assert abs(expected[1]) > 1.0  # the push really accelerates d2
    b = np.array(spec.joints.passive_friction)
    with Twin(spec) as tw:
        tw.reset(q)
        tw.apply_effort(tau)
        tw.step()
        a1 = tw.dq / tw.dt
        tw.step(19)
        v_twin = tw.dq
    assert np.allclose(a1, expected, rtol=0, atol=1e-5 * np.abs(expected).max())
    # and it is not the naive "F / total moving mass" answer
    naive = tau[1] / sum(link.mass for link in spec.inertia.links[1:])
    assert abs(a1[1] - naive) > 0.05 * abs(naive)
    # 20 ms, Pinocchio integrated with 0.05 ms semi-implicit Euler steps
    qm, vm, h = q.copy(), np.zeros(5), 5e-5
    for _ in range(400):
        vm = vm + h * dyn.forward_dynamics(qm, vm, tau - b * vm)
        qm = qm + h * vm
    speed = np.abs(vm).max()
    assert np.allclose(v_twin, vm, rtol=0, atol=0.02 * speed)


def test_gravity_compensation_holds_five_dof_pedal():
    """Every joint motorised: tau = g(q) from footpad.model.dynamics holds the
    pedal within 1e-4 (m / rad) for 1 s; without it the pedal falls."""
    spec = five_dof(RIGHT)
    dyn = Dynamics(spec)
    q0 = np.array([0.03, -0.05, 0.4, 0.15, -0.25])
    with Twin(spec) as tw:
        tw.reset(q0)
        for _ in range(1000):
            tw.apply_effort(dyn.gravity(tw.q))
            tw.step()
        drift = np.abs(tw.q - q0).max()
        assert drift < 1e-4
        tw.reset(q0)
        tw.step(1000)
        assert np.abs(tw.q - q0).max() > 1e-2


def test_gravity_compensation_holds_paper_pedal_at_passive_rest():
    """Paper platform (roll/yaw passive): find where the passive joints come
    to rest under compensation of the actuated ones, restart there at rest,
    and the pedal stays within 1e-4 (m / rad) for 1 s."""
    dyn = Dynamics(RIGHT)
    with Twin(RIGHT) as tw:
        tw.reset(np.array([0.0, 0.0, 0.3, 0.1, 0.1]))
        for _ in range(3000):  # settle
            tw.apply_effort(dyn.gravity(tw.q))
            tw.step()
        q_rest = tw.q
        tw.reset(q_rest)  # at rest: the slow friction-damped transients gone
        for _ in range(1000):
            tw.apply_effort(dyn.gravity(tw.q))
            tw.step()
        assert np.abs(tw.q - q_rest).max() < 1e-4


def test_passive_friction_is_viscous():
    """A passive joint spinning with no gravity slows as exp(-b t / I_eff)."""
    spec = zero_gravity(RIGHT)
    dyn = Dynamics(spec)
    q = np.array([0.0, 0.0, 0.0, 0.1, 0.0])
    with Twin(spec) as tw:
        tw.reset(q, dq0=np.array([0.0, 0.0, 0.0, 0.0, 1.0]))
        tw.step(50)
        v = tw.dq[4]
    # effective inertia seen by psi with every other joint free: 1 / (M^-1)_44
    i_eff = 1.0 / np.linalg.inv(dyn.mass_matrix(q))[4, 4]
    expected = np.exp(-RIGHT.joints.passive_friction[4] * 0.05 / i_eff)
    assert v == pytest.approx(expected, rel=0.05)
    assert v < 0.9  # friction acted


# ------------------------------------------------------- actuators and stops


def test_saturation_caps_effort(twin):
    applied = twin.apply_effort([100.0, -100.0, 5.0, 0.0, 0.0])
    k = RIGHT.drive.current_limit * RIGHT.drive.torque_constant
    r, n = RIGHT.drive.pulley_radius, RIGHT.drive.pitch_reduction
    expected = np.array([k / r, -k / r, k * n, 0, 0])
    assert np.allclose(applied, expected)
    assert np.allclose(twin.effort, expected)
    assert twin.saturated.tolist() == [True, True, True, False, False]
    assert twin.apply_effort([1.0, 0, 0, 0, 0]).tolist() == [1.0, 0, 0, 0, 0]
    assert not twin.saturated.any()


def test_saturated_effort_is_what_the_physics_feels():
    spec = zero_gravity(RIGHT)
    dyn = Dynamics(spec)
    q = spec.center
    with Twin(spec) as tw:
        tw.reset(q)
        tw.apply_effort([0.0, 1000.0, 0, 0, 0])
        tw.step(2)
        a = tw.dq / (2 * tw.dt)
    capped = np.linalg.solve(dyn.mass_matrix(q), np.array([0, spec.max_effort()[1], 0, 0, 0]))
    assert a[1] == pytest.approx(capped[1], rel=0.02)


def test_passive_entries_are_ignored_by_the_plant(twin):
    assert twin.apply_effort([0, 0, 0, 0.5, -0.5]).tolist() == [0.0] * 5


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 0, 0], [0, np.inf, 0, 0, 0], [1, 2, 3], np.zeros((5, 1)), "abc"])
def test_bad_effort_raises_and_applies_nothing(twin, bad):
    twin.apply_effort([1.0, 2.0, 0.1, 0, 0])
    with pytest.raises((CommandError, ValueError)):
        twin.apply_effort(bad)
    assert twin.effort.tolist() == [1.0, 2.0, 0.1, 0.0, 0.0]


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_hard_stops_hold_against_peak_effort(twin, axis):
    effort = np.zeros(5)
    effort[axis] = twin.max_effort[axis]
    twin.reset()
    twin.apply_effort(effort)
    twin.step(1500)
    assert twin.q[axis] == pytest.approx(HI[axis], abs=1e-4)
    twin.apply_effort(-effort)
    twin.step(1500)
    assert twin.q[axis] == pytest.approx(LO[axis], abs=1e-4)


def test_passive_joints_rest_on_their_stops_not_through_them(twin):
    twin.reset(np.array([0.0, 0.0, 0.0, 0.5, 0.0]))
    twin.step(3000)
    q = twin.q
    assert np.all(q >= LO - 1e-4) and np.all(q <= HI + 1e-4)


# ------------------------------------------------------------ limit switches


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_limit_switch_positions(twin, axis):
    hm = RIGHT.homing
    d, sp = hm.direction[axis], hm.switch_position[axis]
    q = np.array(RIGHT.center)
    q[axis] = sp - d * 10 * SWITCH_TOLERANCE  # just short of the switch
    twin.reset(q)
    assert not twin.limit_switches()[axis]
    q[axis] = sp
    twin.reset(q)
    assert twin.limit_switches()[axis]
    q[axis] = sp - d * 0.2 * (HI[axis] - LO[axis])
    twin.reset(q)
    assert not twin.limit_switches()[axis]


def test_switches_only_on_switched_joints(twin):
    for q in (LO, HI):
        twin.reset(q)
        sw = twin.limit_switches()
        assert not sw[3] and not sw[4]


@pytest.mark.parametrize("axis", [0, 1])
def test_seek_effort_closes_the_switch_at_the_stop(twin, axis):
    hm = RIGHT.homing
    effort = np.zeros(5)
    effort[axis] = hm.direction[axis] * hm.seek_effort[axis]
    twin.reset()
    twin.apply_effort(effort)
    for _ in range(3000):
        twin.step()
        if twin.limit_switches()[axis]:
            break
    assert twin.limit_switches()[axis]
    # closes within one period of travel of its position ...
    assert twin.q[axis] == pytest.approx(hm.switch_position[axis], abs=abs(twin.dq[axis]) * twin.dt + 1e-6)
    twin.step(500)  # ... and the stop there holds the joint
    assert twin.limit_switches()[axis]
    assert twin.q[axis] == pytest.approx(hm.switch_position[axis], abs=1e-4)


# ------------------------------------------------------------------ the foot


def test_foot_force_acts_at_the_tip_and_is_what_the_ft_reads():
    """5-DoF variant held by a stiff joint PD plus gravity compensation; the
    foot pushes.  At rest: the sole spring carries the leg force, the F/T
    sensor reads it (Mini40 resolution) and the ankle's couple, and the
    motors balance both, ``g(q) - tau = J_p(q)^T F + (0, 0, 0, tau_phi,
    tau_psi)`` (pybullet applies the force at the tip, with the sign "force
    on the pedal"; the ankle acts on roll and yaw only)."""
    spec = five_dof(RIGHT)
    dyn = Dynamics(spec)
    q0 = np.array([0.02, -0.04, 0.3, 0.1, -0.1])
    kp = np.array([3000.0, 3000.0, 30.0, 30.0, 30.0])
    kd = np.array([60.0, 60.0, 0.6, 0.3, 0.3])
    push = np.array([0.3, -0.3, -1.0])
    with Twin(spec) as tw:
        tw.reset(q0)
        tw.foot.push(push)
        tau = np.zeros(5)
        for _ in range(1500):
            q, dq = tw.q, tw.dq
            tau = tw.apply_effort(dyn.gravity(q) + kp * (q0 - q) - kd * dq)
            tw.step()
        assert not tw.saturated.any()
        assert np.abs(tw.dq).max() < 1e-4  # at rest
        F = tw.foot.force
        assert np.allclose(F, push, atol=1e-3)
        w = tw.wrench()
        res = np.array(RIGHT.force_sensor.resolution)
        assert np.allclose(w[:3], F, atol=0.5 * res[:3] + 1e-9)
        ankle = tw.foot.ankle_torques
        assert np.abs(ankle).max() > 10 * res[3:].max()  # the PD yields a little: the ankle holds the rest
        assert np.allclose(w[3:], tw.ankle_couple(), atol=0.5 * res[3:] + 1e-9)
        J = kinematics.jacobian(tw.q, spec)
        generalised = J.T @ F
        generalised[3:] += ankle
        assert np.allclose(dyn.gravity(tw.q) - tau, generalised, atol=2e-3)
        tw.foot.release()
        tw.step()
        assert np.allclose(tw.wrench(), 0.0)


def test_an_offset_sensor_reads_the_tip_force_with_its_lever_arm():
    """With the F/T origin offset from the tip (``force_sensor.offset`` ``o`` in Sigma_7),
    the sensor reads the tip's force and the ankle couple plus ``r x F``, ``r = -R o``
    from the sensor origin to the tip, ``R`` the tip frame's rotation (its quaternion
    and numpy's cross product here, pybullet's matrix and plain floats inside the twin)."""
    offset = (0.012, -0.025, 0.031)
    spec = dataclasses.replace(RIGHT, force_sensor=dataclasses.replace(RIGHT.force_sensor, offset=offset))
    with Twin(spec) as tw:
        tw.reset(np.array([0.01, -0.02, 0.25, 0.12, -0.08]))
        tw.foot.push([0.4, -0.7, -3.0])
        for _ in range(150):
            tw.step()
        # the tip frame's rotation when the foot's force was applied (the start of the last step)
        x, y, z, w = tw._foot_quat
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        _, R_now = tw.tip_pose()
        assert np.abs(R - R_now).max() < 1e-3  # one step apart
        F = np.array(tw._foot_force)
        r = -(R @ np.array(offset))
        expected = np.concatenate([F, np.cross(r, F) + np.array(tw.ankle_couple())])
        assert np.abs(np.cross(r, F)).max() > 0.01  # the lever arm matters here
        np.testing.assert_allclose(tw.true_wrench(), expected, rtol=0, atol=1e-8)  # pybullet: a float32 matrix
        res = np.array(spec.force_sensor.resolution)
        assert np.all(np.abs(tw.wrench() - expected) <= 0.5 * res + 1e-12)


def test_foot_tracks_a_scripted_target():
    with Twin(RIGHT, foot=FootParams(leg_stiffness=600.0)) as tw:
        tw.reset(np.array([0.0, 0.0, 0.3, 0.0, 0.0]))
        start = tw.tip
        target = start + np.array([0.0, 0.0, -0.03])
        tw.foot.track(lambda t: target)
        tw.step(2000)
        moved = tw.tip - start
        assert moved[2] < -0.015  # the pedal went most of the way down
        assert np.allclose(tw.wrench()[:3], tw.foot.force, atol=0.05)


def test_ft_bias_and_noise_are_seeded():
    a = Twin(RIGHT, seed=7, ft_noise=0.5, ft_bias=[1, 2, 3, 0, 0, 0])
    b = Twin(RIGHT, seed=7, ft_noise=0.5, ft_bias=[1, 2, 3, 0, 0, 0])
    c = Twin(RIGHT, seed=8, ft_noise=0.5, ft_bias=[1, 2, 3, 0, 0, 0])
    try:
        ra, rb, rc = [], [], []
        for _ in range(400):
            for tw, out in ((a, ra), (b, rb), (c, rc)):
                tw.step()
                out.append(tw.wrench())
        ra, rb, rc = np.array(ra), np.array(rb), np.array(rc)
        assert np.array_equal(ra, rb)
        assert not np.array_equal(ra, rc)
        assert np.allclose(ra.mean(axis=0)[:3], [1, 2, 3], atol=0.15)
        assert np.std(ra[:, 0]) == pytest.approx(0.5, rel=0.15)
        assert np.array_equal(a.wrench(), a.wrench())  # one sample per period
    finally:
        a.close(), b.close(), c.close()


def test_left_twin_has_no_ft_sensor():
    with Twin(PlatformSpec.paper("left")) as tw:
        assert np.all(np.isnan(tw.wrench()))


# ------------------------------------------------------------- independence


def test_two_twins_share_nothing():
    """A right twin driven hard next to a left twin: the left one moves
    exactly as a left twin alone does, and survives the right one closing."""
    q = np.array([0.0, 0.0, 0.2, 0.1, 0.0])
    with Twin(PlatformSpec.paper("left")) as alone:
        alone.reset(q)
        alone.step(100)
        reference = alone.q
    a, b = Twin(RIGHT), Twin(PlatformSpec.paper("left"))
    try:
        assert a.client != b.client
        a.reset(q)
        b.reset(q)
        a.apply_effort([10.0, 0, 0, 0, 0])
        a.foot.push([0, 0, -10.0])
        for _ in range(100):
            a.step()
            b.step()
        assert a.q[0] > 0.005
        assert np.array_equal(b.q, reference)
        assert b.effort.tolist() == [0.0] * 5
        assert np.all(np.isnan(b.wrench())) and np.all(np.isfinite(a.wrench()))
        a.close()
        b.step(10)  # b still runs with a gone
        assert b.t == pytest.approx(0.11)
    finally:
        a.close()
        b.close()


def test_same_inputs_same_trajectory():
    runs = []
    for _ in range(2):
        with Twin(RIGHT, seed=3) as tw:
            tw.foot.push([0.0, 1.0, -5.0])
            for k in range(300):
                tw.apply_effort([np.sin(k * 0.01), 0.5, 0.01, 0, 0])
                tw.step()
            runs.append(tw.q)
    assert np.array_equal(runs[0], runs[1])


def test_close_zeroes_effort_and_is_idempotent():
    tw = Twin(RIGHT)
    tw.apply_effort([5.0, 5.0, 0.2, 0, 0])
    tw.close()
    assert tw.effort.tolist() == [0.0] * 5
    tw.close()
    with pytest.raises(StateError):
        tw.step()
    with pytest.raises(StateError):
        tw.apply_effort(np.zeros(5))


# -------------------------------------------------------------- sensor units


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.sampled_from([1.0, -1.0]), st.integers(-10**6, 10**6))
def test_encoder_quantises_to_its_scale(q_ref, q, sign, counts0):
    scale = RIGHT.sensing.scale[1]
    enc = IncrementalEncoder(scale, sign, power_up_position=0.01, power_up_counts=counts0)
    raw = enc.read(q)
    assert raw / (scale * sign) == pytest.approx(round(raw / (scale * sign)), abs=1e-6)  # whole counts
    enc.reference(q_ref, 0.1465)
    assert enc.read(q_ref) == pytest.approx(0.1465)
    got = enc.read(q)
    steps = (got - 0.1465) / scale
    assert steps == pytest.approx(round(steps), abs=1e-6)
    assert abs((got - 0.1465) - (q - q_ref)) <= scale * (1 + 1e-6)


@settings(max_examples=100, deadline=None)
@given(st.floats(-1.0, 1.5))
def test_potentiometer_quantises_and_clips(q):
    pot = Potentiometer(RIGHT.sensing.scale[3], RIGHT.sensing.adc_bits, RIGHT.center[3])
    got = pot.read(q)
    if pot.low <= q <= pot.low + pot.scale * 4095:
        assert abs(got - q) <= 0.5 * pot.scale + 1e-12
    code = (got - pot.low) / pot.scale
    assert code == pytest.approx(round(code), abs=1e-6) and 0 <= round(code) <= 4095


def test_velocity_estimator_converges_to_the_slope():
    est = VelocityEstimator(dt=0.001)
    v = None
    for k in range(400):
        v = est.update(np.full(5, 0.2 * k * 0.001))
    assert np.allclose(v, 0.2, rtol=1e-3)


def test_ft_quantises_and_clips():
    ft = ForceTorqueSensor.from_spec(RIGHT, np.random.default_rng(0))
    w = ft.measure(np.array([0.011, 0.0, 300.0, 0.0, 0.0, 0.0]))
    assert w[0] == pytest.approx(0.02)
    assert w[2] == RIGHT.force_sensor.full_scale[2] and ft.saturated


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1.5, 1.5), min_size=5, max_size=5),
    st.lists(st.integers(-5000, 5000), min_size=5, max_size=5),
)
def test_joint_sensors_fast_path_matches_the_sensor_classes(q, counts):
    from footpad.sim.sensors import JointSensors

    q0 = np.array(RIGHT.center)
    js = JointSensors(RIGHT, q0, 0.001, tuple(counts))
    js.reference(1, 0.01, 0.175)
    js.sample(list(q))
    assert np.array_equal(js.measured(), js.read(q))
    enc = IncrementalEncoder(RIGHT.sensing.scale[0], RIGHT.sensing.sign[0], q0[0], counts[0])
    assert js.measured()[0] == enc.read(q[0])


def test_pre_step_hook_applies_external_forces_every_physics_step():
    """A constant 10 N along d1's axis through a pre-step hook, 2 substeps
    per period, no gravity: the carriage accelerates as M^-1 J^T F says."""
    spec = zero_gravity(RIGHT)
    dyn = Dynamics(spec)
    q = np.array(spec.center)
    F = np.array([0.0, 10.0, 0.0])
    with Twin(spec, substeps=2) as tw:
        tw.reset(q)
        calls = []

        def push(twin):
            calls.append(twin.t)
            pb = twin.pybullet
            pb.applyExternalForce(twin.body, twin.tip_link, F.tolist(), twin.tip.tolist(), pb.WORLD_FRAME,
                                  physicsClientId=twin.client)

        tw.add_pre_step(push)
        tw.step(1)
        a = tw.dq / tw.dt
        tw.remove_pre_step(push)
        tw.step(1)
    assert len(calls) == 2
    expected = np.linalg.solve(dyn.mass_matrix(q), kinematics.jacobian(q, spec).T @ F)
    assert np.allclose(a, expected, rtol=0, atol=1e-3 * np.abs(expected).max())


def test_reset_refuses_positions_beyond_the_stops(twin):
    with pytest.raises(CommandError, match="theta"):
        twin.reset(np.array([0.0, 0.0, 2.0, 0.0, 0.0]))
    with pytest.raises(CommandError, match="q0"):
        Twin(RIGHT, q0=[0.5, 0, 0, 0, 0])


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_twin_urdf_is_the_same_model_as_pinocchios(u):
    """The URDF the twin loads (pybullet=True, compact=True), read by
    Pinocchio, has the default URDF's tip, mass matrix and gravity."""
    import pinocchio as pin

    from footpad.model.urdf import TIP_LINK, urdf_string

    q = LO + (HI - LO) * np.array(u)
    out = []
    for kw in ({}, {"pybullet": True, "compact": True}):
        model = pin.buildModelFromXML(urdf_string(RIGHT, **kw))
        model.gravity.linear = np.array(RIGHT.inertia.gravity)
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        tip = data.oMf[model.getFrameId(TIP_LINK)].translation.copy()
        M = pin.crba(model, data, q)
        out.append((tip, np.triu(M) + np.triu(M, 1).T, pin.computeGeneralizedGravity(model, data, q).copy()))
    (t0, M0, g0), (t1, M1, g1) = out
    assert np.allclose(t0, kinematics.tip_position(q, RIGHT), atol=1e-9)
    assert np.allclose(t1, t0, atol=1e-9)
    assert np.allclose(M1, M0, rtol=1e-7, atol=1e-10)
    assert np.allclose(g1, g0, rtol=1e-7, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.floats(-0.05, 0.05), min_size=5, max_size=5), min_size=2, max_size=30),
       st.integers(1, 3))
def test_joint_sensors_velocity_is_the_firmware_filter_of_the_measured_q(moves, n):
    """JointSensors' per-period velocity (its own plain-float fast path) equals
    :class:`VelocityEstimator` fed with the measured positions, and a referencing
    jump of the reading does not show up as a velocity spike."""
    from footpad.sim.sensors import JointSensors

    q0 = np.array(RIGHT.center)
    js = JointSensors(RIGHT, q0, 0.001)
    est = VelocityEstimator(dt=0.001)
    est.update(js.measured())
    q = q0.copy()
    for k, dq in enumerate(moves):
        q = q + np.array(dq)
        if k == len(moves) // 2:
            here = q - np.array(dq)  # the true position now, before this period's move
            js.reference(0, float(here[0]), 0.5)  # the reading jumps by about 0.5 m ...
            est.rebase(js.read(here))  # ... which the filter must not see as motion
        js.sample(q.tolist(), n)
        expected = est.update(js.measured(), n)
        assert np.allclose(js.velocity(), expected, rtol=1e-9, atol=1e-9)
