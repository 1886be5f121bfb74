"""LS7366R driver: register encodings at their boundaries, status bits one by
one, configuration errors and the adapters' defaults, against the datasheet.

Written against the survivors of ``python tools/mutation.py --module ls7366``
(docs/testing.md).  Expected bytes and values are written out from the
LS7366R datasheet (instruction byte B7-B6 operation, B5-B3 register, B2-B0
don't care; STR bits CY BW CMP IDX CEN PLS U/D S from B7 to B0; registers
MSB first) and the FT232H / spidev conventions; error messages are matched
whole.
"""

from __future__ import annotations

import re
import sys
import types

import pytest

from footpad.drivers import ls7366
from footpad.drivers.ls7366 import (
    LS7366R,
    CounterConfig,
    CycleMode,
    IndexMode,
    PyFtdiPort,
    QuadratureMode,
    SpidevPort,
    Status,
)
from footpad.errors import CommandError, LinkError


def whole(text: str) -> str:
    return "^" + re.escape(text) + "$"


class RecordingPort:
    """Records MOSI lists; answers from a queue of canned MISO lists."""

    def __init__(self, replies=None):
        self.sent: list[list[int]] = []
        self.replies = list(replies or [])

    def xfer2(self, data):
        self.sent.append(list(data))
        return self.replies.pop(0) if self.replies else [0] * len(data)


# ------------------------------------------------------------ instruction byte


@pytest.mark.parametrize("byte, op, reg", [
    (0x4F, 0x40, 0x08),  # 01 001 111: RD MDR0, B2-B0 set
    (0xE1, 0xC0, 0x20),  # 11 100 001: LOAD CNTR
    (0xEF, 0xC0, 0x28),  # 11 101 111: LOAD OTR
    (0x3F, 0x00, 0x38),  # 00 111 111: CLR, register code 111 (none on the chip)
    (0xFF, 0xC0, 0x38),
    (0x07, 0x00, 0x00),
])
def test_instruction_fields_ignore_b2_to_b0(byte, op, reg):
    assert ls7366.decode_instruction(byte) == (op, reg)


# ------------------------------------------------------------ register values


@pytest.mark.parametrize("value, width, data", [
    (255, 1, [0xFF]), (-128, 1, [0x80]), (-1, 1, [0xFF]),
    (65535, 2, [0xFF, 0xFF]), (-32768, 2, [0x80, 0x00]), (-2, 2, [0xFF, 0xFE]),
    (0x123456, 3, [0x12, 0x34, 0x56]), (-(1 << 23), 3, [0x80, 0x00, 0x00]),
    (0xFFFFFFFF, 4, [0xFF, 0xFF, 0xFF, 0xFF]), (-(1 << 31), 4, [0x80, 0, 0, 0]),
])
def test_encode_value_at_the_ends_of_each_width(value, width, data):
    assert ls7366.encode_value(value, width) == data


@pytest.mark.parametrize("value, width", [(256, 1), (-129, 1), (65536, 2), (-32769, 2), (1 << 24, 3),
                                          (1 << 32, 4), (-(1 << 31) - 1, 4)])
def test_encode_value_refuses_what_does_not_fit(value, width):
    with pytest.raises(CommandError, match=whole(f"value {value} does not fit a {width}-byte LS7366R register")):
        ls7366.encode_value(value, width)


def test_decode_value_signed_by_default_and_unsigned_on_request():
    assert ls7366.decode_value([0xFF, 0xFF]) == -1
    assert ls7366.decode_value([0xFF, 0xFF], signed=False) == 65535
    assert ls7366.decode_value([0x80], signed=False) == 128
    assert ls7366.decode_value([0x7F, 0xFF]) == 32767
    assert ls7366.decode_value([]) == 0 and ls7366.decode_value([], signed=False) == 0


def test_to_signed_keeps_only_the_register_width():
    assert ls7366.to_signed(0x1FF, 1) == -1  # the ninth bit is not part of a 1-byte register
    assert ls7366.to_signed(0x17F, 1) == 127
    assert ls7366.to_signed(0x1_8000_0000, 4) == -(1 << 31)


def test_unsigned_driver_reads_cntr_and_otr_unsigned():
    port = RecordingPort([[0, 0xFF, 0xFF, 0xFF, 0xFE], [0, 0x80, 0x00, 0x00, 0x01]])
    chip = LS7366R(port, signed=False)
    assert chip.read_count() == 0xFFFFFFFE
    assert chip.read_otr() == 0x80000001
    assert port.sent == [[0x60, 0, 0, 0, 0], [0x68, 0, 0, 0, 0]]


def test_read_otr_decodes_every_data_byte():
    port = RecordingPort([[0x00, 0x12, 0x34]])
    chip = LS7366R(port, CounterConfig(width=2))
    assert chip.read_otr() == 0x1234
    assert port.sent == [[0x68, 0, 0]]


def test_read_config_reads_mdr0_then_mdr1():
    # MDR0 0x13 = 00 01 00 11: x4, free run, index loads CNTR; MDR1 0x22 = flag on CMP, 2-byte counter
    port = RecordingPort([[0, 0x13], [0, 0x22]])
    cfg = LS7366R(port).read_config()
    assert port.sent == [[0x48, 0], [0x50, 0]]
    assert cfg == CounterConfig(quadrature=QuadratureMode.X4, cycle=CycleMode.FREE_RUN, index=IndexMode.LOAD_CNTR,
                                width=2, flag_on_cmp=True)


