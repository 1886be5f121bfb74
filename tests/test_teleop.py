"""Tests of footpad.teleop: mapping, DS-modulated damping, passivity, J^T F, point-mass arm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from footpad.model import kinematics
from footpad.errors import CommandError, StateError
from footpad.model.spec import PlatformSpec
from footpad.teleop.arms.base import ArmBackend
from footpad.teleop.arms.point_mass import PointMassArm, Wall
from footpad.teleop.ds_impedance import (
    DSImpedanceConfig,
    DSImpedanceController,
    EnergyTank,
    ModulatedDamping,
    rotation_error,
)
from footpad.teleop.mapping import PLATFORM_TO_ROBOT, Omega, Upsilon, paper_preset
from footpad.teleop.rendering import AccelerationEstimator, force_effort

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)


# ------------------------------------------------------------------ mapping


_quaternions = st.tuples(finite, finite, finite, finite).filter(lambda v: sum(x * x for x in v) > 1e-2)
_scales = st.tuples(*[st.floats(0.05, 20.0) | st.floats(-20.0, -0.05)] * 3)


def _rotation_of(quat: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = np.asarray(quat) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@settings(max_examples=300, deadline=None)
@given(_quaternions, _scales, vec3, vec3, vec3)
def test_upsilon_inverse_of_one_point_is_the_matrix_inverse(quat, scale, p0, r0, x) -> None:  # type: ignore[no-untyped-def]
    """The one-point path (Cramer's rule on floats) agrees with ``M^-1`` from numpy (the
    (N, 3) path, and an independent ``np.linalg.solve``), and undoes the map."""
    up = Upsilon(rotation=_rotation_of(quat), scale=np.array(scale), platform_origin=p0, robot_origin=r0)
    one = up.inverse(x)
    assert one.shape == (3,)
    many = up.inverse(np.array([x, x]))
    ref = np.linalg.solve(up.matrix, x - r0) + p0
    tol = 1e-12 * (1.0 + np.abs(ref).max() + np.abs(x - r0).max() / min(abs(v) for v in scale))
    np.testing.assert_allclose(one, ref, rtol=0, atol=tol)
    np.testing.assert_allclose(many[1], ref, rtol=0, atol=tol)
    np.testing.assert_allclose(up(one), x, rtol=0, atol=1e-11 * (1.0 + np.abs(x).max() + np.abs(r0).max()))


def test_paper_preset_scales_position_by_five_and_z_force_by_a_fifth() -> None:
    tf = paper_preset("right", platform_origin=(0.01, 0.3, 0.28), robot_origin=(0.5, -0.3, 0.3))
    # platform +x (lateral) by 2 cm -> robot -y by 10 cm; +y (forward) 1 cm -> robot +x 5 cm; z 1 cm -> 5 cm
    x = np.array([0.03, 0.31, 0.29])
    assert np.allclose(tf.upsilon(x), [0.55, -0.40, 0.35])
    assert np.allclose(tf.upsilon.inverse(tf.upsilon(x)), x)
    # a robot force straight down (world z) of 10 N -> 2 N down on the foot; lateral unchanged
    assert np.allclose(tf.omega([0.0, 0.0, -10.0]), [0.0, 0.0, -2.0])
    assert np.allclose(tf.omega([0.0, -7.0, 0.0]), [7.0, 0.0, 0.0])  # robot -y is platform +x
    assert np.allclose(tf.omega([3.0, 0.0, 0.0]), [0.0, 3.0, 0.0])


def test_mapping_validation() -> None:
    with pytest.raises(CommandError):
        Upsilon(rotation=np.diag([1.0, 1.0, -1.0]))  # a reflection, not a rotation
    with pytest.raises(CommandError):
        Upsilon(scale=(1.0, 0.0, 1.0))
    with pytest.raises(CommandError):
        Omega(gain=(1.0, float("nan"), 1.0))
    with pytest.raises(CommandError):
        paper_preset("middle")  # type: ignore[arg-type]
    assert np.isclose(np.linalg.det(PLATFORM_TO_ROBOT), 1.0)


# ------------------------------------------------------- damping matrix


@settings(max_examples=150, deadline=None)
@given(f=vec3, l0=st.floats(1.0, 500.0), l1=st.floats(1.0, 500.0))
def test_damping_first_eigenvector_is_the_velocity_direction(f: np.ndarray, l0: float, l1: float) -> None:
    if np.linalg.norm(f) < 1e-3:
        return
    D = ModulatedDamping(l0, l1).update(f)
    e = f / np.linalg.norm(f)
    assert np.allclose(D, D.T, atol=1e-9)
    assert np.allclose(D @ e, l0 * e, rtol=1e-9, atol=1e-7)  # f/|f| is an eigenvector with eigenvalue l0
    # any direction orthogonal to f has eigenvalue l1
    o = np.cross(e, [1.0, 0.0, 0.0] if abs(e[0]) < 0.9 else [0.0, 1.0, 0.0])
    o /= np.linalg.norm(o)
    assert np.allclose(D @ o, l1 * o, rtol=1e-9, atol=1e-7)
    w = np.linalg.eigvalsh(D)
    assert w.min() > 0  # SPD
    assert np.allclose(sorted(w), sorted([l0, l1, l1]), rtol=1e-9, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(f=vec3, tiny=vec3)
def test_damping_keeps_its_basis_below_min_speed(f: np.ndarray, tiny: np.ndarray) -> None:
    if np.linalg.norm(f) < 1e-3:
        return
    damping = ModulatedDamping(100.0, 10.0)
    D1 = damping.update(f).copy()
    basis = damping.basis.copy()
    small = tiny / max(np.linalg.norm(tiny), 1e-12) * 0.9e-6  # |small| < 1e-6
    D2 = damping.update(small)
    assert np.array_equal(damping.basis, basis)
    assert np.array_equal(D2, D1)


def test_damping_rejects_bad_eigenvalues() -> None:
    with pytest.raises(CommandError):
        ModulatedDamping(0.0, 1.0)
    with pytest.raises(CommandError):
        ModulatedDamping(1.0, float("inf"))


# ----------------------------------------------------------------- controller


def test_controller_force_is_damping_times_velocity_error() -> None:
    ctl = DSImpedanceController(DSImpedanceConfig(l0=100.0, l1=20.0))
    x, v, target = np.zeros(3), np.array([0.1, 0.2, 0.0]), np.array([0.3, 0.0, 0.0])
    out = ctl.update(x, v, target, dt=0.002)
    f = target - x
    # D(f - v) with D having eigenvalue 100 along x and 20 in y, z
    expected = np.array([100.0 * (0.3 - 0.1), 20.0 * (0.0 - 0.2), 0.0])
    assert np.allclose(out.force, expected)
    assert np.allclose(out.xd_dot, f)


def test_rotation_error_is_the_axis_angle_of_rd_rt() -> None:
    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])

    assert np.allclose(rotation_error(rz(0.7), rz(0.2)), [0.0, 0.0, 0.5])
    assert np.allclose(rotation_error(np.eye(3), np.eye(3)), 0.0)
    e = rotation_error(rz(math.pi), np.eye(3))
    assert np.isclose(np.linalg.norm(e), math.pi) and np.isclose(abs(e[2]), math.pi)


def _chase_moving_attractor(ctl: DSImpedanceController, steps: int = 4000):
    """Drive a frictionless 1.5 kg point-mass arm (2 ms period) with ``ctl`` toward a
    Lissajous attractor; yields ``(arm period [s], arm state before the step, controller output)``."""
    arm = PointMassArm(mass=1.5, drag=0.0, period=0.002, substeps=4)
    for k in range(steps):
        t = k * arm.period
        target = np.array([0.5 * math.sin(3.0 * t), 0.4 * math.cos(2.0 * t), 0.2 * math.sin(5.0 * t)])
        s = arm.read()
        out = ctl.update(s.position, s.velocity, target, dt=arm.period)
        arm.command_force(out.force)
        arm.step()
        yield arm.period, s, out


def test_passive_controller_injects_no_more_energy_than_its_tank() -> None:
    """Free motion toward a moving attractor: the energy the controller puts into
    the arm through the non-conservative drive is bounded by the tank."""
    tank = EnergyTank(s_max=1.0, ds=0.05, dz=0.01)
    cfg = DSImpedanceConfig(l0=80.0, l1=80.0, passive=True, tank=tank)
    ctl = DSImpedanceController(cfg)
    s0 = ctl.tank.s  # type: ignore[union-attr]
    injected = 0.0  # work of the non-dissipative part: F.v + v^T D v
    work = 0.0
    dissipated = 0.0
    for period, s, out in _chase_moving_attractor(ctl):
        v = s.velocity
        work += out.power * period
        vdv = float(v @ out.damping @ v)
        dissipated += vdv * period
        injected += (out.power + vdv) * period
    s_end = ctl.tank.s  # type: ignore[union-attr]
    assert s_end >= 0.0
    # energy balance: what was injected came from the tank (initial level plus refills by dissipation)
    assert injected <= s0 - s_end + dissipated + 0.05 * s0
    # a non-passive controller on the same run would inject far more than the tank holds
    plain = DSImpedanceController(DSImpedanceConfig(l0=80.0, l1=80.0))
    inj2 = 0.0
    for period, s, out in _chase_moving_attractor(plain):
        inj2 += (out.power + float(s.velocity @ out.damping @ s.velocity)) * period
    assert inj2 > 5 * s0


# -------------------------------------------------------------- J^T F


@settings(max_examples=60, deadline=None)
@given(
    q=st.tuples(st.floats(-0.14, 0.14), st.floats(-0.17, 0.17), st.floats(-1.3, 1.3), st.floats(-0.4, 0.7),
                st.floats(-0.7, 0.7)).map(np.array),
    F=vec3,
)
def test_jt_omega_f_is_the_virtual_work_of_the_force(q: np.ndarray, F: np.ndarray) -> None:
    spec = PlatformSpec.paper("right")
    omega = paper_preset("right").omega
    Fp = omega(F)
    tau = force_effort(q, Fp, spec)
    h = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = h
        dx = (kinematics.tip_position(q + dq, spec) - kinematics.tip_position(q - dq, spec)) / (2 * h)
        assert math.isclose(tau[i], float(Fp @ dx), rel_tol=1e-5, abs_tol=1e-6)


def test_acceleration_estimator_follows_a_ramp_and_ignores_repeats() -> None:
    est = AccelerationEstimator(cutoff=20.0, n=1)
    for k in range(2000):
        t = k * 0.001
        a = est.update(t, [2.0 * t])  # dq = 2 t -> ddq = 2
        est.update(t, [2.0 * t])  # a repeated sample changes nothing
    assert np.allclose(a, 2.0, rtol=1e-3)


# ------------------------------------------------------------ point-mass arm


def test_point_mass_arm_implements_the_protocol_and_measures_wall_force() -> None:
    arm = PointMassArm(walls=[Wall(normal=(0.0, -1.0, 0.0), offset=-0.1)])  # wall at y = 0.1
    assert isinstance(arm, ArmBackend)
    for _ in range(2000):
        arm.command_force([0.0, 10.0, 0.0])
        arm.step()
    s = arm.read()
    assert np.allclose(s.force, [0.0, -10.0, 0.0], atol=0.05)  # the wall pushes back with what we push
    assert 0.1 < s.position[1] < 0.1 + 0.003
    with pytest.raises(CommandError):
        arm.command_force([np.nan, 0.0, 0.0])
    arm.close()
    with pytest.raises(StateError):
        arm.command_force([1.0, 0.0, 0.0])


def test_velocity_only_backend_refuses_force() -> None:
    arm = PointMassArm(control="velocity")
    with pytest.raises(StateError):
        arm.command_force([1.0, 0.0, 0.0])
    for _ in range(500):
        arm.command_velocity([0.1, 0.0, 0.0])
        arm.step()
    assert np.isclose(arm.read().velocity[0], 0.1, rtol=0.02)


def test_an_empty_tank_is_refilled_by_the_damping() -> None:
    """Target at the arm (no DS drive) and the arm moving: the damping dissipates
    v^T D v = 80 * 0.1^2 = 0.8 W, which the tank stores (alpha = 1 away from full),
    also from empty (a tank that stayed empty would gate the drive off for good)."""
    tank = EnergyTank(s_max=1.0, ds=0.05, dz=0.01)
    tank.s = 0.0
    ctl = DSImpedanceController(DSImpedanceConfig(l0=80.0, l1=80.0, passive=True, tank=tank))
    for _ in range(100):  # 0.2 s at 2 ms
        ctl.update(np.zeros(3), np.array([0.1, 0.0, 0.0]), np.zeros(3), dt=0.002)
    assert math.isclose(ctl.tank.s, 0.8 * 0.2, rel_tol=1e-9)  # type: ignore[union-attr]
    # a full tank stores nothing more
    full = EnergyTank(s_max=1.0, ds=0.05, dz=0.01)
    assert full.alpha() == 0.0 and full.s == 1.0


# ------------------------------------- equivalence: per-cycle float paths vs the matrix law
#
# The controller, the maps and the estimator compute on plain floats per cycle; these
# transcribe the law in numpy matrix form (module docstrings) and compare to ~1e-9.

unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quat = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(x * x for x in q) > 1e-2)


def _rot(q: tuple[float, float, float, float]) -> np.ndarray:
    x, y, z, w = np.asarray(q) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _skew(e: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])


def _rodrigues(e: np.ndarray) -> np.ndarray:
    a = float(np.linalg.norm(e))
    if a < 1e-12:
        return np.eye(3) + _skew(e)
    K = _skew(e / a)
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


class _ReferenceController:
    """The DS-impedance law in matrix form: Q from a QR of [f, previous basis] (Gram-Schmidt
    with positive diagonal), D = Q diag(l0, l1, l1) Q^T, F = -D v + l0 f or the tank variant."""

    def __init__(self, cfg: DSImpedanceConfig) -> None:
        self.cfg = cfg
        self.Q = np.eye(3)
        self.s = cfg.tank.s if cfg.passive else float("nan")
        self.tank = EnergyTank(cfg.tank.s_max, cfg.tank.ds, cfg.tank.dz) if cfg.passive else None

    def update(self, x, v, target, dt, R=None, w=None, Rd=None):  # type: ignore[no-untyped-def]
        c = self.cfg
        f = c.ds_gain * (target - x)
        if c.max_speed is not None and np.linalg.norm(f) > c.max_speed:
            f = f / np.linalg.norm(f) * c.max_speed
        if np.linalg.norm(f) > c.min_speed:
            B = self.Q.copy()
            B[:, 0] = f
            Q, Rr = np.linalg.qr(B)
            self.Q = Q * np.sign(np.diag(Rr))
        D = self.Q @ np.diag([c.l0, c.l1, c.l1]) @ self.Q.T
        if self.tank is None:
            F = -D @ v + c.l0 * f  # = D (f - v) while the basis follows f (D f = l0 f), not when it is held
        else:
            self.tank.s = self.s
            z = float(v @ f)
            F = -D @ v + c.l0 * self.tank.beta_r(z) * f
            sdot = self.tank.alpha() * float(v @ D @ v) - self.tank.beta_s(z) * c.l0 * z
            self.s = min(self.tank.s_max, max(0.0, self.s + sdot * dt))
        if c.max_force is not None and np.linalg.norm(F) > c.max_force:
            F = F / np.linalg.norm(F) * c.max_force
        T = np.zeros(3)
        if R is not None:
            T = c.orientation_stiffness * rotation_error(Rd, R) - c.orientation_damping * w
        return F, T, f, D, self.s


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    passive=st.booleans(),
    max_speed=st.one_of(st.none(), st.floats(0.05, 1.0)),
    max_force=st.one_of(st.none(), st.floats(5.0, 100.0)),
    qd=quat, q=quat,
)
def test_controller_update_equals_the_matrix_law(seed, passive, max_speed, max_force, qd, q) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    cfg = DSImpedanceConfig(l0=150.0, l1=300.0, max_speed=max_speed, max_force=max_force, passive=passive,
                            tank=EnergyTank(s_max=0.5, ds=0.05, dz=0.01))
    ctl, ref = DSImpedanceController(cfg), _ReferenceController(cfg)
    Rd, R = _rot(qd), _rot(q)
    for k in range(40):
        x, v, target, w = rng.normal(scale=0.2, size=(4, 3))
        if k % 7 == 3:
            target = x + 1e-8 * rng.normal(size=3)  # |f| below min_speed: the basis is held
        out = ctl.update(x, v, target, dt=0.002, R=R, w=w, R_desired=Rd)
        F, T, f, D, s = ref.update(x, v, target, 0.002, R, w, Rd)
        scale = 1.0 + float(np.abs(F).max())
        assert np.allclose(out.force, F, rtol=1e-9, atol=1e-9 * scale)
        assert np.allclose(out.torque, T, rtol=1e-9, atol=1e-9)
        assert np.allclose(out.xd_dot, f, rtol=1e-12, atol=1e-15)
        assert np.allclose(out.damping, D, rtol=1e-9, atol=1e-9 * cfg.l1)
        assert math.isclose(out.power, float(out.force @ v), rel_tol=1e-12, abs_tol=1e-12)
        if passive:
            assert math.isclose(out.tank, s, rel_tol=1e-9, abs_tol=1e-12)


@settings(max_examples=200, deadline=None)
@given(qd=quat, q=quat)
def test_rotation_error_exponentiates_back_to_rd_rt(qd, q) -> None:  # type: ignore[no-untyped-def]
    Rd, R = _rot(qd), _rot(q)
    e = rotation_error(Rd, R)
    assert np.linalg.norm(e) <= math.pi + 1e-12
    E = Rd @ R.T
    # at pi - d the axis' sign is decided from the antisymmetric part, of size 2 d: it can
    # only come out wrong (a rotation 2 d apart) where 2 d is at the rounding of E
    near_pi = math.pi - float(np.linalg.norm(e))
    assert np.allclose(_rodrigues(e), E, atol=max(1e-9, 4.0 * near_pi))
    v = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    angle = math.atan2(0.5 * float(np.linalg.norm(v)), 0.5 * (np.trace(E) - 1.0))
    if 1e-6 < angle < math.pi - 0.1:  # closer to pi, 1/sin amplifies the rounding of E
        assert np.allclose(e, angle * v / (2 * math.sin(angle)), rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("where", ["near pi", "near 0", "anywhere"])
def test_rotation_error_is_the_axis_angle_to_1e_9(where: str) -> None:
    """Rotations built from a known axis u and angle a (Rodrigues) give back a u
    to 1e-9 rad, also within 1e-14..1e-4 rad of pi and of 0.  (Found by
    hypothesis: the angle from acos of the trace and the axis taken with the
    antisymmetric part in it were off by up to 1.8e-3 rad just below pi.)"""
    rng = np.random.default_rng(7)
    for _ in range(3000):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        d = 10.0 ** rng.uniform(-14, -4)
        a = {"near pi": math.pi - d, "near 0": d, "anywhere": rng.uniform(0.0, math.pi)}[where]
        E = _rodrigues(a * u)
        assert np.allclose(rotation_error(E, np.eye(3)), a * u, rtol=0.0, atol=1e-9), (a, u)
        assert np.allclose(rotation_error(np.eye(3), E.T), a * u, rtol=0.0, atol=1e-9), (a, u)


@settings(max_examples=100, deadline=None)
@given(x=vec3, q=quat, s=st.tuples(st.floats(0.1, 10.0), st.floats(-10.0, -0.1), st.floats(0.1, 10.0)), p0=vec3, r0=vec3)
def test_maps_of_one_point_equal_the_matrix_form(x, q, s, p0, r0) -> None:  # type: ignore[no-untyped-def]
    R = _rot(q)
    up = Upsilon(rotation=R, scale=np.array(s), platform_origin=p0, robot_origin=r0)
    om = Omega(rotation=R, gain=np.array(s))
    assert np.allclose(up(x), R @ np.diag(s) @ (x - p0) + r0, rtol=1e-12, atol=1e-12)
    assert np.allclose(up(x), up(x[None, :])[0], rtol=1e-12, atol=1e-12)  # one point = the batch path
    assert np.allclose(om(x), np.diag(s) @ R.T @ x, rtol=1e-12, atol=1e-12)
    assert np.allclose(om(x), om(x[None, :])[0], rtol=1e-12, atol=1e-12)


def test_acceleration_estimator_equals_the_two_filters() -> None:
    rng = np.random.default_rng(3)
    est = AccelerationEstimator(cutoff=15.0)
    tau = 1.0 / (2 * math.pi * 15.0)
    v = a = None
    t = 0.0
    for k in range(300):
        t += 0.001 if k % 11 else 0.0  # a repeated sample now and then
        dq = rng.normal(size=5)
        out = est.update(t, dq)
        if v is None:
            v, a, t_last = dq.copy(), np.zeros(5), t
        elif t > t_last:
            dt = t - t_last
            alpha = dt / (dt + tau)
            v_new = v + alpha * (dq - v)
            a = a + alpha * ((v_new - v) / dt - a)
            v, t_last = v_new, t
        assert np.allclose(out, a, rtol=1e-12, atol=1e-12)
        assert np.array_equal(est.value, out)
