"""``footpad.open("ros2:/footpad/right")``: the Platform API on the other end of ``footpad serve``,
and the ``footpad serve`` command itself."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Iterator

import numpy as np
import pytest

import footpad
from footpad.net import NetworkConfig, Server

pytestmark = pytest.mark.timeout(90)


@pytest.fixture()
def domain(dds_domain: Callable[[], int]) -> int:
    return dds_domain()


@pytest.fixture()
def served_twin(domain: int) -> Iterator[tuple[Any, Server]]:
    """A held twin (the foot keeps the pedal put) served from a thread of this process."""
    from footpad.sim.foot import FootParams
    from footpad.teleop.task.operator import SoleHold

    p = footpad.open("sim://right?homed=1", foot=FootParams(leg_stiffness=2000.0, leg_damping=200.0))
    x0 = p.read().tip.copy()
    p.foot.track(lambda t: x0)
    server = Server(p, network=NetworkConfig(domain=domain), pre_step={"/footpad/right": SoleHold(p)})
    server.start()
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield p, server
    finally:
        server.stop()
        thread.join(timeout=5)
        server.close()
        p.close()


def test_remote_platform_reads_commands_and_stops(served_twin: tuple[Any, Server], domain: int) -> None:
    p, server = served_twin
    with footpad.open(f"ros2:/footpad/right?domain={domain}&timeout=20") as r:
        assert r.spec.side == "right" and r.capabilities.wrench_sensor
        s = r.read()
        assert s.has_wrench and np.allclose(s.q, p.twin.q, atol=2e-3)
        assert s.homed[:3].all() and s.mode.value == "idle"
        r.enable()
        assert p.mode.value == "enabled"
        x0 = r.read().tip.copy()
        for _ in range(600):
            s = r.read()
            r.command_force(-200.0 * (s.tip - x0) + np.array([0.0, 0.6, 0.0]))
            r.step()
        remote = p.read()
        assert remote.mode.value == "enabled" and not remote.faults
        assert not r.read().faults
        # what the remote twin was asked for is what this end's supervisor decided (one cycle apart)
        assert np.allclose(remote.effort_requested, r.decision.effort, atol=0.05)
        assert abs(remote.effort_requested[0]) > 0.1
        r.estop("test")
        deadline = time.monotonic() + 5
        while not any(f.code.value == "estop" for f in p.faults) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert any(f.code.value == "estop" for f in p.faults)
        assert not np.any(p.read().effort)
        r.clear_faults()
        assert not p.faults and r.read().mode.value == "idle"
    deadline = time.monotonic() + 2
    while np.any(p.read().effort_requested) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not np.any(p.read().effort_requested)


def test_ros2_url_errors_name_the_problem(domain: int) -> None:
    with pytest.raises(footpad.URLError, match="not a ROS name"):
        footpad.open("ros2:/footpad/9right")
    with pytest.raises(footpad.URLError, match="unknown parameter"):
        footpad.open("ros2:/footpad/right?domian=3")
    t0 = time.monotonic()
    with pytest.raises(footpad.FootpadError, match="footpad serve"):
        footpad.open(f"ros2:/footpad/right?domain={domain}&timeout=0.5")
    assert time.monotonic() - t0 < 5


def test_footpad_serve_command_publishes_and_stops_on_ctrl_c(domain: int) -> None:
    from footpad.net.client import PlatformClient

    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    proc = subprocess.Popen([sys.executable, "-m", "footpad", "serve", "sim://right?homed=1", "--domain",
                             str(domain), "--duration", "60"], stderr=subprocess.PIPE, text=True, env=env)
    client = PlatformClient("/footpad/right", NetworkConfig(domain=domain))
    try:
        assert client.wait_joint_state(30), "no joint state from footpad serve"
        client.wait_status(lambda s: s.mode == "idle", 10, "idle")
        ok, message = client.call("estop", 10)
        assert ok
        st = client.wait_status(lambda s: s.mode == "faulted", 10, "faulted")
        assert st.faults[0][0] == "estop" and "remote e-stop" in st.faults[0][1]
        ok, message = client.call("enable", 10)
        assert not ok and "latched faults" in message
        ok, message = client.call("clear_faults", 10)
        assert ok
        client.wait_status(lambda s: s.mode == "idle" and not s.faults, 10, "idle again")
    finally:
        client.close()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    assert "serving sim://right?homed=1 as /footpad/right" in err and "interrupted" in err


def test_call_ledger_runs_a_request_once_and_answers_its_repeats() -> None:
    from footpad.net.commands import CallLedger

    calls = CallLedger()
    assert calls.take("home", 7, 1) == (True, None)  # new: run it
    assert calls.take("home", 7, 1) == (False, None)  # the client repeated it while it runs: nothing
    calls.answered("home", 7, 1, True, "homed")
    assert calls.take("home", 7, 1) == (False, (True, "homed"))  # repeated after the reply: the reply again
    assert calls.take("home", 7, 2) == (True, None)  # the client's next call
    assert calls.take("home", 8, 2) == (True, None)  # another client
    assert calls.take("enable", 7, 2) == (True, None)  # another service
    calls.answered("home", 7, 1, False, "stale")  # a reply for a request no longer the newest: not kept
    assert calls.take("home", 7, 2) == (False, None)


def test_a_repeated_service_request_runs_once_and_is_answered_again(served_twin: tuple[Any, Server],
                                                                   domain: int) -> None:
    """A client that hears no reply sends the same request again (DDS can lose the request or the
    reply right after discovery): footpad serve runs it once (one e-stop) and answers each repeat."""
    from footpad.net import msgs
    from footpad.net.cdr import decode
    from footpad.net.client import PlatformClient

    p, server = served_twin
    client = PlatformClient("/footpad/right", NetworkConfig(domain=domain))
    try:
        assert client.wait_joint_state(30)
        ok, _ = client.call("estop", 10)
        assert ok and server.stats()[0]["estops"] == 1
        w, r = client._svc["estop"]
        for _ in range(2):  # the same guid and seq again, twice
            w.write(msgs.TriggerRequest(client._guid, client._seq, 0))
        replies: list[Any] = []
        deadline = time.monotonic() + 10
        while len(replies) < 2 and time.monotonic() < deadline:
            replies += [decode(msgs.TriggerResponse, d) for d, _ in r.take(16)]
            time.sleep(0.01)
        assert [(m.guid, m.seq, m.success) for m in replies] == [(client._guid, client._seq, True)] * 2
        time.sleep(0.2)
        assert server.stats()[0]["estops"] == 1  # run once
    finally:
        client.close()
