"""What the two STM32 firmware backends share: a rosserial link under a Platform.

:class:`RosserialLinkPlatform` is the base of
:class:`~footpad.backends.stm32.Stm32Platform` (first generation) and
:class:`~footpad.backends.stm32_gen2.Stm32Gen2Platform` (second
generation): the session's reader thread calls back into the platform
(``weak_callback``: the thread never keeps a platform alive), takes the
platform's lock without ever blocking a closing platform
(:meth:`RosserialLinkPlatform._try_lock`), refuses commands while the link is
down, and on SIGTERM runs an exit action that holds the link but not the
platform (the firmware has no command watchdog).

A subclass sets ``self.session`` (a started
:class:`~footpad.drivers.rosserial.session.RosserialSession`),
``self._closing`` and ``self._sample`` (the newest decoded telemetry, with
``.stamp`` and ``.t``, its host arrival time) before it uses these helpers.

**Nothing stale reaches a firmware that resumes.**  Bytes written into a
serial link cannot be recalled once the device side holds them (its UART
receive buffer, a pty, a TCP peer), and neither firmware generation has a
command watchdog: a firmware whose main loop blocked reads, when it resumes,
everything the host wrote meanwhile.  So the effort is *paced by the
telemetry* (:meth:`RosserialLinkPlatform._effort_gate`, called by the
backends' ``_write_effort``): at most one non-zero effort frame per
telemetry frame received, and none while the newest telemetry frame is
older than :attr:`RosserialLinkPlatform.write_gate` (``timeout / 2``); a
command withheld meanwhile is not lost -- the next telemetry frame's
decision writes it (:meth:`RosserialLinkPlatform._after_cycle`).  A zero
after a non-zero effort is written at once, repeated zeros at most once per
telemetry frame; the exit and fault zeros always.  On the stale-telemetry fault the session's
output buffer is discarded (:meth:`RosserialSession.drop_output`, pyserial's
``reset_output_buffer()``: what a USB CDC device that stopped reading has
not taken yet) before the fault's zero is written; on a link loss the port
is reset and closed.  At most one non-zero frame -- written in reply to the
firmware's last telemetry frame, before anything could tell that it
stalled -- can precede the zero; none does when the firmware had read its
input before it blocked (docs/reliability.md).  Pacing also keeps the host
-> device direction within the line rate (a 1 kHz loop of 30-byte gen1
frames alone would need 300 kbaud on the 230400 baud UART).
"""

from __future__ import annotations

import math
import signal
import threading
import time
import weakref
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from footpad.drivers.rosserial.session import RosserialSession
from footpad.errors import LinkError
from footpad.platform import Platform
from footpad.state import FaultCode


