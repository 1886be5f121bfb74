"""Serve a :class:`~footpad.sim.rosserial.firmware.VirtualFirmware` over a real channel.

* ``port="pty"``: a pseudo-terminal pair (``os.openpty``); the host opens
  the slave path (``/dev/pts/N``) with pyserial, like the Nucleo's
  ``/dev/ttyACM0``.  ``link=PATH`` keeps a symlink to the current slave
  (like a udev rule's ``/dev/footpad-right``), so a host can reconnect after
  :meth:`FirmwareServer.unplug` / :meth:`FirmwareServer.replug`.
* ``port="socket://127.0.0.1:PORT"``: a TCP server for pyserial's
  ``socket://`` URLs (one client at a time; port 0 picks a free one).

Output is paced like a UART at ``baud`` with 10 bits per byte (8N1): a frame
of n bytes occupies ``10 n / baud`` seconds of line time, and the firmware
publishes a new telemetry frame as soon as the line is free (so the link
bounds the rate, ~288 frames/s of 80 bytes at 230400 baud) -- or, for a
firmware with a ``next_due(now)`` method (the gen2 firmware's 250 Hz ticker),
when it is due.  The control loop and the plant advance in simulated time
paced to the wall clock.

On a pty the host's baud rate is visible (the pair shares its termios): when
it differs from ``baud`` (``baud_check``, on by default) the line carries
garbage both ways, as a real UART at the wrong rate would -- no byte the
host receives is a frame start, and the firmware ignores what it receives.

Fault hooks (played by :class:`footpad.sim.faults.FaultPlayer`, kinds
``fw_*``): :meth:`FirmwareServer.stall` (the firmware's main loop blocks: it
neither reads nor writes, the plant keeps the last set values),
:meth:`~FirmwareServer.corrupt` and :meth:`~FirmwareServer.drop` (bytes /
frames on the line, either direction), :meth:`~FirmwareServer.reset_firmware`,
:meth:`~FirmwareServer.unplug` / :meth:`~FirmwareServer.replug`,
:meth:`~FirmwareServer.swap_firmware` (another build flashed: a power cycle).
:attr:`FirmwareServer.fault_log` records when each took effect
(``time.monotonic()``, for detection latencies).
"""

from __future__ import annotations

import errno
import math
import os
import random
import select
import socket
import termios
import threading
import time
import tty
from pathlib import Path
from typing import Any

from footpad.errors import LinkError
from footpad.sim.rosserial.firmware import VirtualFirmware

#: termios speed constant -> baud rate
_SPEEDS = {getattr(termios, n): int(n[1:]) for n in dir(termios) if n.startswith("B") and n[1:].isdigit()}


