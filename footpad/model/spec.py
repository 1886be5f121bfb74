"""Platform specification: everything side-specific about one foot platform.

A :class:`PlatformSpec` is frozen and validated.  :meth:`PlatformSpec.paper`
gives the documented defaults of the paper's left and right platforms; TOML
files load with :func:`load_spec` / :meth:`PlatformSpec.from_toml` and save
with :meth:`PlatformSpec.to_toml`.

Units are SI throughout (m, rad, N, Nm, kg, A, s).  Per-joint tuples are in
the paper's chain order ``d1, d2, theta, phi, psi`` (``d1`` = Y axis,
``d2`` = X axis, ``theta`` = pitch, ``phi`` = roll, ``psi`` = yaw).

Sources quoted in comments:

* [paper]  Hernandez et al., "Four-Arm Manipulation via Feet Interfaces" (2019),
  Table 1 (DH), Table 2 (specifications), section "Resulting Workspace".
* [fw]     first-generation STM32 firmware constants (shared/reference/firmware-gen1.md).
* [fw2]    second-generation firmware ``epfl-lasa/5_axis_platform`` @ 127d67e
           (shared/reference/firmware-gen2.md; file paths there), :meth:`PlatformSpec.gen2`.
* [hw]     datasheet facts (shared/reference/hardware.md).
* [est]    an engineering estimate: not published; identify it on your platform.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

from footpad.errors import SpecError

JOINT_NAMES: tuple[str, ...] = ("d1", "d2", "theta", "phi", "psi")
"""Joint order of every ``q`` vector in footpad."""

N_JOINTS = 5
Side = Literal["left", "right"]

Vec5 = tuple[float, float, float, float, float]
Bool5 = tuple[bool, bool, bool, bool, bool]
Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]
VecN = tuple[float, ...]  #: empty, or one value per joint (5)

_DEG = math.pi / 180.0


def _deg(x: float) -> float:
    return x * _DEG


# ----------------------------------------------------------------------------
# sections
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Geometry:
    """DH geometry of Table 1 of the paper (m).  The variable parameters are
    the joints; these are the constant offsets."""

    d2s: float  #: d_2* [m], offset along z_2*
    d3: float  #: d_3 [m], offset along z_3
    a2s: float  #: a_2* [m], height of the pitch axis (along x_3)
    a3: float  #: a_3 [m], offset between pitch and roll axes (avoids gimbal lock)
    a4: float  #: a_4 [m]
    d5: float  #: d_5 [m], yaw axis offset
    a6: float  #: a_6 [m], pedal length to the tip frame Sigma_7

    _positive = ("d2s", "d3", "a2s", "a3", "a4", "d5", "a6")


@dataclass(frozen=True)
class Joints:
    """Joint ranges (hard stops) and which joints are motorised."""

    lower: Vec5  #: lower hard stop per joint [m or rad]
    upper: Vec5  #: upper hard stop per joint [m or rad]
    actuated: Bool5  #: True where a motor drives the joint; passive joints never receive effort
    passive_friction: Vec5  #: viscous friction of each joint [N s/m or Nm s/rad]
    velocity_limit: Vec5  #: max joint speed used for moves (centering) [m/s or rad/s]
    acceleration_limit: Vec5  #: max joint acceleration for moves [m/s^2 or rad/s^2]
    jerk_limit: Vec5  #: max joint jerk for moves [m/s^3 or rad/s^3]


@dataclass(frozen=True)
class Drive:
    """Actuators and transmission.  Effort at the joint = motor torque x
    transmission, with motor torque = k_t x current.

    The scalars describe one motor type for every joint (the first
    generation); the ``joint_*`` tuples, when given (5 values, q order),
    override them per joint (the second generation has three motor types),
    and ``effort_saturation`` is the firmware's own clip of the joint effort."""

    pulley_radius: float  #: belt pulley radius of the linear axes [m]
    pitch_reduction: float  #: pitch pulley reduction (joint torque / motor torque) [-]
    torque_constant: float  #: motor torque constant k_t [Nm/A]
    current_limit: float  #: amplifier current limit I_max [A]
    max_motor_speed: float  #: motor speed limit [rad/s]
    joint_torque_constant: VecN = ()  #: per joint k_t [Nm/A]; empty = ``torque_constant``
    joint_current_limit: VecN = ()  #: per joint I_max [A]; empty = ``current_limit``
    joint_transmission: VecN = ()  #: per joint effort per motor torque [1/m or -]; empty = pulley / pitch reduction
    effort_saturation: VecN = ()  #: per joint firmware effort clip [N, Nm]; empty = none