def test_a_port_answering_none_is_a_link_error():
    class Silent:
        def xfer2(self, data):
            return None

    with pytest.raises(LinkError, match=whole("LS7366R SPI transfer of 2 bytes returned 0 bytes")):
        LS7366R(Silent()).read_status()


# ------------------------------------------------------------ STR


@pytest.mark.parametrize("bit, name", [(7, "carry"), (6, "borrow"), (5, "compare"), (4, "index"),
                                       (3, "count_enabled"), (2, "power_loss"), (1, "up"), (0, "negative")])
def test_each_status_bit_alone(bit, name):
    flags = ("carry", "borrow", "compare", "index", "count_enabled", "power_loss", "up", "negative")
    s = Status.from_byte(1 << bit)
    assert {f: getattr(s, f) for f in flags} == {f: f == name for f in flags}
    assert s.raw == 1 << bit


def test_status_byte_range():
    s = Status.from_byte(0xFF)
    assert s.raw == 0xFF and s.carry and s.negative
    for bad in (256, -1):
        with pytest.raises(CommandError, match=whole(f"STR is one byte, got {bad}")):
            Status.from_byte(bad)


# ------------------------------------------------------------ configuration errors


@pytest.mark.parametrize("kw, text", [
    ({"quadrature": 7}, "LS7366R quadrature mode 7 not accepted; use one of non_quadrature, x1, x2, x4"),
    ({"cycle": 4}, "LS7366R cycle mode 4 not accepted; use one of free_run, single_cycle, range_limit, modulo_n"),
    ({"index": "reset"}, "LS7366R index mode 'reset' not accepted; use one of disabled, load_cntr, reset_cntr, "
                         "load_otr"),
])
def test_bad_mode_names_the_field_and_the_accepted_modes(kw, text):
    with pytest.raises(CommandError, match=whole(text)):
        CounterConfig(**kw)


def test_from_dict_mode_names_are_case_insensitive_for_every_mode():
    cfg = CounterConfig.from_dict({"quadrature": "X2", "cycle": "Modulo_N", "index": "reset_cntr"})
    assert (cfg.quadrature, cfg.cycle, cfg.index) == (QuadratureMode.X2, CycleMode.MODULO_N, IndexMode.RESET_CNTR)
    assert cfg.mdr0() == 0b0010_1110  # index 10, cycle 11, quadrature 10


@pytest.mark.parametrize("key, value, accepted", [
    ("cycle", "wrap", "free_run, single_cycle, range_limit, modulo_n"),
    ("index", "latch", "disabled, load_cntr, reset_cntr, load_otr"),
])
def test_from_dict_bad_mode_names_the_key_and_the_accepted_names(key, value, accepted):
    with pytest.raises(CommandError, match=whole(f"LS7366R {key} = {value!r} not accepted; use one of {accepted}")):
        CounterConfig.from_dict({key: value})


def test_from_dict_unknown_keys_list_every_accepted_key():
    accepted = ("counting_enabled, cycle, filter_div2, flag_on_bw, flag_on_cmp, flag_on_cy, flag_on_idx, index, "
                "index_synchronous, quadrature, width")
    with pytest.raises(CommandError, match=whole(f"LS7366R config: unknown key(s) mode, widht; accepted: {accepted}")):
        CounterConfig.from_dict({"widht": 2, "mode": "x4", "width": 2})


# ------------------------------------------------------------ adapters' defaults


def _fake_libraries(monkeypatch, calls):
    class SpiDev:
        def open(self, bus, device):
            calls.append(("open", bus, device))

    class SpiController:
        def configure(self, url):
            calls.append(("configure", url))

        def get_port(self, cs, freq, mode):
            calls.append(("get_port", cs, freq, mode))
            return object()

        def terminate(self):
            calls.append(("terminate",))

    monkeypatch.setitem(sys.modules, "spidev", types.SimpleNamespace(SpiDev=SpiDev))
    monkeypatch.setitem(sys.modules, "pyftdi", types.ModuleType("pyftdi"))
    monkeypatch.setitem(sys.modules, "pyftdi.spi", types.SimpleNamespace(SpiController=SpiController))


def test_adapter_defaults_are_spidev0_0_and_ft232h_cs0_at_1_mhz(monkeypatch):
    calls: list[tuple] = []
    _fake_libraries(monkeypatch, calls)
    sp = SpidevPort()
    assert sp._spi.mode == 0 and sp._spi.max_speed_hz == 1_000_000
    PyFtdiPort()
    assert calls == [("open", 0, 0), ("configure", "ftdi://ftdi:232h/1"), ("get_port", 0, 1e6, 0)]


def test_closing_a_wrapped_ftdi_port_releases_nothing():
    PyFtdiPort(port=object()).close()  # no controller was opened: nothing to terminate, no error


def test_missing_library_messages_whole(monkeypatch):
    monkeypatch.setitem(sys.modules, "spidev", None)
    monkeypatch.setitem(sys.modules, "pyftdi", None)
    monkeypatch.setitem(sys.modules, "pyftdi.spi", None)
    with pytest.raises(LinkError, match=whole("SpidevPort needs the 'spidev' package (pip install spidev) on Linux")):
        SpidevPort()
    with pytest.raises(LinkError, match=whole("PyFtdiPort needs the 'pyftdi' package (pip install pyftdi)")):
        PyFtdiPort()
