"""Fault injection on the STM32 link: the virtual firmware (gen1 and gen2) behind the ``stm32:``
backend over a real pty / TCP port on 127.0.0.1, faults played by :mod:`footpad.sim.faults`
(``fw_*`` kinds).

Each latching scenario teleoperates (effort flowing), plays one fault, and checks: the host
detects it (latched with the expected code) within a bound derived from the configured timeouts
(:func:`test_fault_firmware_helpers.stale_bound`), the firmware holds zero effort once it can act
on the host's zero, the link recovers (re-handshake by itself) and, after ``clear_faults()`` (+
``home()`` where the firmware lost its reference) + ``enable()``, the effort ramps back in (the
supervisor's 0.5 s ramp: no jump).  Short faults below the timeouts are counted, not latched.
``-s`` prints the latencies (docs/reliability.md)."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import pytest

from footpad.drivers.rosserial import gen1
from footpad.errors import ConfigError, FaultError, FootpadError
from footpad.sim.faults import FW_KINDS, FaultPlayer, FaultScript, TimedFault
from footpad.state import FaultCode, Mode
from test_fault_firmware_helpers import (
    SAFETY, event_time, is_zero_input, link_bound, open_link, run_until, serve, stale_bound, teleoperate, to_effort,
)

pytestmark = pytest.mark.timeout(90)

TCP = "socket://127.0.0.1:0"


def device_zero(fw: Any) -> bool:
    """The firmware applies no effort (gen1: the quantised wrench; gen2: effortD)."""
    if getattr(fw, "generation", 1) == 2:
        return all(e == 0.0 for e in fw.effort)
    return tuple(fw.applied) == (0.0, 0.0, 0.0)


def latched(p: Any) -> set[FaultCode]:
    return {f.code for f in p.faults if f.latched}


@dataclass(frozen=True)
class Case:
    id: str
    gen: int
    fault: TimedFault
    code: FaultCode
    #: the server's fault_log entry the latency is measured from (None: when the player began it)
    event: str | None
    #: the detection bound [s] from the platform and firmware under test
    bound: Callable[[Any, Any], float]
    port: str = "pty"
    cfg: dict = field(default_factory=dict)
    rehome: bool = False  #: the firmware lost its reference (gen2 power cycle / reset): home() again
    reset: bool = False  #: recovery needs clear_faults(reset=True)


def _sync_bound(p: Any, fw: Any) -> float:
    """Starved time replies: the firmware's own sync timeout, then the host's staleness rule."""
    return fw.timers[1] + stale_bound(p)


def _wrong_side_bound(p: Any, fw: Any) -> float:
    """The flashed build boots (silent or announcing), the host re-negotiates, then names it."""
    return stale_bound(p) + 2 * p.session.renegotiate_after


def _device_bound(p: Any, fw: Any) -> float:
    """The next telemetry frames carry the firmware's new state: one timeout's allowance."""
    return p.timeout


def _stale(p: Any, fw: Any) -> float:
    return stale_bound(p)


def _link(p: Any, fw: Any) -> float:
    return link_bound(p)


LATCHING = [
    Case("gen1-stall-5s", 1, TimedFault(0.0, "fw_stall", duration=5.0), FaultCode.STALE_TELEMETRY, "stall", _stale),
    Case("gen2-stall-5s", 2, TimedFault(0.0, "fw_stall", duration=5.0), FaultCode.STALE_TELEMETRY, "stall", _stale),
    Case("gen1-stall-1.5s-tcp", 1, TimedFault(0.0, "fw_stall", duration=1.5), FaultCode.STALE_TELEMETRY, "stall",
         _stale, port=TCP),
    Case("gen1-corrupt-burst", 1, TimedFault(0.0, "fw_corrupt", duration=1.2, mode="garbage"),
         FaultCode.STALE_TELEMETRY, "corrupt", _stale),
    Case("gen2-corrupt-burst", 2, TimedFault(0.0, "fw_corrupt", duration=1.2, mode="garbage"),
         FaultCode.STALE_TELEMETRY, "corrupt", _stale),
    Case("gen1-drop-1.2s", 1, TimedFault(0.0, "fw_drop", duration=1.2), FaultCode.STALE_TELEMETRY, "drop", _stale),
    Case("gen2-drop-1.2s", 2, TimedFault(0.0, "fw_drop", duration=1.2), FaultCode.STALE_TELEMETRY, "drop", _stale),
    Case("gen1-reset", 1, TimedFault(0.0, "fw_reset"), FaultCode.STALE_TELEMETRY, "reset", _stale),
    Case("gen2-reset", 2, TimedFault(0.0, "fw_reset"), FaultCode.DEVICE, "reset", _device_bound, rehome=True),
    Case("gen1-unplug-pty", 1, TimedFault(0.0, "fw_unplug", duration=0.5), FaultCode.LINK_LOSS, "unplug", _link),
    Case("gen1-unplug-tcp", 1, TimedFault(0.0, "fw_unplug", duration=0.5), FaultCode.LINK_LOSS, "unplug", _link,
         port=TCP),
    Case("gen2-unplug-pty", 2, TimedFault(0.0, "fw_unplug", duration=0.5), FaultCode.LINK_LOSS, "unplug", _link,
         rehome=True),
    Case("gen1-timesync-starve", 1, TimedFault(0.0, "fw_timesync_starve", duration=2.0), FaultCode.STALE_TELEMETRY,
         None, _sync_bound, cfg={"timer_scale": 0.1}),
    Case("gen2-timesync-starve", 2, TimedFault(0.0, "fw_timesync_starve", duration=2.0), FaultCode.STALE_TELEMETRY,
         None, _sync_bound, cfg={"timer_scale": 0.1}),
    Case("gen1-wrong-side", 1, TimedFault(0.0, "fw_wrong_side", duration=1.5), FaultCode.DEVICE, "flash left",
         _wrong_side_bound),
    Case("gen2-wrong-side", 2, TimedFault(0.0, "fw_wrong_side", duration=1.5), FaultCode.DEVICE, "flash left",
         _wrong_side_bound, rehome=True),
    Case("gen2-emergency", 2, TimedFault(0.0, "fw_emergency"), FaultCode.DEVICE, None, _device_bound, rehome=True,
         reset=True),
]


def recover(p: Any, case: Case, t0: float) -> None:
    """What the user does once the cause is gone (docs/reliability.md, column "recovery"); like a
    lab loop it retries for a while when a telemetry gap of the loaded test machine latches again."""
    if case.reset:
        with pytest.raises(FaultError, match="reset=True"):
            p.clear_faults()
        p.clear_faults(reset=True)
    if case.rehome:
        assert not p.read().homed.any()  # the firmware lost its reference: footpad says so
    deadline = time.monotonic() + 10.0
    while True:
        try:
            p.clear_faults()
            if case.rehome and not p.read().homed.all():
                p.home()
            p.enable()
            return
        except FootpadError:
            if time.monotonic() > deadline:
                raise
            run_until(p, lambda: False, 0.2, t0)


def check_ramp(log: list[tuple[float, float, float]], t_enable: float) -> None:
    """Every applied d1 effort after enable() within the ramp envelope: |requested| x elapsed / ramp_time."""
    assert log, "no effort applied after recovery"
    for t, want, a in log:
        assert abs(a) <= abs(want) * min(1.0, (t - t_enable) / SAFETY.ramp_time) + 1e-9, (t - t_enable, want, a)


@pytest.mark.parametrize("case", LATCHING, ids=[c.id for c in LATCHING])
def test_firmware_fault_detected_zero_and_ramped_recovery(case: Case, tmp_path) -> None:
    port, link = (case.port, tmp_path / "footpad-right") if case.port == "pty" else (case.port, None)
    cfg = dict(case.cfg)
    if case.port == "pty":
        cfg["link"] = link
    with serve(case.gen, port, **cfg) as srv:
        p = open_link(srv, case.gen, reconnect_interval=0.05)
        try:
            to_effort(p, case.gen)
            t0 = time.monotonic()
            teleoperate(p, 0.4, t0)
            assert p.mode is Mode.ENABLED and not is_zero_input(srv.firmware.last_input)
            negotiations = p.session.stats.negotiations
            player = FaultPlayer(FaultScript((case.fault,)), firmware=srv).start()
            t_fault = run_until(p, lambda: case.code in latched(p), 10.0, t0)
            assert case.code in latched(p), p.faults
            began = event_time(srv, case.event) if case.event else player.played[0].began
            latency, bound = t_fault - began, case.bound(p, srv.firmware)
            print(f"\n[reliability] {case.id}: {case.code.value} after {latency * 1e3:.0f} ms "
                  f"(bound {bound * 1e3:.0f} ms): {[f.cause[:80] for f in p.faults]}")
            assert latency <= bound, (latency, bound)
            run_until(p, lambda: player.done, 10.0, t0)  # the loop keeps running through the fault
            player.stop()
            # effort after detection: zero at the device once it can act on the host's zero
            run_until(p, lambda: device_zero(srv.firmware), 3.0, t0)
            assert device_zero(srv.firmware), srv.firmware
            # the link comes back by itself (re-handshake where the firmware lost it)
            handshake = case.fault.kind in ("fw_reset", "fw_unplug", "fw_wrong_side", "fw_timesync_starve")
            run_until(p, lambda: p.link_up and not p._stale and
                      (not handshake or p.session.stats.negotiations > negotiations), 5.0, t0)
            assert p.link_up and not p._stale
            if handshake:
                assert p.session.stats.negotiations > negotiations
            recover(p, case, t0)
            t_enable = time.monotonic()
            log: list[tuple[float, float, float]] = []
            teleoperate(p, 0.3, t0, log)
            assert p.mode is Mode.ENABLED, p.faults
            check_ramp(log, t_enable)
            run_until(p, lambda: not is_zero_input(srv.firmware.last_input), 1.0, t0)
            assert not is_zero_input(srv.firmware.last_input)  # effort reaches the firmware again
        finally:
            p.close()


HARMLESS = [
    # (id, gen, fault, what counts it)
    ("gen1-stall-50ms", 1, TimedFault(0.0, "fw_stall", duration=0.05), "withheld"),
    ("gen2-stall-50ms", 2, TimedFault(0.0, "fw_stall", duration=0.05), "withheld"),
    ("gen1-corrupt-5-frames", 1, TimedFault(0.0, "fw_corrupt", count=5, mode="truncate"), "rejected"),
    ("gen2-corrupt-5-frames", 2, TimedFault(0.0, "fw_corrupt", count=5, mode="flip"), "rejected"),
    ("gen1-drop-5-frames", 1, TimedFault(0.0, "fw_drop", count=5), "lost"),
    ("gen2-drop-5-frames", 2, TimedFault(0.0, "fw_drop", count=5), "lost"),
    ("gen1-corrupt-to-device", 1, TimedFault(0.0, "fw_corrupt", count=5, mode="flip", value=2), "device_rejected"),
]


@pytest.mark.parametrize("name, gen, fault, counter", HARMLESS, ids=[x[0] for x in HARMLESS])
def test_short_firmware_faults_are_counted_and_effort_continues(name, gen, fault, counter) -> None:
    """Below the telemetry timeout: no fault, the effort goes on; the fault shows in a counter."""
    with serve(gen) as srv:
        fw = srv.firmware
        with open_link(srv, gen) as p:
            to_effort(p, gen)
            t0 = time.monotonic()
            teleoperate(p, 0.4, t0)
            before = (p.telemetry_stats(), p.withheld_efforts, srv.lost_frames, fw.stats.frames_in)
            player = FaultPlayer(FaultScript((fault,)), firmware=srv).start()
            run_until(p, lambda: player.done, 3.0, t0)
            teleoperate(p, 0.3, t0)
            player.stop()
            st = p.telemetry_stats()
            counted = {
                "withheld": p.withheld_efforts - before[1],  # the pacing held effort back while stalled
                "rejected": (st["decoder_rejected"] + st["bad_payloads"] + st["decoder_dropped_bytes"]
                             - before[0]["decoder_rejected"] - before[0]["bad_payloads"]
                             - before[0]["decoder_dropped_bytes"]),
                "lost": srv.lost_frames - before[2],
                "device_rejected": srv.corrupted_frames,
            }[counter]
            assert counted > 0, (counter, st)
            assert p.mode is Mode.ENABLED and not latched(p), p.faults
            assert not is_zero_input(fw.last_input) and not device_zero(fw)
            print(f"\n[reliability] {name}: counted ({counter} +{counted}), no fault, effort continues")


def test_gen1_firmware_has_no_emergency_to_inject(firmware) -> None:
    """fw_emergency is a second-generation fault: the player records the refusal, plays on."""
    with serve(1) as srv:
        with FaultPlayer(FaultScript((TimedFault(0.0, "fw_emergency"),)), firmware=srv) as player:
            deadline = time.monotonic() + 2.0
            while not player.done and time.monotonic() < deadline:
                time.sleep(0.01)
        assert "no emergency state" in player.played[0].error


def test_a_fault_is_recorded_before_it_acts() -> None:
    """What a fault causes can look it up at once: the link loss of an unplug is detected
    while the player is still inside ``unplug()`` (the soak took such losses for unexpected)."""
    seen: list[list[str]] = []

    class Server:  # the two calls fw_unplug makes on a firmware server
        def unplug(self, reset: bool) -> None:
            seen.append([pf.fault.kind for pf in player.played])

        def replug(self) -> None:
            seen.append([pf.fault.kind for pf in player.played])

    player = FaultPlayer(FaultScript((TimedFault(0.0, "fw_unplug", duration=0.05),)), firmware=Server())
    with player:
        deadline = time.monotonic() + 2.0
        while not player.done and time.monotonic() < deadline:
            time.sleep(0.01)
    assert seen == [["fw_unplug"], ["fw_unplug"]] and player.played[0].ended is not None


def test_gen1_reset_into_homing_is_stopped_by_the_hosts_zero() -> None:
    """The real gen1 firmware boots into homing and pushes toward its switches by itself.  After a
    reset mid-stream every frame the host writes carries stateDes=normal (the next effort frame, at
    the latest the stale-telemetry zero): the boot-time homing is aborted within the detection time
    and the firmware ends up holding zero; its positions are relative to the reset pose (re-home)."""
    with serve(1, boot_state=gen1.NORMAL) as srv:
        fw = srv.firmware
        with open_link(srv, 1, reconnect_interval=0.05) as p:
            p.enable()
            t0 = time.monotonic()
            teleoperate(p, 0.3, t0)
            fw.config = dataclasses.replace(fw.config, boot_state=gen1.HOMING)  # the real firmware's boot state
            with FaultPlayer(FaultScript((TimedFault(0.0, "fw_reset"),)), firmware=srv):
                t_fault = run_until(p, lambda: FaultCode.STALE_TELEMETRY in latched(p), 5.0, t0)
            latency = t_fault - event_time(srv, "reset")
            assert latency <= stale_bound(p)
            run_until(p, lambda: fw.state == gen1.NORMAL and device_zero(fw), 2.0, t0)
            assert fw.state == gen1.NORMAL and device_zero(fw)  # homing aborted by the host's zero
            homing_time = max((t for t, a, b in fw.transitions if b == gen1.NORMAL), default=math.inf) - \
                event_time(srv, "reset")
            assert homing_time <= stale_bound(p)  # it pushed for no longer than the detection took
            print(f"\n[reliability] gen1 reset into homing: stale after {latency * 1e3:.0f} ms, boot homing "
                  f"aborted after {homing_time * 1e3:.0f} ms")


def test_fault_script_firmware_kinds_toml_random_and_cli(tmp_path) -> None:
    script = FaultScript.random(3, 120.0, FW_KINDS, mean_gap=5.0)
    assert {f.kind for f in script.faults} <= set(FW_KINDS) and len({f.kind for f in script.faults}) >= 5
    assert FaultScript.from_toml(script.to_toml()) == script
    assert all(f.kind != "fw_emergency" for f in script.for_devices(False, None, firmware=1).faults)
    assert not script.for_devices(True, "modbus").faults  # no firmware in the direct stack
    with pytest.raises(ConfigError, match="direction"):
        TimedFault(0.0, "fw_corrupt", value=4)
    path = tmp_path / "faults.toml"
    path.write_text('[[fault]]\nat = 0.3\nkind = "fw_stall"\nduration = 0.2\n\n'
                    '[[fault]]\nat = 0.8\nkind = "fw_drop"\ncount = 3\n')
    from typer.testing import CliRunner

    from footpad.cli import app

    res = CliRunner().invoke(app, ["sim", "firmware", "--plant", "simple", "--faults", str(path),
                                   "--duration", "1.5"])
    assert res.exit_code == 0, res.output
    assert "playing 2 fault(s)" in res.output and "fault fw_stall at 0." in res.output
    assert "fault fw_drop at " in res.output and ": " not in res.output.split("fault fw_drop at ")[1].split("\n")[0]
    bad = tmp_path / "bad.toml"
    bad.write_text('[[fault]]\nat = 0.3\nkind = "netft_stall"\nduration = 0.2\n')
    res = CliRunner().invoke(app, ["sim", "firmware", "--plant", "simple", "--faults", str(bad), "--duration", "0.2"])
    assert res.exit_code != 0 and "not firmware faults" in res.output


def test_write_failure_reports_the_loss_outside_the_write_lock() -> None:
    """Regression (found by the soak): a write failing on one thread (the reader answering a time
    request into a full pty) reported the link loss while holding the session's write lock; the
    platform's handler then waited for the platform lock, held by the user's thread, which waited for
    the write lock in its own write: both stuck for good.  The loss is now reported outside it."""
    import threading

    from footpad.drivers.rosserial.session import RosserialSession
    from footpad.errors import LinkError

    class FullPort:
        timeout, write_timeout, in_waiting = 0.01, 0.5, 0

        def __init__(self) -> None:
            self.writes = 0

        def write(self, data: bytes) -> int:
            self.writes += 1
            if self.writes > 1:  # the first (request topics at start) goes through
                time.sleep(0.05)
                raise OSError("write timeout: the device does not read")
            return len(data)

        def read(self, n: int = 1) -> bytes:
            time.sleep(0.01)
            return b""

        def close(self) -> None:
            pass

    platform_lock = threading.RLock()  # stands for the platform's lock (an RLock too)
    got: list[float] = []

    def on_link_lost(reason: str) -> None:  # what the platform's handler does: take its lock
        if platform_lock.acquire(timeout=3.0):
            got.append(time.monotonic())
            platform_lock.release()

    s = RosserialSession(FullPort, reconnect_interval=10.0)
    s.events.on_link_lost = on_link_lost
    s.start()
    try:
        errors: list[Exception] = []

        def user() -> None:  # holds the platform lock and writes an effort
            with platform_lock:
                time.sleep(0.02)  # the "reader" write below is failing meanwhile
                try:
                    s.write_frame(100, b"x")
                except LinkError as exc:
                    errors.append(exc)

        t_user = threading.Thread(target=user)
        t0 = time.monotonic()
        t_user.start()
        with pytest.raises(LinkError, match="write failed"):
            s.write_frame(10, b"\0" * 8)  # this thread plays the reader answering a time request
        t_user.join(timeout=5.0)
        assert not t_user.is_alive()
        assert got and got[0] - t0 < 1.0, got  # the handler got the platform lock at once
        assert errors and ("link down" in str(errors[0]) or "write failed" in str(errors[0]))
    finally:
        s.close(tx_stop=False)
