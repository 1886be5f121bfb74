"""ESCON 50/5 channel: configuration errors, range boundaries, the I^2 t
budget and the wires, against values worked out by hand.

Written against the survivors of ``python tools/mutation.py --module escon``
(docs/testing.md): every expected number comes from the datasheet mapping
(-I..+I over 10..90 % duty or -10..+10 V; monitor -4..+4 V) or from the
I^2 t rule ``used += (I^2 - Icont^2) dt`` done by hand; every error message
is matched whole, because it is what a user reads when a setup file is
wrong.
"""

from __future__ import annotations

import math
import re

import pytest

from footpad.drivers.escon import (
    CurrentLimiter,
    CurrentLimits,
    EsconChannel,
    EsconChannelConfig,
    EsconGroup,
    MonitorMap,
    SetValueMap,
)
from footpad.drivers.io.base import MemoryIO
from footpad.errors import CommandError, DeviceError, LinkError


def whole(text: str) -> str:
    """A regex matching exactly ``text`` (pytest.raises(match=...) searches)."""
    return "^" + re.escape(text) + "$"


# ------------------------------------------------------------ SetValueMap


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_current_range_must_be_finite_and_positive(bad):
    with pytest.raises(CommandError, match=whole(f"ESCON current_range must be a finite number > 0 A, got {bad}")):
        SetValueMap(current_range=bad)


def test_small_current_ranges_and_the_whole_duty_span_are_accepted():
    assert SetValueMap(current_range=0.5).current_range == 0.5
    m = SetValueMap(current_range=2.0, duty_min=0.0, duty_max=1.0)  # both ends of 0..1 included
    assert m.current_to_duty(-2.0) == 0.0 and m.current_to_duty(2.0) == 1.0 and m.current_to_duty(1.0) == 0.75


@pytest.mark.parametrize("dmin, dmax", [(0.5, 0.5), (0.6, 0.4), (-0.01, 0.9), (0.1, 1.01), (0.1, 1.5)])
def test_duty_range_errors_name_both_ends(dmin, dmax):
    with pytest.raises(CommandError, match=whole(
            f"ESCON duty range must satisfy 0 <= duty_min < duty_max <= 1, got {dmin}..{dmax}")):
        SetValueMap(duty_min=dmin, duty_max=dmax)


@pytest.mark.parametrize("bad", [0.0, -5.0, 10.5, 11.0, math.nan])
def test_analog_range_must_be_within_zero_and_ten_volts(bad):
    with pytest.raises(CommandError, match=whole(f"ESCON analog set value range must be in (0, 10] V, got {bad}")):
        SetValueMap(voltage_range=bad)


def test_analog_range_ends():
    assert SetValueMap(voltage_range=10.0).current_to_voltage(5.0) == 10.0
    m = SetValueMap(current_range=2.0, voltage_range=0.5)  # 0.5 V at 2 A: 0.25 V/A
    assert m.current_to_voltage(1.0) == 0.25 and m.voltage_to_current(-0.5) == -2.0


def test_an_asymmetric_duty_span_by_hand():
    # 20 % at -4 A, 60 % at +4 A: 40 % = 0 A, 5 %/A
    m = SetValueMap(current_range=4.0, duty_min=0.2, duty_max=0.6)
    assert m.current_to_duty(0.0) == pytest.approx(0.4)
    assert m.current_to_duty(2.0) == pytest.approx(0.5)
    assert m.current_to_duty(-9.0) == pytest.approx(0.2)
    assert m.duty_to_current(0.3) == pytest.approx(-2.0)
    assert m.duty_to_current(0.95) == pytest.approx(4.0)  # beyond duty_max: the range end


@pytest.mark.parametrize("call, what", [
    (lambda m: m.clamp(math.nan), "current"),
    (lambda m: m.current_to_duty(math.inf), "current"),
    (lambda m: m.current_to_voltage(-math.inf), "current"),
    (lambda m: m.duty_to_current(math.nan), "duty"),
    (lambda m: m.voltage_to_current(math.nan), "voltage"),
])
def test_non_finite_inputs_are_named(call, what):
    with pytest.raises(CommandError, match=rf"^{what} must be finite, got "):
        call(SetValueMap())


# ------------------------------------------------------------ MonitorMap


