"""footpad.net's ROS 2 types against rosbags, an independent CDR serializer.

Every declared type is serialized by cyclonedds (what footpad puts on the
wire) and compared byte for byte with rosbags' ``serialize_cdr`` of the
same values (a second implementation written from the ROS 2 .msg files, not
a round trip).  The strict decoder reads rosbags' bytes, and refuses short,
oversized, forged and wrong-type samples with a reason."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from footpad.net import cdr, msgs

rosbags_typesys = pytest.importorskip("rosbags.typesys")
TS = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
if "std_srvs/srv/Trigger_Request" not in TS.types:  # the store has messages only: add std_srvs/srv/Trigger.srv
    _srv = {}
    for _name, _text in (("std_srvs/srv/Trigger_Request", ""),
                         ("std_srvs/srv/Trigger_Response", "bool success\nstring message")):
        ((_, _fields),) = rosbags_typesys.get_types_from_msg(_text, _name).items()
        _srv[_name] = _fields
    TS.register(_srv)
R = TS.types


def r_time(sec: int, nsec: int) -> object:
    return R["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def r_header(sec: int, nsec: int, frame: str) -> object:
    return R["std_msgs/msg/Header"](stamp=r_time(sec, nsec), frame_id=frame)


def r_vec(name: str, x: float, y: float, z: float) -> object:
    return R[f"geometry_msgs/msg/{name}"](x=x, y=y, z=z)


def arr(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=np.float64)


# (ROS type, footpad value, rosbags value): strings of several lengths and empty / non-empty
# sequences exercise the alignment rules
CASES = [
    ("builtin_interfaces/msg/Time", msgs.Time(1_700_000_000, 123_456_789), r_time(1_700_000_000, 123_456_789)),
    ("std_msgs/msg/Header", msgs.Header(msgs.Time(-3, 7), "footpad_right_base"), r_header(-3, 7, "footpad_right_base")),
    ("std_msgs/msg/String", msgs.String("home"), R["std_msgs/msg/String"](data="home")),
    ("std_msgs/msg/Float64MultiArray",
     msgs.Float64MultiArray(msgs.MultiArrayLayout([msgs.MultiArrayDimension("joints", 5, 5)], 0),
                            [1.5, -2.0, 0.25, 0.0, 0.0]),
     R["std_msgs/msg/Float64MultiArray"](
         layout=R["std_msgs/msg/MultiArrayLayout"](
             dim=[R["std_msgs/msg/MultiArrayDimension"](label="joints", size=5, stride=5)], data_offset=0),
         data=arr([1.5, -2.0, 0.25, 0.0, 0.0]))),
    ("std_msgs/msg/Float64MultiArray", msgs.Float64MultiArray(msgs.MultiArrayLayout([], 3), []),
     R["std_msgs/msg/Float64MultiArray"](layout=R["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=3),
                                         data=arr([]))),
    ("geometry_msgs/msg/PoseStamped",
     msgs.PoseStamped(msgs.Header(msgs.Time(5, 6), "a"),
                      msgs.Pose(msgs.Point(0.1, -0.2, 0.3), msgs.Quaternion(0.0, 0.6, 0.0, 0.8))),
     R["geometry_msgs/msg/PoseStamped"](header=r_header(5, 6, "a"), pose=R["geometry_msgs/msg/Pose"](
         position=r_vec("Point", 0.1, -0.2, 0.3), orientation=R["geometry_msgs/msg/Quaternion"](
             x=0.0, y=0.6, z=0.0, w=0.8)))),
    ("geometry_msgs/msg/WrenchStamped",
     msgs.WrenchStamped(msgs.Header(msgs.Time(9, 10), "footpad_left_base"),
                        msgs.Wrench(msgs.Vector3(1.0, 2.0, -3.0), msgs.Vector3(0.01, 0.0, -0.02))),
     R["geometry_msgs/msg/WrenchStamped"](header=r_header(9, 10, "footpad_left_base"),
                                          wrench=R["geometry_msgs/msg/Wrench"](
                                              force=r_vec("Vector3", 1.0, 2.0, -3.0),
                                              torque=r_vec("Vector3", 0.01, 0.0, -0.02)))),
    ("sensor_msgs/msg/JointState",
     msgs.JointState(msgs.Header(msgs.Time(1, 2), "footpad_right_base"), ["d1", "d2", "theta", "phi", "psi"],
                     [0.01, -0.02, 0.3, 0.0, 0.1], [0.0] * 5, [1.0, 2.0, 0.1, 0.0, 0.0]),
     R["sensor_msgs/msg/JointState"](header=r_header(1, 2, "footpad_right_base"),
                                     name=["d1", "d2", "theta", "phi", "psi"],
                                     position=arr([0.01, -0.02, 0.3, 0.0, 0.1]), velocity=arr([0.0] * 5),
                                     effort=arr([1.0, 2.0, 0.1, 0.0, 0.0]))),
    ("sensor_msgs/msg/JointState", msgs.JointState(msgs.Header(msgs.Time(0, 0), ""), ["x"], [1.0], [], []),
     R["sensor_msgs/msg/JointState"](header=r_header(0, 0, ""), name=["x"], position=arr([1.0]),
                                     velocity=arr([]), effort=arr([]))),
    ("diagnostic_msgs/msg/DiagnosticArray",
     msgs.DiagnosticArray(msgs.Header(msgs.Time(3, 4), ""), [
         msgs.DiagnosticStatus(2, "footpad/footpad/right", "faulted: watchdog", "sim://right",
                               [msgs.KeyValue("mode", "faulted"), msgs.KeyValue("fault0", "watchdog: no command")]),
         msgs.DiagnosticStatus(0, "b", "", "", [])]),
     R["diagnostic_msgs/msg/DiagnosticArray"](header=r_header(3, 4, ""), status=[
         R["diagnostic_msgs/msg/DiagnosticStatus"](
             level=2, name="footpad/footpad/right", message="faulted: watchdog", hardware_id="sim://right",
             values=[R["diagnostic_msgs/msg/KeyValue"](key="mode", value="faulted"),
                     R["diagnostic_msgs/msg/KeyValue"](key="fault0", value="watchdog: no command")]),
         R["diagnostic_msgs/msg/DiagnosticStatus"](level=0, name="b", message="", hardware_id="", values=[])])),
]


def _ids() -> list[str]:
    return [f"{name.split('/')[-1]}-{i}" for i, (name, _, _) in enumerate(CASES)]


def test_every_declared_message_type_has_a_case() -> None:
    covered = {name for name, _, _ in CASES}
    nested = {"std_msgs/msg/MultiArrayDimension", "std_msgs/msg/MultiArrayLayout", "geometry_msgs/msg/Vector3",
              "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion", "geometry_msgs/msg/Pose",
              "geometry_msgs/msg/Wrench", "diagnostic_msgs/msg/KeyValue", "diagnostic_msgs/msg/DiagnosticStatus"}
    services = {"std_srvs/srv/Trigger_Request", "std_srvs/srv/Trigger_Response"}
    assert set(msgs.ROS_TYPES) == covered | nested | services


@pytest.mark.parametrize("name,ours,theirs", CASES, ids=_ids())
def test_bytes_equal_rosbags(name: str, ours: object, theirs: object) -> None:
    expected = bytes(TS.serialize_cdr(theirs, name))
    got = ours.serialize()  # type: ignore[attr-defined]
    assert got[:4] == b"\x00\x01\x00\x00"  # XCDR1 little endian, what ROS 2 reads
    assert got == expected


@pytest.mark.parametrize("name,ours,theirs", CASES, ids=_ids())
def test_strict_decoder_reads_rosbags_bytes(name: str, ours: object, theirs: object) -> None:
    data = bytes(TS.serialize_cdr(theirs, name))
    assert cdr.decode(msgs.ROS_TYPES[name], data) == ours


@pytest.mark.parametrize("name", sorted(msgs.ROS_TYPES))
def test_dds_type_names_follow_ros2(name: str) -> None:
    pkg, kind, typ = name.split("/")
    cls = msgs.ROS_TYPES[name]
    assert cls.__idl_typename__ == f"{pkg}::{kind}::dds_::{typ}_"


def test_trigger_service_wire_is_identity_plus_rosbags_body() -> None:
    """rmw_cyclonedds: 16 bytes of sample identity (guid uint64, sequence int64), then the .srv body."""
    guid, seq = 0x1122334455667788, 42
    ident = struct.pack("<Qq", guid, seq)
    req = bytes(TS.serialize_cdr(R["std_srvs/srv/Trigger_Request"](), "std_srvs/srv/Trigger_Request"))
    rep = bytes(TS.serialize_cdr(R["std_srvs/srv/Trigger_Response"](success=True, message="homed"),
                                 "std_srvs/srv/Trigger_Response"))
    assert msgs.TriggerRequest(guid, seq, 0).serialize() == req[:4] + ident + req[4:]
    assert msgs.TriggerResponse(guid, seq, True, "homed").serialize() == rep[:4] + ident + rep[4:]


def test_stamp_round_trip() -> None:
    t = msgs.stamp(1_700_000_000.25)
    assert (t.sec, t.nanosec) == (1_700_000_000, 250_000_000)
    assert math.isclose(msgs.seconds(t), 1_700_000_000.25)


# ------------------------------------------------------------------ refusals

JS_BYTES = bytes(TS.serialize_cdr(CASES[7][2], "sensor_msgs/msg/JointState"))
WRENCH_BYTES = bytes(TS.serialize_cdr(CASES[6][2], "geometry_msgs/msg/WrenchStamped"))


@pytest.mark.parametrize("data,cls,why", [
    (b"", msgs.WrenchStamped, "no encapsulation header"),
    (b"\x00\x01\x00\x00\x01\x00", msgs.WrenchStamped, "short"),
    (WRENCH_BYTES[:-8], msgs.WrenchStamped, "short"),
    (b"\x00\x00\x00\x00" + WRENCH_BYTES[4:], msgs.WrenchStamped, "not XCDR1 little endian"),
    (JS_BYTES, msgs.WrenchStamped, "wrong type"),
    (WRENCH_BYTES + b"\x00" * 64, msgs.WrenchStamped, "oversized"),
    (b"\x00\x01\x00\x00" + b"\x00" * (2 << 20), msgs.Float64MultiArray, "exceeds the limit"),
    # a Float64MultiArray whose data length claims 2**31 doubles
    (b"\x00\x01\x00\x00" + struct.pack("<II", 0, 0) + struct.pack("<I", 1 << 31), msgs.Float64MultiArray,
     "cannot fit"),
    # a string without its NUL
    (b"\x00\x01\x00\x00" + struct.pack("<I", 4) + b"home", msgs.String, "NUL"),
    (b"\x00\x01\x00\x00" + struct.pack("<I", 3) + b"\xff\xfe\x00", msgs.String, "UTF-8"),
    (b"\x00\x01\x00\x00" + struct.pack("<Qq", 1, 2) + b"\x07" + b"\x00" * 3 + struct.pack("<I", 1) + b"\x00",
     msgs.TriggerResponse, "bool"),
])
def test_strict_decoder_refuses(data: bytes, cls: type, why: str) -> None:
    with pytest.raises(cdr.MalformedSample, match=why):
        cdr.decode(cls, data)


# ------------------------------------------------- the network process's precompiled packers


@pytest.mark.parametrize("frame", ["footpad_right_base", "", "abc", "footpad_left_base_x"])
def test_precompiled_packers_give_the_idlstruct_and_rosbags_bytes(frame: str) -> None:
    """fastpack fills a template; its bytes must be cyclonedds' and rosbags' for any values."""
    from footpad.net import fastpack

    rng = np.random.default_rng(7)
    names = ["d1", "d2", "theta", "phi", "psi"]
    js_p, w_p, pose_p = (fastpack.JointStatePacker(frame, names), fastpack.WrenchStampedPacker(frame),
                         fastpack.PoseStampedPacker(frame))
    for t in [0.0, 0.9999999996, 1_766_000_000.123456, *rng.uniform(0, 2e9, 20)]:
        st = msgs.stamp(float(t))
        hdr = msgs.Header(st, frame)
        rh = r_header(st.sec, st.nanosec, frame)
        p, v, e = (rng.normal(size=5).tolist() for _ in range(3))
        got = js_p.pack(float(t), p, v, e)
        assert got == pad4(msgs.JointState(hdr, names, p, v, e).serialize())
        assert got == pad4(TS.serialize_cdr(R["sensor_msgs/msg/JointState"](
            header=rh, name=names, position=arr(p), velocity=arr(v), effort=arr(e)), "sensor_msgs/msg/JointState"))
        w = rng.normal(size=6).tolist()
        got = w_p.pack(float(t), w)
        assert got == pad4(msgs.WrenchStamped(hdr, msgs.Wrench(msgs.Vector3(*w[:3]), msgs.Vector3(*w[3:]))).serialize())
        assert got == pad4(TS.serialize_cdr(R["geometry_msgs/msg/WrenchStamped"](
            header=rh, wrench=R["geometry_msgs/msg/Wrench"](force=r_vec("Vector3", *w[:3]),
                                                           torque=r_vec("Vector3", *w[3:]))),
            "geometry_msgs/msg/WrenchStamped"))
        pose = rng.normal(size=7).tolist()
        got = pose_p.pack(float(t), pose)
        ref = msgs.PoseStamped(hdr, msgs.Pose(msgs.Point(*pose[:3]), msgs.Quaternion(*pose[3:]))).serialize()
        assert got == pad4(ref)
        assert cdr.decode(msgs.PoseStamped, got).pose.orientation.w == pose[6]
    empty = fastpack.JointStatePacker(frame, [])
    assert empty.pack(1.5, [], [], []) == pad4(msgs.JointState(msgs.Header(msgs.stamp(1.5), frame), [], [], [], []).serialize())


def pad4(data: bytes) -> bytes:
    """As cyclonedds pads a sample before writing it."""
    return bytes(data).ljust((len(data) + 3) & ~3, b"\0")


@pytest.mark.parametrize("side", ["left", "right"])
def test_tip_orientation_is_the_dh_product_rotation(side: str) -> None:
    from footpad.model import kinematics
    from footpad.model.spec import PlatformSpec
    from footpad.net import fastpack
    from footpad.net.convert import rotation_to_quaternion

    spec = PlatformSpec.paper(side)  # type: ignore[arg-type]
    orient = fastpack.TipOrientation(spec)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-math.pi, math.pi, (300, 5)):
        R_ref = kinematics.forward(q, spec)[:3, :3]
        np.testing.assert_allclose(np.array(orient.matrix(q.tolist())), R_ref, atol=1e-12)
        np.testing.assert_allclose(orient(q.tolist()), rotation_to_quaternion(R_ref), atol=1e-12)
    for R in (np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        np.testing.assert_allclose(fastpack.quaternion(R.tolist()), rotation_to_quaternion(R), atol=1e-15)


def test_template_decoder_gives_the_strict_decoders_result_and_refuses_what_it_refuses() -> None:
    from footpad.net import fastpack

    names = ["d1", "d2", "theta", "phi", "psi"]
    rng = np.random.default_rng(11)
    dec = fastpack.StateDecoder()
    js_p, w_p = fastpack.JointStatePacker("footpad_left_base", names), fastpack.WrenchStampedPacker("footpad_left_base")
    for i in range(30):
        t = float(rng.uniform(0, 2e9))
        vals = [rng.normal(size=5).tolist() for _ in range(3)]
        if i % 7 == 3:
            vals[1][2] = float("nan")  # any double goes through, as in the strict decoder
        data = js_p.pack(t, *vals)
        got, ref = dec.joint_state(data), cdr.decode(msgs.JointState, data)
        assert got.header == ref.header and got.name == ref.name
        np.testing.assert_array_equal(got.position + got.velocity + got.effort, ref.position + ref.velocity + ref.effort)
        w = w_p.pack(t, rng.normal(size=6).tolist())
        assert dec.wrench(w) == cdr.decode(msgs.WrenchStamped, w)
    # another frame, other names, a different padding byte: decoded strictly, still right
    other = fastpack.JointStatePacker("elsewhere", ["a", "b"]).pack(1.0, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    assert dec.joint_state(other) == cdr.decode(msgs.JointState, other)
    data = bytearray(js_p.pack(2.0, *vals))
    data[-1] = 7  # trailing padding that is not zero: not the template; the strict decoder decides
    assert dec.joint_state(bytes(data)).position == cdr.decode(msgs.JointState, bytes(data)).position
    for bad in (bytes(data[:-8]), b"\x00\x00\x00\x00" + bytes(data[4:]), bytes(data) + b"\0" * 8):
        with pytest.raises(cdr.MalformedSample):
            cdr.decode(msgs.JointState, bad)
        with pytest.raises(cdr.MalformedSample):
            dec.joint_state(bad)


@pytest.mark.parametrize("n", [0, 1, 6])
def test_float64_array_packer_gives_the_idlstruct_and_rosbags_bytes(n: int) -> None:
    from footpad.net import fastpack

    vals = np.random.default_rng(n).normal(size=n).tolist()
    got = fastpack.Float64ArrayPacker(n).pack(vals)
    assert got == pad4(msgs.Float64MultiArray(msgs.MultiArrayLayout(), vals).serialize())
    assert got == pad4(TS.serialize_cdr(R["std_msgs/msg/Float64MultiArray"](
        layout=R["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0), data=arr(vals)),
        "std_msgs/msg/Float64MultiArray"))


def test_pack_diagnostics_gives_the_idlstruct_and_rosbags_bytes() -> None:
    from footpad.net import fastpack

    statuses = [(2, "footpad/right", "faulted: watchdog: no command", "sim://right?homed=1",
                 [("mode", "faulted"), ("faults", "1"), ("empty", ""), ("ünï", "cödé ✓")]),
                (0, "footpad/left", "", "", []), (1, "x", "y", "zz", [("a", "bcd")])]
    for t in (0.0, 1_766_000_000.5, 12.9999999999):
        for sub in (statuses, statuses[:1], []):
            st = msgs.stamp(t)
            ours = msgs.DiagnosticArray(msgs.Header(st, ""), [
                msgs.DiagnosticStatus(lv, n, m, h, [msgs.KeyValue(k, v) for k, v in kv]) for lv, n, m, h, kv in sub])
            theirs = R["diagnostic_msgs/msg/DiagnosticArray"](header=r_header(st.sec, st.nanosec, ""), status=[
                R["diagnostic_msgs/msg/DiagnosticStatus"](level=lv, name=n, message=m, hardware_id=h, values=[
                    R["diagnostic_msgs/msg/KeyValue"](key=k, value=v) for k, v in kv]) for lv, n, m, h, kv in sub])
            got = fastpack.pack_diagnostics(t, sub)
            assert got == pad4(ours.serialize())
            assert got == pad4(TS.serialize_cdr(theirs, "diagnostic_msgs/msg/DiagnosticArray"))
