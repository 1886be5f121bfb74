"""Tests that kill mutants of footpad.safety.supervisor which the properties of
test_safety_core.py let through (see docs/testing.md, "Mutation testing").

Each expected number is worked out here by hand from the configuration's
inputs (margins, stiffness, damping, ratings), never read back from the
supervisor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from footpad.model.spec import PlatformSpec
from footpad.safety import SafetyConfig, Supervisor
from footpad.state import Fault, FaultCode, Mode, PlatformState

SPEC = PlatformSpec.paper("right")
LO = (-0.1465, -0.175, -80 * math.pi / 180)  # hard stops of d1, d2, theta (the paper's ranges)
HI = (0.1465, 0.175, 80 * math.pi / 180)
MARGIN = (0.015, 0.015, 5 * math.pi / 180)  # the default wall margins
K = (2000.0, 2000.0, 10.0)  # default wall stiffness
D = (40.0, 40.0, 0.2)  # default wall damping
CONT = (15.1, 15.1, 0.641)
PEAK = (45.3, 45.3, 1.923)
HOMED = np.ones(5, bool)

# no ramp, no watchdog, no stale check: one decision shows the wall alone
WALL_ONLY = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None)


def _state(q=None, dq=None, mode=Mode.ENABLED, seq=0, homed=HOMED, faults=()):
    return PlatformState(seq=seq, q=np.zeros(5) if q is None else np.asarray(q, float),
                         dq=np.zeros(5) if dq is None else np.asarray(dq, float), homed=homed, mode=mode,
                         faults=faults)


def _one(i, x, v, request, cfg=WALL_ONLY):
    q = np.zeros(5)
    dq = np.zeros(5)
    q[i], dq[i] = x, v
    req = np.zeros(5)
    req[i] = request
    d = Supervisor(SPEC, cfg).update(0.0, _state(q, dq), req)
    return d


# ---------------------------------------------------------------- the walls


def test_outward_request_halfway_into_the_upper_margin_is_halved_and_cancelled_by_the_spring():
    # d2 halfway into its upper margin (p = 7.5 mm), at rest, asking 30 N outward:
    # faded request 30 x (1 - 0.5) = 15 N, spring -2000 x 0.0075 = -15 N: 0 N.
    # (Fading the inward request instead gives +15 N toward the hard stop.)
    d = _one(1, HI[1] - 0.0075, 0.0, 30.0)
    assert d.effort[1] == pytest.approx(0.0, abs=1e-9)
    assert "wall:d2" in d.limits


def test_outward_request_halfway_into_the_lower_margin():
    # d1 at 7.5 mm inside its lower margin asking -30 N (outward): -15 + 15 = 0 N
    d = _one(0, LO[0] + 0.0075, 0.0, -30.0)
    assert d.effort[0] == pytest.approx(0.0, abs=1e-9)
    assert "wall:d1" in d.limits


def test_inward_request_is_not_faded():
    # d2 halfway into its upper margin asking -10 N (inward): -10 - 15 = -25 N
    assert _one(1, HI[1] - 0.0075, 0.0, -10.0).effort[1] == pytest.approx(-25.0)
    # d1 halfway into its lower margin asking +10 N (inward): 10 + 15 = 25 N
    assert _one(0, LO[0] + 0.0075, 0.0, 10.0).effort[0] == pytest.approx(25.0)


def test_quarter_into_the_margin_and_the_damper():
    # theta 1.25 deg into its upper margin (p = m / 4), moving outward at 0.5 rad/s, asking +1 Nm:
    # 1 x 0.75 - (10 x p + 0.2 x 0.5)
    p = MARGIN[2] / 4
    want = 0.75 - (10.0 * p + 0.1)
    assert _one(2, HI[2] - 3 * p, 0.5, 1.0).effort[2] == pytest.approx(want)
    # d1 moving outward (negative) near its lower stop, 3.75 mm in, asking nothing:
    # +(2000 x 0.00375 - 40 x (-0.2)) = 7.5 + 8 = 15.5 N
    assert _one(0, LO[0] + 0.015 - 0.00375, -0.2, 0.0).effort[0] == pytest.approx(15.5)


def test_damper_never_pulls_outward():
    # d2 in the upper margin moving inward fast: spring - damper would be positive; it is cut at 0
    # 2000 x 0.001 = 2 N inward spring, 40 x (-0.5) = -20 damper: -(2 - 20) = +18 -> min(0, 18) = 0
    assert _one(1, HI[1] - 0.014, -0.5, 0.0).effort[1] == pytest.approx(0.0, abs=1e-12)
    # the lower wall, mirrored: max(0, 2 - 20) = 0
    assert _one(0, LO[0] + 0.014, 0.5, 0.0).effort[0] == pytest.approx(0.0, abs=1e-12)


def test_at_and_beyond_the_hard_stop_the_outward_request_is_gone():
    # at the stop (p = m) the fade is 0: only the spring, -2000 x 0.015 = -30 N
    assert _one(1, HI[1], 0.0, 40.0).effort[1] == pytest.approx(-30.0)
    # past the stop the fade stays 0 (not negative): p = 0.02, -40 N
    assert _one(1, HI[1] + 0.005, 0.0, 40.0).effort[1] == pytest.approx(-40.0)
    assert _one(0, LO[0] - 0.005, 0.0, -40.0).effort[0] == pytest.approx(40.0)


def test_exactly_at_the_wall_and_outside_the_margin_the_request_passes():
    for x in (HI[1] - 0.015, 0.0, LO[1] + 0.015):
        d = _one(1, x, 0.0, 12.0)
        assert d.effort[1] == pytest.approx(12.0) and not any(s.startswith("wall") for s in d.limits)


def test_walls_off_or_zero_margin_pass_the_request():
    assert _one(1, HI[1], 0.0, 12.0, WALL_ONLY.replace(walls=False)).effort[1] == pytest.approx(12.0)
    no_d2 = WALL_ONLY.replace(wall_margin=(0.015, 0.0, 0.0873, 0.0, 0.0))
    assert _one(1, HI[1], 0.0, 12.0, no_d2).effort[1] == pytest.approx(12.0)


def test_zero_margin_means_no_wall_even_past_the_hard_stop():
    # a zero margin switches that joint's wall off: no fade, no spring, and no division by the margin,
    # even where the joint is already past its stop (a homing offset, a sensor glitch)
    no_d2 = WALL_ONLY.replace(wall_margin=(0.015, 0.0, 0.0873, 0.0, 0.0))
    for x, req in ((HI[1] + 0.005, 12.0), (LO[1] - 0.005, -12.0)):
        d = _one(1, x, 0.0, req, no_d2)
        assert d.effort[1] == pytest.approx(req) and "wall:d2" not in d.limits


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([0, 1, 2]), st.floats(0.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
       st.booleans())
def test_wall_effort_is_bounded_by_the_faded_request(i, frac, rel_req, rel_v, upper):
    """Oracle from the documented rule: inside the margin the outward part of
    the request is scaled by (1 - p / m) and the spring-damper only adds
    inward effort; so the applied effort is never more outward than the
    faded request, and never less inward than the inward request."""
    p = frac * MARGIN[i]
    r = rel_req * CONT[i]  # within the continuous rating: no clipping by the peak limit
    v = rel_v * 0.5
    if upper:
        x = HI[i] - MARGIN[i] + p
        faded = r * (1 - frac) if r > 0 else r
        a = _one(i, x, v, r).effort[i]
        assert a <= faded + 1e-9
    else:
        x = LO[i] + MARGIN[i] - p
        faded = r * (1 - frac) if r < 0 else r
        a = _one(i, x, v, r).effort[i]
        assert a >= faded - 1e-9


def test_walls_are_off_while_homing_but_on_while_centering():
    q = np.zeros(5)
    q[1] = HI[1]
    sup = Supervisor(SPEC, WALL_ONLY)
    d = sup.update(0.0, _state(q, mode=Mode.HOMING, homed=np.zeros(5, bool)), [0.0, 5.0, 0.0, 0.0, 0.0])
    assert d.effort[1] == pytest.approx(5.0) and "wall:d2" not in d.limits
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(q, mode=Mode.CENTERING), [0.0, 5.0, 0.0, 0.0, 0.0])
    assert d.effort[1] == pytest.approx(-30.0) and "wall:d2" in d.limits


def test_free_range_is_inside_the_walls():
    lo, hi = Supervisor(SPEC, WALL_ONLY).free_range()
    assert lo[:3] == pytest.approx((LO[0] + 0.015, LO[1] + 0.015, LO[2] + MARGIN[2]))
    assert hi[:3] == pytest.approx((HI[0] - 0.015, HI[1] - 0.015, HI[2] - MARGIN[2]))
    # passive joints keep their hard stops
    assert lo[3:] == pytest.approx(SPEC.joints.lower[3:]) and hi[3:] == pytest.approx(SPEC.joints.upper[3:])
    lo, hi = Supervisor(SPEC, WALL_ONLY.replace(walls=False)).free_range()
    assert lo == pytest.approx(SPEC.joints.lower) and hi == pytest.approx(SPEC.joints.upper)


# ---------------------------------------------------- watchdog and staleness


@pytest.mark.parametrize("mode", [Mode.ENABLED, Mode.HOMING, Mode.CENTERING])
def test_watchdog_trips_exactly_one_period_after_the_last_command(mode):
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None)  # 0.125: exact in binary
    homed = HOMED if mode is not Mode.HOMING else np.zeros(5, bool)
    sup = Supervisor(SPEC, cfg)
    sup.update(0.0, _state(mode=mode, homed=homed), [1.0, 0, 0, 0, 0])
    d = sup.tick(0.124, _state(mode=mode, seq=1, homed=homed))
    assert not d.faults
    d = sup.tick(0.125, _state(mode=mode, seq=2, homed=homed))  # one period: trips (>=, not >)
    assert [f.code for f in d.new_faults] == [FaultCode.WATCHDOG]
    assert "no command for 0.125 s (watchdog period 0.125 s)" in d.new_faults[0].cause
    assert np.all(d.effort == 0.0) and "fault" in d.limits and d.blocked


def test_a_late_command_trips_the_watchdog_too():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None))
    sup.update(0.0, _state(), [1.0, 0, 0, 0, 0])
    d = sup.update(0.125, _state(seq=1), [1.0, 0, 0, 0, 0])
    assert [f.code for f in d.new_faults] == [FaultCode.WATCHDOG] and np.all(d.effort == 0.0)


def test_watchdog_arms_only_with_a_command():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None))
    for k in range(5):  # enabled, ticking, nobody commands: no watchdog
        d = sup.tick(0.1 * k, _state(seq=k))
    assert not d.faults
    # a command while idle does not arm it either
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None))
    sup.update(0.0, _state(mode=Mode.IDLE), [1.0, 0, 0, 0, 0])
    d = sup.tick(0.5, _state(mode=Mode.ENABLED, seq=1))
    d = sup.tick(1.0, _state(mode=Mode.ENABLED, seq=2))
    assert not d.faults


def test_stale_telemetry_trips_exactly_at_its_period():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=0.25))
    sup.update(0.0, _state(seq=3), [1.0, 0, 0, 0, 0])
    assert not sup.tick(0.2499, _state(seq=3)).faults
    d = sup.tick(0.25, _state(seq=3))
    assert [f.code for f in d.new_faults] == [FaultCode.STALE_TELEMETRY]
    assert "no new telemetry sample for 0.250 s (limit 0.25 s)" in d.new_faults[0].cause


def test_a_new_sample_restarts_the_stale_timer():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=0.25))
    sup.update(0.0, _state(seq=0), [1.0, 0, 0, 0, 0])
    sup.tick(0.2, _state(seq=1))
    assert not sup.tick(0.4, _state(seq=1)).faults  # 0.2 s since the sample at 0.2
    assert sup.tick(0.45, _state(seq=1)).faults


def test_clock_going_backwards_counts_as_no_time():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None, walls=False))
    sup.update(1.0, _state(), [40.0, 0, 0, 0, 0])
    d = sup.tick(0.5, _state(seq=1))
    assert d.t == 1.0 and not d.faults
    assert sup.thermal[0] == 0.0  # nothing charged either


# ------------------------------------------------------------- ramp, thermal


def test_ramp_scales_linearly_from_entry():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.5, watchdog_period=None, stale_period=None))
    d = sup.update(0.0, _state(), [10.0, -4.0, 0.2, 0, 0])
    assert np.all(d.effort == 0.0) and d.ramp == 0.0 and "ramp" in d.limits
    d = sup.update(0.125, _state(seq=1), [10.0, -4.0, 0.2, 0, 0])
    assert d.ramp == pytest.approx(0.25) and d.effort[:3] == pytest.approx([2.5, -1.0, 0.05])
    d = sup.update(0.5, _state(seq=2), [10.0, -4.0, 0.2, 0, 0])
    assert d.ramp == 1.0 and d.effort[:3] == pytest.approx([10.0, -4.0, 0.2]) and "ramp" not in d.limits
    # leaving the effort mode and coming back ramps again from that entry
    sup.tick(0.6, _state(mode=Mode.IDLE, seq=3))
    d = sup.update(1.0, _state(seq=4), [10.0, 0, 0, 0, 0])
    assert d.ramp == 0.0 and d.effort[0] == 0.0
    d = sup.update(1.25, _state(seq=5), [10.0, 0, 0, 0, 0])
    assert d.effort[0] == pytest.approx(5.0)


def test_thermal_limit_tapers_from_peak_to_continuous():
    # d2: budget (45.3^2 - 15.1^2) x 1 s = 1824.16; taper over its last 10 % = 182.416
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None, walls=False, peak_duration=1.0)
    sup = Supervisor(SPEC, cfg)
    budget = 45.3**2 - 15.1**2
    sup.update(0.0, _state(), [0.0, 45.3, 0.0, 0, 0])
    # after 0.95 s at 45.3 N the energy is 0.95 x budget: x = 0.05 / 0.1 = 0.5
    d = sup.update(0.95, _state(seq=1), [0.0, 45.3, 0.0, 0, 0])
    want = math.sqrt(15.1**2 + budget * 0.5)
    assert d.effort[1] == pytest.approx(want) and "thermal:d2" in d.limits
    assert sup.thermal[1] == pytest.approx(0.95)
    assert sup.effort_bound()[1] == pytest.approx(want)
    # a request under the bound passes untouched
    sup2 = Supervisor(SPEC, cfg)
    d = sup2.update(0.0, _state(), [0.0, 20.0, 0.0, 0, 0])
    assert d.effort[1] == 20.0 and not d.limits
    # above peak from cold: "peak:", not "thermal:"
    d = Supervisor(SPEC, cfg).update(0.0, _state(), [0.0, -50.0, 0.0, 0, 0])
    assert d.effort[1] == pytest.approx(-45.3) and d.limits == ("peak:d2",)


def test_thermal_budget_recovers_below_continuous_and_never_goes_negative():
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None, walls=False, peak_duration=1.0)
    sup = Supervisor(SPEC, cfg)
    sup.update(0.0, _state(), [0.0, 45.3, 0.0, 0, 0])
    sup.update(0.5, _state(seq=1), [0.0, 0.0, 0.0, 0, 0])  # 0.5 s at peak: half the budget
    assert sup.thermal[1] == pytest.approx(0.5)
    # at zero effort the budget drains by 15.1^2 per second
    budget = 45.3**2 - 15.1**2
    sup.update(1.5, _state(seq=2), [0.0, 0.0, 0.0, 0, 0])
    assert sup.thermal[1] == pytest.approx((0.5 * budget - 15.1**2) / budget)
    sup.update(100.0, _state(seq=3), [0.0, 0.0, 0.0, 0, 0])
    assert sup.thermal[1] == 0.0


def test_no_thermal_budget_means_continuous_only():
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None, walls=False,
                       continuous=(10.0, 10.0, 0.5, 0, 0), peak=(10.0, 10.0, 0.5, 0, 0))
    sup = Supervisor(SPEC, cfg)
    d = sup.update(0.0, _state(), [0.0, 30.0, 0.0, 0, 0])
    assert d.effort[1] == pytest.approx(10.0) and sup.thermal[1] == 0.0


# ----------------------------------------------------- homing, gating, faults


def test_homing_bound_and_its_name():
    sup = Supervisor(SPEC, WALL_ONLY)
    d = sup.update(0.0, _state(mode=Mode.HOMING, homed=np.zeros(5, bool)), [8.9, -9.5, 0.2, 0, 0])
    # 1.5 x seek effort (6 N, 6 N, 0.3 Nm) = 9 N, 9 N, 0.45 Nm
    assert d.effort[:3] == pytest.approx([8.9, -9.0, 0.2])
    assert d.limits == ("homing:d2",)


def test_not_homed_blocks_outside_homing_and_names_it():
    homed = np.array([True, False, True, True, True])
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(homed=homed), [1.0, 1.0, 0.1, 0, 0])
    assert np.all(d.effort == 0.0) and d.limits == ("not_homed",) and d.blocked


def test_disabled_is_named_only_when_something_was_asked():
    sup = Supervisor(SPEC, WALL_ONLY)
    assert sup.update(0.0, _state(mode=Mode.IDLE), np.zeros(5)).limits == ()
    d = sup.update(0.0, _state(mode=Mode.IDLE), [0.0, 0.0, 0.1, 0, 0])
    assert d.limits == ("disabled",) and np.all(d.effort == 0.0) and d.blocked


def test_non_finite_state_latches_a_sensor_fault():
    q = np.zeros(5)
    q[2] = math.nan
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(q=q), [1.0, 0, 0, 0, 0])
    assert [f.code for f in d.new_faults] == [FaultCode.SENSOR] and np.all(d.effort == 0.0)
    dq = np.zeros(5)
    dq[0] = math.inf
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(dq=dq), [1.0, 0, 0, 0, 0])
    assert [f.code for f in d.new_faults] == [FaultCode.SENSOR]
    # a NaN on a passive joint is not the supervisor's business
    q = np.zeros(5)
    q[4] = math.nan
    assert not Supervisor(SPEC, WALL_ONLY).update(0.0, _state(q=q), [1.0, 0, 0, 0, 0]).faults


def test_velocity_threshold_is_strict_and_watches_homed_joints_only():
    cfg = WALL_ONLY.replace(velocity_threshold=(0.5, 0.5, 2.0, 1.0, 1.0))
    dq = np.zeros(5)
    dq[1] = 0.5  # equal to the threshold: not above
    assert not Supervisor(SPEC, cfg).update(0.0, _state(dq=dq), [0, 1.0, 0, 0, 0]).faults
    dq[1] = -0.5001
    d = Supervisor(SPEC, cfg).update(0.0, _state(dq=dq), [0, 1.0, 0, 0, 0])
    assert [(f.code, f.axis) for f in d.new_faults] == [(FaultCode.VELOCITY, 1)]
    assert "d2 speed 0.5 above threshold 0.5" in d.new_faults[0].cause
    assert "velocity" in d.limits and "brake" in d.limits
    # the brake: -20 x (-0.5001) = +10.002 N, within the continuous rating
    assert d.effort[1] == pytest.approx(10.002) and d.braking
    # an unhomed joint may move fast while homing
    homed = np.array([True, False, True, True, True])
    d = Supervisor(SPEC, cfg).update(0.0, _state(dq=dq, mode=Mode.HOMING, homed=homed), [0, 1.0, 0, 0, 0])
    assert not d.faults


def test_brake_is_bounded_by_the_continuous_rating_and_releases():
    cfg = WALL_ONLY.replace(velocity_threshold=(0.5, 0.5, 2.0, 1.0, 1.0))
    sup = Supervisor(SPEC, cfg)
    dq = np.zeros(5)
    dq[0] = 2.0
    d = sup.update(0.0, _state(dq=dq), [5.0, 0, 0, 0, 0])
    assert d.effort[0] == pytest.approx(-15.1)  # -20 x 2 = -40, bounded at the continuous 15.1 N
    dq[0] = 0.0021  # just above the release speed 0.002: -0.042 N
    assert sup.tick(0.001, _state(dq=dq, seq=1, mode=Mode.FAULTED)).effort[0] == pytest.approx(-0.042)
    dq[0] = 0.002  # at the release speed: let go
    d = sup.tick(0.002, _state(dq=dq, seq=2, mode=Mode.FAULTED))
    assert d.effort[0] == 0.0 and not d.braking and "brake" not in d.limits
    # a NaN speed never drives the brake
    dq[0] = math.nan
    assert sup.tick(0.003, _state(dq=dq, seq=3, mode=Mode.FAULTED)).effort[0] == 0.0


def test_estop_suppresses_the_brake():
    cfg = WALL_ONLY.replace(velocity_threshold=(0.5, 0.5, 2.0, 1.0, 1.0))
    sup = Supervisor(SPEC, cfg)
    dq = np.zeros(5)
    dq[0] = 1.0
    assert sup.update(0.0, _state(dq=dq), [5.0, 0, 0, 0, 0]).braking
    f = sup.estop(0.001, "pedal released")
    assert f.code is FaultCode.ESTOP and f.cause == "pedal released" and f.latched
    d = sup.tick(0.002, _state(dq=dq, seq=1, mode=Mode.FAULTED))
    assert np.all(d.effort == 0.0) and not d.braking


def test_zero_brake_damping_means_no_brake():
    cfg = WALL_ONLY.replace(velocity_threshold=(0.5, 0.5, 2.0, 1.0, 1.0), brake_damping=(0.0,) * 5)
    dq = np.zeros(5)
    dq[0] = 1.0
    d = Supervisor(SPEC, cfg).update(0.0, _state(dq=dq), [5.0, 0, 0, 0, 0])
    assert np.all(d.effort == 0.0) and not d.braking


def test_faulted_mode_alone_blocks():
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(mode=Mode.FAULTED), [5.0, 0, 0, 0, 0])
    assert np.all(d.effort == 0.0) and "fault" in d.limits and not d.faults


def test_latch_is_idempotent_per_code_and_axis():
    sup = Supervisor(SPEC)
    a = sup.latch(FaultCode.DEVICE, "first", 1.0, axis=1)
    assert sup.latch(FaultCode.DEVICE, "second", 2.0, axis=1) is a
    sup.latch(FaultCode.DEVICE, "other axis", 3.0, axis=2)
    assert [(f.cause, f.axis) for f in sup.faults] == [("first", 1), ("other axis", 2)]


def test_reported_faults_mirror_only_latched_ones_once():
    sup = Supervisor(SPEC, WALL_ONLY)
    transient = Fault(FaultCode.DEVICE, "over-temperature warning", 0.0, latched=False)
    latched = Fault(FaultCode.LINK_LOSS, "link lost", 0.0)
    d = sup.update(0.0, _state(faults=(transient,)), [1.0, 0, 0, 0, 0])
    assert not d.faults and d.effort[0] == pytest.approx(1.0)
    d = sup.update(0.001, _state(seq=1, faults=(latched, latched)), [1.0, 0, 0, 0, 0])
    assert d.faults == (latched,) and d.new_faults == (latched,)
    d = sup.update(0.002, _state(seq=2, faults=(latched,)), [1.0, 0, 0, 0, 0])
    assert d.faults == (latched,) and d.new_faults == ()


def test_clear_faults_resets_request_and_timers():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=0.25))
    sup.update(0.0, _state(), [3.0, 0, 0, 0, 0])
    assert sup.tick(0.3, _state(seq=0)).faults
    sup.clear_faults(1.0)
    assert sup.faults == ()
    d = sup.tick(1.1, _state(seq=1))  # re-entered: nothing held from before the fault
    assert not d.faults and np.all(d.effort == 0.0) and np.all(d.requested == 0.0)
    assert sup.last is d


def test_decision_blocked_property():
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(), [1.0, 0, 0, 0, 0])
    assert not d.blocked and d.limits == () and d.ramp == 1.0 and not d.braking


# ------------------------------------- survivors of the first mutation run


def test_fault_records_carry_cause_and_time():
    sup = Supervisor(SPEC)
    f = sup.estop(2.5)
    assert (f.code, f.cause, f.t, f.axis, f.latched) == (FaultCode.ESTOP, "software e-stop", 2.5, None, True)
    q = np.zeros(5)
    q[0] = math.nan
    d = Supervisor(SPEC, WALL_ONLY).update(1.5, _state(q=q), [1.0, 0, 0, 0, 0])
    assert d.new_faults[0].cause == "joint state contains NaN or inf" and d.new_faults[0].t == 1.5


def test_fault_messages_measure_from_the_last_command_and_sample():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None))
    sup.update(10.0, _state(), [1.0, 0, 0, 0, 0])
    d = sup.tick(10.25, _state(seq=1))
    assert "no command for 0.250 s (watchdog period 0.125 s)" in d.new_faults[0].cause
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=0.25))
    sup.update(10.0, _state(seq=4), [1.0, 0, 0, 0, 0])
    d = sup.tick(10.5, _state(seq=4))
    assert "no new telemetry sample for 0.500 s (limit 0.25 s)" in d.new_faults[0].cause


def test_a_tick_keeps_the_held_request_of_a_homed_platform():
    sup = Supervisor(SPEC, WALL_ONLY)
    sup.update(0.0, _state(), [2.0, -3.0, 0.1, 0, 0])
    d = sup.tick(0.01, _state(seq=1))
    assert d.effort[:3] == pytest.approx([2.0, -3.0, 0.1]) and d.limits == ()


def test_clear_faults_forgets_the_request_even_while_idle():
    sup = Supervisor(SPEC, WALL_ONLY)
    sup.update(0.0, _state(), [2.0, 0, 0, 0, 0])
    sup.estop(0.01)
    sup.clear_faults(0.02)
    d = sup.tick(0.03, _state(seq=1, mode=Mode.IDLE))
    assert np.all(d.requested == 0.0) and d.limits == ()  # nothing held: not even "disabled"


def test_braking_flag_is_false_not_just_falsy_and_theta_brakes():
    cfg = WALL_ONLY.replace(velocity_threshold=(0.5, 0.5, 2.0, 1.0, 1.0))
    sup = Supervisor(SPEC, cfg)
    dq = np.zeros(5)
    dq[2] = 3.0  # theta above its threshold: brake -0.1 x 3 = -0.3 Nm (within 0.641)
    d = sup.update(0.0, _state(dq=dq), [0, 0, 0.2, 0, 0])
    assert d.braking is True and d.effort[2] == pytest.approx(-0.3)
    d = sup.tick(0.001, _state(seq=1, mode=Mode.FAULTED))  # stopped: no brake
    assert d.braking is False and np.all(d.effort == 0.0)


def test_limits_are_named_only_when_they_cut():
    # exactly at a bound the request passes and no limit is named
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(mode=Mode.HOMING, homed=np.zeros(5, bool)), [9.0, 0, 0, 0, 0])
    assert d.effort[0] == 9.0 and d.limits == ()
    d = Supervisor(SPEC, WALL_ONLY.replace(walls=False)).update(0.0, _state(), [45.3, 0, 0, 0, 0])
    assert d.effort[0] == 45.3 and d.limits == ()


def test_a_small_thermal_budget_still_allows_peak():
    # peak 10.01 N over continuous 10 N for 1 s: a budget of 0.2001 N^2 s (below 1), peak from cold
    cfg = WALL_ONLY.replace(walls=False, continuous=(10.0, 10.0, 0.5, 0, 0), peak=(10.01, 10.01, 0.5, 0, 0),
                            peak_duration=1.0)
    d = Supervisor(SPEC, cfg).update(0.0, _state(), [20.0, 0, 0, 0, 0])
    assert d.effort[0] == pytest.approx(10.01) and d.limits == ("peak:d1",)


# ------------------------------------------- check(): the per-sample half of a decision


def _check(sup, t, st):
    return sup.check(t, st.mode, st.seq, st.q.tolist(), st.dq.tolist(), [bool(h) for h in st.homed])


def test_check_latches_the_watchdog_one_period_after_the_last_command_and_is_no_command():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=None))
    sup.update(0.0, _state(), [1.0, 0, 0, 0, 0])
    assert _check(sup, 0.124, _state(seq=1)) == ()
    (f,) = _check(sup, 0.125, _state(seq=2))  # the check at 0.124 did not feed the watchdog
    assert f.code is FaultCode.WATCHDOG and f.t == 0.125 and f.latched
    assert "no command for 0.125 s (watchdog period 0.125 s)" in f.cause
    assert _check(sup, 0.125, _state(seq=2)) == ()  # idempotent: latched once
    d = sup.tick(0.125, _state(seq=2))  # the decision on the same sample repeats the checks
    assert [g.code for g in d.faults] == [FaultCode.WATCHDOG] and d.blocked and np.all(d.effort == 0.0)


def test_check_latches_stale_telemetry_and_sensor_faults():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=0.25))
    sup.update(0.0, _state(seq=3), [1.0, 0, 0, 0, 0])
    assert _check(sup, 0.2, _state(seq=3)) == ()
    (f,) = _check(sup, 0.25, _state(seq=3))
    assert f.code is FaultCode.STALE_TELEMETRY and f.t == 0.25
    q = np.zeros(5)
    q[1] = math.nan
    (f,) = _check(Supervisor(SPEC, WALL_ONLY), 0.0, _state(q=q))
    assert f.code is FaultCode.SENSOR and f.cause == "joint state contains NaN or inf"


def test_check_outside_an_effort_mode_latches_nothing():
    q = np.zeros(5)
    q[0] = math.nan
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=0.125, stale_period=0.25))
    assert _check(sup, 0.0, _state(q=q, mode=Mode.IDLE)) == ()
    assert _check(sup, 10.0, _state(q=q, mode=Mode.IDLE)) == ()
    assert sup.tick(10.0, _state(mode=Mode.IDLE)).faults == ()


def test_check_advances_the_clock_and_charges_the_thermal_budget():
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None, walls=False, peak_duration=1.0)
    sup = Supervisor(SPEC, cfg)
    sup.update(0.0, _state(), [0.0, 45.3, 0.0, 0, 0])
    assert _check(sup, 0.25, _state(seq=1)) == ()
    assert sup.thermal[1] == pytest.approx(0.25)  # 0.25 s held at peak: a quarter of the budget
    assert _check(sup, 0.1, _state(seq=2)) == ()  # backwards: no time, nothing charged
    assert sup.thermal[1] == pytest.approx(0.25)
    d = sup.tick(0.5, _state(seq=3))
    assert sup.thermal[1] == pytest.approx(0.5) and d.t == 0.5
    assert d.effort[1] == pytest.approx(45.3)  # half the budget: still peak (taper over the last 10 %)


# ------------------------------------------- a new supervisor, a disable, reported faults


def test_a_new_supervisor_holds_nothing():
    sup = Supervisor(SPEC)
    assert sup.spec is SPEC and sup.config == SafetyConfig() and sup.last is None
    d = sup.tick(0.0, _state(mode=Mode.IDLE))  # nobody asked for anything: nothing is "disabled"
    assert d.limits == () and np.all(d.requested == 0.0) and np.all(d.effort == 0.0)
    assert d.braking is False and d.ramp == 1.0 and not d.blocked


def test_a_disable_forgets_the_request():
    sup = Supervisor(SPEC, WALL_ONLY)
    assert sup.update(0.0, _state(), [10.0, 0, 0, 0, 0]).effort[0] == pytest.approx(10.0)
    d = sup.tick(0.01, _state(mode=Mode.IDLE, seq=1))
    assert np.all(d.effort == 0.0) and d.limits == ("disabled",) and d.ramp == 1.0 and d.braking is False
    # enabled again and only ticked: the 10 N from before the disable must not come back
    d = sup.tick(0.02, _state(seq=2))
    assert np.all(d.effort == 0.0) and np.all(d.requested == 0.0) and d.limits == ()


def test_reported_latched_faults_are_mirrored_per_code_and_axis():
    sup = Supervisor(SPEC, WALL_ONLY)
    link = Fault(FaultCode.LINK_LOSS, "link lost", 0.0)
    device = Fault(FaultCode.DEVICE, "amplifier fault", 0.0)  # same axis (None), another code
    d = sup.update(0.0, _state(faults=(link, device)), [1.0, 0, 0, 0, 0])
    assert d.faults == (link, device) and np.all(d.effort == 0.0) and d.ramp == 1.0
    v0 = Fault(FaultCode.VELOCITY, "d1 too fast", 0.0, axis=0)
    v1 = Fault(FaultCode.VELOCITY, "d2 too fast", 0.0, axis=1)  # same code, another axis
    d = Supervisor(SPEC, WALL_ONLY).update(0.0, _state(faults=(v0, v1)), [1.0, 0, 0, 0, 0])
    assert d.faults == (v0, v1)


def test_the_ramp_starts_at_the_first_decision_whatever_the_clock_reads():
    # platform clocks are monotonic, not zero at open: the first decision in an effort mode is the entry
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.5, watchdog_period=None, stale_period=None, walls=False))
    d = sup.update(100.0, _state(), [10.0, 0, 0, 0, 0])
    assert d.effort[0] == 0.0 and d.ramp == 0.0 and "ramp" in d.limits
    d = sup.update(100.25, _state(seq=1), [10.0, 0, 0, 0, 0])
    assert d.effort[0] == pytest.approx(5.0) and d.ramp == pytest.approx(0.5)
    assert sup.last is d


def test_a_disable_forgets_the_request_when_a_check_sees_the_re_enable_first():
    # the platform reports a sample's faults (check) before the decision on it: the check is the entry
    sup = Supervisor(SPEC, WALL_ONLY)
    sup.update(0.0, _state(), [10.0, 0, 0, 0, 0])
    sup.tick(0.01, _state(mode=Mode.IDLE, seq=1))
    assert _check(sup, 0.02, _state(seq=2)) == ()
    d = sup.tick(0.02, _state(seq=2))
    assert np.all(d.effort == 0.0) and np.all(d.requested == 0.0)
