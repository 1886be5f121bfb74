"""SafetyConfig: what a wrong setup file gets back, field by field.

Written against the survivors of ``python tools/mutation.py --module
safety.config`` (docs/testing.md).  A ``[safety]`` table comes from TOML,
where a quoted number, ``true`` for a number, a scalar for a per-joint list
or a string for a switch are easy typos; each must be refused with a
:class:`SpecError` naming the key (never a TypeError / ValueError from deep
inside, never silently accepted).  Messages are matched whole.

This file builds no SafetyConfig at import and uses no conftest fixture:
mutation testing runs it with ``--noconftest`` (tools/mutation.py).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from footpad.errors import SpecError
from footpad.safety import SafetyConfig, resolve_config

PER_JOINT = ["continuous", "peak", "wall_margin", "wall_stiffness", "wall_damping", "velocity_threshold",
             "brake_damping", "brake_release_speed"]
FIVE = "expected 5 values (d1, d2, theta, phi, psi)"


def whole(text: str) -> str:
    return "^" + re.escape(text) + "$"


# ------------------------------------------------------------ per-joint values


@pytest.mark.parametrize("name", PER_JOINT)
@pytest.mark.parametrize("bad", [5.0, "1,1,1,1,1"])
def test_a_scalar_for_a_per_joint_value_names_the_key(name, bad):
    with pytest.raises(SpecError, match=whole(f"safety.{name}: {FIVE}, got {bad!r}")):
        SafetyConfig(**{name: bad})


@pytest.mark.parametrize("name", ["wall_margin", "wall_stiffness", "wall_damping", "brake_damping",
                                  "brake_release_speed"])
def test_none_only_where_it_means_from_the_spec(name):
    with pytest.raises(SpecError, match=whole(f"safety.{name}: {FIVE}, got None")):
        SafetyConfig(**{name: None})


@pytest.mark.parametrize("name", ["continuous", "peak", "velocity_threshold"])
def test_none_means_from_the_spec(name):
    assert getattr(SafetyConfig(**{name: None}), name) is None


@pytest.mark.parametrize("bad, shown", [("x", "'x'"), ("0.02", "'0.02'"), (True, "True"), (None, "None")])
def test_a_list_entry_that_is_not_a_number_is_named_with_its_joint(bad, shown):
    # before: a string in a list was converted by float() (or raised ValueError), True became 1.0
    with pytest.raises(SpecError, match=whole(f"safety.wall_margin[1] (d2): must be a finite number >= 0, got {shown}")):
        SafetyConfig(wall_margin=[0.01, bad, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("i, joint", [(0, "d1"), (3, "phi"), (4, "psi")])
def test_every_joint_is_checked_and_named(i, joint):
    values = [1.0] * 5
    values[i] = -0.5
    with pytest.raises(SpecError, match=whole(f"safety.brake_damping[{i}] ({joint}): must be a finite number >= 0, "
                                              "got -0.5")):
        SafetyConfig(brake_damping=tuple(values))


def test_ints_and_numpy_arrays_become_tuples_of_floats():
    cfg = SafetyConfig(peak=(100, 100, 5, 1, 1), wall_stiffness=np.array([1000.0, 1000.0, 8.0, 8.0, 8.0]))
    assert cfg.peak == (100.0, 100.0, 5.0, 1.0, 1.0) and all(type(v) is float for v in cfg.peak)
    assert cfg.wall_stiffness == (1000.0, 1000.0, 8.0, 8.0, 8.0) and type(cfg.wall_stiffness) is tuple
    with pytest.raises(SpecError, match=whole(f"safety.peak: {FIVE}, got 3")):
        SafetyConfig(peak=np.array([1.0, 2.0, 3.0]))


# ------------------------------------------------------------ scalars


@pytest.mark.parametrize("bad", ["false", 1, 0, None])
def test_walls_must_be_true_or_false(bad):
    # before: walls = "false" in a TOML file (a string, truthy) left the walls on
    with pytest.raises(SpecError, match=whole(f"safety.walls: must be true or false, got {bad!r}")):
        SafetyConfig(walls=bad)


@pytest.mark.parametrize("name", ["peak_duration", "watchdog_period", "stale_period"])
def test_true_is_not_a_period(name):
    with pytest.raises(SpecError, match=whole(f"safety.{name}: must be a positive number of seconds or None, got True")):
        SafetyConfig(**{name: True})


@pytest.mark.parametrize("name", ["peak_duration", "watchdog_period", "stale_period"])
def test_whole_seconds_are_a_period(name):
    assert getattr(SafetyConfig(**{name: 2}), name) == 2


@pytest.mark.parametrize("bad", ["0.5", True, None])
def test_thermal_taper_of_the_wrong_type_is_a_spec_error(bad):
    # before: "0.5" raised TypeError ('<' between float and str), True was taken as 1
    with pytest.raises(SpecError, match=whole(f"safety.thermal_taper: must be within (0, 1], got {bad!r}")):
        SafetyConfig(thermal_taper=bad)


@pytest.mark.parametrize("bad", ["0.5", True, None])
def test_ramp_time_of_the_wrong_type_is_a_spec_error(bad):
    with pytest.raises(SpecError, match=whole(f"safety.ramp_time: must be >= 0 s, got {bad!r}")):
        SafetyConfig(ramp_time=bad)


@pytest.mark.parametrize("bad", ["2", True, None])
def test_homing_effort_factor_of_the_wrong_type_is_a_spec_error(bad):
    with pytest.raises(SpecError, match=whole(f"safety.homing_effort_factor: must be > 0, got {bad!r}")):
        SafetyConfig(homing_effort_factor=bad)


def test_scalar_boundaries_accepted():
    cfg = SafetyConfig(thermal_taper=1, ramp_time=0, homing_effort_factor=1e-3)
    assert (cfg.thermal_taper, cfg.ramp_time, cfg.homing_effort_factor) == (1, 0, 1e-3)


# ------------------------------------------------------------ TOML, dict, path


def test_toml_typos_are_named():
    with pytest.raises(SpecError, match=whole('safety.walls: must be true or false, got "no"'.replace('"', "'"))):
        SafetyConfig.from_toml('[safety]\nwalls = "no"\n')
    with pytest.raises(SpecError, match=whole(f"safety.wall_margin: {FIVE}, got 0.02")):
        SafetyConfig.from_toml("[safety]\nwall_margin = 0.02\n")
    with pytest.raises(SpecError, match=whole("safety.ramp_time: must be >= 0 s, got '0.2'")):
        SafetyConfig.from_toml('ramp_time = "0.2"\n')


def test_every_field_survives_toml_and_dict():
    cfg = SafetyConfig(continuous=(10.0, 11.0, 1.0, 0.5, 0.5), peak=(30.0, 31.0, 3.0, 1.5, 1.5), peak_duration=2.5,
                       thermal_taper=0.25, walls=False, wall_margin=(0.02, 0.03, 0.1, 0.05, 0.05),
                       wall_stiffness=(1500.0, 1600.0, 9.0, 8.0, 7.0), wall_damping=(30.0, 31.0, 0.3, 0.2, 0.1),
                       velocity_threshold=(1.0, 1.1, 5.0, 6.0, 7.0), brake_damping=(10.0, 11.0, 0.2, 0.3, 0.4),
                       brake_release_speed=(0.001, 0.003, 0.02, 0.03, 0.04), watchdog_period=0.05,
                       stale_period=0.25, ramp_time=0.125, homing_effort_factor=2.0)
    d = cfg.to_dict()
    assert d["peak"] == [30.0, 31.0, 3.0, 1.5, 1.5] and d["walls"] is False and d["ramp_time"] == 0.125
    assert len(d) == 15  # every field: none is None here
    assert SafetyConfig.from_dict(d) == cfg
    assert SafetyConfig.from_toml(cfg.to_toml()) == cfg
    assert cfg.to_toml().startswith("[safety]\n")


def test_replace_changes_only_what_is_named():
    base = SafetyConfig(ramp_time=0.25)
    new = base.replace(watchdog_period=None)
    assert new.watchdog_period is None and new.ramp_time == 0.25
    assert base.watchdog_period == 0.15  # the documented default, untouched


def test_resolve_config_refuses_other_types_by_name():
    with pytest.raises(SpecError, match=whole("safety config: expected SafetyConfig, dict, TOML path or None, got int")):
        resolve_config(3)  # type: ignore[arg-type]
    with pytest.raises(SpecError, match=whole("safety config: expected SafetyConfig, dict, TOML path or None, got list")):
        resolve_config([("ramp_time", 0.1)])  # type: ignore[arg-type]


def test_resolve_config_reads_a_top_level_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("ramp_time = 0.0625\nwalls = false\n", encoding="utf-8")
    cfg = resolve_config(str(f))
    assert cfg.ramp_time == 0.0625 and cfg.walls is False


def test_bad_toml_names_the_parser_error():
    with pytest.raises(SpecError, match=r"^safety config is not valid TOML: .*line 1"):
        SafetyConfig.from_toml("ramp_time = = 1\n")


def test_an_inf_or_nan_period_is_named():
    for bad in (math.inf, math.nan):
        with pytest.raises(SpecError, match=r"^safety\.stale_period: must be a positive number of seconds or None, got "):
            SafetyConfig(stale_period=bad)


def test_unknown_keys_message_lists_every_accepted_key():
    accepted = ("brake_damping, brake_release_speed, continuous, homing_effort_factor, peak, peak_duration, "
                "ramp_time, stale_period, thermal_taper, velocity_threshold, wall_damping, wall_margin, "
                "wall_stiffness, walls, watchdog_period")
    with pytest.raises(SpecError, match=whole(f"safety: unknown key(s) peak_time; accepted: {accepted}")):
        SafetyConfig.from_dict({"peak_time": 1.0})
