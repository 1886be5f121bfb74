"""Net F/T codecs: hand-written bytes of every format (the emulated box shares
these codecs with the client) and every error path of rdt.py / calinfo.py."""

from __future__ import annotations

import math

import numpy as np

import pytest

from footpad.drivers.netft.calinfo import (
    CalInfo, decode_calinfo_reply, encode_calinfo_reply, encode_readcalinfo_request, parse_netftapi2_xml,
    render_netftapi2_xml,
)
from footpad.drivers.netft.rdt import (
    CMD_SET_SOFTWARE_BIAS, CMD_START_BUFFERED, CMD_START_REALTIME, RdtRecord, decode_datagram, decode_request,
    encode_records, encode_request,
)
from footpad.errors import ProtocolError, UnitError

H = bytes.fromhex

# ---------------------------------------------------------------- RDT


def test_rdt_request_bytes_by_hand():
    # header 0x1234, command, sample count, all big-endian
    assert encode_request(CMD_START_REALTIME) == H("12 34 00 02 00 00 00 00")
    assert encode_request(CMD_START_BUFFERED, 0x01020304) == H("12 34 00 03 01 02 03 04")
    assert encode_request(CMD_SET_SOFTWARE_BIAS, 0xFFFFFFFF) == H("12 34 00 42 FF FF FF FF")
    assert decode_request(H("12 34 00 02 00 00 01 2C")) == (2, 300)
    assert decode_request(H("12 34 FF FF 00 00 00 00")) == (0xFFFF, 0)  # unknown commands decode too


@pytest.mark.parametrize("command,count", [(-1, 0), (0x10000, 0), (2, -1), (2, 2**32)])
def test_rdt_request_out_of_range(command, count):
    with pytest.raises(ValueError, match="RDT command must be 0..0xFFFF and sample_count 0..2"):
        encode_request(command, count)


def test_rdt_request_errors():
    with pytest.raises(ProtocolError, match="RDT request must be 8 bytes, got 7"):
        decode_request(H("12 34 00 02 00 00 00"))
    with pytest.raises(ProtocolError, match="RDT request must be 8 bytes, got 9"):
        decode_request(H("12 34 00 02 00 00 00 00 00"))
    with pytest.raises(ProtocolError, match="RDT request header 0x1235, expected 0x1234"):
        decode_request(H("12 35 00 02 00 00 00 00"))


# rdt_sequence 0x01020304, ft_sequence 0xFFFFFFFE, status 0x80000001, Fx 1, Fy -1, Fz 0x7FFFFFFF,
# Tx -2^31, Ty 256, Tz -256
RECORD = H("01 02 03 04  FF FF FF FE  80 00 00 01  00 00 00 01  FF FF FF FF  7F FF FF FF"
           "  80 00 00 00  00 00 01 00  FF FF FF 00")


def test_rdt_record_bytes_by_hand():
    rec = RdtRecord(0x01020304, 0xFFFFFFFE, 0x80000001, (1, -1, 2**31 - 1, -(2**31), 256, -256))
    assert encode_records([rec]) == RECORD
    assert encode_records([tuple(rec[:3]) + rec.counts]) == RECORD  # flat 9-sequences too
    (got,) = decode_datagram(RECORD)
    assert got == rec
    assert (got.fx, got.fy, got.fz, got.tx, got.ty, got.tz) == (1, -1, 2**31 - 1, -(2**31), 256, -256)
    # sequence numbers are masked to uint32
    assert encode_records([RdtRecord(2**32 + 5, -1, 0, (0,) * 6)])[:8] == H("00 00 00 05 FF FF FF FF")