@dataclass(frozen=True)
class Sensing:
    """Joint sensing.  ``scale`` is joint units per count: encoder counts for
    actuated joints (x4 quadrature), ADC counts of the membrane potentiometers
    for the passive ones.  ``sign`` is the count direction."""

    scale: Vec5  #: [m/count or rad/count]
    sign: Vec5  #: +1 or -1 per joint
    adc_bits: int  #: potentiometer ADC resolution [bits]


@dataclass(frozen=True)
class Ratings:
    """Effort ratings at the joints (N for d1/d2, Nm for rotations)."""

    nominal: Vec5  #: continuous effort per joint
    peak: Vec5  #: peak effort per joint (allowed briefly, thermal budget)
    peak_duration: float  #: how long peak may be held from cold [s]


@dataclass(frozen=True)
class ForceSensor:
    """6-axis F/T sensor at the pedal (ATI Mini40)."""

    present: bool
    full_scale: Vec6  #: calibration full scale Fx Fy Fz [N] Tx Ty Tz [Nm]
    resolution: Vec6  #: counts resolution, same units
    offset: Vec3  #: sensor origin relative to the pedal-tip frame Sigma_7 [m]


@dataclass(frozen=True)
class Link:
    """Rigid body moved by one joint, in the frame of that joint's child link."""

    mass: float  #: [kg]
    com: Vec3  #: centre of mass [m]
    inertia: Vec6  #: ixx iyy izz ixy ixz iyz about the COM [kg m^2]


@dataclass(frozen=True)
class Inertia:
    """Mass properties of the moving bodies, one per joint, ordered like q.

    The body of joint ``i`` is everything that moves with joint ``i`` but not
    with joint ``i+1``.  Frames: the child frame of each joint in the
    generated URDF (see :mod:`footpad.model.urdf`)."""

    links: tuple[Link, Link, Link, Link, Link]
    gravity: Vec3  #: gravity in the base frame Sigma_0 [m/s^2] (z is up)


@dataclass(frozen=True)
class Homing:
    """Limit switches and the homing procedure's defaults, in joint units."""

    has_switch: Bool5  #: joints with a homing limit switch
    direction: Vec5  #: +1 / -1: which way to seek the switch (0 = no switch)
    switch_position: Vec5  #: joint position at which the switch closes
    pretravel: Vec5  #: switch stays closed within this distance past its position toward the stop
    seek_effort: Vec5  #: effort while seeking (N / Nm)
    axis_timeout: float  #: per-axis time limit [s]
    total_timeout: float  #: whole-procedure time limit [s]


@dataclass(frozen=True)
class FirmwareMap:
    """How the first-generation firmware's fields map to q (the one place
    where axis order, signs and degrees -> rad are configured).

    ``field[i]`` is the FootOutputMsg field giving joint ``i``, ``sign[i]``
    its sign and ``unit[i]`` ``"m"`` or ``"deg"``.  For the second
    generation (``generation = 2``) ``field`` names the message axes
    ``x, y, pitch, roll, yaw`` (index into its ``float32[5]`` arrays), and
    ``wall_lower`` / ``wall_upper`` are the firmware's default virtual walls
    (SOFT_LIMITS component) in q order [m, rad] (all zero: none)."""

    field: tuple[str, str, str, str, str]
    sign: Vec5
    unit: tuple[str, str, str, str, str]
    platform_id: int  #: FootOutputMsg.id of this side (1 right, 2 left)
    generation: int = 1  #: firmware generation: 1 (the paper's) or 2 (5_axis_platform)
    wall_lower: Vec5 = (0.0, 0.0, 0.0, 0.0, 0.0)  #: firmware default walls, lower [m, rad], q order
    wall_upper: Vec5 = (0.0, 0.0, 0.0, 0.0, 0.0)  #: firmware default walls, upper [m, rad], q order


