"""Tests that kill mutants of footpad.drivers.rosserial.framing which the
fuzz tests let through, and of the ros1 message codec (ros1.py) which the
message tests let through (see docs/testing.md, "Mutation testing").

The decoder's counters obey a conservation law that needs no model of the
decoder: every byte fed is in a delivered frame, counted as dropped, or
still buffered.  The other expectations are hand-written bytes."""

from __future__ import annotations

import hashlib
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from footpad.drivers.rosserial.framing import FrameDecoder, encode_frame
from footpad.drivers.rosserial.ros1 import REQUEST_PARAM, ServiceDef
from footpad.errors import ProtocolError

H = bytes.fromhex
T256 = H("FF FE 01 00 FE 00 01 05 F9")  # topic 0x0100, one byte 0x05 (see test_rosserial_wire.py)


def _conserved(d: FrameDecoder, frames: list) -> None:
    delivered = sum(len(f.data) + 8 for f in frames)
    assert d.stats.bytes_in == delivered + d.stats.dropped_bytes + d.buffered, (d.stats, delivered, d.buffered)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=40), st.sampled_from([T256, T256[:5], H("FF FE"), H("FF"), H("FF FE 00 00 FF"),
                                                                   H("FF FE FF 7F 81 00 00")]),
                          st.builds(encode_frame, st.integers(0, 0xFFFF), st.binary(max_size=30))), max_size=20),
       st.lists(st.integers(0, 400), max_size=6), st.sampled_from([None, 0.01]))
def test_every_byte_is_delivered_dropped_or_buffered(parts, cuts, timeout):
    stream = b"".join(parts)
    d = FrameDecoder(max_payload=40, frame_timeout=timeout)
    frames = []
    pos = 0
    for k, c in enumerate(sorted(set(c for c in cuts if c <= len(stream))) + [len(stream)]):
        frames += d.feed(stream[pos:c], now=100.0 + 0.015 * k)
        pos = c
        _conserved(d, frames)


def test_every_rejection_counts_once_each_time():
    bad_len = H("FF FE 05 00 00 07 00")  # length checksum should be 0xFA
    oversize = H("FF FE FF 7F 81 00 00")  # 32767 bytes announced, checksum right
    bad_msg = T256[:-1] + H("00")
    d = FrameDecoder(max_payload=512)
    out = d.feed(bad_len + bad_len + oversize + oversize + bad_msg + bad_msg + H("FF 00 FF 01") + T256)
    assert [f.topic for f in out] == [0x0100]
    s = d.stats
    # bad_version: "FF 00", "FF 01", and the 0xFF length byte of each oversize header (followed by 0x7F)
    assert (s.bad_length_checksum, s.oversize, s.bad_message_checksum, s.bad_version) == (2, 2, 2, 4)
    assert s.rejected == 10 and s.frames == 1
    _conserved(d, out)


def test_two_bytes_with_a_wrong_version_are_rejected_at_once():
    d = FrameDecoder()
    assert d.feed(H("FF 00")) == []
    assert d.stats.bad_version == 1 and d.buffered == 0 and d.stats.dropped_bytes == 2
    # a lone 0xFF is kept: its version byte may follow
    assert d.feed(H("FF")) == [] and d.buffered == 1


def test_a_bare_header_with_a_bad_length_checksum_is_rejected_at_once():
    d = FrameDecoder()
    assert d.feed(H("FF FE 00 00 00 07 00")) == []  # exactly 7 bytes
    assert d.stats.bad_length_checksum == 1 and d.buffered == 0
    # a good bare header waits for its checksum byte
    d = FrameDecoder()
    assert d.feed(H("FF FE 00 00 FF 07 00")) == [] and d.buffered == 7
    assert [f.topic for f in d.feed(H("F8"))] == [7]


def test_length_checksum_sums_above_511():
    # length 0x01FF: 255 + 1 + 255 = 511 (the checksum sum wraps once): accepted
    frame = encode_frame(9, bytes(0x1FF))
    assert frame[:7] == H("FF FE FF 01 FF 09 00") and frame[-1] == 0xF6  # 255 - 9
    assert [len(f.data) for f in FrameDecoder(max_payload=1024).feed(frame)] == [0x1FF]
    # a checksum summing to 512 is wrong: length 0x01FF with checksum 0x00 (255 + 1 + 0 = 256 -> 0)
    d = FrameDecoder(max_payload=1024)
    assert d.feed(frame[:4] + H("00") + frame[5:]) == [] and d.stats.bad_length_checksum == 1


def test_defaults():
    d = FrameDecoder()
    assert d.max_payload == 1024 and d.frame_timeout is None
    assert [len(f.data) for f in d.feed(encode_frame(3, bytes(1024)))] == [1024]
    assert d.feed(encode_frame(3, bytes(1025))) == [] and d.stats.oversize == 1
    # feed's clock defaults to 0.0; encode_frame's payload to nothing
    (f,) = FrameDecoder().feed(T256)
    assert f.t == 0.0
    assert encode_frame(11) == H("FF FE 00 00 FF 0B 00 F4")