def test_rdt_datagram_errors():
    with pytest.raises(ProtocolError, match="RDT datagram of 0 bytes is not a whole number of 36-byte records"):
        decode_datagram(b"")
    with pytest.raises(ProtocolError, match="RDT datagram of 35 bytes"):
        decode_datagram(RECORD[:-1])
    assert len(decode_datagram(RECORD * 40)) == 40
    with pytest.raises(ProtocolError, match="RDT datagram holds 41 records, more than the accepted 40"):
        decode_datagram(RECORD * 41)
    with pytest.raises(ProtocolError, match="holds 3 records, more than the accepted 2"):
        decode_datagram(RECORD * 3, max_records=2)


# ---------------------------------------------------------- READCALINFO


def test_readcalinfo_request_and_reply_bytes_by_hand():
    assert encode_readcalinfo_request() == H("01") + bytes(19)
    info = CalInfo("N", "N-m", 1_000_000, 1_000_000, (1, 2, 3, 0x1234, 0xFFFF, 0))
    # 0x1234, force unit 2 (N), torque unit 3 (N-m), 1 000 000 = 0x000F4240 twice, six uint16
    reply = H("12 34 02 03  00 0F 42 40  00 0F 42 40  00 01 00 02 00 03 12 34 FF FF 00 00")
    assert encode_calinfo_reply(info) == reply
    got = decode_calinfo_reply(reply)
    assert (got.force_unit, got.torque_unit, got.counts_per_force, got.counts_per_torque) == ("N", "N-m", 1e6, 1e6)
    assert got.scale_factors == (1, 2, 3, 0x1234, 0xFFFF, 0) and got.source == "readcalinfo"
    # lbf / lbf-in: codes 1 / 1; gf / kN-m: 6 / 6
    lbf = decode_calinfo_reply(H("12 34 01 01  00 00 03 E8  00 00 03 E8") + bytes(12))
    assert (lbf.force_unit, lbf.torque_unit, lbf.counts_per_force) == ("lbf", "lbf-in", 1000.0)
    assert encode_calinfo_reply(CalInfo("gf", "kN-m", 1, 1))[2:4] == H("06 06")


@pytest.mark.parametrize("reply,msg", [
    (bytes(23), "READCALINFO reply must be 24 bytes, got 23"),
    (bytes(25), "READCALINFO reply must be 24 bytes, got 25"),
    (H("12 35 02 03 00 0F 42 40 00 0F 42 40") + bytes(12), "READCALINFO reply header is 0x1235, expected 0x1234"),
    (H("12 34 00 03 00 0F 42 40 00 0F 42 40") + bytes(12), "force unit code 0 unknown; accepted 1..6"),
    (H("12 34 07 03 00 0F 42 40 00 0F 42 40") + bytes(12), "force unit code 7 unknown"),
    (H("12 34 02 00 00 0F 42 40 00 0F 42 40") + bytes(12), "torque unit code 0 unknown"),
    (H("12 34 02 07 00 0F 42 40 00 0F 42 40") + bytes(12), "torque unit code 7 unknown"),
    (H("12 34 02 03 00 00 00 00 00 0F 42 40") + bytes(12), r"counts per force/torque is zero \(0/1000000\)"),
    (H("12 34 02 03 00 0F 42 40 00 00 00 00") + bytes(12), r"counts per force/torque is zero \(1000000/0\)"),
])
def test_readcalinfo_reply_errors(reply, msg):
    with pytest.raises(ProtocolError, match=msg):
        decode_calinfo_reply(reply)


@pytest.mark.parametrize("cpf,cpt", [(0, 1), (1, 0), (-1, 1), (1, math.inf), (math.nan, 1)])
def test_calinfo_counts_must_be_positive_and_finite(cpf, cpt):
    with pytest.raises(ProtocolError, match="counts per force/torque must be positive and finite"):
        CalInfo("N", "N-m", cpf, cpt)


def test_calinfo_unit_without_a_code():
    # a unit footpad can convert but the box has no code for (if any): UnitError names the accepted ones
    with pytest.raises(UnitError):
        CalInfo("bogus", "N-m")
    info = CalInfo("N", "N-m", 1e6, 1e6)
    assert info.to_si([1e6, 0, 0, 0, 0, 2e6]).tolist() == [1.0, 0.0, 0.0, 0.0, 0.0, 2.0]
    assert info.to_counts([1e6, -1e6, 0, 0, 0, 0]).tolist() == [2**31 - 1, -(2**31), 0, 0, 0, 0]


