"""Checking what arrives from the network, before anything reaches the device loop (pure).

Every sample on a command topic is decoded strictly (:mod:`footpad.net.cdr`)
and checked here; a sample that fails is *counted and refused* with a
reason (:class:`InboxStats`), never applied and never a crash.  What passes
is only well-formed: the platform's supervisor still decides what reaches
the plant (peak ratings, walls, thermal budget, mode), exactly as for a
local ``command_force`` / ``command_effort``.

Range checks here are sanity bounds against garbage (``max_force`` [N],
``max_effort`` [N, Nm], far above any rating), not safety limits.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

from footpad.net import cdr, msgs

MAX_FORCE = 1.0e4  #: |force component| above this [N] is garbage, refused
MAX_EFFORT = 1.0e4  #: |effort entry| above this [N, Nm] is garbage, refused
MAX_STEPS = 1000  #: most periods one lockstep command may advance
COMMAND_SIZE = 4096  #: largest command sample accepted [bytes]


class Refused(ValueError):
    """A well-decoded command with values footpad will not pass on (NaN, out of range, wrong length or frame)."""


@dataclass
class TopicStats:
    """Counters of one inbound topic."""

    received: int = 0
    accepted: int = 0
    malformed: int = 0  #: did not decode (short, oversized, wrong type, bad header)
    refused: int = 0  #: decoded, but values refused (NaN, range, length, frame)
    dropped: int = 0  #: lost before delivery (DDS could not deserialize it, or lost it): SAMPLE_LOST
    rejected: int = 0  #: refused by DDS resource limits: SAMPLE_REJECTED
    last_error: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"received": self.received, "accepted": self.accepted, "malformed": self.malformed,
                "refused": self.refused, "dropped": self.dropped, "rejected": self.rejected,
                "last_error": self.last_error}


@dataclass
class InboxStats:
    """Counters per inbound topic (keys: ROS names relative to the namespace)."""

    topics: dict[str, TopicStats] = field(default_factory=dict)

    def topic(self, name: str) -> TopicStats:
        s = self.topics.get(name)
        if s is None:
            s = self.topics[name] = TopicStats()
        return s

    def as_dict(self) -> dict[str, Any]:
        return {k: v.as_dict() for k, v in self.topics.items()}


def _finite(values: list[float], what: str, limit: float) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise Refused(f"{what}[{i}] is {v}: NaN and inf are refused")
        if abs(v) > limit:
            raise Refused(f"{what}[{i}] = {v:g} is out of range (|value| <= {limit:g})")


def parse_force(data: bytes, frame: str, *, max_force: float = MAX_FORCE) -> tuple[list[float], float]:
    """A ``force_cmd`` sample (geometry_msgs/WrenchStamped) -> ``(force [N] (3,), stamp [s])``.

    The force is at the pedal tip in the base frame; ``header.frame_id``
    must be empty or ``frame``.  The torque is not a command of this
    platform (its rotations are passive; pitch torque follows from the
    force through J^T): it must be finite and is otherwise ignored.
    Raises :class:`footpad.net.cdr.MalformedSample` or :class:`Refused`."""
    m = cdr.decode(msgs.WrenchStamped, data, max_size=COMMAND_SIZE)
    if m.header.frame_id not in ("", frame):
        raise Refused(f"frame_id {m.header.frame_id!r}: force_cmd is taken in {frame!r} (or an empty frame_id)")
    f = m.wrench.force
    force = [f.x, f.y, f.z]
    _finite(force, "force", max_force)
    t = m.wrench.torque
    _finite([t.x, t.y, t.z], "torque", max_force)
    return force, msgs.seconds(m.header.stamp)


def parse_effort(data: bytes, n: int = 5, *, max_effort: float = MAX_EFFORT) -> list[float]:
    """An ``effort_cmd`` sample (std_msgs/Float64MultiArray) -> ``n`` joint efforts [N, Nm]."""
    m = cdr.decode(msgs.Float64MultiArray, data, max_size=COMMAND_SIZE)
    if len(m.data) != n:
        raise Refused(f"effort_cmd has {len(m.data)} values; it takes exactly {n} (d1 d2 theta phi psi)")
    _finite(m.data, "effort", max_effort)
    return list(m.data)


def parse_lockstep(data: bytes, n: int = 5, *, max_effort: float = MAX_EFFORT) -> tuple[int, list[float]]:
    """A ``lockstep_cmd`` sample (Float64MultiArray ``[steps, effort x n]``) -> ``(steps, effort)``."""
    m = cdr.decode(msgs.Float64MultiArray, data, max_size=COMMAND_SIZE)
    if len(m.data) != n + 1:
        raise Refused(f"lockstep_cmd has {len(m.data)} values; it takes {n + 1}: steps, then {n} efforts")
    steps = m.data[0]
    if not (math.isfinite(steps) and steps == int(steps) and 1 <= steps <= MAX_STEPS):
        raise Refused(f"lockstep_cmd steps = {steps!r}: an integer 1..{MAX_STEPS}")
    _finite(m.data[1:], "effort", max_effort)
    return int(steps), list(m.data[1:])


def parse_trigger(data: bytes) -> tuple[int, int]:
    """A std_srvs/Trigger request (rmw_cyclonedds layout) -> its sample identity ``(guid, seq)``."""
    m = cdr.decode(msgs.TriggerRequest, data, max_size=COMMAND_SIZE)
    return m.guid, m.seq


class CallLedger:
    """The service requests a server has taken, one per ``(service, client guid)``.

    A service's request and reply topics are matched by DDS independently, so
    right after discovery one of the two samples can be lost; a client that
    hears no reply sends the *same* request again (same guid and sequence
    number).  :meth:`take` tells a new request, which runs, from such a
    repeat, which must not run twice (a second home, a second e-stop): its
    stored reply is sent again, or nothing while it still runs.  Thread-safe
    (requests arrive on DDS's listener thread, replies on the network loop)."""

    def __init__(self) -> None:
        self._calls: dict[tuple[str, int], tuple[int, tuple[bool, str] | None]] = {}
        self._lock = threading.Lock()

    def take(self, service: str, guid: int, seq: int) -> tuple[bool, tuple[bool, str] | None]:
        """``(True, None)`` for a new request (run it); ``(False, reply)`` for a repeat:
        ``reply`` the ``(success, message)`` to send again, None while the request runs."""
        with self._lock:
            known = self._calls.get((service, guid))
            if known is not None and known[0] == seq:
                return False, known[1]
            self._calls[(service, guid)] = (seq, None)
            return True, None

    def answered(self, service: str, guid: int, seq: int, ok: bool, message: str) -> None:
        """Keep the reply of a taken request (for a repeat that comes after it)."""
        with self._lock:
            known = self._calls.get((service, guid))
            if known is not None and known[0] == seq:
                self._calls[(service, guid)] = (seq, (bool(ok), message))


__all__ = ["COMMAND_SIZE", "CallLedger", "InboxStats", "MAX_EFFORT", "MAX_FORCE", "MAX_STEPS", "Refused",
           "TopicStats", "parse_effort", "parse_force", "parse_lockstep", "parse_trigger"]
