"""``footpad demo --config SETUP.toml`` applies the setup file (issue 17): specs, safety
overrides, telefunctioning maps and twin models reach the running task; without
a file (or with one that states the defaults) the task is the default one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from footpad.cli import app
from footpad.errors import ConfigError
from footpad.model.spec import PlatformSpec
from footpad.safety.config import SafetyConfig
from footpad.teleop.mapping import PLATFORM_TO_ROBOT
from footpad.teleop.task.config import TaskConfig
from footpad.teleop.task.run import run_task
from footpad.teleop.task.scene import TaskWorld
from footpad.teleop.task.setup import apply_setup
from footpad.tools.setup_file import ENV_VAR, TelefunctioningConfig, load_setup

pytestmark = pytest.mark.timeout(240)

SHORT = dict(duration_scale=0.5)
PHASES = ("a", "b")  # 3 s simulated: idle and the right arm's reach

LAB = """
name = "lab test"
[left]
url = "sim://left?homed=1&model=left-model.toml"
[right]
url = "sim://right?homed=1"
spec = "right"
[right.spec_overrides]
joints = { passive_friction = [3.0, 3.5, 0.02, 0.05, 0.05] }
[safety]
watchdog_period = 0.1
[safety.right]
ramp_time = 0.3
[telefunctioning.right]
scale = [4.0, 4.0, 4.0]
"""
LEFT_MODEL = """
[friction.d2]
coulomb = 0.5
viscous = 2.5
"""


@pytest.fixture(autouse=True)
def _no_env_setup(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)


class Spy:
    """A run_task observer that keeps what the opened platforms were given."""

    def __init__(self) -> None:
        self.seen: dict[str, dict[str, Any]] = {}

    def start(self, world: Any, platforms: dict[str, Any]) -> None:
        for side, p in platforms.items():
            self.seen[side] = {"spec": p.spec, "safety": p.safety_config, "model": p.twin.model,
                               "plant": p.twin.plant_spec}

    def cycle(self, t: float, samples: Any) -> None:
        pass


def _write(tmp_path: Path, text: str, name: str = "lab.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _same_logs(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert set(a) == set(b)
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key


def test_default_task_is_unchanged_by_a_setup_that_states_the_defaults(tmp_path: Path) -> None:
    """The default config and one whose new fields are set to what the defaults
    mean (paper specs, default SafetyConfig, the paper preset, no model) give
    the identical log: the setup path changes nothing it is not told to."""
    plain = run_task(TaskConfig(**SHORT), phases=PHASES)
    explicit = TaskConfig(**SHORT, specs={s: PlatformSpec.paper(s) for s in ("left", "right")},  # type: ignore[misc]
                          safety={s: SafetyConfig() for s in ("left", "right")},
                          telefunctioning={s: TelefunctioningConfig(side=s) for s in ("left", "right")})
    _same_logs(plain.log, run_task(explicit, phases=PHASES).log)
    # and through a setup file that names the defaults
    setup = load_setup(_write(tmp_path, '[left]\nurl = "sim://left"\nspec = "left"\n'
                                        '[right]\nurl = "sim://right?homed=1"\nspec = "right"\n'
                                        '[telefunctioning]\npreset = "paper"\n'))
    cfg, notes = apply_setup(TaskConfig(**SHORT), setup)  # type: ignore[arg-type]
    assert cfg.specs and cfg.telefunctioning and not cfg.safety and not cfg.models
    _same_logs(plain.log, run_task(cfg, phases=PHASES).log)


def test_setup_file_reaches_the_running_task(tmp_path: Path) -> None:
    _write(tmp_path, LEFT_MODEL, "left-model.toml")
    setup = load_setup(_write(tmp_path, LAB))
    cfg, notes = apply_setup(TaskConfig(**SHORT), setup)  # type: ignore[arg-type]
    spy = Spy()
    res = run_task(cfg, phases=PHASES, observer=spy)
    right, left = spy.seen["right"], spy.seen["left"]
    # the spec (with its override) and the safety overrides, per side
    assert right["spec"] == setup.right.spec
    assert right["spec"].joints.passive_friction[:2] == (3.0, 3.5)
    assert right["plant"].joints.passive_friction[:2] == (3.0, 3.5)  # the twin's physics takes it
    assert left["spec"] == PlatformSpec.paper("left")
    assert right["safety"].ramp_time == 0.3 and right["safety"].watchdog_period == 0.1
    assert left["safety"].ramp_time == SafetyConfig().ramp_time and left["safety"].watchdog_period == 0.1
    # the left twin's model from its URL (relative to the setup file)
    assert left["model"] is not None and left["model"].friction["d2"].coulomb == 0.5
    assert right["model"] is None
    # the mapping actually used: target = R diag(s) (foot - origin) + ready, fitted on the log
    for side, scale in (("right", 4.0), ("left", 5.0)):
        foot, target = res.log[f"{side}_foot"], res.log[f"{side}_target"]
        A = np.hstack([foot, np.ones((len(foot), 1))])
        coef, *_ = np.linalg.lstsq(A, target, rcond=None)
        assert np.allclose(coef[:3].T, PLATFORM_TO_ROBOT * scale, atol=1e-6), side
        assert np.allclose(target[0], TaskWorld.READY[side], atol=1e-6)  # anchored at the task's poses
    assert any("right telefunctioning: preset paper, scale [4, 4, 4] -- applied" in n for n in notes)
    assert any(n.startswith("left url") and "left-model.toml -- applied" in n for n in notes)


def test_cli_applies_and_prints_the_setup(tmp_path: Path, monkeypatch) -> None:
    seen: list[TaskConfig] = []

    class Stop(Exception):
        pass

    def fake_run_task(config: TaskConfig, progress: Any = None, **_: Any) -> Any:
        seen.append(config)
        raise Stop

    monkeypatch.setattr("footpad.teleop.task.run.run_task", fake_run_task)
    _write(tmp_path, LEFT_MODEL, "left-model.toml")
    path = _write(tmp_path, LAB + '[sensor]\nhost = "192.168.1.1"\n')
    r = CliRunner().invoke(app, ["demo", "--config", str(path), "--no-plot", "--out", str(tmp_path / "d")])
    assert isinstance(r.exception, Stop), r.output
    text = " ".join(r.output.split())
    assert "lab test" in text
    assert "right spec: paper default (right) + overrides -- applied to the right twin" in text
    assert "right safety: watchdog_period = 0.1, ramp_time = 0.3 -- applied" in text
    assert "left safety: watchdog_period = 0.1 -- applied" in text
    assert "sensor: netft at 192.168.1.1:49152 -- not used" in text
    (cfg,) = seen
    assert cfg.specs["right"].joints.passive_friction[1] == 3.5 and "left" not in cfg.specs
    assert cfg.safety["right"] == SafetyConfig(watchdog_period=0.1, ramp_time=0.3)
    assert cfg.telefunctioning["right"].scale == (4.0, 4.0, 4.0)
    assert cfg.telefunctioning.get("left", TelefunctioningConfig(side="left")) == TelefunctioningConfig(side="left")
    assert cfg.model_for("left") == str(tmp_path / "left-model.toml") and cfg.model_for("right") is None
    # an explicit --model wins over the file's right model
    _write(tmp_path, LEFT_MODEL, "right-model.toml")
    path2 = _write(tmp_path, '[right]\nurl = "sim://right?model=right-model.toml&substeps=2"\n', "m.toml")
    r = CliRunner().invoke(app, ["demo", "--config", str(path2), "--model", str(tmp_path / "left-model.toml"),
                                 "--no-plot", "--out", str(tmp_path / "d")])
    text = " ".join(r.output.split())
    assert "not applied: --model" in text and "substeps -- not applied" in text
    assert seen[-1].model_for("right") == str(tmp_path / "left-model.toml")


@pytest.mark.parametrize("text, words", [
    ('[right]\nurl = "sim://right?model=missing.toml"\n', ["lab.toml: right.url", "missing.toml"]),
    ('[left]\nurl = "sim://right"\n', ["lab.toml: left.url", "configured as [left]"]),
    ('[right]\nurl = "sim://right?modl=x"\n', ["lab.toml: right.url", "modl"]),
    ('[safety.right]\nramp_time = -1.0\n', ["lab.toml: safety.right", "ramp_time"]),
    ('[telefunctioning.left]\nscale = [0.0, 5.0, 5.0]\n', ["lab.toml: telefunctioning.left", "scale"]),
    ('[right]\nurl = "sim://right"\nspec = "left"\n', ["lab.toml: right.spec", "left side"]),
    ('[right]\nurl = "sim://right"\n[right.spec_overrides]\njoints = { passive_friction = [1.0] }\n',
     ["lab.toml: right.spec_overrides", "passive_friction"]),
    ('[safety]\nwatchdog_period = "fast"\n', ["lab.toml: safety", "watchdog_period"]),
])
def test_bad_setup_files_give_clear_errors(tmp_path: Path, text: str, words: list[str], monkeypatch) -> None:
    def no_run(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the task must not start")

    monkeypatch.setattr("footpad.teleop.task.run.run_task", no_run)
    path = _write(tmp_path, text)
    r = CliRunner().invoke(app, ["demo", "--config", str(path), "--no-plot", "--out", str(tmp_path / "d")])
    assert r.exit_code == 1, r.output
    flat = " ".join(r.output.split())
    assert "footpad: error:" in flat
    for w in words:
        assert w in flat, (w, flat)


def test_split_gets_the_applied_setup(tmp_path: Path, monkeypatch) -> None:
    """``demo --config --split`` hands the config with the setup applied to the split run
    (tests/test_net_split.py shows the feet process runs it)."""
    seen: list[TaskConfig] = []

    class Stop(Exception):
        pass

    def fake_run_split(config: TaskConfig, **_: Any) -> Any:
        seen.append(config)
        raise Stop

    monkeypatch.setattr("footpad.net.split_task.run_split", fake_run_split)
    path = _write(tmp_path, '[telefunctioning.right]\nscale = [4.0, 4.0, 4.0]\n')
    r = CliRunner().invoke(app, ["demo", "--config", str(path), "--split", "--out", str(tmp_path / "d")])
    assert isinstance(r.exception, Stop), r.output
    assert seen and seen[0].telefunctioning["right"].scale == (4.0, 4.0, 4.0)


def test_apply_setup_without_a_file_path_names_the_setup() -> None:
    from footpad.tools.setup_file import parse_setup

    setup = parse_setup({"right": {"url": "sim://right?model=/nonexistent/m.toml"}})
    with pytest.raises(ConfigError, match="setup: right.url"):
        apply_setup(TaskConfig(), setup)