def test_monitor_map_by_hand_both_signs():
    mon = MonitorMap(current_range=5.0, volts_range=4.0)  # 0.8 V/A
    assert mon.current_to_volts(2.5) == pytest.approx(2.0)
    assert mon.current_to_volts(-2.5) == pytest.approx(-2.0)
    assert mon.current_to_volts(-10.0) == pytest.approx(-4.0)  # clipped at the output's range
    assert mon.volts_to_current(-2.0) == pytest.approx(-2.5)


def test_monitor_map_small_ranges_are_accepted():
    mon = MonitorMap(current_range=0.5, volts_range=0.5)  # 1 V/A
    assert mon.volts_to_current(0.25) == pytest.approx(0.25) and mon.current_to_volts(2.0) == pytest.approx(0.5)


@pytest.mark.parametrize("kw, text", [
    ({"current_range": 0.0}, "ESCON monitor current_range must be a finite number > 0 A, got 0.0"),
    ({"current_range": math.inf}, "ESCON monitor current_range must be a finite number > 0 A, got inf"),
    ({"volts_range": 0.0}, "ESCON monitor volts_range must be in (0, 4] V, got 0.0"),
    ({"volts_range": -4.0}, "ESCON monitor volts_range must be in (0, 4] V, got -4.0"),
    ({"volts_range": 4.5}, "ESCON monitor volts_range must be in (0, 4] V, got 4.5"),
    ({"volts_range": 10.0}, "ESCON monitor volts_range must be in (0, 4] V, got 10.0"),
])
def test_monitor_map_refuses_ranges_that_cannot_be_converted(kw, text):
    # before: a zero range was a ZeroDivisionError at the first status read, a negative one read +4 V always
    with pytest.raises(CommandError, match=whole(text)):
        MonitorMap(**kw)


# ------------------------------------------------------------ CurrentLimits / CurrentLimiter


@pytest.mark.parametrize("cont, peak", [(0.0, 15.0), (-1.0, 15.0), (10.0, 5.0), (math.nan, 15.0), (5.0, math.inf)])
def test_current_limits_errors_name_both_values(cont, peak):
    with pytest.raises(CommandError, match=whole(
            f"current limits need 0 < continuous <= peak (finite), got {cont} / {peak} A")):
        CurrentLimits(continuous=cont, peak=peak)


@pytest.mark.parametrize("bad", [-1.0, -1e-9, math.nan, math.inf])
def test_peak_duration_must_be_finite_and_not_negative(bad):
    with pytest.raises(CommandError, match=whole(f"peak_duration must be a finite number >= 0 s, got {bad}")):
        CurrentLimits(peak_duration=bad)


def test_limit_boundaries_that_are_accepted():
    assert CurrentLimits(continuous=0.5, peak=0.5).peak == 0.5  # continuous == peak, below 1 A
    assert CurrentLimits(peak_duration=0.0).peak_duration == 0.0
    assert CurrentLimits(peak_duration=0.5).peak_duration == 0.5


def test_i2t_budget_by_hand():
    lim = CurrentLimiter(CurrentLimits(continuous=5.0, peak=15.0, peak_duration=20.0))
    assert lim.capacity == 4000.0  # (15^2 - 5^2) A^2 x 20 s
    assert lim.limit(10.0, 0.5) == (10.0, False)  # within peak: unchanged, not limited
    assert lim.used == 37.5  # (100 - 25) x 0.5
    assert lim.limit(-20.0, 0.25) == (-15.0, True)
    assert lim.used == 87.5  # + (225 - 25) x 0.25
    assert lim.limit(3.0, 1.0) == (3.0, False)
    assert lim.used == 71.5  # below continuous the budget recovers: - (25 - 9) x 1
    assert lim.limit(0.0, 10.0) == (0.0, False)
    assert lim.used == 0.0  # never below zero
    assert lim.limit(12.0, -1.0) == (12.0, False) and lim.used == 0.0  # a negative dt counts as 0


def test_budget_spent_exactly_switches_to_continuous():
    lim = CurrentLimiter(CurrentLimits(continuous=1.0, peak=3.0, peak_duration=0.5))
    assert lim.capacity == 4.0  # (9 - 1) x 0.5
    assert lim.limit(3.0, 0.25)[0] == 3.0 and lim.used == 2.0 and not lim.exhausted
    assert lim.limit(3.0, 0.25)[0] == 3.0 and lim.used == 4.0 and lim.exhausted  # used == capacity: spent
    assert lim.limit(3.0, 0.25) == (1.0, True)


