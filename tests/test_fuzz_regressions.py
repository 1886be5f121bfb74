"""Regression tests of what fuzz/ and the fault injection found (docs/reliability.md lists them).

Each input below made a parser raise something other than a FootpadError (a crash by
fuzz/targets.py's contract) or made a driver misbehave; each is fixed in the decoder."""

from __future__ import annotations

import re
import struct
import sys
from pathlib import Path

import pytest

from footpad.backends.direct_config import DirectConfig
from footpad.drivers.netft.atical import parse_cal
from footpad.drivers.netft.calinfo import CalInfo, parse_netftapi2_xml
from footpad.drivers.netft.client import RESYNC_AFTER, RESYNC_RECORDS, NetFT
from footpad.drivers.netft.rdt import RdtRecord, encode_records
from footpad.errors import CalFileError, CommandError, ConfigError, FootpadError, ProtocolError, SpecError, URLError
from footpad.model.spec import load_spec
from footpad.tools.setup_file import load_setup

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "direct_lab.toml"


# fuzz target netftapi2_xml / atical: an unknown encoding in the XML declaration raised LookupError
@pytest.mark.parametrize("enc, words", [("utf-f-8", "unknown encoding"), ("utf-7", "multi-byte")])
def test_netftapi2_xml_bad_encoding_is_a_protocol_error(enc, words):
    with pytest.raises(ProtocolError, match=words):
        parse_netftapi2_xml(f'<?xml version="1.0" encoding="{enc}"?><netft><cfgcpf>1</cfgcpf></netft>'.encode())


@pytest.mark.parametrize("enc, words", [("ut8", "unknown encoding"), ("utf-7", "multi-byte")])
def test_cal_file_bad_encoding_is_a_cal_file_error(enc, words):
    with pytest.raises(CalFileError, match=words):
        parse_cal(f'<?xml version="1.0" encoding="{enc}"?><FTSensor/>'.encode())


# fuzz targets setup_toml / lab_toml / spec_toml: a file that is not UTF-8 raised UnicodeDecodeError
def test_non_utf8_files_are_footpad_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_setup(bad)
    with pytest.raises(URLError, match="not UTF-8"):
        DirectConfig.from_toml(bad)
    with pytest.raises(SpecError, match="not UTF-8"):
        load_spec(bad)
    setup = tmp_path / "setup.toml"
    setup.write_text(f'[right]\nurl = "sim://right"\nspec = "{bad.name}"\n')
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_setup(setup)


# fuzz target lab_toml: an unknown key in a [counters.<joint>] table raised TypeError (CounterPort(**entry))
def test_lab_file_unknown_counter_port_key(tmp_path):
    lab = tmp_path / "lab.toml"
    lab.write_text(EXAMPLE.read_text().replace("[counters.d1]\nbus = 0", "[counters.d1]\ndigital_out_address = 0"))
    with pytest.raises(URLError, match="counters.d1: unknown key"):
        DirectConfig.from_toml(lab)


@pytest.mark.parametrize("text", ['emulation = 3\n', 'period = "fast"\n', 'channels = "all"\n',
                                  '[counters]\nd1 = 5\n', '[netft]\nenabled = true\nstale_timeout = []\n'])
def test_lab_file_values_of_the_wrong_kind(tmp_path, text):
    lab = tmp_path / "lab.toml"
    lab.write_text('spec = "right"\n' + text)
    with pytest.raises(FootpadError):  # URLError / CommandError naming the key, never a TypeError
        DirectConfig.from_toml(lab)


# fuzz target lab_toml (2026-12-22): an [escon] value of the wrong kind (a dotted key makes a table,
# a quoted number a string, true a bool) raised TypeError from the ESCON maps' range checks, or (the
# monitor range) was accepted and failed at the first status read
@pytest.mark.parametrize("line, msg", [
    ("monitor_volts_range.7 = 0", "ESCON monitor volts_range must be a number, got {'7': 0}"),
    ('voltage_range = "10"', "ESCON voltage_range must be a number, got '10'"),
    ("duty_min = []", "ESCON duty_min must be a number, got []"),
    ("peak = true", "current limits: peak must be a number, got True"),
    ('current_range = "5"', "ESCON current_range must be a number, got '5'"),  # the spec-derived defaults
    ('continuous = "4"', "ESCON continuous must be a number, got '4'"),       # compute with these two
])
def test_lab_file_escon_values_of_the_wrong_kind(tmp_path, line, msg):
    lab = tmp_path / "lab.toml"
    lab.write_text('spec = "right"\n[escon]\n' + line + "\n")
    cfg = DirectConfig.from_toml(lab)
    joints = list(cfg.channels.amplifier_joints())
    assert joints
    for j in joints:
        with pytest.raises(CommandError, match="^" + re.escape(msg) + "$"):
            cfg.escon_config(j)


# fuzz target setup_toml (2026-12-22): spec = "~user/..." for a user that does not exist raised
# RuntimeError ("Could not determine home directory") from Path.expanduser in tools/setup_file.py;
# it is a ConfigError naming the key now.
def test_setup_file_spec_path_of_an_unknown_user_is_a_config_error(tmp_path):
    setup = tmp_path / "setup.toml"
    setup.write_text('[left]\nurl = "sim://left"\nspec = "~nosuchuser-footpad/spec.toml"\n')
    with pytest.raises(ConfigError, match="left.spec.*cannot expand"):
        load_setup(setup)
    with pytest.raises(ConfigError, match="cannot expand the setup file path"):
        load_setup("~nosuchuser-footpad/setup.toml")


# fault injection (netft_flood, soak run): one stray datagram with a far-ahead ft_sequence made every
# real record "out of order" (ignored) for up to 2**31 samples: the client went blind
def test_client_resyncs_after_a_stray_far_ahead_datagram():
    ft = NetFT("127.0.0.1", 9, calinfo=CalInfo())
    try:
        t = 100.0
        for k in range(10):
            ft.feed(encode_records([RdtRecord(k + 1, 7 * k, 0, (k, 0, 0, 0, 0, 0))]), t)
            t += 0.001
        ft.feed(encode_records([RdtRecord(999, 2**31 - 5, 0, (0,) * 6)]), t)  # the stray
        for k in range(10, 10 + 2 * RESYNC_RECORDS + int(RESYNC_AFTER / 0.001) + 5):
            t += 0.001
            ft.feed(encode_records([RdtRecord(k + 1, 7 * k, 0, (k, 0, 0, 0, 0, 0))]), t)
        s = ft.stats
        assert s.resyncs == 1
        assert ft._sample().counts[0] == k  # following the real stream again (the latest sample)
        assert s.out_of_order < int(RESYNC_AFTER / 0.001) + RESYNC_RECORDS + 2
    finally:
        ft.close()
