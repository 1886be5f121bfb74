"""Stm32Platform end to end against the virtual firmware over a real pty and TCP."""

from __future__ import annotations

import gc
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from typing import Callable

import numpy as np
import pytest

import footpad
from conftest import LENIENT
from footpad.backends.stm32 import Stm32Platform
from footpad.drivers.rosserial import gen1
from footpad.drivers.rosserial.ros1 import MessageDef
from footpad.errors import ChecksumMismatchError, CommandError, LinkError, NotHomedError, URLError
from footpad.sim.rosserial.firmware import FirmwareConfig, VirtualFirmware
from footpad.sim.rosserial.plant import SimplePlant
from footpad.sim.rosserial.serial_port import FirmwareServer
from footpad.model.spec import PlatformSpec
from footpad.state import FaultCode, Mode

pytestmark = pytest.mark.timeout(60)


def wait_for(pred: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.005)


def open_platform(srv: FirmwareServer, **params) -> Stm32Platform:
    # the firmware shares this process (and its GIL) with the host on a loaded
    # 2-core machine: a generous staleness timeout unless a test sets its own
    params.setdefault("timeout", 0.5)
    p = footpad.open(srv.platform_url(**params), safety=LENIENT)
    assert isinstance(p, Stm32Platform)
    return p


def home(p: Stm32Platform, timeout: float = 15.0) -> list[str]:
    """Drive homing through stateDes and return the device states seen per frame."""
    seen: list[str] = []

    def hook(_platform, state) -> None:
        if not seen or seen[-1] != state.device_state:
            seen.append(state.device_state)

    p.add_cycle_hook(hook)
    p.request_device_state("homing")
    wait_for(lambda: seen[-1:] == ["normal"], timeout, "the firmware to reach normal")
    p.remove_cycle_hook(hook)
    return seen


def check_efforts_and_close(srv: FirmwareServer, p: Stm32Platform, plant) -> None:
    fw = srv.firmware
    p.enable()
    p.command_effort([1.5, -2.0, 0.1, 0.0, 0.0])  # d1 (Y), d2 (X), theta (= -pitch)
    wait_for(lambda: fw.last_input is not None and fw.last_input.FxDes != 0.0, 2.0, "the input to arrive")
    inp = fw.last_input
    assert (inp.FxDes, inp.FyDes, inp.TphiDes, inp.stateDes) == pytest.approx((-2.0, 1.5, -0.1, gen1.NORMAL))
    assert inp.TthetaDes == 0.0 and inp.TpsiDes == 0.0
    q_before = p.read().q
    plant_before = plant.q
    time.sleep(0.05)
    # the plant receives it on the same joints, the reported effort comes back in q order
    assert plant.effort[:3] == pytest.approx([1.5, -2.0, 0.1], abs=0.02)
    time.sleep(0.4)
    moved, plant_moved = p.read().q - q_before, plant.q - plant_before
    assert moved[0] > 0.005 and moved[1] < -0.005  # d1 pushed +, d2 pushed -
    assert moved[:3] == pytest.approx(plant_moved[:3], rel=0.25, abs=2e-3)  # host sees the plant's motion
    wait_for(lambda: abs(p.read().effort[1] + 2.0) < 0.02, 1.0, "the reported effort")
    assert p.read().effort[:3] == pytest.approx([1.5, -2.0, 0.1], abs=0.02)
    p.close()
    wait_for(lambda: fw.stats.tx_stops == 1, 1.0, "TX stop")
    assert fw.last_input == gen1.FootInput(0.0, 0.0, 0.0, 0.0, 0.0, gen1.NORMAL)  # sent before TX stop
    assert not fw.configured


def test_pty_handshake_homing_readout_efforts_close(firmware) -> None:
    q0 = (0.05, -0.06, math.radians(-20.0), math.radians(17.0), math.radians(-8.0))
    with firmware("pty", q0=q0, homing_scale=0.3) as srv:
        fw = srv.firmware
        p = open_platform(srv)
        assert p.session.topic_ids() == {"/FI_Output/Right": 125, "/FI_Input/Right": 100}
        s = p.read()
        assert s.device_state == "homing" and s.mode is Mode.HOMING and not s.homed.any()
        assert np.all(np.isnan(s.wrench))
        # passive roll/yaw are absolute (potentiometers): SI radians right away
        assert s.q[3] == pytest.approx(math.radians(17.0), abs=math.radians(0.05))
        assert s.q[4] == pytest.approx(math.radians(-8.0), abs=math.radians(0.05))
        with pytest.raises(NotHomedError, match="homing"):
            p.enable()
        seen = home(p)
        assert fw.inputs[0][1].stateDes == gen1.HOMING
        assert seen[-3:] == ["homing", "centering", "normal"]
        s = p.read()
        assert s.mode is Mode.IDLE and list(s.homed) == [True, True, True, False, False]
        # referenced: q in SI and q order equals the plant's true joints
        time.sleep(0.3)
        s, q = p.read(), fw.plant.q
        assert s.q[:2] == pytest.approx(q[:2], abs=2e-4)
        assert s.q[2] == pytest.approx(q[2], abs=math.radians(0.2) + 0.05 * abs(fw.plant.dq[2]))
        assert s.dq == pytest.approx(fw.plant.dq, abs=0.05)
        check_efforts_and_close(srv, p, fw.plant)