def test_no_peak_budget_means_continuous_at_once():
    lim = CurrentLimiter(CurrentLimits(continuous=2.0, peak=6.0, peak_duration=0.0))
    assert lim.capacity == 0.0 and lim.exhausted
    assert lim.limit(5.0, 0.0) == (2.0, True)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_limiter_refuses_a_non_finite_dt(bad):
    # before: dt = NaN set the spent budget back to 0 (max(0.0, nan) is 0.0), re-allowing peak current
    lim = CurrentLimiter(CurrentLimits(continuous=1.0, peak=3.0, peak_duration=0.5))
    lim.limit(3.0, 0.5)
    assert lim.exhausted
    with pytest.raises(CommandError, match=whole(f"dt must be finite, got {bad}")):
        lim.limit(3.0, bad)
    assert lim.used == 4.0 and lim.exhausted


def test_limiter_names_the_current():
    with pytest.raises(CommandError, match=whole("current must be finite, got nan")):
        CurrentLimiter(CurrentLimits()).limit(math.nan, 0.1)


# ------------------------------------------------------------ channel configuration


@pytest.mark.parametrize("kw", [{"set_value_channel": -1, "enable_channel": 0},
                                {"set_value_channel": 0, "enable_channel": -1}])
def test_set_value_and_enable_channels_are_each_required(kw):
    with pytest.raises(CommandError, match=whole("an ESCON channel needs a set-value and an enable channel (>= 0)")):
        EsconChannelConfig(**kw)


def test_set_value_kind_error_names_the_value():
    with pytest.raises(CommandError, match=whole("ESCON set_value must be 'analog' or 'pwm', got 'PWM'")):
        EsconChannelConfig(set_value_channel=0, enable_channel=0, set_value="PWM")


def test_from_dict_every_key():
    cfg = EsconChannelConfig.from_dict(
        {"current_range": 6.0, "duty_min": 0.2, "duty_max": 0.8, "voltage_range": 5.0,
         "monitor_current_range": 10.0, "monitor_volts_range": 2.0, "continuous": 3.0, "peak": 9.0,
         "peak_duration": 4.0, "set_value": "pwm", "enable_active_high": False, "ready_active_high": False},
        set_value_channel=2, enable_channel=3, ready_channel=4, monitor_channel=5)
    assert cfg.mapping == SetValueMap(current_range=6.0, duty_min=0.2, duty_max=0.8, voltage_range=5.0)
    assert cfg.monitor == MonitorMap(current_range=10.0, volts_range=2.0)
    assert cfg.limits == CurrentLimits(continuous=3.0, peak=9.0, peak_duration=4.0)
    assert (cfg.set_value, cfg.enable_active_high, cfg.ready_active_high) == ("pwm", False, False)
    assert (cfg.set_value_channel, cfg.enable_channel, cfg.ready_channel, cfg.monitor_channel) == (2, 3, 4, 5)


def test_from_dict_monitor_follows_the_set_value_range_unless_given():
    cfg = EsconChannelConfig.from_dict({"current_range": 8.0}, set_value_channel=0, enable_channel=0)
    assert cfg.monitor == MonitorMap(current_range=8.0, volts_range=4.0)
    cfg = EsconChannelConfig.from_dict({}, set_value_channel=0, enable_channel=0)
    assert cfg.monitor == MonitorMap(current_range=5.0, volts_range=4.0)


def test_from_dict_names_every_unknown_key_sorted():
    with pytest.raises(CommandError, match=whole("ESCON config: unknown key(s) curent_range, enable_active_low")):
        EsconChannelConfig.from_dict({"enable_active_low": True, "curent_range": 1.0, "peak": 15.0},
                                     set_value_channel=0, enable_channel=0)


def test_from_dict_bad_monitor_range_is_a_clear_error():
    with pytest.raises(CommandError, match=r"^ESCON monitor volts_range must be in \(0, 4\] V, got 0$"):
        EsconChannelConfig.from_dict({"monitor_volts_range": 0}, set_value_channel=0, enable_channel=0)


# ------------------------------------------------------------ channel on the wires


def _channel(**kw):
    io = MemoryIO()
    kw.setdefault("set_value_channel", 1)
    kw.setdefault("enable_channel", 2)
    return io, EsconChannel(io, EsconChannelConfig(**kw))


def test_a_new_channel_is_disabled_at_zero_amperes():
    _, ch = _channel()
    assert ch.enabled is False and ch.current_command == 0.0
    s = ch.status()
    assert s.enabled is False and s.current_command == 0.0


