"""RosserialSession against a scripted device on the other end of a real pty."""

from __future__ import annotations

import logging
import os
import select
import struct
import time
import tty

import pytest
import serial

from footpad.drivers.rosserial import gen1
from footpad.drivers.rosserial.framing import (
    ID_LOG, ID_PUBLISHER, ID_SUBSCRIBER, ID_TIME, ID_TX_STOP, REQUEST_TOPICS, FrameDecoder, TopicInfo, encode_frame,
    encode_log,
)
from footpad.drivers.rosserial.session import RosserialSession
from footpad.errors import ChecksumMismatchError, LinkError

pytestmark = pytest.mark.timeout(30)

OUT = "/FI_Output/Right"
IN = "/FI_Input/Right"


class Device:
    """The device end of a pty, scripted by the test."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave = slave
        self.path = os.ttyname(slave)
        self.dec = FrameDecoder()
        self.got: list = []

    def send(self, topic: int, data: bytes = b"") -> None:
        os.write(self.master, encode_frame(topic, data))

    def expect(self, topic: int, timeout: float = 3.0):
        deadline = time.monotonic() + timeout
        while True:
            for i, f in enumerate(self.got):
                if f.topic == topic:
                    return self.got.pop(i)
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no frame on topic {topic} within {timeout} s; got {self.got}")
            r, _, _ = select.select([self.master], [], [], left)
            if r:
                self.got += self.dec.feed(os.read(self.master, 4096))

    def announce(self, pub_id: int = 125, sub_id: int = 100, out_md5: str = gen1.FOOT_OUTPUT_MD5) -> None:
        self.send(ID_PUBLISHER, TopicInfo(pub_id, OUT, gen1.FOOT_OUTPUT.type, out_md5, 512).encode())
        self.send(ID_SUBSCRIBER, TopicInfo(sub_id, IN, gen1.FOOT_INPUT.type, gen1.FOOT_INPUT_MD5, 512).encode())

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture
def device():
    d = Device()
    yield d
    d.close()


def make_session(path: str, received: list, **kw) -> RosserialSession:
    s = RosserialSession(lambda: serial.serial_for_url(path, baudrate=230400, timeout=0.01), **kw)
    s.subscribe(OUT, gen1.FOOT_OUTPUT, lambda data, t: received.append(data))
    s.advertise(IN, gen1.FOOT_INPUT)
    return s


def test_negotiation_uses_announced_ids_and_answers_time(device: Device) -> None:
    received: list = []
    s = make_session(device.path, received, time_source=lambda: 1234.25)
    s.start()
    try:
        f = device.expect(ID_PUBLISHER)
        assert encode_frame(f.topic, f.data) == REQUEST_TOPICS
        device.send(ID_TIME, bytes(8))  # time request
        device.announce(pub_id=131, sub_id=107)  # not the default 125/100: must not be assumed
        s.wait_configured(3.0)
        assert s.topic_ids() == {OUT: 131, IN: 107}
        reply = device.expect(ID_TIME)
        assert struct.unpack("<II", reply.data) == (1234, 250_000_000)
        payload = gen1.encode_output(gen1.FootOutput(0.0, 1, *([0.5] * 15), 2))
        device.send(131, payload)
        device.send(125, payload)  # a stale id: not delivered
        deadline = time.monotonic() + 2
        while len(received) < 1 and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(0.05)
        assert received == [payload]
        s.publish(IN, gen1.encode_input(gen1.FootInput(1.0, 2.0, 3.0, 0.0, 0.0, 2)))
        f = device.expect(107)
        assert gen1.decode_input(f.data).FyDes == 2.0
        assert s.stats.time_requests == 1
    finally:
        s.close()
    assert device.expect(ID_TX_STOP).data == b""


def test_md5_mismatch_names_both(device: Device) -> None:
    s = make_session(device.path, [])
    s.start()
    try:
        device.expect(ID_PUBLISHER)
        device.announce(out_md5="0123456789abcdef0123456789abcdef")
        with pytest.raises(ChecksumMismatchError) as err:
            s.wait_configured(3.0)
        msg = str(err.value)
        assert "0123456789abcdef0123456789abcdef" in msg and gen1.FOOT_OUTPUT_MD5 in msg and OUT in msg
    finally:
        s.close()


def test_timeout_message_lists_what_the_device_announced(device: Device) -> None:
    s = make_session(device.path, [])
    s.start()
    try:
        device.expect(ID_PUBLISHER)
        device.send(ID_PUBLISHER, TopicInfo(125, "/FI_Output/Left", gen1.FOOT_OUTPUT.type,
                                            gen1.FOOT_OUTPUT_MD5, 512).encode())
        with pytest.raises(LinkError, match="/FI_Output/Left"):
            s.wait_configured(0.5)
    finally:
        s.close()


def test_device_log_goes_to_python_logging(device: Device, caplog: pytest.LogCaptureFixture) -> None:
    s = make_session(device.path, [], logger_name="footpad.device.test")
    s.start()
    try:
        device.expect(ID_PUBLISHER)
        with caplog.at_level(logging.DEBUG, logger="footpad.device.test"):
            device.send(ID_LOG, encode_log(2, "motor hot"))
            device.send(ID_LOG, encode_log(3, "encoder lost"))
            want = [(logging.WARNING, f"{s.name}: motor hot"), (logging.ERROR, f"{s.name}: encoder lost")]

            def recs() -> list:
                return [(r.levelno, r.getMessage()) for r in list(caplog.records) if r.name == "footpad.device.test"]

            # wait for the records themselves: the session counts stats.logs before it emits the record
            deadline = time.monotonic() + 5
            while not all(w in recs() for w in want) and time.monotonic() < deadline:
                time.sleep(0.01)
        assert recs() == want  # both, in order, nothing else
        assert s.stats.logs == 2
    finally:
        s.close()


def test_renegotiation_after_silence_and_reannounce(device: Device) -> None:
    received: list = []
    s = make_session(device.path, received, renegotiate_after=0.2)
    s.start()
    try:
        device.expect(ID_PUBLISHER)
        device.announce()
        s.wait_configured(2.0)
        # the device resets: silence -> the host asks for topics again
        f = device.expect(ID_PUBLISHER, timeout=2.0)
        assert f.data == b""
        assert not s.configured
        # during re-negotiation only safety messages go out, on the last announced id
        with pytest.raises(LinkError, match="not negotiated"):
            s.publish(IN, bytes(22))
        s.publish(IN, bytes(22), force=True)
        assert device.expect(100).data == bytes(22)
        # after the reset it announces different ids
        device.announce(pub_id=126, sub_id=101)
        s.wait_configured(2.0)
        assert s.topic_ids() == {OUT: 126, IN: 101}
        assert s.stats.negotiations == 2
        # a spontaneous re-announcement while configured is taken as well
        device.announce(pub_id=127, sub_id=102)
        deadline = time.monotonic() + 2
        while s.topic_ids()[OUT] != 127 and time.monotonic() < deadline:
            time.sleep(0.01)
        s.wait_configured(2.0)
        assert s.topic_ids() == {OUT: 127, IN: 102}
    finally:
        s.close()


def test_late_answer_to_a_second_request_is_no_renegotiation(device: Device) -> None:
    """A device slow to answer gets request-topics twice; its second, identical
    answer arrives configured and must not drop telemetry for a re-negotiation
    (it did, on a loaded CI host).  An unprompted announcement is a boot."""
    received: list = []
    s = make_session(device.path, received, renegotiate_after=0.2)
    s.start()
    try:
        device.expect(ID_PUBLISHER)
        device.expect(ID_PUBLISHER, timeout=2.0)  # the first went unanswered: asked again
        device.announce()
        s.wait_configured(2.0)
        device.announce()  # the late answer to the second request, ids unchanged
        device.send(125, bytes(22))  # telemetry on the negotiated id (the session passes payloads through)
        deadline = time.monotonic() + 2
        while not received and time.monotonic() < deadline:
            time.sleep(0.005)
        assert received and s.configured
        assert s.stats.negotiations == 1 and s.stats.device_boots == 0
        # nobody asked now: the same announcement is a device that booted
        device.announce()
        deadline = time.monotonic() + 2
        while s.stats.negotiations < 2 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert s.stats.device_boots == 1 and s.stats.negotiations == 2 and s.configured
    finally:
        s.close()


def test_link_loss_and_reconnect(tmp_path) -> None:
    dev = Device()
    link = tmp_path / "footpad-right"
    os.symlink(dev.path, link)
    lost: list = []
    s = make_session(str(link), [], reconnect_interval=0.05)
    s.events.on_link_lost = lost.append
    s.start()
    try:
        dev.expect(ID_PUBLISHER)
        dev.announce()
        s.wait_configured(2.0)
        dev.close()  # unplug
        link.unlink()
        deadline = time.monotonic() + 3
        while (s.link_up or not lost) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not s.link_up and lost and "read failed" in lost[0]
        with pytest.raises(LinkError, match="link down"):
            s.publish(IN, bytes(22))
        dev2 = Device()  # plugged back: a new pty behind the same name
        os.symlink(dev2.path, link)
        try:
            dev2.expect(ID_PUBLISHER, timeout=3.0)
            dev2.announce()
            s.wait_configured(3.0)
            assert s.stats.reconnects >= 1
        finally:
            s.close()
            dev2.close()
    finally:
        s.close()
        dev.close()


def test_start_on_a_missing_port_is_a_link_error(tmp_path) -> None:
    s = make_session(str(tmp_path / "nope"), [])
    with pytest.raises(LinkError, match="cannot open"):
        s.start()


def test_port_without_timeouts_gets_bounded_ones(device: Device) -> None:
    # serial_for_url(..., timeout=None) blocks read(1) forever: the reader
    # thread could never see close(); the session must bound both timeouts
    import threading

    ports: list = []

    def open_port():
        ports.append(serial.serial_for_url(device.path, baudrate=230400, timeout=None, write_timeout=None))
        return ports[-1]

    s = RosserialSession(open_port, name="untimed")
    s.subscribe(OUT, gen1.FOOT_OUTPUT, lambda data, t: None)
    s.advertise(IN, gen1.FOOT_INPUT)
    s.start()
    try:
        assert ports[0].timeout is not None and ports[0].write_timeout is not None
        device.expect(ID_PUBLISHER)
        device.announce()
        s.wait_configured(3.0)
    finally:
        s.close()
    assert device.expect(ID_TX_STOP).data == b""
    assert not [t for t in threading.enumerate() if t.name == "untimed-reader" and t.is_alive()]
