"""Nothing stale reaches an I/O module that resumes after a stall (Modbus TCP and CANopen, emulated stack).

The emulated node is stalled mid-teleoperation (the host keeps commanding),
then resumed; the first set value it applies after resuming must be zero, and
it must be applied without any user action (no clear_faults / enable).  A
negative control disables the host's drop of queued output and shows the
same check catching the stale set value."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import footpad
from footpad.backends.direct import DirectPlatform
from footpad.drivers.io.modbus import ModbusIO
from footpad.errors import FootpadError
from footpad.safety import SafetyConfig
from footpad.state import FaultCode, Mode

pytestmark = pytest.mark.timeout(60)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "direct_lab.toml"
SAFETY = SafetyConfig(walls=False, watchdog_period=None, stale_period=None, ramp_time=0.0)


def lab(tmp_path: Path, transport: str) -> str:
    text = EXAMPLE.read_text()
    for old, new in (('transport = "modbus-tcp"   #', f'transport = "{transport}"   #'),
                     ("timeout = 0.5\n", "timeout = 0.05\n"),  # Modbus request timeout: detection in 50 ms
                     ("heartbeat_timeout = 0.25", "heartbeat_timeout = 0.5")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / f"lab-{transport}.toml"
    path.write_text(text)
    return str(path)


def held(p: DirectPlatform, q: np.ndarray) -> np.ndarray:
    tau = p.force_to_effort([0.0, 0.0, 0.0], q=q)  # gravity compensation
    tau[0] += 3.0
    return tau


def teleop_cycle(p: DirectPlatform, stall_before_command: object = None) -> None:
    """One cycle of a robust lab loop: read, command, step; footpad errors are reported, not fatal."""
    try:
        tau = held(p, p.read().q)
        if stall_before_command is not None:
            stall_before_command.stall()  # the node stalls while a non-zero set value is on its way
        p.command_effort(tau)
    except FootpadError:
        pass
    p.step()


def stall_and_resume(p: DirectPlatform, wait: float = 3.0) -> tuple[float, list]:
    """Teleoperate, stall the node right before a command, keep the loop running, resume; return
    the resume time and the module's output writes after it."""
    stack, node, module = p.emulation, p.emulation.server, p.emulation.module
    for j in p.counters:
        p.set_axis_origin(j, float(stack.twin.q[j]))
    p.enable()
    for _ in range(300):
        teleop_cycle(p)
    assert module.ao[0] > 0.1 and p.mode is Mode.ENABLED  # effort flowing
    t_stall = time.monotonic()
    teleop_cycle(p, stall_before_command=node)
    while p.mode is not Mode.FAULTED and time.monotonic() - t_stall < 5.0:
        teleop_cycle(p)
    assert p.mode is Mode.FAULTED and any(f.code is FaultCode.LINK_LOSS for f in p.faults)
    for _ in range(5):  # the loop keeps running against the stalled node
        teleop_cycle(p)
    t_resume = time.monotonic()
    node.resume()
    deadline = t_resume + wait
    while time.monotonic() < deadline:
        teleop_cycle(p)
        if any(t >= t_resume and kind == "analog" for t, kind, _ in list(module.output_log)):
            break
    for _ in range(20):
        teleop_cycle(p)
    return t_resume, [e for e in list(module.output_log) if e[0] >= t_resume]


@pytest.mark.parametrize("transport", ["modbus-tcp", "canopen"])
def test_first_set_value_after_resume_is_zero(tmp_path, transport):
    with footpad.open(f"direct:{lab(tmp_path, transport)}?lockstep=1", safety=SAFETY) as p:
        amp_ch = [p.config.channels.set_value[j] for j in p.amps.channels]
        t_resume, after = stall_and_resume(p)
        analog = [v for _, kind, v in after if kind == "analog" and set(amp_ch) & set(v)]
        assert analog, "the host never wrote to the resumed module"
        assert all(analog[0][ch] == 0.0 for ch in amp_ch if ch in analog[0]), analog[0]
        digital = [v for _, kind, v in after if kind == "digital"]
        assert digital and all(level == 0.0 for level in digital[0].values())  # enable low
        # without any user action the module now holds zero
        module = p.emulation.module
        assert [module.ao[ch] for ch in amp_ch] == [0.0] * len(amp_ch)
        assert p.mode is Mode.FAULTED and p.link_recoveries >= 1
        assert np.all(p.emulation.twin.effort == 0.0)
        # recovery: clear, enable, the ramp-free config applies the request at once but only after zero
        p.clear_faults()
        p.enable()
        teleop_cycle(p)
        assert p.mode is Mode.ENABLED and module.ao[0] > 0.1


def test_negative_control_without_drop_the_stale_write_arrives(tmp_path, monkeypatch):
    """The same check catches a host that leaves the timed-out request queued."""
    monkeypatch.setattr(ModbusIO, "drop_pending", lambda self: None)
    with footpad.open(f"direct:{lab(tmp_path, 'modbus-tcp')}?lockstep=1", safety=SAFETY) as p:
        amp_ch = [p.config.channels.set_value[j] for j in p.amps.channels]
        t_resume, after = stall_and_resume(p)
        analog = [v for _, kind, v in after if kind == "analog" and set(amp_ch) & set(v)]
        assert analog and analog[0][amp_ch[0]] > 0.1  # the stale set value reached the resumed module first


