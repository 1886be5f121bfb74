"""URDF of a foot platform, generated from its :class:`~footpad.spec.PlatformSpec`.

One generator serves both the dynamics model (Pinocchio) and the simulated
twin (pybullet), so the two can never disagree about the geometry.

Structure: every DH row ``Rz(beta) Tz(d) Rx(alpha) Tx(a)`` of
:func:`footpad.kinematics.dh_table` becomes

* a fixed joint for a constant row, or
* a movable joint named after the joint (``d1``, ``d2``, ``theta``, ``phi``,
  ``psi``; axis z, origin ``Rz(beta0) Tz(d0)``) whose child link
  ``body_<joint>`` carries that joint's mass properties, followed by a fixed
  joint ``Rx(alpha) Tx(a)`` to the next DH frame.

Links named ``sigma_<frame>`` are the DH frames (``sigma_2s`` is Sigma_2*,
``sigma_7`` the pedal tip).  Units SI.
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .kinematics import dh_table, dh_transform
from .spec import JOINT_NAMES, PlatformSpec

TIP_LINK = "sigma_7"
"""Name of the pedal-tip link (frame Sigma_7)."""
BASE_LINK = "sigma_0"


def frame_link(frame: str) -> str:
    """URDF link name of DH frame ``frame`` (``"2*"`` -> ``"sigma_2s"``)."""
    return "sigma_" + frame.replace("*", "s")


def body_link(joint: int) -> str:
    """URDF link carrying the mass of joint ``joint`` (index in q)."""
    return "body_" + JOINT_NAMES[joint]


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    sy = -R[2, 0]
    if abs(sy) < 1.0 - 1e-12:
        pitch = math.asin(sy)
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything on yaw
        pitch = math.copysign(math.pi / 2, sy)
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def _fmt(v: float) -> str:
    return repr(float(0.0 if abs(v) < 1e-15 else v))


def _origin(T: np.ndarray) -> str:
    r, p, y = _rpy(T[:3, :3])
    xyz = " ".join(_fmt(v) for v in T[:3, 3])
    return f'<origin xyz="{xyz}" rpy="{_fmt(r)} {_fmt(p)} {_fmt(y)}"/>'


def _link(name: str, inertial: str = "", visual: str = "") -> str:
    return f"  <link name={quoteattr(name)}>{inertial}{visual}</link>\n"


def _inertial(spec: PlatformSpec, joint: int) -> str:
    link = spec.inertia.links[joint]
    if link.mass <= 0.0:
        return ""
    ixx, iyy, izz, ixy, ixz, iyz = (_fmt(v) for v in link.inertia)
    com = " ".join(_fmt(v) for v in link.com)
    return (
        f'<inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{_fmt(link.mass)}"/>'
        f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" iyz="{iyz}"/></inertial>'
    )


def _visual(joint: int) -> str:
    size = {0: "0.35 0.05 0.02", 1: "0.05 0.30 0.02", 2: "0.04 0.04 0.10", 3: "0.03 0.03 0.05", 4: "0.30 0.10 0.01"}[joint]
    return f'<visual><geometry><box size="{size}"/></geometry></visual>'


def _fixed(name: str, parent: str, child: str, T: np.ndarray) -> str:
    return (
        f"  <joint name={quoteattr(name)} type=\"fixed\"><parent link={quoteattr(parent)}/>"
        f"<child link={quoteattr(child)}/>{_origin(T)}</joint>\n"
    )


def urdf_string(spec: PlatformSpec | None = None) -> str:
    """The URDF text of the platform described by ``spec`` (default: right, paper)."""
    spec = spec if spec is not None else PlatformSpec.paper("right")
    j = spec.joints
    effort = spec.max_effort()
    parts = [f'<?xml version="1.0"?>\n<robot name="footpad_{spec.side}">\n', _link(BASE_LINK)]
    for row in dh_table(spec):
        parent, child = frame_link(row.parent), frame_link(row.child)
        if row.kind == "fixed":
            parts.append(_link(child))
            parts.append(_fixed(f"fix_{parent}_{child}", parent, child, dh_transform(row.beta, row.d, row.alpha, row.a)))
            continue
        i = row.joint
        body = body_link(i)
        parts.append(_link(body, _inertial(spec, i), _visual(i)))
        kind = "prismatic" if row.kind == "prismatic" else "revolute"
        lim_effort = max(effort[i], 1e-6) if j.actuated[i] else 0.0
        parts.append(
            f"  <joint name={quoteattr(JOINT_NAMES[i])} type=\"{kind}\"><parent link={quoteattr(parent)}/>"
            f"<child link={quoteattr(body)}/>{_origin(dh_transform(row.beta, row.d, 0.0, 0.0))}"
            f'<axis xyz="0 0 1"/><limit lower="{_fmt(j.lower[i])}" upper="{_fmt(j.upper[i])}" '
            f'effort="{_fmt(lim_effort)}" velocity="{_fmt(j.velocity_limit[i] * 10)}"/>'
            f'<dynamics damping="{_fmt(j.passive_friction[i])}" friction="0"/></joint>\n'
        )
        parts.append(_link(child))
        parts.append(_fixed(f"fix_{body}_{child}", body, child, dh_transform(0.0, 0.0, row.alpha, row.a)))
    parts.append("</robot>\n")
    return "".join(parts)


def write_urdf(path: str | Path, spec: PlatformSpec | None = None) -> Path:
    """Write the URDF of ``spec`` to ``path`` and return the path."""
    out = Path(path)
    out.write_text(urdf_string(spec), encoding="utf-8")
    return out
