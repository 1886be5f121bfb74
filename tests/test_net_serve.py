"""``footpad serve`` against a second process that knows nothing of footpad.net.

The peer (:data:`PEER`, run as its own Python process) declares the ROS 2
types itself with cyclonedds, serializes what it sends with rosbags and
deserializes what it receives with rosbags (the independent CDR
implementation), and speaks only DDS on loopback.  The platform and its
server run in the test process; the test checks what the plant received
(the twin's ``apply_effort`` input), not what footpad meant to send.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest

import footpad
from footpad.net import NetworkConfig, ServeOptions, Server
from footpad.net.server import StaleRamp

pytestmark = pytest.mark.timeout(90)

PEER = r'''
import json, math, struct, sys, time
from dataclasses import dataclass, field
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.core import Policy, Qos, SampleState, ViewState, InstanceState
from cyclonedds.topic import Topic
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int32, uint32, uint8, int64, uint64, float64, sequence
from cyclonedds._clayer import ddspy_write, ddspy_take
import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

# ---- the ROS 2 types, declared here independently of footpad ----
@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0
@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""
@dataclass
class JointState_(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header_ = field(default_factory=Header_)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)
@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0
@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point_ = field(default_factory=Point_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)
@dataclass
class PoseStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header_ = field(default_factory=Header_)
    pose: Pose_ = field(default_factory=Pose_)
@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
@dataclass
class Wrench_(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3_ = field(default_factory=Vector3_)
    torque: Vector3_ = field(default_factory=Vector3_)
@dataclass
class WrenchStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header_ = field(default_factory=Header_)
    wrench: Wrench_ = field(default_factory=Wrench_)
@dataclass
class MultiArrayDimension_(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0
@dataclass
class MultiArrayLayout_(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension_] = field(default_factory=list)
    data_offset: uint32 = 0
@dataclass
class Float64MultiArray_(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout_ = field(default_factory=MultiArrayLayout_)
    data: sequence[float64] = field(default_factory=list)
@dataclass
class KeyValue_(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""
@dataclass
class DiagnosticStatus_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue_] = field(default_factory=list)
@dataclass
class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header_ = field(default_factory=Header_)
    status: sequence[DiagnosticStatus_] = field(default_factory=list)
@dataclass
class Trigger_Request_(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    guid: uint64 = 0  # rmw_cyclonedds' cdds_request_header_t
    seq: int64 = 0
    structure_needs_at_least_one_member: uint8 = 0
@dataclass
class Trigger_Response_(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    guid: uint64 = 0
    seq: int64 = 0
    success: bool = False
    message: str = ""

LOOPBACK = ('<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><General><Interfaces>'
            '<NetworkInterface name="lo" multicast="false"/></Interfaces><AllowMulticast>false</AllowMulticast>'
            '</General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32'
            '</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>')
TS = get_typestore(Stores.ROS2_JAZZY)
_srv = {}
for _name, _text in (("std_srvs/srv/Trigger_Request", ""), ("std_srvs/srv/Trigger_Response", "bool success\nstring message")):
    ((_, _fields),) = get_types_from_msg(_text, _name).items()
    _srv[_name] = _fields
TS.register(_srv)
R = TS.types
NS = sys.argv[2]
DOMAIN = int(sys.argv[-1])
dom = Domain(DOMAIN, config=LOOPBACK)
dp = DomainParticipant(DOMAIN)
REL = Qos(Policy.Reliability.Reliable(max_blocking_time=0), Policy.Durability.Volatile, Policy.History.KeepLast(200))
MASK = SampleState.Any | ViewState.Any | InstanceState.Any
topics = {}
def topic(name, cls):
    if name not in topics:
        topics[name] = Topic(dp, name, cls)
    return topics[name]
def writer(name, cls):
    return DataWriter(dp, topic(name, cls), qos=REL)
def reader(name, cls):
    return DataReader(dp, topic(name, cls), qos=REL)
def send(w, data):
    data = bytes(data)
    ddspy_write(w._ref, data.ljust((len(data) + 3) & ~3, b"\0"))
def take(r):
    ret = ddspy_take(r._ref, MASK, 256)
    return [] if isinstance(ret, int) else [d for d, i in ret if i.valid_data]
def matched(w, timeout=10.0):
    end = time.time() + timeout
    while not w.get_matched_subscriptions():
        if time.time() > end:
            raise SystemExit("no match")
        time.sleep(0.01)
def stamp_now():
    t = time.time()
    return R["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int((t - int(t)) * 1e9))
def wrench_bytes(f, frame=""):
    V = R["geometry_msgs/msg/Vector3"]
    m = R["geometry_msgs/msg/WrenchStamped"](header=R["std_msgs/msg/Header"](stamp=stamp_now(), frame_id=frame),
        wrench=R["geometry_msgs/msg/Wrench"](force=V(x=f[0], y=f[1], z=f[2]), torque=V(x=0.0, y=0.0, z=0.0)))
    return TS.serialize_cdr(m, "geometry_msgs/msg/WrenchStamped")
def array_bytes(values):
    m = R["std_msgs/msg/Float64MultiArray"](layout=R["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0),
                                            data=np.array(values, dtype=np.float64))
    return TS.serialize_cdr(m, "std_msgs/msg/Float64MultiArray")
def out(obj):
    print(json.dumps(obj), flush=True)

mode = sys.argv[1]
if mode == "read":
    n = int(sys.argv[3])
    js, ps, ws, dg = (reader("rt" + NS + "/joint_states", JointState_), reader("rt" + NS + "/tip_pose", PoseStamped_),
                      reader("rt" + NS + "/wrench", WrenchStamped_), reader("rt/diagnostics", DiagnosticArray_))
    got = {"js": [], "pose": [], "wrench": [], "diag": []}
    end = time.time() + 20
    while time.time() < end and (min(len(got["js"]), len(got["pose"]), len(got["wrench"])) < n or not got["diag"]):
        for d in take(js):
            m = TS.deserialize_cdr(d, "sensor_msgs/msg/JointState")
            got["js"].append({"names": list(m.name), "frame": m.header.frame_id, "q": m.position.tolist(),
                              "dq": m.velocity.tolist(), "effort": m.effort.tolist()})
        for d in take(ps):
            m = TS.deserialize_cdr(d, "geometry_msgs/msg/PoseStamped")
            p, o = m.pose.position, m.pose.orientation
            got["pose"].append({"frame": m.header.frame_id, "p": [p.x, p.y, p.z], "o": [o.x, o.y, o.z, o.w]})
        for d in take(ws):
            m = TS.deserialize_cdr(d, "geometry_msgs/msg/WrenchStamped")
            f, t = m.wrench.force, m.wrench.torque
            got["wrench"].append({"frame": m.header.frame_id, "w": [f.x, f.y, f.z, t.x, t.y, t.z]})
        for d in take(dg):
            m = TS.deserialize_cdr(d, "diagnostic_msgs/msg/DiagnosticArray")
            for s in m.status:
                got["diag"].append({"name": s.name, "level": int(s.level), "message": s.message,
                                    "values": {kv.key: kv.value for kv in s.values}})
        time.sleep(0.002)
    out(got)
elif mode == "force":  # publish a force at a rate until killed
    f = [float(v) for v in sys.argv[3].split(",")]
    period = 1.0 / float(sys.argv[4])
    w = writer("rt" + NS + "/force_cmd", WrenchStamped_)
    matched(w)
    out("matched")
    while True:
        send(w, wrench_bytes(f))
        time.sleep(period)
elif mode == "sendforce":  # a few samples, then stay until killed
    f = [float(v) for v in sys.argv[3].split(",")]
    w = writer("rt" + NS + "/force_cmd", WrenchStamped_)
    matched(w)
    for _ in range(int(sys.argv[4])):
        send(w, wrench_bytes(f))
        time.sleep(0.002)
    out("sent")
    time.sleep(30)
elif mode == "services":
    guid = 0x0123456789ABCDEF
    results = []
    for k, svc in enumerate(sys.argv[3:-1]):
        rq = writer("rq" + NS + "/" + svc + "Request", Trigger_Request_)
        rr = reader("rr" + NS + "/" + svc + "Reply", Trigger_Response_)
        matched(rq)
        time.sleep(0.2)  # let the reply writer match our reader too
        body = TS.serialize_cdr(R["std_srvs/srv/Trigger_Request"](), "std_srvs/srv/Trigger_Request")
        send(rq, bytes(body[:4]) + struct.pack("<Qq", guid, k + 1) + bytes(body[4:]))
        end = time.time() + 40
        answer = None
        while answer is None and time.time() < end:
            for d in take(rr):
                g, s = struct.unpack_from("<Qq", d, 4)
                if (g, s) == (guid, k + 1):
                    m = TS.deserialize_cdr(d[:4] + d[20:], "std_srvs/srv/Trigger_Response")
                    answer = {"service": svc, "success": bool(m.success), "message": m.message}
            time.sleep(0.005)
        results.append(answer)
    out(results)
elif mode == "garbage":
    wf = writer("rt" + NS + "/force_cmd", WrenchStamped_)
    we = writer("rt" + NS + "/effort_cmd", Float64MultiArray_)
    matched(wf); matched(we)
    good = bytes(wrench_bytes([0.0, 0.0, 0.0]))
    js = TS.serialize_cdr(R["sensor_msgs/msg/JointState"](header=R["std_msgs/msg/Header"](stamp=stamp_now(),
          frame_id="x"), name=["a"], position=np.array([1.0]), velocity=np.array([]), effort=np.array([])),
          "sensor_msgs/msg/JointState")
    force_bad = [good[:10], good[:-8], b"\x00\x00\x00\x00" + good[4:], bytes(js), good + b"\x01" * 5000]
    force_refused = [bytes(wrench_bytes([math.nan, 0.0, 0.0])), bytes(wrench_bytes([0.0, math.inf, 0.0])),
                     bytes(wrench_bytes([1e9, 0.0, 0.0])), bytes(wrench_bytes([1.0, 0.0, 0.0], frame="world"))]
    effort_bad = [b"\x00\x01\x00\x00" + struct.pack("<III", 0, 0, 1 << 30), b"\x00\x01", bytes(array_bytes([1.0] * 5))[:-4]]
    effort_refused = [bytes(array_bytes([1.0, 2.0, 3.0])), bytes(array_bytes([math.nan, 0.0, 0.0, 0.0, 0.0])),
                      bytes(array_bytes([1e12, 0.0, 0.0, 0.0, 0.0])), bytes(array_bytes([0.0] * 500))]
    for d in force_bad + force_refused:
        send(wf, d); time.sleep(0.01)
    for d in effort_bad + effort_refused:
        send(we, d); time.sleep(0.01)
    time.sleep(0.1)
    send(we, array_bytes([0.5, 0.0, 0.0, 0.0, 0.0]))  # and a good one: the server still works
    time.sleep(0.2)
    out({"force_malformed": len(force_bad), "force_refused": len(force_refused),
         "effort_malformed": len(effort_bad), "effort_refused": len(effort_refused)})
    time.sleep(30)
'''


_PEERS: list["Peer"] = []


@pytest.fixture(scope="module")
def peer_script(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("peer") / "ros2_peer.py"
    path.write_text(PEER)
    return path


@pytest.fixture(autouse=True)
def domain(dds_domain: Callable[[], int]) -> Iterator[int]:
    """A DDS domain of this test's own (nothing of another test, or a stray process, can reach it);
    every peer started is killed at the end."""
    global DOMAIN
    DOMAIN = dds_domain()
    yield DOMAIN
    while _PEERS:
        _PEERS.pop().kill()


DOMAIN = 0


class Peer:
    """The peer process (on this test's domain); :meth:`poll_line` reads its JSON output."""

    def __init__(self, script: Path, *args: str) -> None:
        env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
        self.proc = subprocess.Popen([sys.executable, str(script), *args, str(DOMAIN)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)
        _PEERS.append(self)
        os.set_blocking(self.proc.stdout.fileno(), False)  # type: ignore[union-attr]
        self._buf = ""

    def poll_line(self) -> Any:
        try:
            chunk = self.proc.stdout.read()  # type: ignore[union-attr]
        except (BlockingIOError, TypeError):
            chunk = None
        if chunk:
            self._buf += chunk
        if "\n" in self._buf:
            line, self._buf = self._buf.split("\n", 1)
            return json.loads(line)
        if self.proc.poll() is not None and not self._buf:
            err = self.proc.stderr.read()  # type: ignore[union-attr]
            raise AssertionError(f"peer exited with {self.proc.returncode}: {err[-2000:]}")
        return None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)


def held_twin(url: str) -> tuple[Any, Any]:
    """A twin whose simulated foot holds the pedal where it starts (tip spring plus the
    task's sole on roll and yaw), so that it stays put with zero effort."""
    from footpad.sim.foot import FootParams
    from footpad.teleop.task.operator import SoleHold

    p = footpad.open(url, foot=FootParams(leg_stiffness=2000.0, leg_damping=200.0))
    x0 = p.read().tip.copy()
    p.foot.track(lambda t: x0)
    return p, SoleHold(p)


@contextmanager
def served(url: str, held: bool = True, **options: Any) -> Iterator[tuple[Any, Server]]:
    """Serve ``url`` on this test's domain (``held``: the foot holds the pedal, see :func:`held_twin`)."""
    if held:
        p, sole = held_twin(url)
    else:
        p, sole = footpad.open(url), None
    with p, Server(p, options=ServeOptions(**options), network=NetworkConfig(domain=DOMAIN),
                   pre_step={"/footpad/right": sole} if sole else None) as server:
        server.sole = sole  # type: ignore[attr-defined]
        yield p, server


def run_until(server: Server, done: Callable[[], Any], timeout: float, what: str) -> Any:
    """Serve (real time, 1 kHz) until ``done()`` returns something truthy."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        server.step()
        value = done()
        if value:
            return value
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class PlantRecorder:
    """Wraps the twin's ``apply_effort``: every effort the plant received, with the simulated time."""

    def __init__(self, platform: Any) -> None:
        self.twin = platform.twin
        self._orig = self.twin.apply_effort
        self.efforts: list[np.ndarray] = []
        self.times: list[float] = []
        self.wall: list[float] = []

        def apply(tau: Any) -> Any:
            self.efforts.append(np.array(tau, dtype=float))
            self.times.append(self.twin.t)
            self.wall.append(time.monotonic())
            return self._orig(tau)

        self.twin.apply_effort = apply

    def in_force(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, effort)``: the effort the plant integrates from each simulated time ``t`` on
        (the last one written at that time; a write superseded before a step never acts)."""
        last: dict[float, np.ndarray] = {}
        for t, e in zip(self.times, self.efforts):
            last[t] = e
        ts = np.array(sorted(last))
        return ts, np.array([last[t] for t in ts])


def test_peer_reads_the_twins_values(peer_script: Path) -> None:
    with served("sim://right?homed=1") as (p, server):
        p.foot.push([1.0, -2.0, -1.0])  # the F/T sensor reads something, joints move
        states: list[Any] = []
        p.add_cycle_hook(lambda plat, st: states.append(st.copy()))
        peer = Peer(peer_script, "read", "/footpad/right", "30")
        got = run_until(server, peer.poll_line, 30, "the peer's samples")
        peer.kill()
    assert len(got["js"]) >= 30 and len(got["pose"]) >= 30 and len(got["wrench"]) >= 30
    # q is encoder-quantized (it repeats): identify a state by position, velocity and effort together
    seen = {tuple(st.q.tolist() + st.dq.tolist() + st.effort.tolist()) for st in states}
    for m in got["js"]:
        assert m["names"] == ["d1", "d2", "theta", "phi", "psi"]
        assert m["frame"] == "footpad_right_base"
        assert tuple(m["q"] + m["dq"] + m["effort"]) in seen  # exactly a state the twin had (float64 end to end)
    assert len({tuple(m["dq"]) for m in got["js"]}) > 5  # and not one state over and over
    tips = {tuple(st.tip.tolist()) for st in states}
    wrenches = {tuple(st.wrench.tolist()) for st in states}
    assert all(tuple(m["p"]) in tips and m["frame"] == "footpad_right_base" for m in got["pose"])
    assert all(abs(np.linalg.norm(m["o"]) - 1.0) < 1e-9 for m in got["pose"])
    assert all(tuple(m["w"]) in wrenches for m in got["wrench"])
    assert abs(np.mean([m["w"][2] for m in got["wrench"]])) > 0.5  # the F/T sensor reads the foot
    diag = [d for d in got["diag"] if d["name"] == "footpad/right"]
    assert diag and diag[-1]["values"]["mode"] == "idle" and diag[-1]["values"]["homed"] == "11111"
    assert diag[-1]["values"]["wrench_sensor"] == "true"


def test_remote_force_moves_the_twin_exactly_as_command_force(peer_script: Path) -> None:
    """Twin A is served and driven by the peer's force_cmd; twin B, identical, gets
    command_force(F) locally from the cycle A first applies the command.  Same plant
    input, same trajectory, to the last bit."""
    F = [0.0, 1.5, 0.5]
    b, sole_b = held_twin("sim://right?homed=1")
    # a long stale timeout: on a loaded machine the peer may pause > 50 ms, and the ramp (tested
    # on its own below) would then scale A's command
    with served("sim://right?homed=1", command_timeout=5.0) as (a, server), b:
        a.enable()
        b.enable()
        rec_a, rec_b = PlantRecorder(a), PlantRecorder(b)
        peer = Peer(peer_script, "force", "/footpad/right", ",".join(map(str, F)), "500")
        started = False
        traj_a, traj_b = [], []
        end = time.monotonic() + 30
        while len(traj_a) < 400 and time.monotonic() < end:
            server.poll()  # applies the newest remote command through a's write path
            if not started and server.stats()[0]["applied"] > 0:
                started = True
            if started:
                b.command_force(F)
            else:  # both hold gravity compensation until the remote force arrives
                a.command_force([0.0, 0.0, 0.0])
                b.command_force([0.0, 0.0, 0.0])
            server.sole(a)  # type: ignore[attr-defined]
            a.step()
            sole_b(b)
            b.step()
            if started:
                traj_a.append(a.read().q.copy())
                traj_b.append(b.read().q.copy())
        peer.kill()
        assert started, f"the peer's force never arrived: {server.stats()[0]}"
    assert len(traj_a) == 400
    np.testing.assert_array_equal(np.array(traj_a), np.array(traj_b))
    (ta, ea), (tb, eb) = rec_a.in_force(), rec_b.in_force()
    n = 400  # the steps since the remote force arrived
    np.testing.assert_array_equal(ta[-n:] - ta[-n], tb[-n:] - tb[-n])
    np.testing.assert_array_equal(ea[-n:], eb[-n:])
    moved = np.array(traj_a[-1]) - np.array(traj_a[0])
    assert np.abs(moved).max() > 1e-5  # the force did move the twin


def test_killed_client_zeroes_effort_within_the_watchdog_period(peer_script: Path) -> None:
    with served("sim://right?homed=1") as (p, server):
        p.enable()
        rec = PlantRecorder(p)
        peer = Peer(peer_script, "force", "/footpad/right", "0,2.0,0", "500")
        run_until(server, lambda: p.command_force([0.0, 0.0, 0.0]) is None or server.stats()[0]["applied"] > 0,
                  30, "the first remote force")
        run_until(server, lambda: server.stats()[0]["applied"] > 20, 30, "the peer's force")
        run_until(server, lambda: np.any(rec.efforts[-1] != 0.0), 5, "effort")
        peer.kill()
        t_kill = time.monotonic()
        run_until(server, lambda: not np.any(rec.efforts[-1]), 5, "zero effort")
        t_zero = rec.wall[-1]
        last_received = server._served[0].latest.received  # CLOCK_MONOTONIC of the last sample taken
        for _ in range(50):
            server.step()
        assert not np.any(np.array(rec.efforts[-50:]))  # zero is held
        state = p.read()
    watchdog = p.safety_config.watchdog_period
    assert StaleRamp(0.05, 0.05).zero_after <= watchdog
    slack = 0.02  # one late cycle of a loaded 2-core machine
    assert t_zero - last_received <= watchdog + slack, (t_zero - last_received)
    assert t_zero - t_kill <= watchdog + slack
    assert state.mode.value == "enabled" and not state.faults  # held at zero, not tripped
    # the ramp is gradual: between the last full command and zero, intermediate efforts
    nz = [np.abs(e).max() for e in rec.efforts[-200:]]
    assert len({round(x, 6) for x in nz}) > 3


def test_services_home_and_enable_the_twin(peer_script: Path) -> None:
    with served("sim://right", held=False) as (p, server):  # a held foot would keep homing from the switches
        assert not p.read().homed[:3].any()
        peer = Peer(peer_script, "services", "/footpad/right", "enable", "home", "enable")
        replies = run_until(server, peer.poll_line, 60, "the service replies")
        peer.kill()
        state = p.read()
    assert replies[0]["service"] == "enable" and replies[0]["success"] is False
    assert "home the platform first" in replies[0]["message"]
    assert replies[1] == {"service": "home", "success": True, "message": replies[1]["message"]}
    assert replies[2] == {"service": "enable", "success": True, "message": "enabled"}
    assert state.homed[:3].all() and state.mode.value == "enabled"


def test_remote_force_cannot_go_around_the_supervisor(peer_script: Path) -> None:
    with served("sim://right?homed=1") as (p, server):
        p.enable()
        rec = PlantRecorder(p)
        # 400 samples, 2 ms apart: longer than the enable ramp, which starts at the session's first command
        peer = Peer(peer_script, "sendforce", "/footpad/right", "0,1000,0", "400")
        run_until(server, peer.poll_line, 30, "1000 N sent")
        for _ in range(100):
            server.step()
        peak = np.asarray(p.spec.ratings.peak, dtype=float)
        stats = server.stats()[0]
        peer.kill()
        peer2 = Peer(peer_script, "sendforce", "/footpad/right", "0,nan,0", "5")
        run_until(server, peer2.poll_line, 30, "NaN sent")
        for _ in range(100):
            server.step()
        net = server.stats()[0]["network"]["inbound"]["force_cmd"]
        peer2.kill()
    assert stats["applied"] >= 1
    efforts = np.array(rec.efforts)
    assert np.all(np.isfinite(efforts))
    assert np.all(np.abs(efforts) <= peak + 1e-9), (np.abs(efforts).max(axis=0), peak)
    assert np.abs(efforts[:, 0]).max() > 0.5 * min(peak[0], 19.0)  # it did push, limited
    assert net["refused"] >= 5 and "NaN" in net["last_error"]


def test_malformed_and_out_of_range_samples_are_counted_and_refused(peer_script: Path) -> None:
    """Garbage on force_cmd / effort_cmd never crashes the network process and is never applied.

    Two layers refuse it.  Cyclone's type-aware receive path drops samples that are not valid
    CDR for the type (short, truncated, wrong header, forged lengths) before any application
    sees them; what parses reaches footpad's strict decoder (oversized: counted ``malformed``)
    and its checks (NaN, inf, out of range, wrong length or frame: counted ``refused``, with the
    reason in /diagnostics).  The decoder's own refusals of every malformed kind are tested on
    bytes in test_net_msgs.py."""
    with served("sim://right?homed=1") as (p, server):
        p.enable()
        rec = PlantRecorder(p)
        peer = Peer(peer_script, "garbage", "/footpad/right")
        sent = run_until(server, peer.poll_line, 30, "garbage sent")
        for _ in range(100):
            server.step()
        net = server.stats()[0]["network"]["inbound"]
        assert server._proc.poll() is None  # the network process survived every sample
        status = server._served[0].channel.status.read()[1]
        peer.kill()
    f, e = net["force_cmd"], net["effort_cmd"]
    assert f["refused"] == sent["force_refused"] and e["refused"] == sent["effort_refused"]
    assert f["accepted"] == 0 and e["accepted"] == 1  # only the good effort at the end
    assert f["received"] == f["accepted"] + f["malformed"] + f["refused"]
    assert 0 < f["malformed"] <= sent["force_malformed"] and e["malformed"] <= sent["effort_malformed"]
    assert "exactly 5" in e["last_error"] or "500 values" in e["last_error"]
    assert status["refused"] == 0  # nothing refused reached the platform
    efforts = np.array(rec.efforts)
    assert np.all(np.isfinite(efforts))
    assert np.abs(efforts[:, 1:]).max() < 5.0 and np.abs(efforts[:, 0]).max() <= 0.5 + 1e-12  # nothing but 0.5
    # ...which did arrive: the session's first command, so it ramps in from 0 (0.5 N / ramp_time); how far
    # it got depends on how many cycles ran before the stale-command timeout took it back
    assert np.abs(efforts[:, 0]).max() > 0.0


def test_stale_ramp_is_pure_and_reaches_zero() -> None:
    r = StaleRamp(0.05, 0.05)
    assert r.factor(10.0, 10.0) == 1.0 and r.factor(10.04, 10.0) == 1.0
    assert math.isclose(r.factor(10.075, 10.0), 0.5)
    assert r.factor(10.1 + 1e-9, 10.0) == 0.0 and r.factor(99.0, 10.0) == 0.0
    assert StaleRamp(0.05, 0.0).factor(10.06, 10.0) == 0.0


def test_priority_option_sets_fifo_while_serving_and_restores_it() -> None:
    """``ServeOptions(priority=N)``: the device loop's thread SCHED_FIFO N and every thread of the
    network process N - 1 while serving, the caller's policy back after close; where the OS
    refuses, a FootpadError that says what it needs (never a silent no-op)."""
    import threading

    from footpad.errors import FootpadError

    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    result: dict[str, Any] = {}

    def serve() -> None:  # in its own thread: the test runner's thread keeps its policy regardless
        result["start"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        try:
            with served("sim://right?homed=1", priority=10) as (_p, server):
                result["loop"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                tids = os.listdir(f"/proc/{server.child_pid}/task")
                result["net"] = {(os.sched_getscheduler(int(t)), os.sched_getparam(int(t)).sched_priority)
                                 for t in tids}
            result["after"] = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        except FootpadError as exc:
            result["refused"] = str(exc)

    th = threading.Thread(target=serve)
    th.start()
    th.join(60)
    assert not th.is_alive()
    if "refused" in result:
        assert "priority" in result["refused"] and "CAP_SYS_NICE" in result["refused"]
    else:
        assert result["loop"] == (os.SCHED_FIFO, 10)
        assert result["net"] == {(os.SCHED_FIFO, 9)}
        assert result["after"] == result["start"]
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    with pytest.raises(FootpadError, match="priority"):
        ServeOptions(priority=1)


@pytest.mark.parametrize("nice", [5, 0])
def test_the_network_process_runs_at_a_lower_priority(nice: int) -> None:
    """``ServeOptions.network_nice`` (default 5): every thread of the network process (DDS's
    included: they start after it) is that much nicer than the device loop; 0 keeps ours."""
    from footpad.errors import FootpadError

    ours = os.getpriority(os.PRIO_PROCESS, 0)
    expected = min(19, ours + nice)
    with served("sim://right?homed=1", network_nice=nice) as (_p, server):
        tids = os.listdir(f"/proc/{server.child_pid}/task")
        assert len(tids) > 1  # the DDS threads
        assert {os.getpriority(os.PRIO_PROCESS, int(t)) for t in tids} == {expected}
    assert os.getpriority(os.PRIO_PROCESS, 0) == ours
    for bad in (-1, 20, 2.5):
        with pytest.raises(FootpadError, match="network_nice"):
            ServeOptions(network_nice=bad)  # type: ignore[arg-type]


def test_lockstep_serving_hooks_the_platform_only_while_a_procedure_runs() -> None:
    """Lockstep serving does the cycle hook's work once per ``lockstep_cmd`` (one state per
    command, the twin's one decision per period); while a service's procedure blocks the loop
    (home, center) the hook is on, so a remote e-stop still acts within one period."""
    import time as _time

    from footpad.net.shm import ESTOP
    from footpad.state import FaultCode

    p = footpad.open("sim://right")  # not homed: the home service runs the procedure
    seen: dict[str, Any] = {}
    with p, Server(p, options=ServeOptions(lockstep=True), network=NetworkConfig(domain=DOMAIN)) as server:
        assert p._hooks == []
        served = server._served[0]
        real_step = p.step

        def step_with_remote_estop() -> None:  # the procedure's 50th period: an e-stop arrives
            seen["steps"] = seen.get("steps", 0) + 1
            if seen["steps"] == 50:
                seen["hooks"] = len(p._hooks)
                served.channel.commands.write((ESTOP, 0, _time.monotonic(), 0.0, 0.0, 0, 0, 0, 0, 0, 0))
            real_step()
            if seen["steps"] == 50:
                seen["faults_after_one_period"] = [f.code for f in p.faults]

        p.step = step_with_remote_estop  # type: ignore[method-assign]
        ok, text = server._execute(served, "home")
        assert seen["hooks"] == 1
        assert FaultCode.ESTOP in seen["faults_after_one_period"]
        assert not ok and "fault" in text.lower(), text  # the procedure ended on the e-stop
        assert p._hooks == []