class RosserialLinkPlatform(Platform):
    """A platform behind a rosserial session (see the module docstring)."""

    session: RosserialSession
    _closing: bool = False
    _sample: Any = None
    _sig: tuple[Any, Any] | None = None
    #: [s] no non-zero effort is written while the newest telemetry frame is
    #: older than this (the backends set ``timeout / 2``: well under the
    #: stale-telemetry fault)
    write_gate: float = 0.05
    _credit: bool = False  # a telemetry frame arrived since the last non-zero effort frame
    _withheld: bool = False  # the newest decision's non-zero effort was not written yet
    _sent_zero: bool = False  # the last effort frame written was zero
    _zero_credit: bool = False  # a telemetry frame arrived since the last zero frame
    #: non-zero effort frames the pacing held back (a later frame carried the newest effort)
    withheld_efforts: int = 0
    _foreign_reported: bool = False

    # ------------------------------------------------------------ pacing

    def _effort_gate(self, tau: NDArray[np.float64]) -> bool:
        """May the effort frame for ``tau`` be written now?  Zero: at once
        after a non-zero frame; a repeated zero at most once per telemetry
        frame (the device holds it already; a 1 kHz loop of zeros, e.g. a
        homing procedure's, would overrun the line).  Non-zero: once per
        telemetry frame received, and only while the newest one is younger
        than :attr:`write_gate`; otherwise it is held back (False) and the
        next telemetry frame's cycle writes the newest decision.  The exit and
        fault zeros (``_write_zero``) bypass the gate.  Called by the
        backends' ``_write_effort`` (the single write path)."""
        if not np.any(tau):
            self._withheld = False
            if self._sent_zero and not self._zero_credit:
                return False  # the device holds this zero already: repeat it at most once per telemetry frame
            self._sent_zero, self._zero_credit = True, False
            return True
        s = self._sample
        if s is None or not self._credit or time.monotonic() - s.t > self.write_gate:
            self._withheld = True
            self.withheld_efforts += 1
            return False
        self._credit = False
        self._withheld = False
        self._sent_zero = False
        return True

    def _telemetry_arrived(self) -> None:
        """A telemetry frame arrived (reader thread, before its cycle): one
        non-zero effort frame (or one repeated zero) may be written again."""
        self._credit = True
        self._zero_credit = True
        self._foreign_reported = False

    def _after_cycle(self) -> None:
        """After a telemetry frame's cycle (platform lock held): write the
        newest decision if the pacing held it back and nothing was written
        on this frame (through the supervisor: ``_decide``)."""
        if self._withheld and self._credit and not self.closed:
            try:
                self._decide(None, force_write=True)
            except LinkError:
                pass  # the write failed: the session dropped the port and LINK_LOSS is latched

    def _drop_queued_output(self) -> None:
        """Stale telemetry: discard what is still queued for the device
        before the fault's zero is written (see the module docstring)."""
        self._credit = False
        self.session.drop_output()

    def _check_foreign(self, expected: str, message_type: str) -> None:
        """Reader thread: a device that announced (since our last request,
        newest per message type) a publisher of our telemetry type under
        another name -- the other side's build -- latches a ``device`` fault
        naming both, once per telemetry gap."""
        if self._foreign_reported or not self.session.link_up:
            return
        for (kind, name), info in self.session.foreign_announcements().items():
            if kind == 0 and info.message_type == message_type:
                self._foreign_reported = True
                self._fault_from_reader(FaultCode.DEVICE, f"the firmware announces {name} ({message_type}), this "
                                        f"platform expects {expected}: wrong-side firmware (or a spec of the "
                                        "wrong side)?")
                return

    # ------------------------------------------------------- reader thread

    def _try_lock(self) -> bool:
        """Take the platform's lock from the reader thread; give up (False)
        once the platform is closing, so close() never waits on the reader."""
        while not self._closing:
            if self._lock.acquire(timeout=0.05):
                return True
        return False

    def _fault_from_reader(self, code: FaultCode, cause: str) -> None:
        """Latch ``code`` from a reader-thread callback (never while closing)."""
        if not self._closing and self._try_lock():
            try:
                self.raise_fault(code, cause)
            finally:
                self._lock.release()

    # ------------------------------------------------------------- link

    @property
    def link_up(self) -> bool:
        """The port is open and the topics are negotiated."""
        return self.session.configured

    @property
    def last_stamp(self) -> float:
        """Device time stamp [s] of the newest telemetry frame (the firmware's
        host-synced clock); pairs with ``last_arrival`` (host monotonic)."""
        s = self._sample
        return s.stamp if s is not None else math.nan

    def _check_link(self) -> None:
        if not self.session.link_up:
            raise LinkError(f"{self.url}: link lost ({self.session.link_reason}); footpad reconnects by itself "
                            "when the device is back, then call clear_faults()")
        if not self.session.configured:
            foreign = ", ".join(f"{n} ({i.message_type})" for (_, n), i in
                                self.session.foreign_announcements().items())
            raise LinkError(f"{self.url}: the firmware is (re-)negotiating topics; retry in a moment"
                            + (f" (it announces {foreign}, which this platform does not use)" if foreign else ""))

    def command_effort(self, tau: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Platform.command_effort`; :class:`~footpad.errors.LinkError`
        while the link is down."""
        if not self.closed:
            self._check_link()
        return super().command_effort(tau)

    # ------------------------------------------------------------ signals

    def _install_sigterm(self, exit_action: Callable[[], None]) -> None:
        """On SIGTERM run ``exit_action`` (it must hold the link, not the
        platform), then the previous handler (or exit 128 + 15).  Main thread only."""
        if threading.current_thread() is not threading.main_thread():
            return
        prev = signal.getsignal(signal.SIGTERM)

        def handler(signum: int, frame: Any) -> None:
            try:
                exit_action()
            except Exception:
                pass
            if callable(prev):
                prev(signum, frame)
            elif prev == signal.SIG_IGN:
                return
            else:
                raise SystemExit(128 + signum)

        try:
            signal.signal(signal.SIGTERM, handler)
        except (ValueError, OSError):  # pragma: no cover - not allowed here
            return
        self._sig = (handler, prev)

    def _restore_sigterm(self) -> None:
        """Put the previous SIGTERM handler back (if ours is still installed)."""
        sig, self._sig = self._sig, None
        if sig is None or threading.current_thread() is not threading.main_thread():
            return
        handler, prev = sig
        try:
            if signal.getsignal(signal.SIGTERM) is handler:
                signal.signal(signal.SIGTERM, prev if prev is not None else signal.SIG_DFL)
        except (ValueError, OSError):  # pragma: no cover
            pass


def weak_callback(ref: "weakref.ref[Any]", name: str) -> Callable[..., None]:
    """A callback calling ``ref().name(...)`` while the platform lives."""

    def call(*args: Any) -> None:
        obj = ref()
        if obj is not None:
            getattr(obj, name)(*args)

    return call


__all__ = ["RosserialLinkPlatform", "weak_callback"]
