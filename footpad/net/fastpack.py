"""Precompiled XCDR1 packers for the state messages the network process sends every cycle.

``IdlStruct.serialize`` costs 50-90 us per message in pure Python; the
network process publishes ``joint_states``, ``wrench`` and ``tip_pose`` for
every device cycle (1 kHz), and that time is GIL time which delays the
listener that hands ``force_cmd`` to the device loop.  These packers build
the constant part of each message once (encapsulation header, frame id,
joint names, sequence lengths, padding) and fill in only the stamp and the
doubles with one ``struct.pack_into`` each: a few microseconds, the same
bytes (``tests/test_net_msgs.py`` compares them with ``IdlStruct`` and with
rosbags' serializer).

Also :class:`TipOrientation`: the pedal-tip orientation (Sigma_7 in
Sigma_0) as a quaternion in plain floats, for ``tip_pose`` (the position
is the device loop's own ``tip``).
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

from footpad.net import msgs
from footpad.net.cdr import XCDR1_LE

_TIME = struct.Struct("<iI")


class _Writer:
    """Appends XCDR1 primitives with alignment relative to the end of the 4-byte header."""

    def __init__(self) -> None:
        self.buf = bytearray(XCDR1_LE)

    @property
    def pos(self) -> int:
        return len(self.buf) - 4

    def align(self, n: int) -> None:
        self.buf += b"\0" * ((-self.pos) % n)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def string(self, s: str) -> None:
        data = s.encode() + b"\0"
        self.u32(len(data))
        self.buf += data

    def hole(self, align: int, size: int) -> int:
        """Reserve ``size`` zero bytes at alignment ``align``; their offset in the buffer."""
        self.align(align)
        at = len(self.buf)
        self.buf += b"\0" * size
        return at


class _Packer:
    """A template plus the offsets of its stamp and its block of doubles."""

    def __init__(self, w: _Writer, stamp_at: int, blocks: Sequence[tuple[int, int]]) -> None:
        self.template = bytes(w.buf.ljust((len(w.buf) + 3) & ~3, b"\0"))  # padded as cyclonedds pads
        self.stamp_at = stamp_at
        self.blocks = [(at, struct.Struct(f"<{n}d")) for at, n in blocks]

    def _fill(self, t: float, values: Sequence[Sequence[float]]) -> bytes:
        buf = bytearray(self.template)
        sec = math.floor(t)
        ns = int(round((t - sec) * 1e9))
        if ns >= 1_000_000_000:
            sec, ns = sec + 1, ns - 1_000_000_000
        _TIME.pack_into(buf, self.stamp_at, int(sec), ns)
        for (at, st), v in zip(self.blocks, values):
            st.pack_into(buf, at, *v)
        return bytes(buf)


def _header(w: _Writer, frame: str) -> int:
    at = w.hole(4, 8)  # builtin_interfaces/Time: int32 sec, uint32 nanosec
    w.string(frame)
    return at


class _Template:
    """Decoding by template: a sample whose bytes equal a packer's template everywhere but in the
    stamp and the doubles *is* that message with those values (every bit pattern of a double or
    of the stamp's integers is valid), so it is read with two ``unpack_from`` s; anything else
    goes to the strict decoder :func:`footpad.net.cdr.decode`."""

    def __init__(self, packer: _Packer) -> None:
        t = packer.template
        self.size = len(t)
        self.stamp_at = packer.stamp_at
        holes = [(packer.stamp_at, _TIME.size)] + [(at, st.size) for at, st in packer.blocks]
        self.fixed: list[tuple[int, int, bytes]] = []
        pos = 0
        for at, size in sorted(holes):
            if at > pos:
                self.fixed.append((pos, at, t[pos:at]))
            pos = at + size
        if pos < len(t):
            self.fixed.append((pos, len(t), t[pos:]))
        self.blocks = packer.blocks

    def values(self, data: bytes) -> tuple[float, list[tuple[float, ...]]] | None:
        """``(stamp [s], [doubles per block])`` if ``data`` matches the template, else None."""
        if len(data) != self.size:
            return None
        for a, b, want in self.fixed:
            if data[a:b] != want:
                return None
        sec, ns = _TIME.unpack_from(data, self.stamp_at)
        return sec + ns * 1e-9, [st.unpack_from(data, at) for at, st in self.blocks]


class StateDecoder:
    """Fast decoding of the ``joint_states`` and ``wrench`` samples of one server.

    The first sample of each type is decoded strictly; its frame and joint names make a
    template (:class:`JointStatePacker`, :class:`WrenchStampedPacker`), and later samples equal
    to the template outside the stamp and the doubles are read straight from their bytes.  Any
    other sample (another frame, other names, another padding) is decoded strictly again.
    :meth:`joint_state` and :meth:`wrench` give what :func:`footpad.net.cdr.decode` gives (or
    raise its :class:`~footpad.net.cdr.MalformedSample`)."""

    def __init__(self) -> None:
        self._js: tuple[_Template, str, list[str]] | None = None
        self._w: tuple[_Template, str] | None = None

    def joint_state(self, data: bytes) -> msgs.JointState:
        from footpad.net import cdr

        if self._js is not None:
            tpl, frame, names = self._js
            got = tpl.values(data)
            if got is not None:
                t, (p, v, e) = got
                sec, ns = _TIME.unpack_from(data, tpl.stamp_at)
                return msgs.JointState(msgs.Header(msgs.Time(sec, ns), frame), list(names), list(p),  # type: ignore[arg-type]
                                       list(v), list(e))
        m = cdr.decode(msgs.JointState, data)
        n = len(m.name)
        if self._js is None and n and len(m.position) == len(m.velocity) == len(m.effort) == n:
            self._js = (_Template(JointStatePacker(m.header.frame_id, list(m.name))), m.header.frame_id, list(m.name))
        return m

    def wrench(self, data: bytes) -> msgs.WrenchStamped:
        from footpad.net import cdr

        if self._w is not None:
            tpl, frame = self._w
            got = tpl.values(data)
            if got is not None:
                (w,) = got[1]
                sec, ns = _TIME.unpack_from(data, tpl.stamp_at)
                return msgs.WrenchStamped(msgs.Header(msgs.Time(sec, ns), frame),
                                          msgs.Wrench(msgs.Vector3(w[0], w[1], w[2]), msgs.Vector3(w[3], w[4], w[5])))
        m = cdr.decode(msgs.WrenchStamped, data)
        if self._w is None:
            self._w = (_Template(WrenchStampedPacker(m.header.frame_id)), m.header.frame_id)
        return m


class JointStatePacker(_Packer):
    """sensor_msgs/JointState with fixed ``frame`` and joint ``names``; :meth:`pack` fills
    the stamp [s, ROS time] and position, velocity, effort (``len(names)`` each)."""

    def __init__(self, frame: str, names: Sequence[str]) -> None:
        n = len(names)
        w = _Writer()
        stamp_at = _header(w, frame)
        w.u32(n)
        for name in names:
            w.string(name)
        blocks = []
        for _ in range(3):
            w.u32(n)
            blocks.append((w.hole(8, 8 * n) if n else w.hole(1, 0), n))
        super().__init__(w, stamp_at, blocks)

    def pack(self, t: float, position: Sequence[float], velocity: Sequence[float],
             effort: Sequence[float]) -> bytes:
        return self._fill(t, (position, velocity, effort))


class WrenchStampedPacker(_Packer):
    """geometry_msgs/WrenchStamped in ``frame``: force [N], torque [Nm]."""

    def __init__(self, frame: str) -> None:
        w = _Writer()
        stamp_at = _header(w, frame)
        super().__init__(w, stamp_at, [(w.hole(8, 48), 6)])

    def pack(self, t: float, wrench: Sequence[float]) -> bytes:
        return self._fill(t, (wrench,))


class PoseStampedPacker(_Packer):
    """geometry_msgs/PoseStamped in ``frame``: position [m], quaternion (x, y, z, w)."""

    def __init__(self, frame: str) -> None:
        w = _Writer()
        stamp_at = _header(w, frame)
        super().__init__(w, stamp_at, [(w.hole(8, 56), 7)])

    def pack(self, t: float, pose: Sequence[float]) -> bytes:
        return self._fill(t, (pose,))


def pack_diagnostics(t: float, statuses: Sequence[tuple[int, str, str, str, Sequence[tuple[str, str]]]]) -> bytes:
    """diagnostic_msgs/DiagnosticArray stamped ``t`` [s, ROS time] (empty frame) of ``statuses``
    ``(level, name, message, hardware_id, [(key, value)])``: the bytes of ``IdlStruct.serialize``
    (padded to 4), written field by field without building the message objects."""
    w = _Writer()
    sec = math.floor(t)
    ns = int(round((t - sec) * 1e9))
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    w.buf += _TIME.pack(int(sec), ns)
    w.string("")
    w.u32(len(statuses))
    string = w.string
    for level, name, message, hardware_id, values in statuses:
        w.buf.append(level)  # uint8: alignment 1
        string(name)
        string(message)
        string(hardware_id)
        w.u32(len(values))
        for key, value in values:
            string(key)
            string(value)
    return bytes(w.buf.ljust((len(w.buf) + 3) & ~3, b"\0"))


class Float64ArrayPacker:
    """std_msgs/Float64MultiArray with an empty layout and ``n`` doubles (effort_cmd, lockstep_cmd)."""

    def __init__(self, n: int) -> None:
        w = _Writer()
        w.u32(0)  # layout.dim: empty sequence
        w.u32(0)  # layout.data_offset
        w.u32(n)
        self._at = w.hole(8, 8 * n) if n else w.hole(1, 0)
        self.template = bytes(w.buf.ljust((len(w.buf) + 3) & ~3, b"\0"))
        self._st = struct.Struct(f"<{n}d")

    def pack(self, values: Sequence[float]) -> bytes:
        buf = bytearray(self.template)
        self._st.pack_into(buf, self._at, *values)
        return bytes(buf)


def _mul(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3))
                 for i in range(3))


def _rz(b: float) -> tuple[tuple[float, ...], ...]:
    c, s = math.cos(b), math.sin(b)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def _rx(a: float) -> tuple[tuple[float, ...], ...]:
    c, s = math.cos(a), math.sin(a)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


class TipOrientation:
    """The pedal-tip orientation (Sigma_7 in Sigma_0) as a quaternion, in plain floats.

    The rotation of the DH product ``Rz(beta) Tz(d) Rx(alpha) Tx(a)`` per row does not
    depend on the translations: it is ``C0 Rz(q_theta + b) M1 Rz(q_phi + b) M2 ...`` with the
    constant factors folded once here, so a call costs three planar rotations."""

    def __init__(self, spec: object) -> None:
        from footpad.model.kinematics import dh_table

        lead: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        self._joints: list[tuple[int, float, tuple[tuple[float, ...], ...]]] = []
        for row in dh_table(spec):  # type: ignore[arg-type]
            if row.kind == "revolute":
                self._joints.append((row.joint, row.beta, _rx(row.alpha)))
            else:
                m = _mul(_rz(row.beta), _rx(row.alpha))
                if self._joints:
                    j, b, after = self._joints[-1]
                    self._joints[-1] = (j, b, _mul(after, m))
                else:
                    lead = _mul(lead, m)
        self._lead = lead

    def matrix(self, q: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """The rotation (3x3, rows) at ``q`` (five joint values, order d1 d2 theta phi psi)."""
        r: tuple[tuple[float, ...], ...] = self._lead
        for joint, beta, after in self._joints:
            c, s = math.cos(beta + q[joint]), math.sin(beta + q[joint])
            (a0, a1, a2), (b0, b1, b2), row2 = r
            # r @ Rz: columns 0 and 1 rotate
            r = ((a0 * c + a1 * s, a1 * c - a0 * s, a2), (b0 * c + b1 * s, b1 * c - b0 * s, b2),
                 (row2[0] * c + row2[1] * s, row2[1] * c - row2[0] * s, row2[2]))
            r = _mul(r, after)
        return r

    def __call__(self, q: Sequence[float]) -> tuple[float, float, float, float]:
        """Unit quaternion ``(x, y, z, w)``, ``w >= 0`` (as :func:`footpad.net.convert.rotation_to_quaternion`)."""
        return quaternion(self.matrix(q))


def quaternion(m: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """Rotation matrix (rows) -> unit quaternion ``(x, y, z, w)`` with ``w >= 0``; the algorithm of
    :func:`footpad.net.convert.rotation_to_quaternion` on plain floats."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
    else:
        d = (m[0][0], m[1][1], m[2][2])
        i = d.index(max(d))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(1e-300, 1.0 + m[i][i] - m[j][j] - m[k][k])) * 2.0
        q = [0.0, 0.0, 0.0, (m[k][j] - m[j][k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j][i] + m[i][j]) / s
        q[k] = (m[k][i] + m[i][k]) / s
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    x, y, z, w = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    if w < 0:
        return -x, -y, -z, -w
    return x, y, z, w


__all__ = ["Float64ArrayPacker", "JointStatePacker", "PoseStampedPacker", "StateDecoder", "TipOrientation",
           "WrenchStampedPacker", "pack_diagnostics", "quaternion"]