# ---------------------------------------------------------- netftapi2.xml


def _xml(body: str) -> str:
    return f'<?xml version="1.0"?><netft>{body}</netft>'


def test_netftapi2_by_hand_and_round_trip():
    info = parse_netftapi2_xml(_xml("<cfgcpf>1000</cfgcpf><cfgcpt>2000</cfgcpt><scfgfu>lbf</scfgfu><scfgtu>lbf-in</scfgtu>"))
    assert (info.force_unit, info.torque_unit, info.counts_per_force, info.counts_per_torque, info.source) == (
        "lbf", "lbf-in", 1000.0, 2000.0, "http")
    # numeric unit codes when the strings are missing; bytes input
    info = parse_netftapi2_xml(_xml("<cfgcpf>5</cfgcpf><cfgcpt>6</cfgcpt><cfgfu>4</cfgfu><cfgtu>4</cfgtu>").encode())
    assert (info.force_unit, info.torque_unit) == ("kN", "N-mm")
    page = render_netftapi2_xml(CalInfo("kgf", "kgf-cm", 100, 200))
    assert "<cfgfu>5</cfgfu><cfgtu>5</cfgtu>" in page and "<cfgcpf>100</cfgcpf><cfgcpt>200</cfgcpt>" in page
    back = parse_netftapi2_xml(page)
    assert (back.force_unit, back.torque_unit, back.counts_per_force, back.counts_per_torque) == ("kgf", "kgf-cm", 100, 200)


@pytest.mark.parametrize("text,msg", [
    ("<netft><cfgcpf>", "netftapi2.xml is not valid XML"),
    (b'<?xml version="1.0" encoding="x-nope"?><netft/>', "netftapi2.xml is not valid XML: unknown encoding"),
    (_xml("<cfgcpt>1</cfgcpt><scfgfu>N</scfgfu><scfgtu>N-m</scfgtu>"), "has no <cfgcpf> field"),
    (_xml("<cfgcpf>1</cfgcpf><scfgfu>N</scfgfu><scfgtu>N-m</scfgtu>"), "has no <cfgcpt> field"),
    (_xml("<cfgcpf>one</cfgcpf><cfgcpt>1</cfgcpt>"), r"<cfgcpf> is not a number: 'one'"),
    (_xml("<cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><scfgtu>N-m</scfgtu>"), "no usable <scfgfu> or <cfgfu> unit field"),
    (_xml("<cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgfu>9</cfgfu><scfgtu>N-m</scfgtu>"), "no usable <scfgfu> or <cfgfu>"),
    (_xml("<cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><cfgfu>x</cfgfu><scfgtu>N-m</scfgtu>"), "no usable <scfgfu> or <cfgfu>"),
    (_xml("<cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><scfgfu>N</scfgfu>"), "no usable <scfgtu> or <cfgtu> unit field"),
    (_xml("<cfgcpf>1</cfgcpf><cfgcpt>1</cfgcpt><scfgfu>furlong</scfgfu><scfgtu>N-m</scfgtu>"), "netftapi2.xml: "),
    (_xml("<cfgcpf>0</cfgcpf><cfgcpt>1</cfgcpt><scfgfu>N</scfgfu><scfgtu>N-m</scfgtu>"), "must be positive and finite"),
])
def test_netftapi2_errors(text, msg):
    with pytest.raises(ProtocolError, match=msg):
        parse_netftapi2_xml(text)


def test_rdt_request_range_bounds_are_inclusive():
    assert encode_request(0xFFFF, 0xFFFFFFFF) == H("12 34 FF FF FF FF FF FF")
    assert encode_request(0, 0) == H("12 34 00 00 00 00 00 00")


