"""CANopen CiA 401 I/O against an emulated node on python-can's virtual bus."""

from __future__ import annotations

import time
import uuid

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from footpad.drivers.io import cia401 as co
from footpad.drivers.escon import EsconChannel
from footpad.drivers.io.base import ChannelMap
from footpad.drivers.io.cia401 import CanopenIO, CanopenLayout
from footpad.errors import DeviceError, LinkError, ProtocolError
from footpad.sim.io.canopen_node import CanopenIONode
from footpad.sim.io.device import EmulatedIOModule, default_amplifiers

pytestmark = pytest.mark.timeout(60)


def _channel() -> str:
    return f"footpad-test-{uuid.uuid4().hex[:10]}"


@pytest.fixture
def stack():
    cm = ChannelMap()
    amps = default_amplifiers(cm)
    module = EmulatedIOModule(cm, amps)
    channel = _channel()
    node = CanopenIONode(module, channel).start()
    io = CanopenIO.open(channel, "virtual", CanopenLayout(heartbeat_ms=20, heartbeat_timeout=0.5, pdo_timeout=0.25))
    yield module, node, io, amps, channel
    io.close()
    node.stop()


def _wait(pred, timeout=1.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.002)
    return pred()


def test_configuration_by_sdo(stack):
    module, node, io, _, _ = stack
    assert node.operational
    assert node.node.sdo[co.OD_HEARTBEAT_PRODUCER].raw == 20  # written by the client
    raw = io.node.sdo.upload(co.OD_DEVICE_TYPE, 0)
    assert int.from_bytes(raw, "little") & 0xFFFF == 401
    assert io.check() is None


def test_pdo_outputs_and_sync_inputs(stack):
    module, node, io, _, _ = stack
    io.write_analog({0: 3.0, 3: -7.5})
    io.write_digital({1: True, 6: True})
    assert _wait(lambda: abs(module.ao[3] + 7.5) < 1e-3 and module.do[6])
    assert module.ao[0] == pytest.approx(3.0, abs=1e-3)
    assert module.do[:8] == [False, True, False, False, False, False, True, False]
    module.set_switch(1, True)  # DI 4
    module.set_potentiometer(4, 4.5)  # AI 4 (second analog TPDO)
    assert io.refresh()
    assert io.read_digital([4, 3]) == [True, False]
    assert io.read_analog([4]) == pytest.approx([4.5], abs=1e-3)
    assert node.syncs == 1


def test_refused_write_changes_no_output(stack):
    # a write naming a missing channel is refused whole: its valid channels
    # must not ride along with the next PDO
    module, node, io, _, _ = stack
    with pytest.raises(DeviceError, match="does not exist"):
        io.write_digital({0: True, 99: True})
    with pytest.raises(DeviceError, match="does not exist"):
        io.write_analog({1: 5.0, 99: 1.0})
    io.write_digital({2: True})
    io.write_analog({2: 1.0})
    assert _wait(lambda: module.do[2] and abs(module.ao[2] - 1.0) < 1e-3)
    assert module.do[0] is False and module.ao[1] == pytest.approx(0.0, abs=1e-3)


def test_sdo_access_to_io_objects(stack):
    module, node, io, _, _ = stack
    module.set_switch(0, True)  # DI 3 -> bit 3 of 0x6000 sub 1
    assert io.node.sdo.upload(co.OD_DIGITAL_IN, 1)[0] & 0x08
    io.node.sdo.download(co.OD_ANALOG_OUT, 2, (-1000).to_bytes(2, "little", signed=True))
    assert module.ao[1] == pytest.approx(-1000 / 32767 * 10.0)


def test_escon_channel_over_canopen(stack):
    module, node, io, amps, _ = stack
    ch = EsconChannel(io, amps[2])
    ch.enable()
    ch.set_current(1.5)
    assert _wait(lambda: abs(module.motor_currents()[2] - 1.5) < 1e-3)
    s = ch.status()
    assert s.ready and s.current_measured == pytest.approx(1.5, abs=2e-3)


def test_heartbeat_loss_is_a_fault(stack):
    module, node, io, _, _ = stack
    assert io.check() is None
    node.stop_heartbeat()
    assert _wait(lambda: io.check() is not None, timeout=3.0)
    assert "no heartbeat" in io.check()


def test_silent_node_pdo_timeout(stack):
    module, node, io, _, _ = stack
    node.mute()
    for _ in range(3):
        assert not io.refresh()
    assert io.stats.errors == 3
    assert io.check() is not None


def test_wrong_profile_refused():
    cm = ChannelMap()
    module = EmulatedIOModule(cm, default_amplifiers(cm))
    channel = _channel()
    node = CanopenIONode(module, channel).start()
    try:
        node.node.data_store.setdefault(co.OD_DEVICE_TYPE, {})[0] = (402).to_bytes(4, "little")
        with pytest.raises(DeviceError, match="not CiA 401"):
            CanopenIO.open(channel, "virtual")
    finally:
        node.stop()


def test_absent_node_is_link_error():
    with pytest.raises(LinkError, match="SDO"):
        CanopenIO.open(_channel(), "virtual", CanopenLayout(sdo_timeout=0.05))