def test_timeout_is_measured_from_when_the_partial_frame_arrived():
    # late clock values: "now - since" matters, not "now + since"
    d = FrameDecoder(frame_timeout=0.02)
    d.feed(T256[:4], now=1000.0)
    out = d.feed(T256[4:], now=1000.01)
    assert [f.topic for f in out] == [0x0100] and d.stats.timeouts == 0
    d = FrameDecoder(frame_timeout=0.02)
    d.feed(T256[:4], now=1000.0)
    assert d.feed(T256[4:], now=1000.03) == [] and d.stats.timeouts == 1
    _conserved(d, [])


def test_timeout_abandons_exactly_the_first_byte():
    d = FrameDecoder(frame_timeout=0.02)
    d.feed(T256[:3], now=0.0)
    # the partial frame is old: its first byte (0xFF) is abandoned, then no 0xFF is left
    assert d.feed(T256[3:], now=1.0) == []
    assert d.stats.timeouts == 1 and d.stats.dropped_bytes == len(T256) and d.buffered == 0
    _conserved(d, [])


def test_the_partial_frame_clock_survives_reset_completion_and_timeout():
    # after reset(), after a buffer emptied by a complete frame and after a timeout, a new
    # partial frame starts its own clock (a stale marker would break the timeout arithmetic)
    for prepare in ("reset", "complete", "timeout"):
        d = FrameDecoder(frame_timeout=0.02)
        if prepare == "reset":
            d.feed(T256[:3], now=0.0)
            d.reset()
        elif prepare == "complete":
            d.feed(T256, now=0.0)
        else:
            d.feed(T256[:3], now=0.0)
            d.feed(b"", now=1.0)
        d.feed(T256[:3], now=5.0)
        assert d.feed(T256[3:], now=5.01) != [], prepare
        d.feed(T256[:3], now=6.0)
        assert d.feed(T256[3:], now=6.5) == [] and d.stats.timeouts >= 1, prepare


def test_long_random_stream_conserves_bytes():
    rng = random.Random(7)
    parts = []
    for _ in range(300):
        r = rng.random()
        f = encode_frame(rng.randrange(65536), bytes(rng.randrange(256) for _ in range(rng.randrange(60))))
        if r < 0.2:
            parts.append(bytes(rng.choice([0xFF, 0xFE, 0x00, rng.randrange(256)]) for _ in range(rng.randrange(12))))
        elif r < 0.3:
            f = f[:rng.randrange(1, len(f))]
        parts.append(f)
    stream = b"".join(parts)
    d = FrameDecoder(max_payload=64)
    frames = []
    for i in range(0, len(stream), 29):
        frames += d.feed(stream[i:i + 29])
    _conserved(d, frames)
    assert d.stats.rejected > 0


def test_timeouts_are_counted_each_time():
    d = FrameDecoder(frame_timeout=0.02)
    d.feed(T256[:3], now=0.0)
    d.feed(b"", now=1.0)
    d.feed(T256[:3], now=2.0)
    d.feed(b"", now=3.0)
    assert d.stats.timeouts == 2


def test_a_timeout_right_before_a_new_frame_start_restarts_the_clock():
    # a lone 0xFF times out just as the next chunk brings a real frame's start at offset 0
    d = FrameDecoder(frame_timeout=0.02)
    d.feed(H("FF"), now=0.0)
    assert d.feed(T256[:3], now=1.0) == [] and d.stats.timeouts == 1
    assert [f.topic for f in d.feed(T256[3:], now=1.01)] == [0x0100]


# ------------------------------------------------ ros1 message codec (mutants of ros1.py)


def test_a_service_definition_parsed_at_run_time():
    # ServiceDef.parse of the module-level services runs at import, where mutation testing cannot see it
    srv = ServiceDef.parse("pkg/Srv", "int8 a\nuint8[] b", "bool ok")
    assert (srv.type, srv.request.type, srv.response.type) == ("pkg/Srv", "pkg/Srv", "pkg/Srv")
    assert srv.request.md5 == hashlib.md5(b"int8 a\nuint8[] b").hexdigest()
    assert srv.response.md5 == hashlib.md5(b"bool ok").hexdigest()
    assert srv.md5 == hashlib.md5(b"int8 a\nuint8[] bbool ok").hexdigest()  # genmsg: no separator
    assert srv.request.encode({"a": -1, "b": [1, 2]}) == H("FF 02000000 01 02")
    assert srv.response.decode(H("01")) == {"ok": True}


def test_a_string_array_after_other_arrays_by_hand():
    # RequestParam response: int32[] ints = [1], float32[] floats = [], string[] strings = ["ab", ""]
    data = H("01000000 01000000" "00000000" "02000000 02000000 6162 00000000")
    assert REQUEST_PARAM.response.decode(data) == {"ints": [1], "floats": [], "strings": ["ab", ""]}
    assert REQUEST_PARAM.response.encode({"ints": [1], "floats": [], "strings": ["ab", ""]}) == data


def test_the_empty_param_response_decodes():
    # the answer that makes the firmware take its default: three empty arrays, the last one ending the payload
    assert REQUEST_PARAM.response.decode(bytes(12)) == {"ints": [], "floats": [], "strings": []}


def test_a_string_count_that_overruns_names_the_field():
    with pytest.raises(ProtocolError, match=r"^rosserial_msgs/RequestParam\.strings: 2 strings overrun the payload$"):
        REQUEST_PARAM.response.decode(H("00000000 00000000 02000000 00"))
