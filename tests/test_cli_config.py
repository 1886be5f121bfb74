"""Every CLI command accepts ``--config SETUP.toml`` (issue 7) and does what
docs/cli.md says with it -- checked through typer's CliRunner, on twins and
emulators named by the setup files (examples/setup.toml and small variants)."""

from __future__ import annotations

import re
import socket
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

import footpad
from footpad.cli import app
from footpad.tools.setup_file import ENV_VAR

pytestmark = pytest.mark.timeout(90)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = str(ROOT / "examples" / "setup.toml")
runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, list(args))


@pytest.fixture(autouse=True)
def _no_env_setup(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)


@pytest.fixture
def opened(monkeypatch):
    """Spy on footpad.open: the (url, kwargs, platform) of every call."""
    calls: list[tuple[str, dict, object]] = []
    real = footpad.open

    def spy(url, **kwargs):
        p = real(url, **kwargs)
        calls.append((url, kwargs, p))
        return p

    monkeypatch.setattr(footpad, "open", spy)
    return calls


def flat(text: str) -> str:
    """Help/output text without rich's box drawing and line wrapping."""
    return " ".join(re.sub(r"[│╭╮╰╯─┃━]", " ", text).split())


def write(tmp_path: Path, text: str, name: str = "bench.toml") -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def broken(tmp_path: Path) -> str:
    return write(tmp_path, '[left]\nurl = "sim://left"\nbogus = 1\n', "broken.toml")


def leaf_commands() -> list[tuple[str, ...]]:
    root = typer.main.get_command(app)
    out: list[tuple[str, ...]] = []

    def walk(cmd, path):
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in sorted(subs.items()):
                walk(sub, path + (name,))
        elif path:
            out.append(path)

    walk(root, ())
    return out


# ---------------------------------------------------------------------------
# every command declares it

def test_every_command_declares_config_the_same_way():
    paths = leaf_commands()
    assert {("home",), ("center",), ("demo",), ("sim", "firmware"), ("sim", "netft"), ("udev",), ("bench",),
            ("replay",), ("plot",), ("info",), ("workspace",)} <= set(paths)
    for path in paths:
        cmd = typer.main.get_command(app)
        for name in path:
            cmd = cmd.commands[name]
        opts = {o: p for p in cmd.params for o in p.opts}
        assert "--config" in opts and "-c" in opts, path
        assert opts["--config"] is opts["-c"]
        assert "Setup TOML describing the bench" in (opts["--config"].help or ""), path


@pytest.mark.parametrize("path", [("replay", "x.mcap"), ("plot", "x.mcap", "--out", "x.png"), ("bench", "--list"),
                                  ("udev",), ("info", "--no-workspace"), ("sim", "netft", "--duration", "0.1"),
                                  ("demo",), ("home",)])
def test_a_broken_setup_file_is_a_footpad_error_everywhere(tmp_path, path):
    r = invoke(*path, "--config", broken(tmp_path))
    assert r.exit_code == 1, r.output
    assert "left.bogus: unknown key" in r.output


# ---------------------------------------------------------------------------
# info / workspace: the spec of --side

def test_info_shows_the_setup_spec_of_a_side(tmp_path):
    r = invoke("info", "--config", EXAMPLE, "--side", "right", "--no-workspace")
    assert r.exit_code == 0, r.output
    assert "right platform, bench A" in r.output  # the example's spec_overrides name
    r = invoke("info", "--config", EXAMPLE, "--no-workspace")
    assert r.exit_code == 1 and "--side" in r.output
    cfg = write(tmp_path, '[left]\nurl = "sim://left"\nspec = "left"\n[left.spec_overrides]\ndrive = { current_limit = 4.25 }\n')
    r = invoke("info", "--config", cfg, "--no-workspace")  # its only platform
    assert r.exit_code == 0, r.output
    assert "left foot platform" in r.output
    assert re.search(r"amplifier current limit I_max\s*│?\s*4\.25 A", r.output), r.output
    assert "4.25 A" not in invoke("info", "--side", "left", "--no-workspace").output
    r = invoke("info", "--config", cfg, "--side", "right", "--no-workspace")
    assert r.exit_code == 1 and "no [right] platform" in r.output
    r = invoke("info", "--config", cfg, "--spec", cfg, "--no-workspace")
    assert r.exit_code == 2