def test_set_value_output_names_the_kind_channel_and_value():
    _, ch = _channel(set_value_channel=7, mapping=SetValueMap(current_range=4.0))
    assert ch.set_value_output(2.0) == ("analog", 7, 5.0)  # 2 A of 4 A -> 5 V of 10 V
    _, ch = _channel(set_value_channel=6, set_value="pwm", mapping=SetValueMap(current_range=4.0))
    assert ch.set_value_output(-2.0) == ("pwm", 6, pytest.approx(0.3))  # 50 % - 20 % x 1/2


def test_channel_zero_is_a_wired_ready_and_monitor_input():
    io, ch = _channel(set_value_channel=1, enable_channel=1, ready_channel=0, monitor_channel=0)
    io.set_inputs(digital={0: False}, analog={0: 1.6})
    ch.enable()
    s = ch.status()
    assert s.ready is False and s.current_measured == pytest.approx(2.0)  # 1.6 V x 5 A / 4 V
    assert not s.ok


def test_unwired_ready_and_monitor():
    io, ch = _channel()  # ready_channel = monitor_channel = -1
    io.set_inputs(digital={0: False}, analog={0: 3.0})  # must not be read
    ch.enable()
    s = ch.status()
    assert s.ready is True and s.ok and math.isnan(s.current_measured)


def test_active_low_ready_input():
    io, ch = _channel(ready_channel=3, ready_active_high=False)
    ch.enable()
    io.set_inputs(digital={3: False})
    assert ch.status().ready is True and ch.status().ok
    io.set_inputs(digital={3: True})
    assert ch.status().ready is False and not ch.status().ok


def test_require_ready_message_names_the_channel():
    io, ch = _channel(set_value_channel=5, ready_channel=3)
    io.set_inputs(digital={3: False})
    with pytest.raises(DeviceError, match=whole(
            "ESCON on set-value channel 5 is not ready (fault LED? supply? enable wiring?); "
            "clear the fault on the amplifier")):
        ch.require_ready()


def test_set_current_names_a_non_finite_command():
    _, ch = _channel()
    with pytest.raises(CommandError, match=whole("current must be finite, got inf")):
        ch.set_current(math.inf)


def test_set_current_charges_the_budget_only_with_dt_and_with_the_applied_current():
    # continuous 4 A < set-value range 5 A < peak 6 A: a 6 A request is applied as 5 A
    _, ch = _channel(mapping=SetValueMap(current_range=5.0), limits=CurrentLimits(continuous=4.0, peak=6.0))
    ch.enable()
    assert ch.set_current(6.0) == 5.0 and ch.current_command == 5.0
    assert ch.limiter.used == 0.0  # no dt: nothing charged
    assert ch.set_current(6.0, 0.5) == 5.0
    assert ch.limiter.used == 4.5  # (5^2 - 4^2) x 0.5, not (6^2 - 4^2) x 0.5 = 10
    assert ch.limit(6.0) == 5.0 and ch.limiter.used == 4.5  # limit() alone, no dt: nothing charged either


def test_enable_and_disable_leave_a_bool_and_zero():
    io, ch = _channel()
    ch.enable()
    assert ch.enabled is True and io.ao[1] == 0.0 and ch.current_command == 0.0
    ch.set_current(2.0)
    ch.disable()
    assert ch.enabled is False and io.ao[1] == 0.0 and ch.current_command == 0.0


class _FailingAnalog(MemoryIO):
    def write_analog(self, values):  # type: ignore[no-untyped-def]
        raise LinkError("module gone")


def test_enable_that_fails_leaves_the_channel_disabled():
    io = _FailingAnalog()
    ch = EsconChannel(io, EsconChannelConfig(set_value_channel=1, enable_channel=2))
    with pytest.raises(LinkError):
        ch.enable()
    assert ch.enabled is False and io.do[2] is False


def test_disable_drops_enable_even_when_the_set_value_write_fails():
    io = _FailingAnalog()
    ch = EsconChannel(io, EsconChannelConfig(set_value_channel=1, enable_channel=2, enable_active_high=False))
    io.do[2] = False  # active low: enabled
    with pytest.raises(LinkError):
        ch.disable()
    assert io.do[2] is True and ch.enabled is False


# ------------------------------------------------------------ group


