"""The second-generation firmware end to end over a pty: footpad.open("stm32:...") against VirtualFirmware2.

Expected values are worked out from the reference (message order X, Y,
PITCH, ROLL, YAW; theta = -pitch in the gen2 preset; degrees on the wire;
the roll/yaw differential motor4 = (yaw + roll) / 2, motor5 = (yaw - roll) / 2).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import footpad
from footpad.backends.stm32 import Stm32Platform
from footpad.backends.stm32_gen2 import Stm32Gen2Platform
from footpad.drivers.rosserial import gen1, gen2
from footpad.drivers.rosserial.gen2 import CENTERING, EMERGENCY, HOMING, TELEOPERATION
from footpad.errors import ChecksumMismatchError, FaultError, LinkError
from footpad.sim.rosserial.firmware_gen2 import VirtualFirmware2
from footpad.state import FaultCode, Mode

from conftest import LENIENT

DEG = math.pi / 180


def _open(srv, **params):  # type: ignore[no-untyped-def]
    params.setdefault("generation", 2)
    params.setdefault("timeout", 0.5)  # telemetry staleness: generous on a loaded CI machine
    return footpad.open(srv.platform_url(**params), safety=LENIENT)


def _wait(cond, timeout: float = 2.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.005)


def test_one_url_detects_the_generation(firmware, firmware2) -> None:
    with firmware2("pty") as srv:
        t0 = time.monotonic()
        with footpad.open(srv.platform_url(), safety=LENIENT) as p:  # no generation, no baud
            assert isinstance(p, Stm32Gen2Platform) and p.baud == 921600 and p.spec.name == "gen2-right"
        assert time.monotonic() - t0 < 3.0
    with firmware("pty", boot_state=gen1.NORMAL) as srv:
        with footpad.open(srv.platform_url(), safety=LENIENT) as p:
            assert isinstance(p, Stm32Platform) and p.baud == 230400 and p.spec.name == "paper-right"


def test_handshake_and_parameters_answered(firmware2, tmp_path) -> None:
    (tmp_path / "pid_pos.yaml").write_text("p_pos:\n- 4000.0\n- 4100.0\n- 9000.0\n- 4200.0\n- 4300.0\n")
    params = gen2.FirmwareParams.from_lab_yaml(tmp_path)
    with firmware2("pty") as srv:
        fw = srv.firmware
        with footpad.open(srv.platform_url(generation=2), safety=LENIENT, firmware_params=params) as p:
            st = p.read()
            assert st.device_state == "emergency" and st.mode is Mode.IDLE and not st.homed.any()
            ids = p.session.topic_ids()
            assert ids == {"/FI_Output/Right": 125, "/FI_Input/Right": 102, "/update_right_state": 100,
                           "/update_right_state#response": 126, "/update_right_controller": 101,
                           "/update_right_controller#response": 127}
            names = [f.name for f in fw.param_log]
            assert names[:14] == [f"/right/{n}" for n in gen2.FLOAT_PARAMS]
            assert fw.stats.param_timeouts == 0 and max(f.waited for f in fw.param_log) < 0.5  # never the 1 s timeout
            assert fw.params["p_pos"] == (4000.0, 4100.0, 9000.0, 4200.0, 4300.0)  # taken, firmware order
            assert [f.used for f in fw.param_log if f.name != "/right/p_pos"] == [False] * 13  # empty: defaults
            n0, t0 = fw.stats.telemetry, time.monotonic()
            time.sleep(0.4)
            rate = (fw.stats.telemetry - n0) / (time.monotonic() - t0)
            assert 215 < rate < 285, rate  # the 4 ms ticker (250 Hz; loaded CI machines jitter)


def test_home_through_centering_to_teleoperation_and_efforts(firmware2) -> None:
    with firmware2("pty") as srv:
        fw = srv.firmware
        with _open(srv) as p:
            report = p.home()
            assert report.method == "firmware" and all(a.found for a in report.axes)
            seq = [(a, b) for _, a, b in fw.transitions]
            assert seq[:3] == [(EMERGENCY, HOMING), (HOMING, CENTERING), (CENTERING, TELEOPERATION)]
            assert fw.state_requests[-1][1:] == (HOMING, (1, 0, 0, 0, 0))  # exactly five components
            st = p.read()
            assert st.mode is Mode.IDLE and st.device_state == "teleoperation" and st.homed.all()
            assert np.all(np.abs(st.q[:2]) < 0.003) and abs(st.q[2]) < 3 * DEG
            p.enable()
            # d1 = Y, d2 = X, theta = -pitch, phi = roll, psi = yaw
            p.command_effort([1.5, -2.0, 0.25, 0.5, -0.75])
            _wait(lambda: fw.last_input is not None and fw.last_input.effort[0] != 0.0)
            msg = fw.last_input
            assert msg.effort == (-2.0, 1.5, -0.25, 0.5, -0.75)  # X, Y, PITCH, ROLL, YAW
            assert msg.filter_axis_force == (1.0,) * 5
            time.sleep(0.02)
            # the firmware mixes roll/yaw onto motors 4/5 and the plant gets the joint efforts back
            np.testing.assert_allclose(fw.plant.effort, [1.5, -2.0, 0.25, 0.5, -0.75], atol=1e-5)
            kt_r = 0.231 * 12.96
            assert fw.motor_current[3] == pytest.approx((-0.75 + 0.5) / 2 / kt_r, rel=1e-5)
            assert fw.motor_current[4] == pytest.approx((-0.75 - 0.5) / 2 / kt_r, rel=1e-5)
            _wait(lambda: abs(p.read().effort[3] - 0.5) < 1e-5)
            np.testing.assert_allclose(p.read().effort, [1.5, -2.0, 0.25, 0.5, -0.75], atol=1e-5)
            p.command_effort([0.0, 0.0, 0.0, 0.0, 0.0])
            # center(): setState(CENTERING), back to teleoperation by itself
            p.disable()
            rep = p.center()
            assert rep.method == "firmware" and fw.state_requests[-1][1] == CENTERING
            assert p.read().device_state == "teleoperation"
        # close: zero effort, then setState(EMERGENCY)
        _wait(lambda: fw.state == EMERGENCY)
        assert fw.state_requests[-1][1:] == (EMERGENCY, (1, 0, 0, 0, 0))
        assert fw.last_input.effort == (0.0,) * 5
        assert fw.stats.param_timeouts == 0


def test_emergency_on_exception(firmware2) -> None:
    with firmware2("pty", boot_state=TELEOPERATION) as srv:
        fw = srv.firmware
        with pytest.raises(RuntimeError):
            with _open(srv):
                raise RuntimeError("user code failed")
        # the request is recorded when it arrives and takes effect at the end of the firmware's next step
        _wait(lambda: fw.state_requests and fw.state_requests[-1][1] == EMERGENCY and fw.state == EMERGENCY)
        assert fw.state == EMERGENCY and fw.last_input.effort == (0.0,) * 5


def test_emergency_on_sigterm(firmware2) -> None:
    with firmware2("pty", boot_state=TELEOPERATION) as srv:
        fw = srv.firmware
        script = textwrap.dedent(f"""
            import time, footpad
            p = footpad.open({srv.platform_url(generation=2)!r}, safety=dict(ramp_time=0.0, watchdog_period=None))
            p._homed = True   # as after home(): enable() needs a homing seen by this platform
            p.enable()
            p.command_effort([0.0, 3.0, 0.0, 0.0, 0.0])
            print('ready', flush=True)
            time.sleep(30)
        """)
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        try:
            assert proc.stdout is not None and proc.stdout.readline().strip() == "ready", proc.stderr.read()
            _wait(lambda: fw.last_input is not None and fw.last_input.effort[0] == 3.0)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(10) == 128 + signal.SIGTERM
        finally:
            proc.kill()
        _wait(lambda: fw.state == EMERGENCY)
        assert fw.state_requests[-1][1] == EMERGENCY and fw.last_input.effort == (0.0,) * 5


def test_emergency_at_garbage_collection(firmware2) -> None:
    import gc

    with firmware2("pty", boot_state=TELEOPERATION) as srv:
        fw = srv.firmware
        p = _open(srv, timeout=1.0)
        p._homed = True
        p.enable()
        p.command_effort([0.0, 2.0, 0.0, 0.0, 0.0])
        _wait(lambda: fw.last_input is not None and fw.last_input.effort[0] == 2.0)
        del p
        gc.collect()
        _wait(lambda: fw.state == EMERGENCY and fw.state_requests[-1][1] == EMERGENCY)
        assert fw.last_input.effort == (0.0,) * 5


def test_sticky_driver_fault_needs_reset(firmware2) -> None:
    with firmware2("pty") as srv:
        fw = srv.firmware
        with _open(srv) as p:
            p.home()
            p.enable()
            fw.driver_fault()  # an ESCON status pin falls: EMERGENCY every step
            # EMERGENCY against the last requested state -> the sticky fault, saying what recovers it
            _wait(lambda: any("RESET_UC" in f.cause for f in p.read().faults))
            assert p.read().mode is Mode.FAULTED
            fault = next(f for f in p.read().faults if "RESET_UC" in f.cause)
            assert fault.code is FaultCode.DEVICE and "power-cycle" in fault.cause
            with pytest.raises(FaultError, match=r"reset=True"):
                p.clear_faults()
            assert fw.stats.resets == 0  # never silently
            p.clear_faults(reset=True)
            assert fw.stats.resets == 1 and not fw.sticky_fault
            st = p.read()
            assert st.mode is Mode.IDLE and st.device_state == "emergency" and not st.homed.any()
            assert fw.stats.param_timeouts == 0  # the rebooted firmware's parameter requests were answered


def test_sticky_fault_is_seen_by_the_users_read_too(firmware2) -> None:
    """The user's ``read()`` takes the first EMERGENCY sample before the reader thread's cycle
    does (here forced: the reader's cycles are held off, as when the user's loop has the lock
    at that frame): it must still report the sticky fault (not only "left teleoperation",
    after which the requested EMERGENCY would hide it) and ``clear_faults()`` must still ask
    for ``reset=True``."""
    with firmware2("pty") as srv:
        fw = srv.firmware
        with _open(srv) as p:
            p.home()
            p.enable()
            time.sleep(0.2)  # the TELEOPERATION request is older than sticky_after
            try_lock = p._try_lock
            p._try_lock = lambda: False  # type: ignore[method-assign]  # the reader loses every race
            try:
                fw.driver_fault()
                _wait(lambda: p._sample is not None and p._sample.state == EMERGENCY)
                st = p.read()
            finally:
                p._try_lock = try_lock  # type: ignore[method-assign]
            assert st.mode is Mode.FAULTED
            assert any("RESET_UC" in f.cause for f in st.faults), st.faults
            with pytest.raises(FaultError, match=r"reset=True"):
                p.clear_faults()


def test_wrong_baud_and_unknown_md5(firmware2) -> None:
    with firmware2("pty") as srv:
        t0 = time.monotonic()
        with pytest.raises(LinkError, match=r"230400 baud.*921600"):
            footpad.open(srv.platform_url(baud=230400, connect_timeout=0.8), safety=LENIENT)
        assert time.monotonic() - t0 < 2.0
        with pytest.raises(ChecksumMismatchError, match="generation=1.*2008763e24ad7127d2bae04ecfb00678"):
            footpad.open(srv.platform_url(generation=1, baud=921600, connect_timeout=1), safety=LENIENT)

    class Modified(VirtualFirmware2):
        def _announce(self, now: float) -> None:
            n = len(self._queue)
            super()._announce(now)  # queues a time request, then the output topic's TopicInfo
            from footpad.drivers.rosserial.framing import TopicInfo, encode_frame

            self._queue[n + 1] = encode_frame(0, TopicInfo(125, self.output_topic, "custom_msgs/FootOutputMsg",
                                                       "0123456789abcdef0123456789abcdef").encode())

    with firmware2("pty", firmware_class=Modified) as srv:
        with pytest.raises(ChecksumMismatchError) as info:
            footpad.open(srv.platform_url(connect_timeout=2), safety=LENIENT)
        text = str(info.value)
        assert "0123456789abcdef0123456789abcdef" in text
        assert gen1.FOOT_OUTPUT_MD5 in text and gen2.FOOT_OUTPUT_MD5 in text


def test_firmware_impedance_feature(firmware2) -> None:
    with firmware2("pty") as srv:
        fw = srv.firmware
        with _open(srv) as p:
            p.home()
            p.enable()
            target = [0.01, -0.02, 2 * DEG, 0.0, 0.0]
            p.set_firmware_impedance(target, stiffness=[200, 300, 1.0, 1.0, 1.0], damping=[10, 10, 0.05, 0.05, 0.05])
            _wait(lambda: fw.controller == gen2.POSITION_CTRL and fw.components[gen2.CUSTOM_IMPEDANCE] == 1)
            m = fw.last_input
            assert m.position[:3] == pytest.approx((-0.02, 0.01, -2.0), abs=1e-6)  # X, Y [m], pitch [deg]
            assert m.kp[:2] == (300.0, 200.0)
            assert m.kp[2] == pytest.approx(1.0 / (1e-4 * 180 / math.pi), rel=1e-6)  # param unit 1e-4 Nm/deg
            assert not fw.default_control
            _wait(lambda: abs(p.read().q[1] + 0.02) < 0.004 and abs(p.read().q[0] - 0.01) < 0.004, timeout=3.0)
            p.disable()
            _wait(lambda: fw.controller == gen2.TORQUE_CTRL and fw.components == (1, 0, 0, 0, 0))


def test_discovery_reports_the_generation(firmware2) -> None:
    from footpad.tools.discovery import probe_serial

    with firmware2("pty") as srv:
        dev = probe_serial(srv.url, timeout=0.5)  # silent at 230400, answers at 921600
        assert dev.status == "ok" and dev.generation == 2 and dev.details["generation"] == 2
        assert dev.url == f"stm32:{srv.url}?side=right&baud=921600"
        # and `footpad list` shows it: a "gen" column in the table, "generation" in --json
        proc = subprocess.run([sys.executable, "-m", "footpad", "list", "--no-scan", "--port", srv.url, "--json",
                               "--timeout", "0.5"], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout.splitlines()[0])["generation"] == 2


def test_cli_sim_firmware_generation_2() -> None:
    proc = subprocess.run([sys.executable, "-m", "footpad", "sim", "firmware", "--generation", "2", "--plant",
                           "simple", "--duration", "0.3"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("stm32:/dev/pts/") and "generation 2" in proc.stderr and "921600" in proc.stderr


def test_setup_file_firmware_params_reach_the_firmware(firmware2, tmp_path) -> None:
    """``[right.firmware_params]`` in a setup file: the lab's YAML plus a key
    written in the file, answered to the firmware's RequestParam."""
    from footpad.tools.setup_file import load_setup

    (tmp_path / "lab").mkdir()
    (tmp_path / "lab" / "pid_pos.yaml").write_text("p_pos:\n- 4000.0\n- 4100.0\n- 9000.0\n- 4200.0\n- 4300.0\n")
    with firmware2("pty") as srv:
        setup_path = tmp_path / "bench.toml"
        setup_path.write_text(
            f'[right]\nurl = "{srv.platform_url(generation=2, timeout=0.5)}"\nspec = "gen2-right"\n'
            '[right.firmware_params]\nyaml = "lab"\n"i_pos" = [1.0, 2.0, 3.0, 4.0, 5.0]\n')
        setup = load_setup(setup_path)
        with setup.open("right", safety=LENIENT) as p:
            p.read()
            fw = srv.firmware
            assert fw.params["p_pos"] == (4000.0, 4100.0, 9000.0, 4200.0, 4300.0)  # from the YAML, relative path
            assert fw.params["i_pos"] == (1.0, 2.0, 3.0, 4.0, 5.0)  # a key of the file
            assert fw.stats.param_timeouts == 0


def test_setup_file_firmware_params_errors_name_the_file(tmp_path) -> None:
    from footpad.errors import ConfigError
    from footpad.tools.setup_file import load_setup

    bad = tmp_path / "bad.toml"
    bad.write_text('[right]\nurl = "sim://right"\n[right.firmware_params]\nwall_lower = [0, 0, 0, 0, 0]\n')
    with pytest.raises(ConfigError, match=r"bad\.toml: right\.firmware_params: .*wall_lower and wall_upper"):
        load_setup(bad)
