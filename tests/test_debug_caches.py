"""The cache check mode the suite runs in: a stale cache is caught, not served."""

from __future__ import annotations

import numpy as np
import pytest

import footpad
from footpad import debug


def test_the_suite_runs_with_cache_checks_on() -> None:
    assert debug.CHECK_CACHES  # set by tests/conftest.py before footpad was imported


def test_a_stale_twin_cache_is_caught() -> None:
    with footpad.open("sim://right?homed=1") as p:
        p.foot.push([0.0, 0.0, -3.0])
        p.step()
        p.read()  # fills the wrench and switch caches for this physics step
        p.twin.true_wrench()  # and the true wrench's
        version, w = p.twin._true_cache
        p.twin._true_cache = (version, w + 1.0)  # what a missed invalidation would leave behind
        with pytest.raises(AssertionError, match="stale cache Twin._true"):
            p.twin.true_wrench()
        p.twin._true_cache = (version, w)
        key, wversion, reading = p.twin._wrench_cache
        p.twin._wrench_cache = (key, wversion, reading + 1.0)
        with pytest.raises(AssertionError, match="stale cache Twin.wrench"):
            p.read()
        p.twin._wrench_cache = (key, wversion, reading)
        ql, sw = p.twin._switch_cache
        p.twin._switch_cache = (ql, ~sw)
        with pytest.raises(AssertionError, match="stale cache Twin.limit_switches"):
            p.read()


def test_check_cache_compares_values_nan_equal() -> None:
    debug.check_cache("x", np.array([1.0, np.nan]), np.array([1.0, np.nan]))
    with pytest.raises(AssertionError, match="stale cache y"):
        debug.check_cache("y", np.array([1.0, 2.0]), np.array([1.0, 2.5]))
