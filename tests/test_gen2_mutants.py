"""Second-generation link: the parameter files and tables a user writes, the
service payloads at their ranges, and the messages a wrong input gets.

Written against the survivors of ``python tools/mutation.py --module
rosserial.gen2`` (docs/testing.md).  Expected bytes are written out from the
message definitions (``shared/reference/firmware-gen2.md``: ``bool`` / ``int8``
/ ``uint8`` one byte each, little-endian ``float32``); expected parameter
values come from the YAML texts in the test; error messages are matched
whole (they name the file, the line or the key a user must fix).
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import replace

import pytest

from footpad.drivers.rosserial import gen2
from footpad.drivers.rosserial.ros1 import ServiceDef
from footpad.errors import ChecksumMismatchError, ConfigError, ProtocolError


def whole(text: str) -> str:
    return "^" + re.escape(text) + "$"


# ------------------------------------------------------------ messages


@pytest.mark.parametrize("n", [0, 110, 112])
def test_foot_output_of_the_wrong_size_names_the_sizes(n):
    with pytest.raises(ProtocolError, match=whole(f"custom_msgs/FootOutputMsg: payload is {n} bytes, expected 111")):
        gen2.decode_output(bytes(n))


@pytest.mark.parametrize("n", [0, 159, 161])
def test_foot_input_of_the_wrong_size_names_the_sizes(n):
    with pytest.raises(ProtocolError, match=whole(f"custom_msgs/FootInputMsg: payload is {n} bytes, expected 160")):
        gen2.decode_input(bytes(n))


def test_foot_output_effort_m_and_the_last_two_bytes():
    # 4 + 4 + 1 bytes of header, 25 float32, then state and controller (int8)
    data = bytes(9) + bytes(4 * 20) + struct.pack("<5f", 1.0, 2.0, 3.0, 4.0, 5.0) + bytes([3, 6])
    out = gen2.decode_output(data)
    assert out.effort_m == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert (out.machine_state, out.controller_type) == (gen2.EMERGENCY, gen2.SOFT_LIMITS_CTRL)
    assert out.state_name == "emergency"
    assert gen2.decode_output(data[:-2] + bytes([0x7F, 0])).state_name == "unknown(127)"


# ------------------------------------------------------------ services


def test_set_state_refuses_an_unknown_state_by_code():
    with pytest.raises(ValueError, match=r"^state code 7 is not a firmware state \({0: 'homing'"):
        gen2.encode_set_state(7)
    assert gen2.encode_set_state(gen2.ROBOT_STATE_CONTROL) == bytes.fromhex("06" "05000000" "0100000000")


def test_set_state_response_both_values():
    assert gen2.decode_set_state_response(bytes([1])) is True
    assert gen2.decode_set_state_response(bytes([0])) is False


@pytest.mark.parametrize("axis, byte", [(-1, "ff"), (0, "00"), (4, "04")])
def test_set_controller_axis_range_ends(axis, byte):
    assert gen2.encode_set_controller(gen2.SPEED_CTRL, False, axis) == bytes.fromhex("02" "00" + byte)


@pytest.mark.parametrize("axis", [-2, 5])
def test_set_controller_axis_outside_the_range(axis):
    with pytest.raises(ValueError, match=whole(
            f"controlled axis must be -1 (all) or 0..4 (X, Y, PITCH, ROLL, YAW), got {axis}")):
        gen2.encode_set_controller(gen2.TORQUE_CTRL, True, axis)


def test_set_controller_refuses_an_unknown_controller_by_code():
    with pytest.raises(ValueError, match=r"^controller code 7 is not a firmware controller \({0: 'torque'"):
        gen2.encode_set_controller(7, True)


def test_set_controller_response_bytes():
    assert gen2.encode_set_controller_response(True) == b"\x01"
    assert gen2.encode_set_controller_response(False) == b"\x00"
    assert gen2.decode_set_controller_response(b"\x00") is False


def test_param_names_are_lower_case_sides():
    assert gen2.param_name("Right", "p_pos") == "/right/p_pos"
    assert gen2.param_name("LEFT", "v_wall/point_min") == "/left/v_wall/point_min"
    n = gen2.names("RIGHT")
    assert (n.output, n.input, n.set_state, n.set_controller) == (
        "/FI_Output/Right", "/FI_Input/Right", "/update_right_state", "/update_right_controller")


@pytest.mark.parametrize("field, what, want", [
    ("set_state", "setStateSrv request", gen2.SET_STATE_REQUEST_MD5),
    ("set_controller", "setControllerSrv request", gen2.SET_CONTROLLER_REQUEST_MD5),
])
def test_check_md5_names_the_service_request(field, what, want):
    bad = replace(gen2.GEN2, **{field: ServiceDef.parse("x/Srv", "int8 a", "bool ok")})
    got = bad.set_state.request.md5 if field == "set_state" else bad.set_controller.request.md5
    with pytest.raises(ChecksumMismatchError, match=whole(
            f"gen2: {what} definition has md5 {got}, the firmware's is {want}")):
        bad.check_md5()


@pytest.mark.parametrize("field, what, want", [
    ("set_state", "setStateSrv response", gen2.SET_STATE_RESPONSE_MD5),
    ("set_controller", "setControllerSrv response", gen2.SET_CONTROLLER_RESPONSE_MD5),
])
def test_check_md5_names_the_service_response(field, what, want):
    good = gen2.SET_STATE if field == "set_state" else gen2.SET_CONTROLLER
    req = "int8 ros_machineState\nuint8[] ros_effortComp" if field == "set_state" else (
        "uint8 ros_controllerType\nbool ros_defaultControl\nint8 ros_controlledAxis")
    bad_def = ServiceDef.parse(good.type, req, "int32 nope")
    assert bad_def.request.md5 == good.request.md5  # only the response differs
    bad = replace(gen2.GEN2, **{field: bad_def})
    with pytest.raises(ChecksumMismatchError, match=whole(
            f"gen2: {what} definition has md5 {bad_def.response.md5}, the firmware's is {want}")):
        bad.check_md5()


# ------------------------------------------------------------ FirmwareParams


def test_firmware_params_messages_whole():
    accepted = ", ".join(gen2.PARAM_LENGTH)
    with pytest.raises(ConfigError, match=whole(
            f"firmware parameter 'p_rcm' is not one the firmware asks for; accepted: {accepted}")):
        gen2.FirmwareParams({"p_rcm": (1.0,)})
    with pytest.raises(ConfigError, match=whole(
            "firmware parameter 'comp_': expected 6 values (firmware order Y, X, PITCH, ROLL, YAW), got 5")):
        gen2.FirmwareParams({"comp_": (1, 0, 1, 1, 0)})


@pytest.mark.parametrize("bad", [math.nan, math.inf, True, "1.0"])
def test_firmware_params_values_must_be_finite_numbers(bad):
    vals = (1.0, bad, 1.0, 1.0, 1.0)
    with pytest.raises(ConfigError, match=whole(
            f"firmware parameter 'p_vel': values must be finite numbers, got {list(vals)!r}")):
        gen2.FirmwareParams({"p_vel": vals})


def test_compensation_flags_are_0_or_1():
    with pytest.raises(ConfigError, match=whole("firmware parameter 'comp_': each entry is 0 or 1, got [1, 0, 2, 1, 0, 1]")):
        gen2.FirmwareParams({"comp_": (1, 0, 2, 1, 0, 1)})


# ------------------------------------------------------------ the lab's YAML subset


def test_yaml_lists_in_both_forms_with_their_types():
    text = "a: [1, 2.0, 1e3, -3]\nb:\n- 5\n-   -0.25   # comment # with two hashes\n-\t7\n'c': [ ]\n\"d\": []\n"
    out = gen2.parse_param_yaml(text)
    assert out == {"a": [1, 2.0, 1000.0, -3], "b": [5, -0.25, 7], "c": [], "d": []}
    assert [type(v) for v in out["a"]] == [int, float, float, int]  # integer text stays an int (comp_ flags)


@pytest.mark.parametrize("text, msg", [
    ("- 1\n", "line 1: list item before any key"),
    ("# header\n\np_pos\n", "line 3: cannot read 'p_pos' (expected 'key:' or '- number')"),
    ("p_pos:\n  i_pos: [1]\n", "line 2: cannot read '  i_pos: [1]' (expected 'key:' or '- number')"),
    ("p_pos:\n i_pos: [1]\n", "line 2: cannot read ' i_pos: [1]' (expected 'key:' or '- number')"),
    ("p_pos:\n-\n", "line 2: cannot read '-' (expected 'key:' or '- number')"),
    ("p_pos:\n-0.09\n", "line 2: cannot read '-0.09' (expected 'key:' or '- number')"),
    ("p_pos: [1, 2\n", "line 1: expected a list after 'p_pos', got '[1, 2'"),
    ("p_pos: 1, 2]\n", "line 1: expected a list after 'p_pos', got '1, 2]'"),
    ("p_pos: 5\n", "line 1: expected a list after 'p_pos', got '5'"),
    ("p_pos:\n- 1\n- x\n", "line 3: not a number in '- x'"),
])
def test_yaml_errors_name_the_line(text, msg):
    # before: every one of these came out as "line n: not a number in ..." (ConfigError is a ValueError,
    # and the parser's own ``except ValueError`` rewrote it)
    with pytest.raises(ConfigError, match=whole(msg)):
        gen2.parse_param_yaml(text)


def test_lab_yaml_from_one_file_and_from_a_list(tmp_path):
    a = tmp_path / "pid_pos.yaml"
    a.write_text("p_rcm: [1]\np_pos: [1, 2, 3, 4, 5]\n", encoding="utf-8")  # an unknown key first
    b = tmp_path / "pid_virtual_wall.yaml"
    b.write_text("point_max: [0.04, 0.04, 10.0, 30.0, 30.0]\n", encoding="utf-8")
    assert gen2.FirmwareParams.from_lab_yaml(a).values == {"p_pos": (1, 2, 3, 4, 5)}
    assert gen2.FirmwareParams.from_lab_yaml(str(a)).values == {"p_pos": (1, 2, 3, 4, 5)}
    assert gen2.FirmwareParams.from_lab_yaml([a, b]).values == {
        "p_pos": (1, 2, 3, 4, 5), "v_wall/point_max": (0.04, 0.04, 10.0, 30.0, 30.0)}


def test_lab_yaml_errors_name_the_file(tmp_path):
    missing = tmp_path / "pid_speed.yaml"
    with pytest.raises(ConfigError, match=whole(f"cannot read firmware parameters from {missing}: No such file or directory")):
        gen2.FirmwareParams.from_lab_yaml(missing)
    bad = tmp_path / "pid_forceSensor.yaml"
    bad.write_text("p_fs:\n- 1\n- nope\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=whole(f"{bad}: line 3: not a number in '- nope'")):
        gen2.FirmwareParams.from_lab_yaml(bad)
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "compensation.yaml").write_text("comp_: [1, 0, 1, 1, 0, 1]\n", encoding="utf-8")
    short = tmp_path / "d" / "pid_pos.yaml"
    short.write_text("p_pos: [1, 2, 3, 4]\n", encoding="utf-8")
    # before: the count error did not say which of the files it came from
    with pytest.raises(ConfigError, match=whole(
            f"{short}: firmware parameter 'p_pos': expected 5 values (firmware order Y, X, PITCH, ROLL, YAW), got 4")):
        gen2.FirmwareParams.from_lab_yaml(tmp_path / "d")


# ------------------------------------------------------------ setup-file tables


def test_table_without_yaml_or_walls(tmp_path):
    t = gen2.FirmwareParams.from_table({"p_pos": [1.0, 2.0, 3.0, 4.0, 5.0], "comp_": (1, 1, 1, 1, 1, 1)})
    assert t.values == {"p_pos": (1.0, 2.0, 3.0, 4.0, 5.0), "comp_": (1, 1, 1, 1, 1, 1)}
    assert gen2.FirmwareParams.from_table({}).values == {}


def test_table_yaml_path_relative_to_base_and_absolute(tmp_path):
    d = tmp_path / "cfg"
    d.mkdir()
    (d / "pid_speed.yaml").write_text("p_vel: [1, 1, 1, 1, 1]\n", encoding="utf-8")
    assert gen2.FirmwareParams.from_table({"yaml": "cfg"}, base=tmp_path).values == {"p_vel": (1, 1, 1, 1, 1)}
    assert gen2.FirmwareParams.from_table({"yaml": str(d)}, base=tmp_path / "elsewhere").values == {
        "p_vel": (1, 1, 1, 1, 1)}
    # table keys win over the file
    t = gen2.FirmwareParams.from_table({"yaml": "cfg", "p_vel": [2, 2, 2, 2, 2]}, base=tmp_path)
    assert t.values == {"p_vel": (2, 2, 2, 2, 2)}


def test_table_yaml_path_without_base_is_relative_to_the_working_directory(tmp_path, monkeypatch):
    (tmp_path / "pid_forceSensor.yaml").write_text("p_fs: [3, 3, 3, 3, 3]\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert gen2.FirmwareParams.from_table({"yaml": "pid_forceSensor.yaml"}).values == {"p_fs": (3, 3, 3, 3, 3)}


def test_table_value_that_is_not_a_list_names_the_key():
    with pytest.raises(ConfigError, match=whole("firmware_params.p_pos: expected a list of numbers")):
        gen2.FirmwareParams.from_table({"p_pos": 5000.0})


@pytest.mark.parametrize("key", ["wall_lower", "wall_upper"])
def test_table_needs_both_walls(key):
    with pytest.raises(ConfigError, match=whole(
            "firmware_params: give both wall_lower and wall_upper [m, rad, joint order]")):
        gen2.FirmwareParams.from_table({key: [0.0] * 5})


def test_walls_to_firmware_by_hand():
    lo, hi = gen2.walls_to_firmware([-0.05, -0.04, -math.pi / 18, -0.1, -0.2], [0.05, 0.04, math.pi / 36, 0.1, 0.2],
                                    (1, -1, -1, 1, 1), ("m", "m", "deg", "deg", "deg"))
    assert lo[:2] == (-0.05, -0.04) and hi[:2] == (0.05, 0.04)  # d2 sign -1: bounds swap and negate
    assert lo[2] == pytest.approx(-5.0) and hi[2] == pytest.approx(10.0)  # theta: -(pi/36) .. -(-pi/18) in deg


@pytest.mark.parametrize("lower, upper", [([0.0] * 4, [1.0] * 5), ([0.0] * 5, [1.0] * 6)])
def test_walls_need_five_values_each(lower, upper):
    with pytest.raises(ConfigError, match=whole("walls: expected 5 values each (d1, d2, theta, phi, psi)")):
        gen2.walls_to_firmware(lower, upper, (1,) * 5, ("m",) * 5)


def test_an_empty_wall_is_refused():
    with pytest.raises(ConfigError, match=whole("walls[2]: lower 0.1 must be below upper 0.1")):
        gen2.walls_to_firmware([-1, -1, 0.1, -1, -1], [1, 1, 0.1, 1, 1], (1,) * 5, ("m",) * 5)