class FirmwareServer:
    """Run ``firmware`` on a background thread behind a pty or TCP port.

    Use as a context manager (``with FirmwareServer(fw, "pty") as srv:``);
    :attr:`url` is what to open with pyserial and :meth:`platform_url` the
    ``stm32:`` URL for :func:`footpad.open`."""

    def __init__(self, firmware: VirtualFirmware | Any, port: str = "pty", *, baud: int | None = None,
                 link: str | Path | None = None, clock: Any = time.monotonic, baud_check: bool = True) -> None:
        self.firmware = firmware
        self.baud_check = baud_check
        #: the host's baud rate differed from ours at the last transmit (pty only)
        self.baud_mismatch = False
        self._next_due = getattr(firmware, "next_due", None)
        self.baud = int(baud or firmware.config.baud)
        self.byte_time = 10.0 / self.baud  #: line time of one byte [s] (8N1)
        self._clock = clock
        self.link = Path(link) if link is not None else None
        self.kind: str
        self._tcp_port = 0
        if port == "pty":
            self.kind = "pty"
        elif port.startswith("socket://"):
            self.kind = "tcp"
            host_port = port[len("socket://"):]
            host, _, p = host_port.rpartition(":")
            if host not in ("127.0.0.1", "localhost", ""):
                raise LinkError(f"virtual firmware serves on 127.0.0.1 only, got {port!r}")
            try:
                self._tcp_port = int(p)
            except ValueError:
                raise LinkError(f"bad TCP port in {port!r}; expected socket://127.0.0.1:PORT") from None
        else:
            raise LinkError(f"port must be 'pty' or 'socket://127.0.0.1:PORT', got {port!r}")
        self._master = -1
        self._slave = -1
        self.slave_path = ""
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self._plugged = False
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        self._thread: threading.Thread | None = None
        self._lock = threading.RLock()
        self._tx_free_at = 0.0
        self._pending = b""
        self.dropped_frames = 0  #: output frames the host did not take (buffer full / no client)
        #: True: the firmware "hangs" (keeps the port open, transmits nothing, ignores input)
        self.paused = False
        #: (clock, what) when each injected fault took effect / ended (e.g. ``"stall"``, ``"stall end"``)
        self.fault_log: list[tuple[float, str]] = []
        self._stall_request: float | None = None
        self._stalled_until = -math.inf
        self._corrupt = _LineFault()
        self._drop = _LineFault()
        self._rng = random.Random(0x5EED)
        self.corrupted_frames = 0  #: frames (to the host) / chunks (to the device) corrupted on purpose
        self.lost_frames = 0  #: frames / chunks lost on purpose (``drop``)
        self._plug()

    # --------------------------------------------------------------- plugging

    def _plug(self) -> None:
        if self.kind == "pty":
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self._master, self._slave = master, slave
            self.slave_path = os.ttyname(slave)
            if self.link is not None:
                tmp = self.link.with_name(self.link.name + ".tmp")
                try:
                    tmp.unlink()
                except FileNotFoundError:
                    pass
                os.symlink(self.slave_path, tmp)
                os.replace(tmp, self.link)
        else:
            ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            ls.bind(("127.0.0.1", self._tcp_port))
            ls.listen(1)
            ls.setblocking(False)
            self._tcp_port = ls.getsockname()[1]
            self._listener = ls
        self._pending = b""
        self._plugged = True

    def _unplug_fds(self) -> None:
        self._plugged = False
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1
        if self.link is not None and self.kind == "pty":
            try:
                self.link.unlink()
            except FileNotFoundError:
                pass
        for s in (self._client, self._listener):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        self._client = self._listener = None

    def unplug(self, reset: bool = True) -> None:
        """Pull the cable: the host's port fails (pty hang-up / TCP closed).
        ``reset=True`` also power-cycles the firmware (USB powers the Nucleo)."""
        with self._lock:
            self._unplug_fds()
            if reset:
                self.firmware.reset()
            self.fault_log.append((self._clock(), "unplug"))
        self._kick()

    def replug(self) -> None:
        """Plug the cable back: a new pty (``link`` updated) or the same TCP port."""
        with self._lock:
            if not self._plugged:
                self._plug()
                self.fault_log.append((self._clock(), "replug"))
        self._kick()

    # ------------------------------------------------------------ faults

    def stall(self, seconds: float) -> None:
        """Block the firmware's main loop for ``seconds``: from its next
        iteration (after it has read what the host had sent) it neither reads
        nor writes nor runs its control law; the plant keeps the last set
        values (the ESCONs hold their PWM).  Bytes the host writes meanwhile
        wait in the channel and are read when it resumes."""
        with self._lock:
            self._stall_request = max(0.0, float(seconds))

    @property
    def stalled(self) -> bool:
        """The firmware's loop is blocked by :meth:`stall` now."""
        return self._clock() < self._stalled_until or self._stall_request is not None

    def corrupt(self, seconds: float = 0.0, count: int = 0, mode: str = "flip", direction: int = 1) -> None:
        """Corrupt the line for ``seconds`` and / or ``count`` frames: ``mode``
        ``flip`` (1-3 bit flips per frame), ``truncate`` (the frame cut short)
        or ``garbage`` (random bytes); ``direction`` 1 to the host, 2 to the
        device (chunks the firmware reads), 3 both."""
        if mode not in ("flip", "truncate", "garbage"):
            raise ValueError(f"mode must be flip, truncate or garbage, got {mode!r}")
        with self._lock:
            self._corrupt = _LineFault(self._clock() + seconds if seconds > 0 else -math.inf, int(count),
                                       int(direction), mode)
            self.fault_log.append((self._clock(), "corrupt"))

    def drop(self, count: int = 0, seconds: float = 0.0, direction: int = 1) -> None:
        """Lose the next ``count`` frames and / or every frame for ``seconds``
        (to the host: the line stays silent for their time; to the device:
        what the firmware would read is lost)."""
        with self._lock:
            self._drop = _LineFault(self._clock() + seconds if seconds > 0 else -math.inf, int(count),
                                    int(direction))
            self.fault_log.append((self._clock(), "drop"))

    def end_faults(self) -> None:
        """End a running stall, corruption and loss at once."""
        with self._lock:
            self._stall_request = None
            if self._stalled_until > self._clock():
                self._stalled_until = self._clock()
                unblock = getattr(self.firmware, "block_until", None)
                if unblock is not None:
                    unblock(self._clock())
            self._corrupt = _LineFault()
            self._drop = _LineFault()
        self._kick()

    def reset_firmware(self) -> None:
        """MCU reset with the cable in (the host must re-handshake)."""
        with self._lock:
            self.firmware.reset()
            self.fault_log.append((self._clock(), "reset"))

    def swap_firmware(self, firmware: Any) -> None:
        """Flash ``firmware`` (another build, e.g. the other side's): it boots
        (reset) and runs from now on; output in flight is lost."""
        with self._lock:
            self.firmware = firmware
            self._next_due = getattr(firmware, "next_due", None)
            self._pending = b""
            firmware.reset()
            self.fault_log.append((self._clock(), f"flash {firmware.spec.side}"))

    @property
    def plugged(self) -> bool:
        """The cable is in (see :meth:`unplug`)."""
        return self._plugged

    # ------------------------------------------------------------------ URLs

    @property
    def url(self) -> str:
        """The pyserial URL of the device side: the pty path (or ``link``) or ``socket://...``."""
        if self.kind == "pty":
            return str(self.link) if self.link is not None else self.slave_path
        return f"socket://127.0.0.1:{self._tcp_port}"

    def platform_url(self, **params: Any) -> str:
        """``stm32:<url>?side=<side>&...`` for :func:`footpad.open`."""
        q = {"side": self.firmware.spec.side, **params}
        return f"stm32:{self.url}?" + "&".join(f"{k}={v}" for k, v in q.items())

    # -------------------------------------------------------------- running

    def start(self) -> "FirmwareServer":
        """Start the firmware thread (idempotent); returns ``self``."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="virtual-firmware", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and release the pty / sockets."""
        self._stop.set()
        self._kick()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        with self._lock:
            self._unplug_fds()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    def __enter__(self) -> "FirmwareServer":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def _kick(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def _rx_fds(self) -> list[Any]:
        fds: list[Any] = [self._wake_r]
        if self.kind == "pty":
            if self._master >= 0:
                fds.append(self._master)
        else:
            if self._client is not None:
                fds.append(self._client)
            elif self._listener is not None:
                fds.append(self._listener)
        return fds

    def _connected(self) -> bool:
        return self._master >= 0 if self.kind == "pty" else self._client is not None

    def _run(self) -> None:
        while not self._stop.is_set():
            fw = self.firmware
            if self.paused:
                self._stop.wait(0.005)
                continue
            now = self._clock()
            if now < self._stalled_until:
                fw.advance_to(now)  # blocked loop: the plant runs on the held set values
                self._stop.wait(min(0.002, self._stalled_until - now))
                continue
            if self._stalled_until > -math.inf:
                self.fault_log.append((self._stalled_until, "stall end"))
                self._stalled_until = -math.inf
            fw.advance_to(now)
            with self._lock:
                timeout = 0.005
                if self._connected() and (self._pending or fw.configured):
                    due = self._tx_free_at
                    if self._next_due is not None and not self._pending:
                        due = max(due, self._next_due(now))
                    timeout = min(timeout, max(0.0, due - now))
                fds = self._rx_fds()
            try:
                readable, _, _ = select.select(fds, [], [], timeout)
            except (OSError, ValueError):
                readable = []
            now = self._clock()
            with self._lock:
                for fd in readable:
                    if fd == self._wake_r:
                        try:
                            os.read(self._wake_r, 64)
                        except OSError:
                            pass
                    elif fd is self._listener and self._listener is not None:
                        self._accept()
                    else:
                        data = self._read(fd)
                        if data and not self._wrong_baud():
                            data = self._line_in(data, now)
                            if data:
                                fw.receive(data, now)
                if self._stall_request is not None:
                    # the loop has read its input; now it blocks (before its next publish)
                    self._stalled_until = now + self._stall_request
                    self._stall_request = None
                    block = getattr(fw, "block_until", None)
                    if block is not None:
                        block(self._stalled_until)
                    self.fault_log.append((now, "stall"))
                    continue
                self._transmit(now)

    def _line_in(self, data: bytes, now: float) -> bytes:
        """Bytes from the host as the firmware receives them (injected loss / corruption)."""
        if self._drop.active(now, 2):
            self._drop.used()
            self.lost_frames += 1
            return b""
        if self._corrupt.active(now, 2):
            self._corrupt.used()
            self.corrupted_frames += 1
            return _mangle(data, self._corrupt.mode, self._rng)
        return data

    def _line_out(self, frame: bytes, now: float) -> bytes:
        """A frame as it goes on the line to the host (b"": lost)."""
        if self._drop.active(now, 1):
            self._drop.used()
            self.lost_frames += 1
            return b""
        if self._corrupt.active(now, 1):
            self._corrupt.used()
            self.corrupted_frames += 1
            return _mangle(frame, self._corrupt.mode, self._rng)
        return frame

    def _accept(self) -> None:
        assert self._listener is not None
        try:
            conn, _ = self._listener.accept()
        except OSError:
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = conn
        self._pending = b""

    def _read(self, fd: Any) -> bytes:
        try:
            if self.kind == "pty":
                return os.read(fd, 4096)
            data = fd.recv(4096)
            if not data:  # the host closed the connection
                self._drop_client()
            return data
        except BlockingIOError:
            return b""
        except OSError:
            if self.kind == "tcp":
                self._drop_client()
            return b""

    def _drop_client(self) -> None:
        if self._client is not None:
            try:
                self._client.close()
            except OSError:
                pass
        self._client = None
        self._pending = b""

    def _wrong_baud(self) -> bool:
        """The host opened the pty at another baud rate than ours."""
        if not self.baud_check or self.kind != "pty" or self._master < 0:
            self.baud_mismatch = False
            return False
        try:
            host = _SPEEDS.get(termios.tcgetattr(self._master)[5])
        except termios.error:
            host = None
        self.baud_mismatch = host is not None and host != self.baud
        return self.baud_mismatch

    def _write(self, data: bytes) -> int:
        if self._wrong_baud():
            # what a UART at another rate makes of it: never a 0xFF sync byte
            data = bytes(((b * 7 + 3) & 0x7F) for b in data)
        try:
            if self.kind == "pty":
                return os.write(self._master, data)
            assert self._client is not None
            return self._client.send(data)
        except BlockingIOError:
            return 0
        except OSError as exc:
            if self.kind == "tcp":
                self._drop_client()
            elif exc.errno == errno.EIO:
                return 0
            return -1

    def _transmit(self, now: float) -> None:
        fw = self.firmware
        if not self._connected():
            # nobody listening: the firmware still runs its timers, output is lost
            if fw.next_output(now) is not None:
                self.dropped_frames += 1
            self._tx_free_at = now
            return
        if self._tx_free_at < now - 0.01:  # the line was idle (or we stalled): no burst catch-up
            self._tx_free_at = now - 0.01
        while self._tx_free_at <= now:
            if not self._pending:
                frame = fw.next_output(now)
                if frame is None:
                    self._tx_free_at = now
                    return
                sent = self._line_out(frame, now)
                if not sent:  # lost on the line: silence for its time
                    self._tx_free_at += len(frame) * self.byte_time
                    continue
                self._pending = sent
            n = self._write(self._pending)
            if n <= 0:
                # host not reading (buffer full): the UART keeps shifting bits out; the frame is lost
                self.dropped_frames += 1
                self._tx_free_at += len(self._pending) * self.byte_time
                self._pending = b""
                return
            self._tx_free_at += n * self.byte_time
            self._pending = self._pending[n:]
            if self._pending:
                return


class _LineFault:
    """An injected line fault: active until ``until`` (clock) and / or for ``count`` more frames, in ``direction``."""

    __slots__ = ("until", "count", "direction", "mode")

    def __init__(self, until: float = -math.inf, count: int = 0, direction: int = 0, mode: str = "flip") -> None:
        self.until, self.count, self.direction, self.mode = until, count, direction, mode

    def active(self, now: float, direction: int) -> bool:
        return bool(self.direction & direction) and (now < self.until or self.count > 0)

    def used(self) -> None:
        if self.count > 0:
            self.count -= 1


def _mangle(data: bytes, mode: str, rng: random.Random) -> bytes:
    """``data`` with 1-3 bit flips (``flip``), cut short (``truncate``) or replaced by random bytes (``garbage``)."""
    if not data:
        return data
    if mode == "truncate":
        return data[:rng.randrange(0, len(data))] if len(data) > 1 else b""
    if mode == "garbage":
        return bytes(rng.randrange(256) for _ in data)
    out = bytearray(data)
    for _ in range(rng.randint(1, 3)):
        out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
    return bytes(out)


def serve_firmware(firmware: VirtualFirmware, port: str = "pty", **options: Any) -> FirmwareServer:
    """Create and start a :class:`FirmwareServer` (remember to ``stop()`` it)."""
    return FirmwareServer(firmware, port, **options).start()