def test_counts_to_si_in_other_units_by_hand():
    # 1000 counts per lbf, 500 counts per lbf-in: 2000 counts = 2 lbf = 2 x 4.44822161526 N,
    # 1000 counts = 2 lbf-in = 2 x 0.112984829028 N m
    info = CalInfo("lbf", "lbf-in", 1000, 500)
    w = info.to_si([2000, 0, 0, 0, 0, 1000])
    assert w[0] == pytest.approx(2 * 4.44822161526, rel=1e-12) and w[5] == pytest.approx(2 * 0.112984829028, rel=1e-12)
    assert info.to_si([1, 0, 0, 0, 0, 0]).dtype == float and info.to_si([1, 2, 3, 4, 5, 6]).shape == (6,)
    assert info.to_counts([4.44822161526, 0, 0, 0, 0, 0.112984829028]).tolist() == [1000, 0, 0, 0, 0, 500]
    assert info.to_counts([0.5 * 4.44822161526 / 1000, 0, 0, 0, 0, 0]).dtype == np.int64
    with pytest.raises(ValueError):
        info.counts_per_si[0] = 1.0  # read-only


def test_calinfo_reply_pads_scale_factors_with_zeros():
    reply = encode_calinfo_reply(CalInfo("N", "N-m", 1, 1, (7, 8)))
    assert reply[12:] == H("00 07 00 08") + bytes(8)


def test_netftapi2_namespaced_tags_and_render_fields():
    ns = '<netft xmlns="http://www.ati-ia.com/netft">'  # ElementTree names the tags "{uri}cfgcpf"
    info = parse_netftapi2_xml(ns + "<cfgcpf>10</cfgcpf><cfgcpt>20</cfgcpt>"
                               "<scfgfu>N</scfgfu><scfgtu>N-m</scfgtu></netft>")
    assert (info.counts_per_force, info.counts_per_torque) == (10.0, 20.0)
    page = render_netftapi2_xml(CalInfo(), rdt_rate=1000.4, buffer_size=3)
    assert "<cfgcalsel>0</cfgcalsel>" in page and "<runstat>0x00000000</runstat>" in page
    assert "<comrdtrate>1000</comrdtrate><comrdtbsiz>3</comrdtbsiz>" in page
    assert "<runstat>0x80000001</runstat>" in render_netftapi2_xml(CalInfo(), status=0x180000001, calsel=2)
    assert "<cfgcalsel>2</cfgcalsel>" in render_netftapi2_xml(CalInfo(), calsel=2)
    # the defaults: the box's 7000 Hz RDT rate, one record per datagram
    assert "<comrdtrate>7000</comrdtrate><comrdtbsiz>1</comrdtbsiz>" in render_netftapi2_xml(CalInfo())


def test_unknown_unit_code_messages_list_the_units():
    with pytest.raises(ProtocolError, match=r"force unit code 9 unknown; accepted 1..6 \(lbf, N, klbf, kN, kgf, gf\)"):
        decode_calinfo_reply(H("12 34 09 03 00 0F 42 40 00 0F 42 40") + bytes(12))
    with pytest.raises(ProtocolError, match=r"torque unit code 9 unknown; accepted 1..6 \(lbf-in, lbf-ft, N-m, N-mm, kgf-cm, kN-m\)"):
        decode_calinfo_reply(H("12 34 02 09 00 0F 42 40 00 0F 42 40") + bytes(12))


def test_rendered_page_defaults_are_the_box_factory_settings() -> None:
    """The emulated box's page, rendered with its defaults, advertises what a
    Net F/T ships with: RDT at 7000 Hz, RDT buffer size 1 (the mutants of
    those two defaults survived every other test)."""
    page = render_netftapi2_xml(CalInfo())
    assert "<comrdtrate>7000</comrdtrate><comrdtbsiz>1</comrdtbsiz>" in page
    assert "<runstat>0x00000000</runstat>" in page and "<cfgcalsel>0</cfgcalsel>" in page
