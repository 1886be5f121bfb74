"""``footpad home URL`` and ``footpad center URL`` on the twin (typer CliRunner)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from footpad.cli import app

pytestmark = pytest.mark.timeout(90)


def test_home_then_center_prints_reports():
    result = CliRunner().invoke(app, ["home", "sim://right", "--center", "-q"])
    assert result.exit_code == 0, result.output
    assert "homing (host)" in result.output
    for axis in ("d1", "d2", "theta"):
        assert f"{axis}" in result.output
    assert "found=True" in result.output and "found=False" not in result.output
    assert "centered in" in result.output


def test_center_homes_first_and_takes_a_target():
    result = CliRunner().invoke(app, ["center", "sim://right", "--target", "0.05,-0.05,20", "-q"])
    assert result.exit_code == 0, result.output
    assert "homing (host)" in result.output and "centered in" in result.output


def test_center_without_homing_is_a_clean_error():
    result = CliRunner().invoke(app, ["center", "sim://right", "--no-home", "-q"])
    assert result.exit_code == 1
    assert "not homed" in result.output


def test_bad_target_is_a_usage_error():
    result = CliRunner().invoke(app, ["center", "sim://right", "--target", "1,2", "-q"])
    assert result.exit_code == 2