def test_pdo_frames_on_the_wire_match_cia401_by_hand(stack):
    # the node decodes with the same codecs as the client: check the raw frames independently
    module, node, io, _, channel = stack
    spy = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        while spy.recv(0.0) is not None:
            pass
        io.write_digital({1: True, 6: True})  # RPDO1 = 0x200 + node 1, DO 0..7 in one byte, bit i = channel i
        io.write_analog({0: 10.0, 1: -5.0})  # RPDO2 = 0x300 + 1, INTEGER16 little-endian, 10 V = 32767
        frames = []
        deadline = time.monotonic() + 2.0
        while len(frames) < 2 and time.monotonic() < deadline:
            m = spy.recv(0.1)
            if m is not None and m.arbitration_id in (0x201, 0x301):
                frames.append((m.arbitration_id, bytes(m.data)))
    finally:
        spy.shutdown()
    assert frames == [(0x201, bytes([0x42])), (0x301, bytes.fromhex("FF7F 00C0 0000 0000"))]


def test_codecs_match_hand_written_bytes():
    assert (co.OD_DIGITAL_IN, co.OD_DIGITAL_OUT, co.OD_ANALOG_IN, co.OD_ANALOG_OUT) == (0x6000, 0x6200, 0x6401, 0x6411)
    assert co.TPDO_COB == (0x180, 0x280, 0x380, 0x480) and co.RPDO_COB == (0x200, 0x300, 0x400, 0x500)
    assert (co.SYNC_COB, co.HEARTBEAT_COB) == (0x80, 0x700)
    levels = [True, False, False, True, False, False, False, False, False, True]
    assert co.encode_digital(levels) == bytes([0x09, 0x02])
    assert co.decode_digital(bytes([0x09, 0x02]), 10) == levels
    assert co.encode_analog([1, -2, 0x1234]) == bytes.fromhex("0100 FEFF 3412")
    assert co.decode_analog(bytes.fromhex("0080 FF7F"), 2) == [-32768, 32767]
    assert co.decode_heartbeat(b"\x85") == 0x05  # toggle bit masked: OPERATIONAL


# --------------------------------------------------------------------- codecs and fuzzing


@given(st.lists(st.booleans(), min_size=1, max_size=64))
@settings(max_examples=100, deadline=None)
def test_digital_codec_round_trip(levels):
    assert co.decode_digital(co.encode_digital(levels), len(levels)) == levels


@given(st.lists(st.integers(-32768, 32767), min_size=1, max_size=4))
@settings(max_examples=100, deadline=None)
def test_analog_codec_round_trip(counts):
    assert co.decode_analog(co.encode_analog(counts), len(counts)) == counts


@given(st.binary(max_size=16), st.integers(0, 70))
@settings(max_examples=300, deadline=None)
def test_decoders_reject_malformed_cleanly(data, n):
    for fn, arg in ((co.decode_digital, n), (co.decode_analog, n % 6)):
        try:
            out = fn(data, arg)
        except ProtocolError:
            continue
        assert len(out) == arg
    try:
        state = co.decode_heartbeat(data)
        assert len(data) == 1 and 0 <= state <= 0x7F
    except ProtocolError:
        assert len(data) != 1


@pytest.fixture
def fuzz_stack():
    cm = ChannelMap()
    module = EmulatedIOModule(cm, default_amplifiers(cm))
    channel = _channel()
    node = CanopenIONode(module, channel).start()
    # generous PDO wait: refresh() returns as soon as the TPDOs are in, a loaded machine must not fail it
    io = CanopenIO.open(channel, "virtual", CanopenLayout(heartbeat_ms=20, pdo_timeout=0.5))
    injector = can.Bus(interface="virtual", channel=channel)
    yield module, node, io, injector
    injector.shutdown()
    io.close()
    node.stop()


@given(st.lists(st.tuples(st.sampled_from([0x181, 0x281, 0x381, 0x701, 0x201, 0x301]), st.binary(max_size=8)),
                min_size=1, max_size=10))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_bus_fuzz_malformed_frames_dropped_never_crash(fuzz_stack, frames):
    module, node, io, injector = fuzz_stack
    start_io, start_node = io.stats.dropped, node.dropped  # before sending: the receivers count as frames arrive
    for cob, data in frames:
        injector.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
    expect_io_drops = sum(
        1 for cob, data in frames
        if (cob == 0x181 and len(data) != 1) or (cob == 0x281 and len(data) != 8)
        or (cob == 0x381 and len(data) != 8) or (cob == 0x701 and len(data) != 1)
    )
    expect_node_drops = sum(1 for cob, data in frames
                            if (cob == 0x201 and len(data) != 1) or (cob == 0x301 and len(data) != 8))
    assert _wait(lambda: io.stats.dropped - start_io >= expect_io_drops and node.dropped - start_node >= expect_node_drops)
    # the link still works after the garbage
    module.set_potentiometer(3, 1.25)
    # one SYNC round may still race the garbage queued on the virtual bus; the link
    # must be back within a few rounds
    assert any(io.refresh() for _ in range(3))
    assert io.read_analog([3]) == pytest.approx([1.25], abs=1e-3)