# ----------------------------------------------------------------------------
# the spec
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class PlatformSpec:
    """Everything side-specific about one foot platform (frozen, validated)."""

    side: Side
    geometry: Geometry
    joints: Joints
    drive: Drive
    sensing: Sensing
    ratings: Ratings
    force_sensor: ForceSensor
    inertia: Inertia
    homing: Homing
    firmware: FirmwareMap
    name: str = ""

    def __post_init__(self) -> None:
        _validate(self)

    # -- convenience -------------------------------------------------------

    @property
    def actuated(self) -> tuple[bool, ...]:
        """Per joint (d1, d2, theta, phi, psi): True when it has an actuator (shortcut for ``joints.actuated``)."""
        return self.joints.actuated

    @property
    def lower(self) -> Vec5:
        """Lower joint limits [m, m, rad, rad, rad] (shortcut for ``joints.lower``)."""
        return self.joints.lower

    @property
    def upper(self) -> Vec5:
        """Upper joint limits [m, m, rad, rad, rad] (shortcut for ``joints.upper``)."""
        return self.joints.upper

    @property
    def center(self) -> Vec5:
        """Middle of every joint range (the default centering target)."""
        return tuple(0.5 * (lo + hi) for lo, hi in zip(self.joints.lower, self.joints.upper))  # type: ignore[return-value]

    def transmission(self) -> Vec5:
        """Joint effort per unit motor torque for each joint (1/m for the
        linear axes, ratio for pitch, 0 for passive joints)."""
        d = self.drive
        out = []
        for i, act in enumerate(self.joints.actuated):
            if not act:
                out.append(0.0)
            elif d.joint_transmission:
                out.append(d.joint_transmission[i])
            elif i < 2:
                out.append(1.0 / d.pulley_radius)
            else:
                out.append(d.pitch_reduction)
        return tuple(out)  # type: ignore[return-value]

    def max_effort(self) -> Vec5:
        """Effort at the amplifier current limit: I_max x k_t x transmission
        (per joint where the drive gives per-joint values), and not above the
        firmware's ``effort_saturation`` where it has one."""
        d = self.drive
        kt = d.joint_torque_constant or (d.torque_constant,) * N_JOINTS
        imax = d.joint_current_limit or (d.current_limit,) * N_JOINTS
        out = [k * i * t for k, i, t in zip(kt, imax, self.transmission())]
        if d.effort_saturation:
            out = [min(e, s) for e, s in zip(out, d.effort_saturation)]
        return tuple(out)  # type: ignore[return-value]

    def replace(self, **changes: Any) -> "PlatformSpec":
        """A copy with top-level fields replaced (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- defaults ------------------------------------------------------------

    @classmethod
    def paper(cls, side: Side = "right") -> "PlatformSpec":
        """The documented platform of the paper for ``"left"`` or ``"right"``."""
        if side not in ("left", "right"):
            raise SpecError(f"side: expected 'left' or 'right', got {side!r}")
        return _paper_spec(side)

    @classmethod
    def gen2(cls, side: Side = "right") -> "PlatformSpec":
        """The second-generation platform (``epfl-lasa/5_axis_platform``
        firmware, all five joints motorised) for ``"left"`` or ``"right"``.
        Values from the firmware [fw2]; those the reference leaves
        unconfirmed are marked [est] in the source.  The DH geometry is the
        paper's: the reference gives no other."""
        if side not in ("left", "right"):
            raise SpecError(f"side: expected 'left' or 'right', got {side!r}")
        from footpad.model.spec_gen2 import gen2_spec

        return gen2_spec(side)

    # -- TOML ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain nested dicts/lists/numbers (SI units, the TOML layout; inverse of :meth:`from_dict`)."""
        return _to_plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "PlatformSpec":
        """Build a spec from plain nested dicts (the layout of :meth:`to_dict`, SI units); a
        wrong key or type raises an error naming it."""
        return _build(cls, data, "")

    def to_toml(self, path: str | Path | None = None) -> str:
        """Serialise to TOML text; also write it to ``path`` when given."""
        import tomli_w

        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    @classmethod
    def from_toml(cls, text: str) -> "PlatformSpec":
        """Parse TOML text (see :func:`load_spec` for files)."""
        try:
            import tomllib  # type: ignore[import-not-found]
        except ModuleNotFoundError:  # pragma: no cover - python 3.10
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"not valid TOML: {exc}") from exc
        return cls.from_dict(data)


