"""The second-generation firmware's link (``epfl-lasa/5_axis_platform``): messages, services, parameters.

The Nucleo-L476RG firmware of the five-motor platform speaks rosserial at
921600 baud (``docs/firmware-protocol.md``, "Second generation"):

* publishes ``custom_msgs/FootOutputMsg`` on ``/FI_Output/<Side>`` (250 Hz),
* subscribes ``custom_msgs/FootInputMsg`` on ``/FI_Input/<Side>``,
* serves ``custom_msgs/setStateSrv`` on ``/update_<side>_state`` and
  ``custom_msgs/setControllerSrv`` on ``/update_<side>_controller``,
* asks the host for 15 parameters (``rosserial_msgs/RequestParam``, topic 6).

Wire units are the firmware's: m, **deg**, m/s, **deg/s**, N, Nm.  Arrays in
the messages are in **message order X, Y, PITCH, ROLL, YAW**
(:data:`MSG_AXES`); parameter arrays are in **firmware order Y, X, PITCH,
ROLL, YAW** (:data:`FIRMWARE_AXES`).  Conversion to footpad's SI joint
vector happens in the backend (:mod:`footpad.backends.stm32_gen2`) through
:class:`footpad.model.spec.FirmwareMap`; this module knows no kinematics.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from footpad.drivers.rosserial.ros1 import REQUEST_PARAM, MessageDef, ServiceDef, split_time
from footpad.errors import ChecksumMismatchError, ConfigError

# ----------------------------------------------------------------------------
# definitions ([H] custom_msgs/{msg,srv}; same fields in the firmware's ros_lib)
# ----------------------------------------------------------------------------

FOOT_INPUT_TEXT = """\
float32[5] ros_position          # target position [m, deg] (POSITION_CTRL / ROBOT_STATE_CONTROL)
float32[5] ros_speed             # target speed [m/s, deg/s]
float32[5] ros_effort            # effort component NORMAL [N, Nm]
float32[5] ros_effortM           # measured foot effort for the force loop [N, Nm]
float32[5] ros_filterAxisForce   # per-axis factor on -effortM and coriolis (1 = keep)
float32[5] ros_kp                # gains when ros_defaultControl = 0
float32[5] ros_kd
float32[5] ros_ki
"""

FOOT_OUTPUT_TEXT = """\
time platform_stamp              # device clock offset by the synced host time
int8 platform_id                 # 1 = right, 2 = left
float32[5] platform_position     # [m, deg], clipped to the workspace limits
float32[5] platform_speed        # [m/s, deg/s]
float32[5] platform_effortRef    # CUSTOM_IMPEDANCE + SOFT_LIMITS [N, Nm]
float32[5] platform_effortD      # saturated total effort [N, Nm]
float32[5] platform_effortM      # echo of ros_effortM
int8 platform_machineState       # State
int8 platform_controllerType     # Controller
"""

SET_STATE_REQUEST_TEXT = "int8 ros_machineState\nuint8[] ros_effortComp"
SET_STATE_RESPONSE_TEXT = "bool platform_newState"
SET_CONTROLLER_REQUEST_TEXT = "uint8 ros_controllerType\nbool ros_defaultControl\nint8 ros_controlledAxis"
SET_CONTROLLER_RESPONSE_TEXT = "bool platform_controlOk"

FOOT_OUTPUT = MessageDef.parse("custom_msgs/FootOutputMsg", FOOT_OUTPUT_TEXT)
FOOT_INPUT = MessageDef.parse("custom_msgs/FootInputMsg", FOOT_INPUT_TEXT)
SET_STATE = ServiceDef.parse("custom_msgs/setStateSrv", SET_STATE_REQUEST_TEXT, SET_STATE_RESPONSE_TEXT)
SET_CONTROLLER = ServiceDef.parse("custom_msgs/setControllerSrv", SET_CONTROLLER_REQUEST_TEXT,
                                  SET_CONTROLLER_RESPONSE_TEXT)

#: the md5 sums the firmware advertises (its ros_lib getMD5(); published constants)
FOOT_OUTPUT_MD5 = "2008763e24ad7127d2bae04ecfb00678"
FOOT_INPUT_MD5 = "728ace458772abb6fc46fc86fef9a7b6"
SET_STATE_REQUEST_MD5 = "a5055ad8e0b2a6be8a39c16fccf50195"
SET_STATE_RESPONSE_MD5 = "11d99a622803a32975b5ee3ee7b6fdad"
SET_STATE_MD5 = "5b36aa67cd8de2192707d9c7c53bf7f8"
SET_CONTROLLER_REQUEST_MD5 = "dfecad7c4bd7acd4a30656a865a27ce2"
SET_CONTROLLER_RESPONSE_MD5 = "b3690307401e27c573abefe10dae9da3"
SET_CONTROLLER_MD5 = "e63cb2a315d20c8327aee794edbb801e"

OUTPUT_SIZE = 111  #: FootOutputMsg payload [bytes]
INPUT_SIZE = 160  #: FootInputMsg payload [bytes]
BAUD = 921600

# ----------------------------------------------------------------------------
# enums ([P] definitions_main.h, definitions_control.h)
# ----------------------------------------------------------------------------

HOMING, CENTERING, TELEOPERATION, EMERGENCY, STANDBY, RESET_UC, ROBOT_STATE_CONTROL = range(7)
STATE_NAMES: dict[int, str] = {
    HOMING: "homing", CENTERING: "centering", TELEOPERATION: "teleoperation", EMERGENCY: "emergency",
    STANDBY: "standby", RESET_UC: "reset_uc", ROBOT_STATE_CONTROL: "robot_state_control",
}
STATE_CODES: dict[str, int] = {v: k for k, v in STATE_NAMES.items()}

TORQUE_CTRL, POSITION_CTRL, SPEED_CTRL, POS_SPEED_CTRL, SPEED_POS_CTRL, FS_CTRL, SOFT_LIMITS_CTRL = range(7)
CONTROLLER_NAMES: dict[int, str] = {
    TORQUE_CTRL: "torque", POSITION_CTRL: "position", SPEED_CTRL: "speed", POS_SPEED_CTRL: "pos_speed",
    SPEED_POS_CTRL: "speed_pos", FS_CTRL: "force_sensor", SOFT_LIMITS_CTRL: "soft_limits",
}

#: effort components (index into ``ros_effortComp``; only components = 1 are summed)
NORMAL, SOFT_LIMITS, COMPENSATION, CUSTOM_IMPEDANCE, FEEDFORWARD = range(5)
N_COMPONENTS = 5
DEFAULT_COMPONENTS: tuple[int, int, int, int, int] = (1, 0, 0, 0, 0)  #: NORMAL only (the boot value)

PLATFORM_IDS = {"right": 1, "left": 2}

MSG_AXES = ("x", "y", "pitch", "roll", "yaw")  #: array order of FootInputMsg / FootOutputMsg
FIRMWARE_AXES = ("y", "x", "pitch", "roll", "yaw")  #: array order of the parameters (the firmware's own)
ANGLE_AXES = frozenset({"pitch", "roll", "yaw"})  #: axes in degrees on the wire

# ----------------------------------------------------------------------------
# topic and service names ([P] definitions_ros.h)
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Gen2Names:
    """Topic and service names of one side's firmware build."""

    output: str  #: ``/FI_Output/<Side>``
    input: str  #: ``/FI_Input/<Side>``
    set_state: str  #: ``/update_<side>_state``
    set_controller: str  #: ``/update_<side>_controller``


