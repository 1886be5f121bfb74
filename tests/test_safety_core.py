"""Property and example tests of the pure safety state machine (footpad.safety.supervisor).

The invariants are checked against the spec's numbers and against histories
recomputed here (sliding-window I^2 t sums), not against the supervisor's own
internal state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from footpad.errors import SpecError
from footpad.safety.supervisor import SafetyConfig, Supervisor
from footpad.model.spec import PlatformSpec
from footpad.state import Fault, FaultCode, Mode, PlatformState

SPEC = PlatformSpec.paper("right")
ACT = [0, 1, 2]
PEAK = np.array(SPEC.ratings.peak)
CONT = np.array(SPEC.ratings.nominal)
LO = np.array(SPEC.joints.lower)
HI = np.array(SPEC.joints.upper)
# a short peak duration so the thermal budget is really exercised in a few steps
PEAK_DURATION = 0.5
TAPER = 0.1
CFG = SafetyConfig(peak_duration=PEAK_DURATION, thermal_taper=TAPER, watchdog_period=0.1, stale_period=0.1,
                   ramp_time=0.2)
BUDGET = (PEAK**2 - CONT**2) * PEAK_DURATION
MARGIN = np.array(CFG.wall_margin)
VTHR = 3.0 * np.array(SPEC.joints.velocity_limit)
BRAKE = np.array(CFG.brake_damping)
MAX_DT = TAPER * PEAK_DURATION  # the documented cycle bound for the thermal guarantee

EFFORT_MODES = (Mode.ENABLED, Mode.HOMING, Mode.CENTERING)

finite = st.floats(allow_nan=False, allow_infinity=False)


MODES = [Mode.ENABLED] * 6 + [Mode.CENTERING, Mode.HOMING, Mode.IDLE, Mode.FAULTED]


@st.composite
def step(draw, vel_scale=0.9, events=True):
    """One cycle: time step, mode (mostly ENABLED), homed flags, joint state
    (speeds mostly below the threshold, sometimes above), request, events."""
    dt = draw(st.floats(0.0, MAX_DT))
    mode = draw(st.sampled_from(MODES))
    homed = draw(st.booleans()) if draw(st.integers(0, 9)) == 0 else True
    fast = draw(st.integers(0, 19)) == 0
    q = np.zeros(5)
    dq = np.zeros(5)
    for i in ACT:
        span = HI[i] - LO[i]
        zone = draw(st.sampled_from(["any", "upper", "lower"]))  # walls get half of the samples
        if zone == "any":
            q[i] = draw(st.floats(LO[i] - 0.02 * span, HI[i] + 0.02 * span))
        elif zone == "upper":
            q[i] = draw(st.floats(HI[i] - 1.5 * MARGIN[i], HI[i] + 0.2 * MARGIN[i]))
        else:
            q[i] = draw(st.floats(LO[i] - 0.2 * MARGIN[i], LO[i] + 1.5 * MARGIN[i]))
        scale = 1.5 if fast else vel_scale
        dq[i] = draw(st.floats(-scale * VTHR[i], scale * VTHR[i]))
    req = np.zeros(5)
    for i in ACT:
        req[i] = draw(st.floats(-2.0 * PEAK[i], 2.0 * PEAK[i]))
    kind = draw(st.sampled_from(["cmd", "cmd", "tick"]))
    event = draw(st.sampled_from([None] * 20 + ["clear", "estop"])) if events else None
    fresh = draw(st.booleans()) if draw(st.integers(0, 9)) == 0 else True
    repeat = draw(st.integers(1, 40))  # held for this many cycles (long runs from small examples)
    return dict(dt=dt, mode=mode, homed=homed, q=q, dq=dq, req=req, kind=kind, event=event, fresh=fresh,
                repeat=repeat)


def run(steps, config=CFG):
    """Drive a Supervisor through ``steps``; return (decisions, per-step records)."""
    sup = Supervisor(SPEC, config)
    t = 0.0
    seq = 0
    out = []
    for s in steps:
        for r in range(s["repeat"]):
            t += s["dt"]
            if s["fresh"]:
                seq += 1
            homed = np.array([s["homed"]] * 3 + [True, True])
            state = PlatformState(t=t, seq=seq, q=s["q"], dq=s["dq"], homed=homed, mode=s["mode"])
            event = s["event"] if r == 0 else None
            if event == "clear":
                sup.clear_faults(t)
            elif event == "estop":
                sup.estop(t)
            d = sup.update(t, state, s["req"]) if s["kind"] == "cmd" else sup.tick(t, state)
            out.append((t, dict(s, event=event), state, d))
    return out


def _is_brake(d, dq):
    """The effort is pure dissipation: opposes the velocity and is no larger than the brake damper."""
    e = d.effort
    return all(e[i] * dq[i] <= 1e-12 and abs(e[i]) <= BRAKE[i] * abs(dq[i]) + 1e-9 for i in ACT)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(step(), min_size=1, max_size=60))
def test_applied_effort_within_ratings_and_thermal_budget(steps):
    hist = run(steps)
    for _, _, _, d in hist:
        assert np.all(np.abs(d.effort) <= PEAK + 1e-9)
        assert np.all(d.effort[3:] == 0.0)
    # every window [a, b): sum of (tau^2 - continuous^2) dt stays within the budget
    taus = np.array([d.effort for *_, d in hist])
    ts = np.array([t for t, *_ in hist])
    dts = np.diff(ts)  # effort k is held from t_k to t_{k+1}
    for i in ACT:
        w = (taus[:-1, i] ** 2 - CONT[i] ** 2) * dts
        csum = np.concatenate([[0.0], np.cumsum(w)])
        # max over a<b of csum[b] - csum[a]
        best = np.max(csum - np.minimum.accumulate(csum)) if len(csum) else 0.0
        assert best <= BUDGET[i] * (1 + 1e-9) + 1e-9, (i, best, BUDGET[i])


@settings(max_examples=150, deadline=None)
@given(st.lists(step(), min_size=1, max_size=50))
def test_walls_never_push_outward(steps):
    for _, s, state, d in run(steps):
        if d.braking or d.blocked:
            continue
        for i in ACT:
            q, req, a = s["q"][i], d.requested[i], d.effort[i]
            if q > HI[i] - MARGIN[i]:
                assert a <= max(req, 0.0) + 1e-9
                if req <= 0:
                    assert a <= 1e-12
            if q < LO[i] + MARGIN[i]:
                assert a >= min(req, 0.0) - 1e-9
                if req >= 0:
                    assert a >= -1e-12


def test_wall_pushes_inward_when_at_rest_in_the_margin():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0))
    q = np.zeros(5)
    q[1] = HI[1] - 0.5 * MARGIN[1]  # d2 inside its upper wall
    q[0] = LO[0] + 0.5 * MARGIN[0]  # d1 inside its lower wall
    st_ = PlatformState(q=q, homed=np.ones(5, bool), mode=Mode.ENABLED)
    d = sup.update(0.0, st_, np.zeros(5))
    assert d.effort[1] < 0 and d.effort[0] > 0
    assert "wall:d1" in d.limits and "wall:d2" in d.limits
    # an outward request fades to zero at the hard stop
    q2 = q.copy()
    q2[1] = HI[1]
    st2 = PlatformState(seq=1, q=q2, homed=np.ones(5, bool), mode=Mode.ENABLED)
    d2 = sup.update(0.001, st2, np.array([0.0, 30.0, 0.0, 0.0, 0.0]))
    assert d2.effort[1] < 0


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 0.25), st.booleans()), min_size=1, max_size=60),
    st.sampled_from(EFFORT_MODES),
)
def test_watchdog_trips_within_one_period_of_the_last_command(events, mode):
    period = CFG.watchdog_period
    sup = Supervisor(SPEC, CFG.replace(stale_period=None))
    req = np.array([1.0, 1.0, 0.01, 0.0, 0.0])

    def state(k, t):
        return PlatformState(t=t, seq=k, q=np.zeros(5), dq=np.zeros(5), homed=np.ones(5, bool), mode=mode)

    sup.update(0.0, state(0, 0.0), req)  # enters the effort mode with a command at t=0
    t = last_cmd = 0.0
    gap_seen = False
    for k, (dt, command) in enumerate(events, start=1):
        t += dt
        d = sup.update(t, state(k, t), req) if command else sup.tick(t, state(k, t))
        gap_seen |= t - last_cmd >= period  # this decision comes one period or more after the last command
        has = any(f.code is FaultCode.WATCHDOG for f in d.faults)
        assert has == gap_seen
        if has:
            assert np.all(d.effort == 0.0)
        if command:
            last_cmd = t


@settings(max_examples=150, deadline=None)
@given(st.lists(step(), min_size=1, max_size=60))
def test_latched_faults_stay_latched_until_cleared(steps):
    seen: set = set()
    for _, s, _, d in run(steps):
        keys = {(f.code, f.axis) for f in d.faults}
        if s["event"] == "clear":
            seen = {(f.code, f.axis) for f in d.new_faults}
        assert seen <= keys, (seen - keys)
        seen |= keys


@settings(max_examples=150, deadline=None)
@given(st.lists(step(), min_size=1, max_size=60))
def test_zero_effort_when_not_homed_faulted_or_estopped(steps):
    for _, s, state, d in run(steps):
        codes = {f.code for f in d.faults}
        faulted = bool(d.faults) or s["mode"] is Mode.FAULTED
        not_homed = not s["homed"] and s["mode"] is not Mode.HOMING
        idle = s["mode"] not in EFFORT_MODES
        if FaultCode.ESTOP in codes:
            assert np.all(d.effort == 0.0)
        elif faulted:
            # only a dissipative brake may act (after a velocity fault)
            assert np.all(d.effort == 0.0) or (FaultCode.VELOCITY in codes and _is_brake(d, s["dq"]))
        elif not_homed or idle:
            assert np.all(d.effort == 0.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-60, 60), min_size=3, max_size=3), st.integers(2, 40))
def test_enable_ramps_without_jump(req, n):
    """After (re-)entering ENABLED a held request reaches the actuators as a ramp."""
    cfg = SafetyConfig(ramp_time=0.2, watchdog_period=None, stale_period=None)
    sup = Supervisor(SPEC, cfg)
    r = np.array(req + [0.0, 0.0])
    prev = np.zeros(5)
    dt = 0.2 / n
    for k in range(n + 3):
        state = PlatformState(t=k * dt, seq=k, homed=np.ones(5, bool), mode=Mode.ENABLED)
        d = sup.update(k * dt, state, r)
        bound = np.minimum(np.abs(r), PEAK)
        assert np.all(np.abs(d.effort - prev) <= bound * dt / 0.2 + 1e-9)
        prev = d.effort
    assert np.allclose(np.abs(prev), np.minimum(np.abs(r), PEAK))


def _enabled(t: float, seq: int, q: np.ndarray) -> PlatformState:
    return PlatformState(t=t, seq=seq, q=q, dq=np.zeros(5), homed=np.ones(5, bool), mode=Mode.ENABLED)


def test_a_late_first_command_still_ramps_from_zero():
    """enable(), then 2 s without a command (the watchdog arms with the first
    command, so nothing trips): the first command ramps from zero over
    ramp_time, it is not applied in full at once (found by the soak)."""
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.2, watchdog_period=0.15, stale_period=None))
    mid = (LO + HI) / 2  # far from every wall: nothing non-zero is applied before the command
    for k in range(2001):
        assert not np.any(sup.tick(k * 0.001, _enabled(k * 0.001, k, mid)).effort)
    r = np.array([0.0, 10.0, 0.0, 0.0, 0.0])
    t1 = 2.001
    assert sup.update(t1, _enabled(t1, 2001, mid), r).effort[1] == 0.0  # the ramp starts at this command
    assert sup.update(t1 + 0.05, _enabled(t1 + 0.05, 2002, mid), r).effort[1] == pytest.approx(2.5)
    assert sup.update(t1 + 0.1, _enabled(t1 + 0.1, 2003, mid), r).effort[1] == pytest.approx(5.0)
    assert sup.update(t1 + 0.2, _enabled(t1 + 0.2, 2004, mid), r).effort[1] == pytest.approx(10.0)


def test_a_wall_already_pushing_keeps_its_ramp_at_the_first_command():
    """enable() inside d2's upper wall margin (at t = 5 s of the platform's
    clock): the wall pushes inward, ramped from the entry.  The session's
    first command, 0.1 s later, neither steps the wall's push back to zero
    nor applies the request at the wall's ramp fraction: the request's part
    ramps from that command."""
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.2, watchdog_period=None, stale_period=None))
    q = (LO + HI) / 2
    q[1] = HI[1] - 0.5 * MARGIN[1]
    t0 = 5.0
    efforts = [sup.tick(t0 + k * 0.001, _enabled(t0 + k * 0.001, k, q)).effort[1] for k in range(101)]
    assert efforts[0] == 0.0 and efforts[-1] < 0.0  # inward, ramping
    wall = efforts[-1] / 0.5  # the full push at this q (the ramp was at 0.5)
    assert efforts[50] == pytest.approx(wall * 0.25)
    r = np.array([0.0, -4.0, 0.0, 0.0, 0.0])  # inward: not faded
    first = sup.update(t0 + 0.101, _enabled(t0 + 0.101, 101, q), r).effort[1]
    assert first == pytest.approx(wall * 0.505)  # the wall's ramp goes on, the request's starts at 0
    later = sup.update(t0 + 0.151, _enabled(t0 + 0.151, 102, q), r).effort[1]
    assert later == pytest.approx(wall * 0.755 + (-4.0) * 0.25)
    done = sup.update(t0 + 0.301, _enabled(t0 + 0.301, 103, q), r).effort[1]
    assert done == pytest.approx(wall - 4.0)


def test_thermal_budget_lets_peak_through_briefly_then_continuous():
    cfg = SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=None, walls=False)
    sup = Supervisor(SPEC, cfg)
    dt = 0.01
    T = SPEC.ratings.peak_duration
    req = np.array([0.0, 100.0, 0.0, 0.0, 0.0])
    applied = []
    for k in range(int(3 * T / dt)):
        state = PlatformState(t=k * dt, seq=k, homed=np.ones(5, bool), mode=Mode.ENABLED)
        applied.append(sup.update(k * dt, state, req).effort[1])
    applied = np.array(applied)
    t = np.arange(len(applied)) * dt
    assert np.all(applied[t < 0.85 * T] == pytest.approx(PEAK[1]))  # peak from cold
    assert applied[-1] == pytest.approx(CONT[1], rel=0.02)  # then the continuous rating
    # total charge never exceeds the budget
    charge = np.cumsum((applied**2 - CONT[1] ** 2) * dt)
    assert charge.max() <= (PEAK[1] ** 2 - CONT[1] ** 2) * T * (1 + 1e-9)
    assert "thermal:d2" in sup.last.limits


def test_velocity_fault_latches_and_brakes_then_releases():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0))
    dq = np.zeros(5)
    dq[1] = 1.2 * VTHR[1]
    d = sup.update(0.0, PlatformState(dq=dq, homed=np.ones(5, bool), mode=Mode.ENABLED), np.array([0, 5.0, 0, 0, 0]))
    assert [f.code for f in d.new_faults] == [FaultCode.VELOCITY] and d.new_faults[0].axis == 1
    assert d.braking and d.effort[1] < 0
    slow = np.zeros(5)
    d = sup.tick(0.001, PlatformState(seq=1, dq=slow, homed=np.ones(5, bool), mode=Mode.FAULTED))
    assert not d.braking and np.all(d.effort == 0) and d.faults


def test_device_reported_latched_fault_is_mirrored_and_blocks():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0))
    f = Fault(FaultCode.ESTOP, "hardware e-stop pressed", 0.0)
    d = sup.update(0.0, PlatformState(homed=np.ones(5, bool), mode=Mode.ENABLED, faults=(f,)), np.ones(5) * [1, 1, 0.1, 0, 0])
    assert np.all(d.effort == 0.0) and any(g.code is FaultCode.ESTOP for g in d.faults)
    # the device no longer reports it: still latched until cleared
    d = sup.update(0.001, PlatformState(seq=1, homed=np.ones(5, bool), mode=Mode.ENABLED), np.ones(5) * [1, 1, 0.1, 0, 0])
    assert np.all(d.effort == 0.0) and d.faults
    sup.clear_faults(0.002)
    d = sup.update(0.5, PlatformState(seq=2, homed=np.ones(5, bool), mode=Mode.ENABLED), np.ones(5) * [1, 1, 0.1, 0, 0])
    assert not d.faults and d.effort[0] > 0


def test_homing_mode_bounds_effort_and_ignores_walls():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0))
    q = np.zeros(5)
    q[0] = HI[0]  # at the switch / stop while unhomed
    d = sup.update(0.0, PlatformState(q=q, mode=Mode.HOMING), np.array([20.0, -20.0, 1.0, 0, 0]))
    bound = 1.5 * np.array(SPEC.homing.seek_effort)
    assert np.allclose(np.abs(d.effort[:3]), bound[:3])
    assert not any(x.startswith("wall") for x in d.limits)


def test_stale_telemetry_latches():
    sup = Supervisor(SPEC, SafetyConfig(ramp_time=0.0, watchdog_period=None, stale_period=0.05))
    for k in range(10):  # commands keep coming, the sample counter does not move
        d = sup.update(k * 0.01, PlatformState(seq=7, homed=np.ones(5, bool), mode=Mode.ENABLED), np.array([1.0, 0, 0, 0, 0]))
    assert any(f.code is FaultCode.STALE_TELEMETRY for f in d.faults) and np.all(d.effort == 0)


def test_config_toml_round_trip_and_validation():
    cfg = SafetyConfig(watchdog_period=0.2, wall_margin=(0.02, 0.02, 0.1, 0.0, 0.0))
    again = SafetyConfig.from_toml(cfg.to_toml())
    assert again == cfg
    with pytest.raises(SpecError, match="unknown key"):
        SafetyConfig.from_dict({"watchdog": 1.0})
    with pytest.raises(SpecError, match="watchdog_period"):
        SafetyConfig(watchdog_period=-1.0)
    with pytest.raises(SpecError, match="5 values"):
        SafetyConfig(wall_margin=(0.1, 0.1))
    with pytest.raises(SpecError, match="below the continuous"):
        Supervisor(SPEC, SafetyConfig(peak=(1.0, 1.0, 0.1, 0.0, 0.0)))
    assert math.isfinite(Supervisor(SPEC).limits.budget[1])
