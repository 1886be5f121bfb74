"""Every script in examples/ runs on the twin (a few seconds each).

Convention for example scripts (see docs/cli.md): run on the simulated twin by
default and accept ``--seconds S`` to bound their run time.  Each script is
started in a subprocess with ``--seconds 1`` when its source mentions
``--seconds`` (``--duration 1`` when it uses that name instead), in a temporary
working directory, with matplotlib's Agg backend.  Nothing is skipped: a
script that fails, hangs past the timeout or needs hardware fails its test."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_"))
TIMEOUT = 120.0


def bounded_args(source: str) -> list[str]:
    """The arguments that bound an example's run time."""
    if "--seconds" in source:
        return ["--seconds", "1"]
    if "--duration" in source:
        return ["--duration", "1"]
    return []


def test_examples_exist():
    assert EXAMPLES, "examples/ holds no example scripts"
    for path in EXAMPLES:
        doc = path.read_text(encoding="utf-8").lstrip()
        assert doc.startswith(('"""', "#!", "#")), f"{path.name}: start with a docstring saying what it teaches"


@pytest.mark.timeout(TIMEOUT + 10)
@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_on_twin(script, tmp_path):
    args = bounded_args(script.read_text(encoding="utf-8"))
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    env.pop("FOOTPAD_CONFIG", None)
    try:
        proc = subprocess.run([sys.executable, str(script), *args], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"{script.name} {' '.join(args)} did not finish within {TIMEOUT:g} s:\n{exc.stdout}\n{exc.stderr}")
    assert proc.returncode == 0, f"{script.name} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip(), f"{script.name} printed nothing; examples should show what they do"