def names(side: str) -> Gen2Names:
    """The endpoint names of the ``"right"`` / ``"left"`` build."""
    s = side.lower()
    return Gen2Names(f"/FI_Output/{s.capitalize()}", f"/FI_Input/{s.capitalize()}", f"/update_{s}_state",
                     f"/update_{s}_controller")


# ----------------------------------------------------------------------------
# FootOutputMsg / FootInputMsg
# ----------------------------------------------------------------------------

_OUT = struct.Struct("<IIb25fbb")
_IN = struct.Struct("<40f")
assert _OUT.size == OUTPUT_SIZE and _IN.size == INPUT_SIZE

Vec5 = tuple[float, float, float, float, float]
_Z5: Vec5 = (0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FootOutput:
    """One decoded FootOutputMsg.  Arrays in message order X, Y, PITCH, ROLL,
    YAW; units m / deg, m/s / deg/s, N / Nm."""

    stamp: float  #: device time stamp [s] (host-synced clock)
    platform_id: int
    position: Vec5
    speed: Vec5
    effort_ref: Vec5
    effort_d: Vec5  #: the saturated total effort the firmware applies
    effort_m: Vec5
    machine_state: int
    controller_type: int

    @property
    def state_name(self) -> str:
        """``"homing"``, ``"teleoperation"``, ... (``"unknown(n)"`` for other codes)."""
        return STATE_NAMES.get(self.machine_state, f"unknown({self.machine_state})")


def decode_output(data: bytes) -> FootOutput:
    """Parse a FootOutputMsg payload (:class:`~footpad.errors.ProtocolError` if not 111 bytes)."""
    from footpad.errors import ProtocolError

    if len(data) != OUTPUT_SIZE:
        raise ProtocolError(f"{FOOT_OUTPUT.type}: payload is {len(data)} bytes, expected {OUTPUT_SIZE}")
    v = _OUT.unpack(data)
    a = v[3:28]
    return FootOutput(v[0] + v[1] * 1e-9, v[2], a[0:5], a[5:10], a[10:15], a[15:20], a[20:25], v[28], v[29])  # type: ignore[arg-type]


def unpack_output(data: bytes) -> tuple[Any, ...]:
    """The flat values of a FootOutputMsg payload (fast path of the telemetry
    reader): ``secs, nsecs, id, position[5], speed[5], effortRef[5],
    effortD[5], effortM[5], state, controller``."""
    return _OUT.unpack(data)


#: index of each array's first element in :func:`unpack_output`
OUT_POSITION, OUT_SPEED, OUT_EFFORT_REF, OUT_EFFORT_D, OUT_EFFORT_M = 3, 8, 13, 18, 23
OUT_ID, OUT_STATE, OUT_CONTROLLER = 2, 28, 29


def encode_output(msg: FootOutput) -> bytes:
    """Serialize a :class:`FootOutput` (the device side uses this)."""
    secs, nsecs = split_time(msg.stamp)
    return _OUT.pack(secs, nsecs, msg.platform_id, *msg.position, *msg.speed, *msg.effort_ref, *msg.effort_d,
                     *msg.effort_m, msg.machine_state, msg.controller_type)


@dataclass(frozen=True)
class FootInput:
    """One FootInputMsg (message order X, Y, PITCH, ROLL, YAW; m / deg, N / Nm)."""

    position: Vec5 = _Z5
    speed: Vec5 = _Z5
    effort: Vec5 = _Z5
    effort_m: Vec5 = _Z5
    filter_axis_force: Vec5 = (1.0, 1.0, 1.0, 1.0, 1.0)  #: 1.0 keeps the force loop / coriolis terms
    kp: Vec5 = _Z5
    kd: Vec5 = _Z5
    ki: Vec5 = _Z5


def encode_input(msg: FootInput) -> bytes:
    """Serialize a :class:`FootInput` (160 bytes, no length prefixes)."""
    return _IN.pack(*msg.position, *msg.speed, *msg.effort, *msg.effort_m, *msg.filter_axis_force, *msg.kp,
                    *msg.kd, *msg.ki)


def decode_input(data: bytes) -> FootInput:
    """Parse a FootInputMsg payload (the device side uses this)."""
    from footpad.errors import ProtocolError

    if len(data) != INPUT_SIZE:
        raise ProtocolError(f"{FOOT_INPUT.type}: payload is {len(data)} bytes, expected {INPUT_SIZE}")
    v = _IN.unpack(data)
    return FootInput(*(tuple(v[k:k + 5]) for k in range(0, 40, 5)))  # type: ignore[arg-type]


# ----------------------------------------------------------------------------
# services
# ----------------------------------------------------------------------------


def encode_set_state(state: int, components: Sequence[int] = DEFAULT_COMPONENTS) -> bytes:
    """setStateSrv request: ``int8 ros_machineState`` + ``uint8[] ros_effortComp``.

    Exactly five components are sent (the firmware reads five regardless of
    the length): each 0 or 1."""
    comps = [int(c) for c in components]
    if len(comps) != N_COMPONENTS or any(c not in (0, 1) for c in comps):
        raise ValueError(f"effort components: expected 5 values of 0 or 1 (NORMAL, SOFT_LIMITS, COMPENSATION, "
                         f"CUSTOM_IMPEDANCE, FEEDFORWARD), got {list(components)!r}")
    if state not in STATE_NAMES:
        raise ValueError(f"state code {state!r} is not a firmware state ({STATE_NAMES})")
    return SET_STATE.request.encode({"ros_machineState": state, "ros_effortComp": comps})


def decode_set_state(data: bytes) -> tuple[int, tuple[int, ...]]:
    """Parse a setStateSrv request (device side): ``(state, components)``."""
    d = SET_STATE.request.decode(data)
    return d["ros_machineState"], tuple(d["ros_effortComp"])


def encode_set_state_response(new_state: bool) -> bytes:
    """setStateSrv response (device side): ``bool platform_newState``."""
    return SET_STATE.response.encode({"platform_newState": bool(new_state)})


def decode_set_state_response(data: bytes) -> bool:
    """``platform_newState``: the requested state differed from the current one."""
    return bool(SET_STATE.response.decode(data)["platform_newState"])


def encode_set_controller(controller: int, default_control: bool, axis: int = -1) -> bytes:
    """setControllerSrv request: controller type, gains from params (``True``)
    or from FootInput ``ros_kp/kd/ki`` (``False``), and the axis in message
    order (``-1`` = all, 0..4 = X, Y, PITCH, ROLL, YAW)."""
    if controller not in CONTROLLER_NAMES:
        raise ValueError(f"controller code {controller!r} is not a firmware controller ({CONTROLLER_NAMES})")
    if not -1 <= axis <= 4:
        raise ValueError(f"controlled axis must be -1 (all) or 0..4 (X, Y, PITCH, ROLL, YAW), got {axis}")
    return SET_CONTROLLER.request.encode({"ros_controllerType": controller, "ros_defaultControl": bool(default_control),
                                          "ros_controlledAxis": axis})


def decode_set_controller(data: bytes) -> tuple[int, bool, int]:
    """Parse a setControllerSrv request (device side): ``(controller, default_control, axis)``."""
    d = SET_CONTROLLER.request.decode(data)
    return d["ros_controllerType"], bool(d["ros_defaultControl"]), d["ros_controlledAxis"]


def encode_set_controller_response(ok: bool) -> bytes:
    """setControllerSrv response (device side)."""
    return SET_CONTROLLER.response.encode({"platform_controlOk": bool(ok)})


def decode_set_controller_response(data: bytes) -> bool:
    """``platform_controlOk``."""
    return bool(SET_CONTROLLER.response.decode(data)["platform_controlOk"])


# ----------------------------------------------------------------------------
# parameters (RequestParam, topic 6; [P] definitions_ros.h, Platform_ros.cpp)
# ----------------------------------------------------------------------------

#: the float[5] parameters, short names as in the lab's YAML (``v_wall/`` = pid_virtual_wall.yaml)
FLOAT_PARAMS = ("p_pos", "i_pos", "d_pos", "v_wall/point_min", "v_wall/point_max", "v_wall/p_pos",
                "v_wall/i_pos", "v_wall/d_pos", "p_vel", "i_vel", "d_vel", "p_fs", "i_fs", "d_fs")
#: the int[6] parameter: gravity, viscous, inertia, coriolis, force_sensor, dry friction (0/1 each)
INT_PARAMS = ("comp_",)
PARAM_LENGTH = {**{n: 5 for n in FLOAT_PARAMS}, "comp_": 6}
DEFAULT_COMPENSATION = (1, 0, 1, 1, 0, 1)  #: the firmware's compiled default of ``comp_``


def param_name(side: str, short: str) -> str:
    """The full parameter name the firmware asks for: ``/right/p_pos``, ``/left/v_wall/point_min``..."""
    return f"/{side.lower()}/{short}"


def encode_param_response(ints: Sequence[int] = (), floats: Sequence[float] = ()) -> bytes:
    """A ``rosserial_msgs/RequestParam`` response: ``int32[] ints, float32[]
    floats, string[] strings`` (strings always empty).  The empty answer (12
    zero bytes) makes the firmware take its compiled default at once."""
    return REQUEST_PARAM.response.encode({"ints": list(ints), "floats": list(floats), "strings": []})


EMPTY_PARAM_RESPONSE = encode_param_response()


def decode_param_request(data: bytes) -> str:
    """The parameter name of a RequestParam request (``string name``)."""
    return str(REQUEST_PARAM.request.decode(data)["name"])


@dataclass(frozen=True)
class FirmwareParams:
    """Values the host's parameter server gives the firmware, by short name
    (:data:`FLOAT_PARAMS`, :data:`INT_PARAMS`), each in the **firmware's
    order Y, X, PITCH, ROLL, YAW and units** (walls in m / deg, gains in the
    firmware's parameter units) -- exactly as in the lab's YAML files
    (``foot_platform_ros/config/<side>/*.yaml``).  A parameter not given is
    answered empty: the firmware uses its compiled default at once.

    Build with :meth:`from_lab_yaml` (the lab's files), :meth:`from_table`
    (a setup-file table) or directly from a mapping."""

    values: Mapping[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, vals in self.values.items():
            if name not in PARAM_LENGTH:
                raise ConfigError(f"firmware parameter {name!r} is not one the firmware asks for; accepted: "
                                  f"{', '.join(PARAM_LENGTH)}")
            if len(vals) != PARAM_LENGTH[name]:
                raise ConfigError(f"firmware parameter {name!r}: expected {PARAM_LENGTH[name]} values "
                                  f"(firmware order Y, X, PITCH, ROLL, YAW), got {len(vals)}")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in vals):
                raise ConfigError(f"firmware parameter {name!r}: values must be finite numbers, got {list(vals)!r}")
            if name in INT_PARAMS and any(v not in (0, 1) for v in vals):
                raise ConfigError(f"firmware parameter {name!r}: each entry is 0 or 1, got {list(vals)!r}")

    def answer(self, full_name: str, side: str) -> bytes:
        """The RequestParam response for ``full_name`` (e.g. ``/right/p_pos``)."""
        prefix = f"/{side.lower()}/"
        if not full_name.startswith(prefix):
            return EMPTY_PARAM_RESPONSE
        short = full_name[len(prefix):]
        vals = self.values.get(short)
        if vals is None:
            return EMPTY_PARAM_RESPONSE
        if short in INT_PARAMS:
            return encode_param_response(ints=[int(v) for v in vals])
        return encode_param_response(floats=[float(v) for v in vals])

    def merged(self, other: "FirmwareParams") -> "FirmwareParams":
        """``other``'s values on top of these."""
        return FirmwareParams({**self.values, **other.values})

    @classmethod
    def from_lab_yaml(cls, source: str | Path | Iterable[str | Path]) -> "FirmwareParams":
        """Load the lab's YAML files (a file, a directory of them, or a list):
        ``pid_pos.yaml``, ``pid_speed.yaml``, ``pid_forceSensor.yaml``,
        ``compensation.yaml`` (top-level keys = short names) and
        ``pid_virtual_wall.yaml`` (loaded under ``v_wall/``, as the lab's
        ``hw_params_upload.launch`` does).  Keys the firmware never asks for
        (e.g. ``rcm_ctrl.yaml``) are ignored."""
        paths: list[Path] = []
        items = [source] if isinstance(source, (str, Path)) else list(source)
        for item in items:
            p = Path(item)
            if p.is_dir():
                paths.extend(sorted(p.glob("*.yaml")))
            else:
                paths.append(p)
        values: dict[str, tuple[float, ...]] = {}
        for p in paths:
            try:
                data = parse_param_yaml(p.read_text(encoding="utf-8"))
            except OSError as exc:
                raise ConfigError(f"cannot read firmware parameters from {p}: {exc.strerror}") from exc
            except ConfigError as exc:
                raise ConfigError(f"{p}: {exc}") from None
            ns = "v_wall/" if "virtual_wall" in p.name else ""
            for key, vals in data.items():
                short = ns + str(key)
                if short not in PARAM_LENGTH:
                    continue
                if not isinstance(vals, list):
                    raise ConfigError(f"{p}: {key}: expected a list of {PARAM_LENGTH[short]} numbers")
                try:
                    cls({short: tuple(vals)})  # validated here, so that the message names the file
                except ConfigError as exc:
                    raise ConfigError(f"{p}: {exc}") from None
                values[short] = tuple(vals)
        return cls(values)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], *, joint_sign: Sequence[float] = (1, 1, 1, 1, 1),
                   joint_unit: Sequence[str] = ("m", "m", "deg", "deg", "deg"),
                   base: Path | None = None) -> "FirmwareParams":
        """A setup-file table (``[right.firmware_params]``):

        * ``yaml = "path"`` -- the lab's YAML file or directory (relative to ``base``);
        * lab keys in the firmware's order and units (``p_pos = [...]``,
          ``"v_wall/point_min" = [...]``, ``comp_ = [1, 0, 1, 1, 0, 1]``);
        * ``wall_lower`` / ``wall_upper`` -- the firmware's virtual walls in
          footpad's units and joint order (d1, d2, theta, phi, psi) [m, rad],
          converted here to the firmware's ``v_wall/point_min`` /
          ``point_max`` (order Y, X, PITCH, ROLL, YAW, m / deg) with the
          joint signs of ``spec.firmware`` (a negative sign swaps min and max).

        Later keys win over the YAML."""
        out = cls()
        rest = dict(table)
        src = rest.pop("yaml", None)
        if src is not None:
            p = Path(str(src))
            if base is not None and not p.is_absolute():
                p = base / p
            out = cls.from_lab_yaml(p)
        lower = rest.pop("wall_lower", None)
        upper = rest.pop("wall_upper", None)
        values: dict[str, tuple[float, ...]] = {}
        for key, vals in rest.items():
            if not isinstance(vals, (list, tuple)):
                raise ConfigError(f"firmware_params.{key}: expected a list of numbers")
            values[str(key)] = tuple(vals)
        if (lower is None) != (upper is None):
            raise ConfigError("firmware_params: give both wall_lower and wall_upper [m, rad, joint order]")
        if lower is not None and upper is not None:
            lo, hi = walls_to_firmware(lower, upper, joint_sign, joint_unit)
            values["v_wall/point_min"], values["v_wall/point_max"] = lo, hi
        return out.merged(cls(values))