def test_group_refuses_a_channel_on_another_module():
    io = MemoryIO()
    other = EsconChannel(MemoryIO(), EsconChannelConfig(set_value_channel=0, enable_channel=0))
    with pytest.raises(CommandError, match=whole("every channel of an EsconGroup must use the group's I/O module")):
        EsconGroup(io, {0: other})


def _mixed_group():
    io = MemoryIO()
    m = SetValueMap(current_range=4.0)
    cfgs = {0: EsconChannelConfig(set_value_channel=0, enable_channel=0, ready_channel=0, monitor_channel=0, mapping=m),
            1: EsconChannelConfig(set_value_channel=1, enable_channel=1, set_value="pwm", mapping=m,
                                  enable_active_high=False)}
    return io, EsconGroup(io, {k: EsconChannel(io, c) for k, c in cfgs.items()})


def test_group_writes_analog_and_pwm_set_values():
    io, g = _mixed_group()
    g.enable()
    assert io.ao[0] == 0.0 and io.pwm[1] == pytest.approx(0.5)  # zero set values first
    assert io.do[:2] == [True, False] and g.enabled is True
    assert g.set_currents({0: 2.0, 1: -2.0}) == {0: 2.0, 1: -2.0}
    assert io.ao[0] == pytest.approx(5.0) and io.pwm[1] == pytest.approx(0.3)
    assert g.channels[0].current_command == 2.0 and g.channels[1].current_command == -2.0
    g.disable()
    assert g.enabled is False and all(c.enabled is False for c in g.channels.values())
    assert io.do[:2] == [False, True] and io.ao[0] == 0.0 and io.pwm[1] == pytest.approx(0.5)


def test_group_enable_writes_zero_even_if_a_current_was_set_before():
    io, g = _mixed_group()
    io.ao[0], io.pwm[1] = 7.0, 0.9  # whatever the module held
    g.enable()
    assert io.ao[0] == 0.0 and io.pwm[1] == pytest.approx(0.5)
    assert g.channels[0].current_command == 0.0


def test_group_budget_is_charged_only_with_dt():
    io, g = _mixed_group()
    g.enable()
    g.channels[0].limiter.used = 10.0
    g.set_currents({0: 3.0})
    assert g.channels[0].limiter.used == 10.0  # no dt: neither charged nor recovered
    g.channels[0].limiter.used = 0.0
    g.set_currents({0: 4.0})
    assert g.channels[0].limiter.used == 0.0
    g.set_currents({0: 4.0}, dt=0.5)
    assert g.channels[0].limiter.used == 0.0  # 4 A is below the continuous 5 A: nothing spent
    g.channels[0].limiter.used = 10.0
    g.set_currents({0: 3.0}, dt=0.5)
    assert g.channels[0].limiter.used == 2.0  # 10 - (25 - 9) x 0.5


def test_group_inputs_with_channel_zero_and_unwired_channels():
    io, g = _mixed_group()
    assert g.input_channels() == ([0], [0])  # channel 1 has no ready / monitor
    g.enable()
    io.set_inputs(digital={0: True}, analog={0: -0.8})
    st = g.status()
    assert st[0].ready is True and st[0].current_measured == pytest.approx(-1.0)
    assert st[1].ready is True and math.isnan(st[1].current_measured) and st[1].ok
    dec = g.decode({0: False}, {0: 4.0})
    assert dec[0].ready is False and dec[0].current_measured == pytest.approx(5.0)


def test_group_enable_that_fails_leaves_every_channel_disabled():
    io = _FailingAnalog()
    g = EsconGroup(io, {0: EsconChannel(io, EsconChannelConfig(set_value_channel=0, enable_channel=0))})
    with pytest.raises(LinkError):
        g.enable()
    assert g.enabled is False and g.channels[0].enabled is False and io.do[0] is False


@pytest.mark.parametrize("make, text", [
    (lambda: SetValueMap(current_range="5"), "ESCON current_range must be a number, got '5'"),
    (lambda: SetValueMap(duty_max=True), "ESCON duty_max must be a number, got True"),
    (lambda: MonitorMap(volts_range={"7": 0}), "ESCON monitor volts_range must be a number, got {'7': 0}"),
    (lambda: CurrentLimits(peak_duration=[]), "current limits: peak_duration must be a number, got []"),
])
def test_values_of_the_wrong_kind_are_named(make, text):
    # from a setup file: a quoted number, true, a dotted key (a table); before: TypeError or accepted
    with pytest.raises(CommandError, match=whole(text)):
        make()