def load_spec(source: str | Path) -> PlatformSpec:
    """Load a spec from a TOML file path, or return a default: the paper's
    for ``"left"`` / ``"right"``, the second generation's for
    ``"gen2-left"`` / ``"gen2-right"``."""
    if str(source) in ("left", "right"):
        return PlatformSpec.paper(str(source))  # type: ignore[arg-type]
    if str(source) in ("gen2-left", "gen2-right"):
        return PlatformSpec.gen2(str(source)[5:])  # type: ignore[arg-type]
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read spec file {path}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:  # found by fuzz/ (spec_toml, setup_toml)
        raise SpecError(f"spec file {path} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return PlatformSpec.from_toml(text)
    except SpecError as exc:
        raise SpecError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------
# paper defaults
# ----------------------------------------------------------------------------


def _paper_spec(side: Side) -> PlatformSpec:
    right = side == "right"
    geometry = Geometry(
        d2s=0.170,  # [paper] d2* = 170 mm
        d3=0.170,  # [paper] d3 = 170 mm
        a2s=0.243,  # [paper] a2* = 243 mm
        a3=0.046,  # [paper] a3 = 46 mm
        a4=0.046,  # [paper] a4 = 46 mm
        d5=0.040,  # [paper] d5 = 40 mm
        a6=0.300,  # [paper] a6 = 300 mm
    )
    joints = Joints(
        # [paper Table 2 + fw] Y = d1 spans 0.293 m, X = d2 spans 0.350 m (the text's
        # d1/d2 ranges are swapped, see firmware-gen1.md); theta +-80 deg,
        # phi [-25, 45] deg, psi +-45 deg [paper].
        lower=(-0.1465, -0.175, _deg(-80.0), _deg(-25.0), _deg(-45.0)),
        upper=(0.1465, 0.175, _deg(80.0), _deg(45.0), _deg(45.0)),
        actuated=(True, True, True, False, False),  # [paper] roll/yaw passive on the prototype
        passive_friction=(2.0, 2.0, 0.02, 0.05, 0.05),  # [est] rollers / belt drag, pot joints
        velocity_limit=(0.3, 0.3, _deg(90.0), _deg(90.0), _deg(90.0)),  # [est] comfortable for a foot
        acceleration_limit=(1.0, 1.0, _deg(360.0), _deg(360.0), _deg(360.0)),  # [est]
        jerk_limit=(10.0, 10.0, _deg(3600.0), _deg(3600.0), _deg(3600.0)),  # [est]
    )
    drive = Drive(
        pulley_radius=0.00915,  # [paper][fw] 9.15 mm
        pitch_reduction=40.0 / 9.15,  # [fw] 40 mm / 9.15 mm = 4.37 (the paper quotes 4.47)
        torque_constant=0.0302 if right else 0.04243,  # [fw] Maxon RE40 148867 / Faulhaber 3890 024CR
        current_limit=6.0 if right else 5.0,  # [fw] ESCON I_max
        max_motor_speed=(12000.0 if right else 6000.0) * 2 * math.pi / 60.0,  # [fw] rpm -> rad/s
    )
    # [fw] encoder scales per side; the firmware gives pitch in deg/count.
    if right:
        sx = (0.350 / 7360) * 0.93129358228
        sy = (0.293 / 7560) * (0.1465 / 0.147585198283)
        sp = _deg(90.0 / 2128)
        signs = (-1.0, -1.0, 1.0, 1.0, 1.0)  # [fw] X, Y, pitch = -1, -1, +1 (order here: Y, X, pitch)
    else:
        sx = (0.350 / 15735) * (350 / 353.937041)
        sy = (0.293 / 16986) * (293 / 273.32206)
        sp = _deg(90.0 / 4256)
        signs = (1.0, -1.0, -1.0, 1.0, 1.0)  # [fw] X, Y, pitch = -1, +1, -1
    adc_bits = 12  # [fw] 12-bit ADC on the membrane potentiometers
    pot_scale_phi = _deg(70.0) / 4096  # [est] full potentiometer span over the roll range
    pot_scale_psi = _deg(90.0) / 4096  # [est] full span over the yaw range
    sensing = Sensing(scale=(sy, sx, sp, pot_scale_phi, pot_scale_psi), sign=signs, adc_bits=adc_bits)
    ratings = Ratings(
        nominal=(15.1, 15.1, 0.641, 0.0, 0.0),  # [paper Table 2] X/Y 15.1 N, pitch 0.641 Nm
        peak=(45.3, 45.3, 1.923, 0.0, 0.0),  # [paper Table 2] X/Y 45.3 N, pitch 1.923 Nm
        peak_duration=20.0,  # [hw] ESCON 50/5 peak current < 20 s
    )
    force_sensor = ForceSensor(
        present=right,  # [paper] only the right platform had the F/T sensor in the experiment
        full_scale=(80.0, 80.0, 240.0, 4.0, 4.0, 4.0),  # [hw] Mini40 SI-80-4
        resolution=(1 / 50, 1 / 50, 1 / 25, 1 / 2000, 1 / 2000, 1 / 2000),  # [paper][hw] SI-80-4
        offset=(0.0, 0.0, 0.0),  # [est] sensor frame at the pedal tip
    )
    # [est] mass properties: not published.  The d1 carriage carries the whole
    # X axis; the pedal body carries the F/T sensor and the foot plate.
    links = (
        Link(mass=3.0, com=(0.0, 0.0, 0.0), inertia=(0.03, 0.03, 0.03, 0.0, 0.0, 0.0)),  # d1 (Y) carriage + X rail
        Link(mass=1.5, com=(0.0, 0.0, 0.0), inertia=(0.01, 0.01, 0.01, 0.0, 0.0, 0.0)),  # d2 (X) gantry plate
        Link(mass=0.8, com=(0.0, 0.0, 0.0), inertia=(0.004, 0.004, 0.004, 0.0, 0.0, 0.0)),  # pitch cradle
        Link(mass=0.3, com=(0.0, 0.0, 0.0), inertia=(0.001, 0.001, 0.001, 0.0, 0.0, 0.0)),  # roll link
        # yaw link + pedal plate + F/T sensor: a 0.30 m x 0.10 m plate whose COM sits
        # 50 mm toward the tip from the yaw axis (gravity torque on pitch ~0.29 Nm).
        Link(mass=0.6, com=(0.05, 0.0, 0.0), inertia=(0.0005, 0.0045, 0.005, 0.0, 0.0, 0.0)),
    )
    inertia = Inertia(links=links, gravity=(0.0, 0.0, -9.81))  # z of Sigma_0 is up [paper eq. 4]
    # [fw] homing efforts and switch positions; joint units of q.  Right: +6 N on
    # X (d2), +6 N on Y (d1), pitch switch at -77 deg seeking with -0.3 Nm;
    # theta = -pitch on this mounting, so in q the pitch switch is +77 deg.
    # Left: X seeks with -6 N to -0.175 m.
    d2_dir = 1.0 if right else -1.0
    homing = Homing(
        has_switch=(True, True, True, False, False),
        direction=(1.0, d2_dir, 1.0, 0.0, 0.0),
        switch_position=(0.1465, 0.175 * d2_dir, _deg(77.0), 0.0, 0.0),
        pretravel=(0.002, 0.002, _deg(3.0), 0.0, 0.0),  # [est] switch lever travel
        seek_effort=(6.0, 6.0, 0.3, 0.0, 0.0),  # [fw] 6 N linear, 0.3 Nm pitch
        axis_timeout=10.0,  # [est]
        total_timeout=30.0,  # [est]
    )
    firmware = FirmwareMap(
        field=("y", "x", "phi", "theta", "psi"),  # [fw] FootOutputMsg names: phi = PITCH, theta = ROLL
        sign=(1.0, 1.0, -1.0, 1.0, 1.0),  # [fw] theta = -pitch; roll/yaw as measured
        unit=("m", "m", "deg", "deg", "deg"),
        platform_id=1 if right else 2,  # [fw] 1 = right, 2 = left
    )
    return PlatformSpec(
        side=side,
        name=f"paper-{side}",
        geometry=geometry,
        joints=joints,
        drive=drive,
        sensing=sensing,
        ratings=ratings,
        force_sensor=force_sensor,
        inertia=inertia,
        homing=homing,
        firmware=firmware,
    )


# ----------------------------------------------------------------------------
# validation and (de)serialisation
# ----------------------------------------------------------------------------


def _fail(path: str, problem: str) -> "typing.NoReturn":
    raise SpecError(f"{path}: {problem}")


def _check_finite(path: str, value: float) -> None:
    if not math.isfinite(value):
        _fail(path, f"must be finite, got {value!r}")


def _check_all_finite(obj: Any, path: str) -> None:
    """Every float anywhere in the spec must be finite (names the field)."""
    if dataclasses.is_dataclass(obj):
        for f in fields(obj):
            _check_all_finite(getattr(obj, f.name), f"{path}.{f.name}" if path else f.name)
    elif isinstance(obj, tuple):
        for i, v in enumerate(obj):
            _check_all_finite(v, f"{path}[{i}]")
    elif isinstance(obj, float):
        _check_finite(path, obj)


def _validate(spec: PlatformSpec) -> None:
    _check_all_finite(spec, "")
    if spec.side not in ("left", "right"):
        _fail("side", f"expected 'left' or 'right', got {spec.side!r}")
    g = spec.geometry
    for name in Geometry._positive:
        v = getattr(g, name)
        _check_finite(f"geometry.{name}", v)
        if v < 0:
            _fail(f"geometry.{name}", f"a length must not be negative, got {v!r} m")
    j = spec.joints
    for i, (lo, hi) in enumerate(zip(j.lower, j.upper)):
        _check_finite(f"joints.lower[{i}]", lo)
        _check_finite(f"joints.upper[{i}]", hi)
        if not lo < hi:
            _fail(f"joints.lower/upper[{i}] ({JOINT_NAMES[i]})", f"inverted or empty range [{lo}, {hi}]")
    for name in ("passive_friction", "velocity_limit", "acceleration_limit", "jerk_limit"):
        for i, v in enumerate(getattr(j, name)):
            _check_finite(f"joints.{name}[{i}]", v)
            if v < 0 or (name != "passive_friction" and v == 0):
                _fail(f"joints.{name}[{i}] ({JOINT_NAMES[i]})", f"must be positive, got {v!r}")
    d = spec.drive
    for name in ("pulley_radius", "pitch_reduction", "torque_constant", "current_limit", "max_motor_speed"):
        v = getattr(d, name)
        _check_finite(f"drive.{name}", v)
        if v <= 0:
            _fail(f"drive.{name}", f"must be positive, got {v!r}")
    for i, (s, sg) in enumerate(zip(spec.sensing.scale, spec.sensing.sign)):
        _check_finite(f"sensing.scale[{i}]", s)
        if s <= 0:
            _fail(f"sensing.scale[{i}] ({JOINT_NAMES[i]})", f"must be positive, got {s!r}")
        if sg not in (1.0, -1.0):
            _fail(f"sensing.sign[{i}] ({JOINT_NAMES[i]})", f"must be +1 or -1, got {sg!r}")
    if not 1 <= spec.sensing.adc_bits <= 32:
        _fail("sensing.adc_bits", f"must be within 1..32, got {spec.sensing.adc_bits}")
    r = spec.ratings
    for i, (n, p) in enumerate(zip(r.nominal, r.peak)):
        if n < 0 or p < 0 or not (math.isfinite(n) and math.isfinite(p)):
            _fail(f"ratings[{i}] ({JOINT_NAMES[i]})", f"ratings must be finite and >= 0, got {n}, {p}")
        if p < n:
            _fail(f"ratings.peak[{i}] ({JOINT_NAMES[i]})", f"peak {p} is below nominal {n}")
        if j.actuated[i] and n == 0:
            _fail(f"ratings.nominal[{i}] ({JOINT_NAMES[i]})", "an actuated joint needs a positive nominal rating")
    if r.peak_duration <= 0:
        _fail("ratings.peak_duration", f"must be positive, got {r.peak_duration}")
    for i, v in enumerate(spec.force_sensor.full_scale):
        if not v > 0:
            _fail(f"force_sensor.full_scale[{i}]", f"must be positive, got {v!r}")
    for i, v in enumerate(spec.force_sensor.resolution):
        if not v > 0:
            _fail(f"force_sensor.resolution[{i}]", f"must be positive, got {v!r}")
    for i, link in enumerate(spec.inertia.links):
        if not link.mass >= 0:
            _fail(f"inertia.links[{i}].mass", f"must not be negative, got {link.mass!r} kg")
        ixx, iyy, izz = link.inertia[:3]
        if min(ixx, iyy, izz) < 0:
            _fail(f"inertia.links[{i}].inertia", "principal moments must not be negative")
    h = spec.homing
    for i in range(N_JOINTS):
        if h.has_switch[i]:
            if h.direction[i] not in (1.0, -1.0):
                _fail(f"homing.direction[{i}] ({JOINT_NAMES[i]})", f"must be +1 or -1 for a joint with a switch, got {h.direction[i]}")
            if not j.lower[i] <= h.switch_position[i] <= j.upper[i]:
                _fail(f"homing.switch_position[{i}] ({JOINT_NAMES[i]})",
                      f"{h.switch_position[i]} lies outside the joint range [{j.lower[i]}, {j.upper[i]}]")
            if h.pretravel[i] < 0:
                _fail(f"homing.pretravel[{i}] ({JOINT_NAMES[i]})", f"must not be negative, got {h.pretravel[i]}")
            if not h.seek_effort[i] > 0:
                _fail(f"homing.seek_effort[{i}] ({JOINT_NAMES[i]})", "must be positive for a joint with a switch")
            if not j.actuated[i]:
                _fail(f"homing.has_switch[{i}] ({JOINT_NAMES[i]})", "a passive joint cannot be homed on a switch")
    if h.axis_timeout <= 0 or h.total_timeout <= 0:
        _fail("homing.axis_timeout/total_timeout", "timeouts must be positive")
    for name in ("joint_torque_constant", "joint_current_limit", "joint_transmission", "effort_saturation"):
        vals = getattr(d, name)
        if vals and len(vals) != N_JOINTS:
            _fail(f"drive.{name}", f"expected no values or {N_JOINTS} (one per joint), got {len(vals)}")
        for i, v in enumerate(vals):
            _check_finite(f"drive.{name}[{i}]", v)
            if v <= 0:
                _fail(f"drive.{name}[{i}] ({JOINT_NAMES[i]})", f"must be positive, got {v!r}")
    fw = spec.firmware
    if fw.generation not in (1, 2):
        _fail("firmware.generation", f"expected 1 or 2, got {fw.generation!r}")
    for i, (lo, hi) in enumerate(zip(fw.wall_lower, fw.wall_upper)):
        if (lo, hi) != (0.0, 0.0) and not lo < hi:
            _fail(f"firmware.wall_lower/upper[{i}] ({JOINT_NAMES[i]})", f"inverted wall [{lo}, {hi}]")
    for i, u in enumerate(fw.unit):
        if u not in ("m", "deg", "rad"):
            _fail(f"firmware.unit[{i}]", f"expected 'm', 'deg' or 'rad', got {u!r}")
        if fw.sign[i] not in (1.0, -1.0):
            _fail(f"firmware.sign[{i}]", f"must be +1 or -1, got {fw.sign[i]!r}")


def _to_plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return [_to_plain(x) for x in obj]
    return obj


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(tp: Any, value: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            _fail(path, f"expected a table, got {type(value).__name__}")
        return _build(tp, value, path)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        if not isinstance(value, (list, tuple)):
            _fail(path, f"expected an array, got {type(value).__name__}")
        return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            _fail(path, f"expected an array of {len(args)} values, got {type(value).__name__}")
        if len(value) != len(args):
            _fail(path, f"expected {len(args)} values, got {len(value)}")
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is Literal:
        if value not in args:
            _fail(path, f"expected one of {', '.join(repr(a) for a in args)}, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, f"expected a number, got {type(value).__name__} {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(path, f"expected an integer, got {type(value).__name__} {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            _fail(path, f"expected true or false, got {type(value).__name__} {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            _fail(path, f"expected a string, got {type(value).__name__} {value!r}")
        return value
    raise TypeError(f"unsupported spec field type {tp!r} at {path}")  # pragma: no cover


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """The resolved field annotations of a spec dataclass (fixed by its class
    definition; resolving them is most of a spec load's time)."""
    return typing.get_type_hints(cls)


def _build(cls: Any, data: dict[str, Any], prefix: str) -> Any:
    hints = _type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            where = f"{prefix}.{key}" if prefix else key
            _fail(where, f"unknown key; accepted keys here: {', '.join(known)}")
    kwargs = {}
    for name, f in known.items():
        path = f"{prefix}.{name}" if prefix else name
        if name not in data:
            if f.default is not dataclasses.MISSING:
                continue
            _fail(path, "missing field")
        kwargs[name] = _convert(hints[name], data[name], path)
    try:
        return cls(**kwargs)
    except SpecError:
        raise
    except (TypeError, ValueError) as exc:  # pragma: no cover - defensive
        raise SpecError(f"{prefix or 'spec'}: {exc}") from exc