def parse_param_yaml(text: str) -> dict[str, list[float]]:
    """The YAML subset of the lab's parameter files: top-level ``key:``
    followed by ``- number`` items, or ``key: [a, b, ...]``; ``#`` comments.
    (No dependency on a YAML library; anything else is a :class:`ConfigError`.)"""
    out: dict[str, list[float]] = {}
    key: str | None = None
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        stripped = line.strip()
        try:
            if stripped.startswith(("- ", "-\t")):  # "-0.09" is a number, not an item
                if key is None:
                    raise ConfigError(f"line {n}: list item before any key")
                out[key].append(_number(stripped[1:].strip()))
            elif ":" in stripped and not line[0].isspace():
                key, _, rest = stripped.partition(":")
                key = key.strip().strip("'\"")
                out[key] = []
                rest = rest.strip()
                if rest:
                    if not (rest.startswith("[") and rest.endswith("]")):
                        raise ConfigError(f"line {n}: expected a list after {key!r}, got {rest!r}")
                    out[key] = [_number(x.strip()) for x in rest[1:-1].split(",") if x.strip()]
            else:
                raise ConfigError(f"line {n}: cannot read {raw!r} (expected 'key:' or '- number')")
        except ConfigError:
            raise  # a ConfigError is a ValueError too: it must not become "not a number"
        except ValueError:
            raise ConfigError(f"line {n}: not a number in {raw!r}") from None
    return out