def test_tcp_with_the_physics_twin_default_timings(firmware) -> None:
    with firmware("socket://127.0.0.1:0", plant="twin") as srv:
        fw = srv.firmware
        assert srv.url.startswith("socket://127.0.0.1:")
        p = open_platform(srv)
        assert fw.config.homing_wait == 0.7 and fw.config.centering_hold == 0.5 and fw.config.homing_scale == 1.0
        seen = home(p, timeout=20.0)
        assert seen[-3:] == ["homing", "centering", "normal"]
        t_center, t_normal = fw.transitions[-2][0], fw.transitions[-1][0]
        assert t_normal - t_center >= 0.5
        time.sleep(0.2)
        s, q = p.read(), fw.plant.q
        # without gravity compensation the pedal tips over in normal: allow the
        # lag of the firmware's ~20 ms position filter on a moving joint
        lag = 0.06 * np.abs(fw.plant.dq)  # ~20 ms filter + frame age + thread scheduling
        assert np.all(np.abs(s.q[:3] - q[:3]) <= np.array([1e-3, 1e-3, math.radians(0.5)]) + lag[:3])
        assert s.tip == pytest.approx(footpad.model.kinematics.tip_position(s.q, p.spec))
        check_efforts_and_close(srv, p, fw.plant)


def test_zero_effort_on_exception_inside_with(firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        with pytest.raises(RuntimeError, match="user bug"):
            with open_platform(srv) as p:
                p.enable()
                p.command_effort([3.0, 3.0, 0.0, 0.0, 0.0])
                wait_for(lambda: fw.desired.FxDes == 3.0, 2.0, "the effort")
                raise RuntimeError("user bug")
        # the zero was written before close() returned; the firmware decodes it on its own thread
        wait_for(lambda: fw.desired == gen1.FootInput(0.0, 0.0, 0.0, 0.0, 0.0, gen1.NORMAL), 1.0, "the zero")
        wait_for(lambda: fw.stats.tx_stops == 1 and fw.applied == (0.0, 0.0, 0.0), 1.0, "TX stop, zero applied")


def test_zero_effort_on_garbage_collection(firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        p = open_platform(srv)
        p.enable()
        p.command_effort([0.0, 4.0, 0.0, 0.0, 0.0])
        wait_for(lambda: fw.desired.FxDes == 4.0, 2.0, "the effort")
        del p
        gc.collect()
        wait_for(lambda: fw.stats.tx_stops == 1, 2.0, "TX stop after garbage collection")
        assert fw.desired == gen1.FootInput(0.0, 0.0, 0.0, 0.0, 0.0, gen1.NORMAL)


def test_closing_during_homing_aborts_to_zero_effort(firmware) -> None:
    # booted in normal operation: the request starts a homing (a firmware that boots
    # homing may latch its switches before the host's request arrives, then applies none)
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        p = open_platform(srv)
        p.request_device_state("homing")
        wait_for(lambda: fw.applied[0] > 5.0, 2.0, "homing effort")
        p.command_effort(np.zeros(5))  # not forwarded: it would not stop the homing anyway
        assert fw.state == gen1.HOMING
        p.close()
        wait_for(lambda: fw.stats.tx_stops == 1, 1.0, "TX stop")
        assert fw.state == gen1.NORMAL and fw.desired.FxDes == 0.0
        wait_for(lambda: fw.applied == (0.0, 0.0, 0.0), 1.0, "zero applied")


def test_stale_telemetry_faults_and_recovers(firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        p = open_platform(srv, timeout=0.05)
        p.enable()
        p.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
        srv.paused = True  # the firmware hangs: the port stays open, nothing comes
        wait_for(lambda: p.mode is Mode.FAULTED, 2.0, "the stale fault")
        s = p.read()
        assert p.read().seq == s.seq  # no new sample
        assert [f.code for f in s.faults] == [FaultCode.STALE_TELEMETRY]
        assert "no custom_msgs/FootOutputMsg" in s.faults[0].cause
        with pytest.raises(LinkError, match="still no telemetry"):
            p.clear_faults()
        srv.paused = False
        # the zero written at the fault is applied once the firmware runs again
        wait_for(lambda: fw.desired.FyDes == 0.0 and fw.stats.inputs >= 2, 2.0, "the zero effort")
        wait_for(lambda: not p._stale, 2.0, "telemetry")
        p.clear_faults()
        assert p.mode is Mode.IDLE
        p.enable()
        p.close()


@pytest.mark.parametrize("kind", ["pty", "tcp"])
def test_unplug_gives_link_error_and_replug_recovers(kind: str, tmp_path, firmware) -> None:
    port, link = ("pty", tmp_path / "footpad-right") if kind == "pty" else ("socket://127.0.0.1:0", None)
    with firmware(port, link=link, boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        p = footpad.open(srv.platform_url(timeout=0.5), safety=LENIENT, reconnect_interval=0.05)
        p.enable()
        p.command_effort([1.0, 1.0, 0.0, 0.0, 0.0])
        srv.unplug(reset=True)  # the cable is pulled: the Nucleo loses power too
        wait_for(lambda: p.mode is Mode.FAULTED, 3.0, "the link-loss fault")
        assert FaultCode.LINK_LOSS in [f.code for f in p.read().faults]
        with pytest.raises(LinkError, match="link lost"):
            p.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
        with pytest.raises(LinkError):
            p.clear_faults()
        srv.replug()
        n = p.session.stats.frames
        wait_for(lambda: p.link_up and p.session.stats.frames > n + 5, 5.0, "reconnection and telemetry")
        assert p.session.stats.reconnects >= 1 and p.session.stats.negotiations >= 2
        p.clear_faults()
        s = p.read()
        assert s.device_state == "normal" and s.mode is Mode.IDLE  # the reset firmware boots in normal here
        p.enable()
        p.command_effort([0.0, 2.0, 0.0, 0.0, 0.0])
        wait_for(lambda: fw.desired.FxDes == 2.0, 2.0, "the effort after recovery")
        p.close()
        wait_for(lambda: fw.stats.tx_stops >= 1, 1.0, "TX stop")
        assert fw.desired.FxDes == 0.0


def test_time_sync_keeps_telemetry_flowing_scaled_timers(firmware) -> None:
    # timer_scale 0.1: time requests every 0.25 s, silence after 1.1 s without replies
    with firmware("pty", boot_state=gen1.NORMAL, timer_scale=0.1) as srv:
        fw = srv.firmware
        with open_platform(srv) as p:
            n0 = p.session.stats.frames
            time.sleep(2.5)
            assert fw.stats.sync_losses == 0 and fw.stats.time_replies >= 8
            assert p.session.stats.frames - n0 > 400 and p.mode is not Mode.FAULTED
            # negative control: a host that stops answering loses the device after 1.1 s
            p.session.answer_time = False
            wait_for(lambda: fw.stats.sync_losses >= 1, 3.0, "the sync loss")


@pytest.mark.slow
@pytest.mark.timeout(40)
def test_telemetry_flows_past_15_s_real_timers(firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        with open_platform(srv) as p:
            time.sleep(16.0)
            n = p.session.stats.frames
            time.sleep(0.2)
            assert p.session.stats.frames > n and fw.configured
            assert fw.stats.sync_losses == 0 and fw.stats.time_replies >= 6
            assert p.mode is not Mode.FAULTED and p.session.stats.negotiations == 1


def test_md5_mismatch_is_a_clear_error(firmware) -> None:
    other = MessageDef.parse("custom_msgs/FootOutputMsg", gen1.FOOT_OUTPUT_TEXT.replace("int16 state", "int32 state"))
    fake = gen1.MessageProfile(**{**gen1.GEN1.__dict__, "output": other})
    with firmware("pty", profile=fake) as srv:
        with pytest.raises(ChecksumMismatchError) as err:
            open_platform(srv, connect_timeout=3)
        assert other.md5 in str(err.value) and gen1.FOOT_OUTPUT_MD5 in str(err.value)


def test_wrong_side_is_named(firmware) -> None:
    with firmware("pty", side="left") as srv:
        with pytest.raises(LinkError, match="/FI_Output/Left"):
            footpad.open(f"stm32:{srv.url}?side=right&connect_timeout=0.5", safety=LENIENT)


def test_wrong_platform_id_is_refused() -> None:
    import dataclasses

    spec = PlatformSpec.paper("right")
    odd = spec.replace(firmware=dataclasses.replace(spec.firmware, platform_id=2))
    fw = VirtualFirmware(SimplePlant(odd), odd, config=FirmwareConfig(boot_state=gen1.NORMAL))
    with FirmwareServer(fw, "pty") as srv:
        with pytest.raises(LinkError, match="platform id 2"):
            footpad.open(srv.platform_url(), safety=LENIENT)


def test_url_and_argument_errors(tmp_path, firmware) -> None:
    with pytest.raises(URLError, match="no serial port"):
        footpad.open("stm32:?side=right", safety=LENIENT)
    with pytest.raises(URLError, match="side"):
        footpad.open("stm32:/dev/null?side=middle", safety=LENIENT)
    with pytest.raises(URLError, match="unknown parameter"):
        footpad.open("stm32:/dev/null?bauds=9600", safety=LENIENT)
    with pytest.raises(LinkError, match="cannot open"):
        footpad.open(f"stm32:{tmp_path / 'missing'}", safety=LENIENT)
    with firmware("pty", boot_state=gen1.NORMAL, baud=115200) as srv:  # the pty checks the host's baud rate
        with open_platform(srv, baud=115200, timeout=0.5) as p:
            assert p.baud == 115200 and p.timeout == 0.5
            with pytest.raises(CommandError, match="homing, centering, normal"):
                p.request_device_state("teleoperation")
            with pytest.raises(CommandError, match="passive"):
                p.command_effort([0.0, 0.0, 0.0, 1.0, 0.0])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_sends_zero_and_exits(sig: int, firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        # SIGTERM: no `with` block (the handler must do it); Ctrl-C: a `with` block unwinds
        body = ("p = footpad.open(URL, safety=dict(ramp_time=0.0, watchdog_period=None))\n" if sig == signal.SIGTERM
                else "with footpad.open(URL, safety=dict(ramp_time=0.0, watchdog_period=None)) as p:\n")
        script = "import sys, time, footpad\nURL = %r\n" % srv.platform_url(timeout=0.5) + body + textwrap.indent(
            "p.enable()\np.command_effort([0.0, 5.0, 0.0, 0.0, 0.0])\nprint('ready', flush=True)\ntime.sleep(30)\n",
            "" if sig == signal.SIGTERM else "    ")
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline()
            assert line.strip() == "ready", proc.stderr.read() if proc.stderr else ""
            wait_for(lambda: fw.desired.FxDes == 5.0, 3.0, "the effort")
            proc.send_signal(sig)
            rc = proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
        if sig == signal.SIGTERM:
            assert rc == 128 + signal.SIGTERM  # SystemExit(143) raised by the chained default
        assert fw.desired == gen1.FootInput(0.0, 0.0, 0.0, 0.0, 0.0, gen1.NORMAL)
        wait_for(lambda: fw.stats.tx_stops == 1, 2.0, "TX stop from close()")


def test_sigterm_handler_is_chained_and_restored(firmware) -> None:
    calls: list[int] = []
    prev = signal.signal(signal.SIGTERM, lambda s, f: calls.append(s))
    try:
        with firmware("pty", boot_state=gen1.NORMAL) as srv:
            fw = srv.firmware
            p = open_platform(srv)
            p.enable()
            p.command_effort([2.0, 0.0, 0.0, 0.0, 0.0])
            wait_for(lambda: fw.desired.FyDes == 2.0, 2.0, "the effort")
            os.kill(os.getpid(), signal.SIGTERM)
            wait_for(lambda: calls == [signal.SIGTERM], 2.0, "the chained handler")
            wait_for(lambda: fw.desired.FyDes == 0.0, 2.0, "the zero from the handler")
            p.close()
            assert signal.getsignal(signal.SIGTERM) is not None
            os.kill(os.getpid(), signal.SIGTERM)
            wait_for(lambda: calls == [signal.SIGTERM] * 2, 2.0, "the restored handler")
    finally:
        signal.signal(signal.SIGTERM, prev)


def test_two_platforms_share_nothing(firmware) -> None:
    with firmware("pty", boot_state=gen1.NORMAL) as right, \
            firmware("pty", side="left", boot_state=gen1.NORMAL) as left:
        with open_platform(right) as pr, open_platform(left) as pl:
            pr.enable()
            pl.enable()
            pr.command_effort([1.0, 0.0, 0.0, 0.0, 0.0])
            pl.command_effort([0.0, 0.0, 0.2, 0.0, 0.0])
            wait_for(lambda: right.firmware.desired.FyDes == 1.0, 2.0, "right")
            wait_for(lambda: left.firmware.desired.TphiDes != 0.0, 2.0, "left")
            assert right.firmware.desired.TphiDes == 0.0 and left.firmware.desired.FyDes == 0.0
            assert pl.read().device_state == "normal" and pl.session.topic_ids()["/FI_Input/Left"] == 100