def test_negative_control_canopen_without_rewrite_the_node_holds_the_stale_value(tmp_path, monkeypatch):
    """CANopen frames to a stalled node are lost: only the host's rewrite of zero on recovery
    changes what the resumed node holds; without it the old set value stays applied."""
    monkeypatch.setattr(DirectPlatform, "_rewrite_zero", lambda self: None)
    with footpad.open(f"direct:{lab(tmp_path, 'canopen')}?lockstep=1", safety=SAFETY) as p:
        t_resume, after = stall_and_resume(p, wait=1.0)
        assert not [v for _, kind, v in after if kind == "analog"]
        assert p.emulation.module.ao[0] > 0.1 and p.emulation.twin.effort[0] > 1.0  # still pushing


# --------------------------------------------------------------------------------------------------
# The STM32 link (rosserial over a pty / TCP): a firmware whose main loop blocks for 1.5 s in the
# middle of teleoperation must read the zero when it resumes, not the efforts the host wrote before
# it noticed the stale telemetry.  The virtual firmware records every FootInputMsg it decodes
# (``fw.inputs``, device clock = time.monotonic()).
#
# What a host can guarantee: bytes handed to the device side cannot be recalled, and the firmware can
# block between the host's reply to its last telemetry frame and reading it.  So at most ONE non-zero
# frame -- that reply, written before anything could tell -- may precede the zero (in the same read);
# every frame written after the telemetry stopped is withheld (the pacing) and the zero follows at
# once.  The test asserts that bound; the negative control shows the old behaviour breaking it.

from footpad.backends.rosserial_link import RosserialLinkPlatform  # noqa: E402
from footpad.sim.faults import FaultPlayer, FaultScript, TimedFault  # noqa: E402
from test_fault_firmware_helpers import (  # noqa: E402
    event_time, faulted, is_zero_input, open_link, run_until, serve, stale_bound, teleoperate, to_effort,
)

STALL = 1.5  # [s] the scenario


def stall_mid_teleoperation(gen: int, port: str) -> tuple[list, Any, float]:
    """Teleoperate at 1 kHz, stall the firmware's loop for STALL s, keep the loop running through the
    resume; returns (every FootInputMsg the firmware decoded after resuming, the platform's faults,
    the detection latency [s] and the bound it must meet)."""
    with serve(gen, port) as srv:
        fw = srv.firmware
        p = open_link(srv, gen)
        try:
            to_effort(p, gen)
            t0 = time.monotonic()
            teleoperate(p, 0.6, t0)
            assert p.mode is Mode.ENABLED and not is_zero_input(fw.last_input)  # effort flowing
            player = FaultPlayer(FaultScript((TimedFault(0.0, "fw_stall", duration=STALL),)), firmware=srv).start()
            t_fault = run_until(p, lambda: faulted(p), STALL + 2.0, t0)
            faults = p.faults
            latency = t_fault - event_time(srv, "stall")
            run_until(p, lambda: event_time(srv, "stall end") < float("inf"), STALL + 2.0, t0)
            t_resume = event_time(srv, "stall end")
            teleoperate(p, 0.3, t0)  # the loop keeps commanding after the resume
            player.stop()
            after = [m for t, m in list(fw.inputs) if t >= t_resume]
            drops = p.session.stats.output_drops
            bound = stale_bound(p)
        finally:
            p.close()
        return after, (faults, latency, bound, drops), t_resume


@pytest.mark.parametrize("gen, port", [(1, "pty"), (1, "socket://127.0.0.1:0"), (2, "pty")],
                         ids=["gen1-pty", "gen1-tcp", "gen2-pty"])
def test_resumed_firmware_reads_the_zero_first(gen, port):
    after, (faults, latency, bound, drops), _ = stall_mid_teleoperation(gen, port)
    assert FaultCode.STALE_TELEMETRY in {f.code for f in faults}, faults
    assert latency <= bound, (latency, bound)
    assert drops >= 1  # the session's output buffer was reset before the fault's zero
    assert after, "the resumed firmware decoded no FootInputMsg"
    first_zero = next((i for i, m in enumerate(after) if is_zero_input(m)), None)
    assert first_zero is not None and first_zero <= 1, after[:3]  # the zero, after at most the one reply
    assert all(is_zero_input(m) for m in after[first_zero:]), [m for m in after if not is_zero_input(m)][:3]
    print(f"\n[reliability] fw_stall {STALL} s (gen{gen}, {port}): stale after {latency * 1e3:.0f} ms "
          f"(bound {bound * 1e3:.0f} ms); on resume {first_zero} non-zero frame(s) before the zero, "
          f"{len(after)} effort frames read")


@pytest.mark.parametrize("gen", [1, 2])
def test_negative_control_unpaced_efforts_reach_the_resumed_firmware(gen, monkeypatch):
    """The old behaviour (every command written at once, whatever the telemetry): the same check
    catches the efforts queued for the stalled firmware arriving ahead of the zero."""
    monkeypatch.setattr(RosserialLinkPlatform, "_effort_gate", lambda self, tau: True)
    after, _, _ = stall_mid_teleoperation(gen, "pty")
    stale = next((i for i, m in enumerate(after) if is_zero_input(m)), len(after))
    assert stale > 1 and not is_zero_input(after[0]), (stale, after[:3])  # beyond the fix's bound
    print(f"\n[reliability] negative control gen{gen}: {stale} stale effort frames reached the resumed "
          "firmware ahead of the zero")