def _volume(output: str) -> float:
    m = re.search(r"volume[^\n]*?([0-9]\.[0-9]+)\s*(?:±|\+-|m)", output)
    assert m, output
    return float(m.group(1))


def test_workspace_uses_the_setup_spec(tmp_path):
    cfg = write(tmp_path, '[right]\nurl = "sim://right"\nspec = "right"\n'
                          '[right.spec_overrides]\njoints = { lower = [-0.02, -0.02, -0.3, -0.2, -0.3] }\n')
    narrowed = invoke("workspace", "--config", cfg, "--resolution", "0.008")
    paper = invoke("workspace", "--side", "right", "--resolution", "0.008")
    assert narrowed.exit_code == 0 and paper.exit_code == 0, narrowed.output + paper.output
    assert _volume(narrowed.output) < 0.8 * _volume(paper.output)
    r = invoke("workspace", "--config", EXAMPLE, "--side", "left", "--resolution", "0.008")
    assert r.exit_code == 0, r.output


# ---------------------------------------------------------------------------
# home / center: URL from the setup, spec and safety passed to footpad.open

def test_home_from_the_example_setup(opened):
    r = invoke("home", "--config", EXAMPLE, "--side", "right", "-q")
    assert r.exit_code == 0, r.output
    assert "found=True" in r.output
    [(url, kwargs, platform)] = opened
    assert url == "sim://right?homed=1"
    assert kwargs["spec"].name == "right platform, bench A"
    assert platform.spec.name == "right platform, bench A"
    r = invoke("home", "--config", EXAMPLE, "-q")
    assert r.exit_code == 1 and "--side" in r.output


def test_center_on_a_twin_with_the_setup_spec_and_safety(tmp_path, opened, monkeypatch):
    cfg = write(tmp_path, '[left]\nurl = "sim://left"\nspec = "left"\n[left.spec_overrides]\nname = "left, bench B"\n'
                          '[safety]\nramp_time = 0.2\n[safety.left]\nwatchdog_period = 0.3\n')
    r = invoke("center", "--config", cfg, "-q")  # not homed: homes first, then centres
    assert r.exit_code == 0, r.output
    assert "homing (host)" in r.output and "centered in" in r.output
    [(url, kwargs, platform)] = opened
    assert url == "sim://left"
    assert platform.spec.name == "left, bench B"
    assert platform.safety_config.ramp_time == 0.2 and platform.safety_config.watchdog_period == 0.3
    # $FOOTPAD_CONFIG stands in for --config; an explicit URL equal to the file's keeps its spec and safety
    monkeypatch.setenv(ENV_VAR, cfg)
    r = invoke("home", "sim://left", "-q")
    assert r.exit_code == 0, r.output
    assert opened[-1][2].spec.name == "left, bench B" and opened[-1][2].safety_config.watchdog_period == 0.3
    # --spec wins over the file's spec
    spec_file = tmp_path / "left.toml"
    spec_file.write_text(footpad.PlatformSpec.paper("left").to_toml().replace('name = "', 'name = "from --spec '), "utf-8")
    r = invoke("home", "--spec", str(spec_file), "-q")
    assert r.exit_code == 0, r.output
    assert opened[-1][2].spec.name.startswith("from --spec")
    monkeypatch.delenv(ENV_VAR)
    r = invoke("center")
    assert r.exit_code == 2 and "--config" in r.output


# ---------------------------------------------------------------------------
# monitor / record / list (already had it; through the shared option now)

