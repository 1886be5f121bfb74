"""Fixtures shared by several test files.

The whole suite runs with ``FOOTPAD_CHECK_CACHES=1`` (set here, before
footpad is imported; subprocesses inherit it): every cache hit in footpad is
recomputed and compared (:mod:`footpad.debug`).

SIGINT is given its default handler here when the suite was started with it
ignored (a runner launched as a background job of a non-interactive shell
inherits ``SIG_IGN``, and so would every command the Ctrl-C tests start):
those tests check what a command does on Ctrl-C in a terminal."""

from __future__ import annotations

import os
import signal

os.environ.setdefault("FOOTPAD_CHECK_CACHES", "1")
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:  # exec keeps an ignored signal ignored, a handler does not
    signal.signal(signal.SIGINT, signal.default_int_handler)

from contextlib import contextmanager  # noqa: E402
from typing import Any, Callable, ContextManager, Iterator  # noqa: E402

import pytest  # noqa: E402

from footpad.safety import SafetyConfig  # noqa: E402

def numeric_jacobian(q: Any, spec: Any) -> Any:
    """The (3, 5) tip Jacobian of ``spec`` at ``q`` [m/m, m/rad] by central
    differences of the tip position: independent of ``kinematics.jacobian``."""
    import numpy as np

    from footpad.model import kinematics

    J = np.zeros((3, 5))
    h = 1e-6
    for i in range(5):
        dq = np.zeros(5)
        dq[i] = h
        J[:, i] = (kinematics.tip_position(q + dq, spec) - kinematics.tip_position(q - dq, spec)) / (2 * h)
    return J


#: DDS domain ids the tests use (a domain's ports: 7400 + 250 * id, so at most 232)
_DDS_DOMAINS = range(100, 233)


@pytest.fixture
def dds_domain() -> Callable[[], int]:
    """A factory of DDS domain ids for this test: random, and disjoint between
    pytest-xdist workers (worker k of n takes the ids ``= k mod n``), so two
    tests running at once never share a domain."""
    import random

    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    k, n = int(worker.removeprefix("gw") or 0), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    ids = [d for d in _DDS_DOMAINS if d % n == k % n]
    return lambda: random.choice(ids)


@contextmanager
def _serve_firmware(port: str = "pty", *, plant: str = "simple", side: str = "right", link: Any = None,
                    profile: Any = None, q0: Any = None, **cfg: Any) -> Iterator[Any]:
    """Serve a :class:`~footpad.sim.rosserial.firmware.VirtualFirmware` on ``port`` ("pty", "socket://host:port", ...).

    ``plant`` is ``"simple"`` (:class:`~footpad.sim.rosserial.plant.SimplePlant`, light numpy) or ``"twin"``
    (the physics :class:`~footpad.sim.twin.Twin`), started at ``q0`` [m, rad]; ``cfg`` are
    :class:`~footpad.sim.rosserial.firmware.FirmwareConfig` fields; ``profile`` defaults to ``gen1.GEN1``.
    Yields the started :class:`~footpad.sim.rosserial.serial_port.FirmwareServer` (``.firmware``,
    ``.firmware.plant``, ``.url``); on exit the server stops, then the plant is closed."""
    from footpad.drivers.rosserial import gen1
    from footpad.sim.rosserial.firmware import FirmwareConfig, VirtualFirmware
    from footpad.sim.rosserial.plant import SimplePlant
    from footpad.sim.rosserial.serial_port import FirmwareServer
    from footpad.model.spec import PlatformSpec

    spec = PlatformSpec.paper(side)
    if plant == "twin":
        from footpad.sim.twin import Twin

        model: Any = Twin(spec, q0=q0)
    else:
        model = SimplePlant(spec, q0=q0)
    fw = VirtualFirmware(model, spec, config=FirmwareConfig(**cfg), profile=profile or gen1.GEN1)
    srv = FirmwareServer(fw, port, link=link).start()
    try:
        yield srv
    finally:
        srv.stop()
        if hasattr(model, "close"):
            model.close()


@pytest.fixture
def firmware() -> Callable[..., ContextManager[Any]]:
    """The virtual firmware on a port, as a context manager factory:
    ``with firmware("pty", plant="twin", boot_state=2) as srv: ...`` (see :func:`_serve_firmware`)."""
    return _serve_firmware


#: a supervisor that shapes nothing a test of the backend itself commands: no
#: walls, no ramp, no watchdog or stale check (peak and thermal limits still
#: apply: there is no unsupervised platform)
LENIENT = SafetyConfig(walls=False, ramp_time=0.0, watchdog_period=None, stale_period=None)


@contextmanager
def _serve_firmware2(port: str = "pty", *, side: str = "right", q0: Any = (0.0, 0.0, 0.0, 0.0, 0.0),
                     firmware_class: Any = None, **cfg: Any) -> Iterator[Any]:
    """Serve a :class:`~footpad.sim.rosserial.firmware_gen2.VirtualFirmware2` (second generation) on ``port``
    with a five-axis :class:`~footpad.sim.rosserial.plant.SimplePlant` of ``PlatformSpec.gen2(side)``
    started at ``q0``; ``cfg`` are :class:`~footpad.sim.rosserial.firmware_gen2.Firmware2Config` fields
    (default ``homing_scale=0.1`` for short tests)."""
    from footpad.model.spec import PlatformSpec
    from footpad.sim.rosserial.firmware_gen2 import Firmware2Config, VirtualFirmware2
    from footpad.sim.rosserial.plant import SimplePlant
    from footpad.sim.rosserial.serial_port import FirmwareServer

    spec = PlatformSpec.gen2(side)  # type: ignore[arg-type]
    cfg.setdefault("homing_scale", 0.1)
    fw = (firmware_class or VirtualFirmware2)(SimplePlant(spec, q0=q0), spec, config=Firmware2Config(**cfg))
    srv = FirmwareServer(fw, port).start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture
def firmware2() -> Callable[..., ContextManager[Any]]:
    """The virtual second-generation firmware on a port (see :func:`_serve_firmware2`)."""
    return _serve_firmware2
