"""Shared helpers of the firmware fault tests (``tests/test_fault_firmware*.py``,
``tests/test_fault_stale_output.py``): open the ``stm32:`` backend on a virtual
firmware (gen1 or gen2) over a real pty / TCP port, bring it to effort,
teleoperate it with a robust ``read / command / step`` loop.  No tests here.

Detection bounds are derived from the configured timeouts of the platform
under test (:func:`stale_bound`): the rule's own timeout, plus the reader
thread's poll period (its port read timeout), plus one more ``timeout`` as the
allowance for a reader thread starved on a loaded machine (the firmware
shares this process and its GIL with the host)."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import numpy as np

import footpad
from footpad.errors import FootpadError
from footpad.safety import SafetyConfig
from footpad.state import Mode

#: the shipped ramp (0.5 s), no walls / watchdog / stale check and a high velocity threshold: the faults
#: under test are the link's (a firmware whose loop blocked reports a speed spike when it resumes -- its
#: speed is a difference over one loop period -- which trips the shipped velocity check: a finding of
#: the soak, docs/reliability.md)
SAFETY = SafetyConfig(walls=False, watchdog_period=None, stale_period=None,
                      velocity_threshold=(10.0, 10.0, 100.0, 100.0, 100.0))
#: the host's telemetry staleness in these tests [s]: generous, as in the other stm32 tests (the
#: firmware shares this process with the host on a loaded 2-core machine; entering TELEOPERATION the
#: gen2 firmware blocks its loop while it fetches 20 parameters, answered across that load)
TIMEOUT = 0.5
#: the session's reader polls its port with this read timeout [s] (stm32.open_port: timeout=0.01)
READ_TIMEOUT = 0.01


def stale_bound(p: Any) -> float:
    """Longest acceptable time from the telemetry stopping to the host's fault [s]."""
    return p.timeout + READ_TIMEOUT + p.timeout


def link_bound(p: Any) -> float:
    """Longest acceptable time from a closed port to the host's ``link_loss`` [s]:
    the reader's next read fails (one poll), with the same load allowance."""
    return READ_TIMEOUT + p.timeout


@contextmanager
def serve(gen: int, port: str = "pty", **cfg: Any) -> Iterator[Any]:
    """The virtual firmware of generation ``gen`` on ``port`` (conftest's servers)."""
    from conftest import _serve_firmware
    from footpad.drivers.rosserial import gen1

    if gen == 1:
        cfg.setdefault("boot_state", gen1.NORMAL)
        with _serve_firmware(port, **cfg) as srv:
            yield srv
        return
    from footpad.model.spec import PlatformSpec
    from footpad.sim.rosserial.firmware_gen2 import Firmware2Config, VirtualFirmware2
    from footpad.sim.rosserial.plant import SimplePlant
    from footpad.sim.rosserial.serial_port import FirmwareServer

    link = cfg.pop("link", None)
    cfg.setdefault("homing_scale", 0.1)
    spec = PlatformSpec.gen2("right")
    fw = VirtualFirmware2(SimplePlant(spec, q0=(0.0,) * 5), spec, config=Firmware2Config(**cfg))
    srv = FirmwareServer(fw, port, link=link).start()
    try:
        yield srv
    finally:
        srv.stop()


def open_link(srv: Any, gen: int, safety: Any = SAFETY, **params: Any) -> Any:
    """``footpad.open`` the server's ``stm32:`` URL (``timeout`` :data:`TIMEOUT` unless given)."""
    params.setdefault("timeout", TIMEOUT)
    params.setdefault("generation", gen)
    opts = {k: params.pop(k) for k in ("reconnect_interval", "renegotiate_after") if k in params}
    return footpad.open(srv.platform_url(**params), safety=safety, **opts)


def to_effort(p: Any, gen: int) -> None:
    """Home if needed (gen2: the firmware's own homing) and enable; like a lab script it tries
    again (up to 3 times) when a telemetry gap of the loaded test machine aborted the homing."""
    for attempt in range(3):
        try:
            p.clear_faults()
            if gen == 2:
                p.home()
            p.enable()
            return
        except FootpadError:
            if attempt == 2:
                raise
            time.sleep(0.6)


#: the teleoperation law: a soft spring-damper around the pose at enable() plus a never-zero push
K = np.array([40.0, 40.0, 0.1, 0.0, 0.0])  #: [N/m, N/m, Nm/rad]
D = np.array([12.0, 12.0, 0.05, 0.0, 0.0])  #: [N s/m, N s/m, Nm s/rad]


def target(t: float, q: Any = None, dq: Any = None) -> np.ndarray:
    """Teleoperation effort (q order) [N, N, Nm, 0, 0] at time ``t`` [s]: a push that never
    crosses zero on d1 / d2 plus (given the state) a spring-damper holding the plant near the
    centre, so a long fault does not run it into its stops."""
    tau = np.array([0.6 + 0.3 * math.sin(3.0 * t), -0.6 + 0.3 * math.cos(2.0 * t), 0.02, 0.0, 0.0])
    if q is not None:  # the spring's clip exceeds the push: an equilibrium near the centre exists
        spring = -K * np.asarray(q) - D * np.asarray(dq)
        tau[:3] += np.clip(spring[:3], [-2.0, -2.0, -0.06], [2.0, 2.0, 0.06])
    return tau


def cycle(p: Any, t0: float, log: list[tuple[float, float, float]] | None = None) -> None:
    """One cycle of a robust teleoperation loop at the platform period: footpad errors are not
    fatal.  ``log`` gets (time after the command, requested d1, applied d1)."""
    try:
        s = p.read()
        want = target(time.monotonic() - t0, s.q, s.dq)
        applied = p.command_effort(want)
        if log is not None:
            log.append((time.monotonic(), float(want[0]), float(applied[0])))
    except FootpadError:
        pass
    p.step()


def run_until(p: Any, pred: Callable[[], bool], timeout: float, t0: float,
              log: list[tuple[float, float, float]] | None = None) -> float:
    """Teleoperate until ``pred()`` or ``timeout`` s; returns the time ``pred`` became true (inf if never)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return time.monotonic()
        cycle(p, t0, log)
    return math.inf


def teleoperate(p: Any, seconds: float, t0: float, log: list[tuple[float, float, float]] | None = None) -> None:
    run_until(p, lambda: False, seconds, t0, log)


def event_time(srv: Any, what: str, after: float = -math.inf) -> float:
    """When the server recorded ``what`` (first after ``after``; inf if never)."""
    return min((t for t, w in list(srv.fault_log) if w == what and t >= after), default=math.inf)


def is_zero_input(msg: Any) -> bool:
    """An effort frame (gen1 or gen2 FootInputMsg) without effort."""
    if hasattr(msg, "FxDes"):
        return (msg.FxDes, msg.FyDes, msg.TphiDes, msg.TthetaDes, msg.TpsiDes) == (0.0,) * 5
    return tuple(msg.effort) == (0.0,) * 5


def faulted(p: Any) -> bool:
    return p.mode is Mode.FAULTED


__all__ = ["SAFETY", "TIMEOUT", "stale_bound", "link_bound", "serve", "open_link", "to_effort", "target", "cycle",
           "run_until", "teleoperate", "event_time", "is_zero_input", "faulted"]