def test_monitor_record_list_with_the_example(tmp_path, monkeypatch):
    r = invoke("monitor", "--config", EXAMPLE, "--side", "left", "--duration", "0.2")
    assert r.exit_code == 0, r.output
    assert "sim://left?homed=1" in r.output
    out = tmp_path / "r.mcap"
    r = invoke("record", "--config", EXAMPLE, "--side", "right", "--out", str(out), "--duration", "0.2")
    assert r.exit_code == 0, r.output
    from footpad.tools.recording import recording_info

    assert recording_info(out).attachments == ["spec-right.toml"]
    assert "right platform, bench A" in out.read_bytes().decode("latin-1")
    probed = {}

    def fake_discover(**kwargs):
        probed.update(kwargs)
        return []

    monkeypatch.setattr("footpad.tools.discovery.discover", fake_discover)
    r = invoke("list", "--config", EXAMPLE, "--no-scan")
    assert r.exit_code == 0, r.output
    assert probed["netft"] == ["192.168.1.1:49152"]  # the example's [sensor]
    assert probed["ports"] == []  # its platforms are sim:// twins


# ---------------------------------------------------------------------------
# replay / plot / bench: accepted, validated, nothing opened

def test_replay_plot_bench_accept_config(tmp_path, opened):
    out = tmp_path / "r.mcap"
    assert invoke("record", "sim://right?homed=1", "--out", str(out), "--duration", "0.1").exit_code == 0
    r = invoke("replay", str(out), "--config", EXAMPLE, "--rows", "2")
    assert r.exit_code == 0 and "/footpad/right/state" in r.output, r.output
    r = invoke("plot", str(out), "--out", str(tmp_path / "r.png"), "--config", EXAMPLE)
    assert r.exit_code == 0 and (tmp_path / "r.png").stat().st_size > 1000, r.output
    r = invoke("bench", "--list", "--config", EXAMPLE)
    assert r.exit_code == 0 and ".py" in r.output, r.output
    assert opened == []  # none of them opened a platform
    for cmd in ("replay", "plot", "bench"):
        r = invoke(cmd, "--help")
        assert "opens no platform" in flat(r.output), cmd


# ---------------------------------------------------------------------------
# udev: serials from usb_serial

def test_udev_takes_serials_from_the_setup(tmp_path):
    r = invoke("udev", "--config", EXAMPLE)  # the example names no serials
    assert r.exit_code == 2 and "usb_serial" in r.output
    cfg = write(tmp_path, '[left]\nurl = "stm32:/dev/footpad-left?side=left"\nusb_serial = "066DFF515049657187212124"\n'
                          '[right]\nurl = "stm32:/dev/footpad-right?side=right"\nusb_serial = "0670FF485550755187121517"\n')
    r = invoke("udev", "--config", cfg)
    assert r.exit_code == 0, r.output
    assert 'ATTRS{serial}=="066DFF515049657187212124", SYMLINK+="footpad-left"' in r.stdout
    assert 'ATTRS{serial}=="0670FF485550755187121517", SYMLINK+="footpad-right"' in r.stdout
    r = invoke("udev", "--config", cfg, "--right", "ABCDEF0123")  # an explicit serial wins
    assert r.exit_code == 0, r.output
    assert 'ATTRS{serial}=="ABCDEF0123", SYMLINK+="footpad-right"' in r.stdout
    assert "0670FF485550755187121517" not in r.stdout
    bad = write(tmp_path, '[left]\nurl = "sim://left"\nusb_serial = 42\n', "bad.toml")
    r = invoke("udev", "--config", bad)
    assert r.exit_code == 1 and "left.usb_serial" in r.output


# ---------------------------------------------------------------------------
# sim firmware / sim netft