def _number(text: str) -> float:
    v = float(text)
    return int(v) if v.is_integer() and "." not in text and "e" not in text.lower() else v  # type: ignore[return-value]


def walls_to_firmware(lower: Sequence[float], upper: Sequence[float], joint_sign: Sequence[float],
                      joint_unit: Sequence[str]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Walls in footpad's joint order d1, d2, theta, phi, psi [m, rad] ->
    the firmware's ``point_min`` / ``point_max`` (Y, X, PITCH, ROLL, YAW;
    m / deg).  Footpad's d1 is Y and d2 is X, so the orders coincide; a joint
    of sign -1 swaps and negates its bounds."""
    if len(lower) != 5 or len(upper) != 5:
        raise ConfigError("walls: expected 5 values each (d1, d2, theta, phi, psi)")
    lo_out, hi_out = [], []
    for i in range(5):
        a, b = float(lower[i]), float(upper[i])
        if not a < b:
            raise ConfigError(f"walls[{i}]: lower {a} must be below upper {b}")
        f = 180.0 / math.pi if joint_unit[i] == "deg" else 1.0  # the wire unit of the joint (spec.firmware.unit)
        s = float(joint_sign[i])
        fa, fb = s * a * f, s * b * f
        lo_out.append(min(fa, fb))
        hi_out.append(max(fa, fb))
    return tuple(lo_out), tuple(hi_out)


# ----------------------------------------------------------------------------
# the profile
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Gen2Profile:
    """What a backend needs to know about the second generation."""

    name: str = "gen2"
    output: MessageDef = FOOT_OUTPUT
    input: MessageDef = FOOT_INPUT
    set_state: ServiceDef = SET_STATE
    set_controller: ServiceDef = SET_CONTROLLER
    baud: int = BAUD
    states: Mapping[int, str] = field(default_factory=lambda: dict(STATE_NAMES))

    def check_md5(self) -> None:
        """Raise :class:`ChecksumMismatchError` if a computed md5 differs from the firmware's."""
        pairs = ((self.output.md5, FOOT_OUTPUT_MD5, self.output.type),
                 (self.input.md5, FOOT_INPUT_MD5, self.input.type),
                 (self.set_state.request.md5, SET_STATE_REQUEST_MD5, "setStateSrv request"),
                 (self.set_state.response.md5, SET_STATE_RESPONSE_MD5, "setStateSrv response"),
                 (self.set_controller.request.md5, SET_CONTROLLER_REQUEST_MD5, "setControllerSrv request"),
                 (self.set_controller.response.md5, SET_CONTROLLER_RESPONSE_MD5, "setControllerSrv response"))
        for got, want, what in pairs:
            if got != want:
                raise ChecksumMismatchError(f"{self.name}: {what} definition has md5 {got}, the firmware's is {want}")


GEN2 = Gen2Profile()
"""The second-generation profile (Nucleo-L476RG, 921600 baud)."""