def test_sim_firmware_emulates_the_setup_side(tmp_path):
    r = invoke("sim", "firmware", "--config", EXAMPLE, "--side", "right", "--plant", "simple",
               "--port", "socket://127.0.0.1:0", "--duration", "0.2")
    assert r.exit_code == 0, r.output
    assert r.stdout.strip().endswith("?side=right")
    assert "spec: right platform, bench A" in r.stderr
    cfg = write(tmp_path, '[left]\nurl = "stm32:/dev/footpad-left?side=left"\nspec = "left"\n')
    r = invoke("sim", "firmware", "--config", cfg, "--plant", "simple", "--port", "socket://127.0.0.1:0",
               "--duration", "0.2")
    assert r.exit_code == 0, r.output
    assert r.stdout.strip().endswith("?side=left")  # the file's only platform, not the default right
    r = invoke("sim", "firmware", "--config", EXAMPLE, "--plant", "simple", "--duration", "0.2")
    assert r.exit_code == 1 and "--side" in r.output


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_sim_netft_serves_the_setup_sensor(tmp_path):
    r = invoke("sim", "netft", "--config", EXAMPLE, "--port", "0", "--cal-port", "0", "--duration", "0.2")
    assert r.exit_code == 0, r.output
    assert "at 1000 Hz" in r.output  # the example's rate; --port wins over its 49152
    port = _free_udp_port()
    cfg = write(tmp_path, f'[sensor]\nhost = "192.168.1.1"\nport = {port}\nrate = 500.0\n')
    r = invoke("sim", "netft", "--config", cfg, "--cal-port", "0", "--duration", "0.2")
    assert r.exit_code == 0, r.output
    assert f"RDT udp 127.0.0.1 {port}" in r.output and "at 500 Hz" in r.output
    r = invoke("sim", "netft", "--config", cfg, "--cal-port", "0", "--rate", "7000", "--port", "0", "--duration", "0.1")
    assert r.exit_code == 0 and "at 7000 Hz" in r.output, r.output
    r = invoke("sim", "netft", "--config", write(tmp_path, '[left]\nurl = "sim://left"\n', "nosensor.toml"),
               "--duration", "0.1")
    assert r.exit_code == 1 and "no [sensor]" in r.output


# ---------------------------------------------------------------------------
# demo: what the simulated task can take is reported, the rest listed as not applied

class _Stop(Exception):
    pass


def test_demo_applies_the_setup_and_lists_what_it_does_not_use(tmp_path, monkeypatch):
    seen = []

    def fake_run_task(config, progress=None):
        seen.append(config)
        raise _Stop

    monkeypatch.setattr("footpad.teleop.task.run.run_task", fake_run_task)
    r = invoke("demo", "--config", EXAMPLE, "--out", str(tmp_path / "d"), "--no-plot")
    assert isinstance(r.exception, _Stop), r.output
    text = " ".join(r.output.split())
    assert "example bench (twins)" in text
    assert "left spec: paper default (left) -- applied to the left twin" in text
    assert "right spec: paper default (right) + overrides -- applied to the right twin" in text
    assert "right telefunctioning: preset paper, robot_origin [0.5, -0.3, 0.4] -- applied" in text
    assert "sensor: netft at 192.168.1.1:49152 -- not used" in text
    assert seen[-1].specs["right"].name == "right platform, bench A"
    assert seen[-1].telefunctioning["right"].robot_origin == (0.5, -0.3, 0.4)
    cfg = write(tmp_path, '[right]\nurl = "sim://right"\n[safety.right]\nramp_time = 0.3\n')
    r = invoke("demo", "--config", cfg, "--no-plot", "--out", str(tmp_path / "d"))
    text = " ".join(r.output.split())
    assert "right safety: ramp_time = 0.3 -- applied" in text
    assert "left safety: no overrides" in text
    assert "right telefunctioning: none in the file" in text
    assert seen[-1].safety["right"].ramp_time == 0.3 and "left" not in seen[-1].safety
    assert len(seen) == 2
    assert "Applied to the task" in flat(invoke("demo", "--help").output)


def test_demo_that_drops_the_box_exits_1_with_the_message_on_stderr(tmp_path, monkeypatch):
    """A failed task follows the CLI's exit-code rule: 1 and 'footpad: error:' (docs/cli.md)."""
    from types import SimpleNamespace

    import numpy as np

    def fake_run_task(config, progress=None):
        metrics = SimpleNamespace(held=False, wall_time=1.0, real_time_factor=1.0, table=lambda: "metrics")

        def save(path):
            Path(path).write_bytes(b"")
            return Path(path)

        return SimpleNamespace(metrics=metrics, log={"t": np.array([0.0, 1.0])}, save=save)

    monkeypatch.setattr("footpad.teleop.task.run.run_task", fake_run_task)
    r = invoke("demo", "--no-plot", "--out", str(tmp_path / "d"))
    assert r.exit_code == 1, r.output
    assert "footpad: error: the box was dropped" in r.output
