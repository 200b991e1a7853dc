"""Packet formats: the binary command (read back by an independent layout), the text
template, the input parsers under hostile bytes, UDP addresses."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import (
    FAULT,
    LIMITED,
    PARKED,
    Command,
    CueSample,
    PacketError,
    decode_binary,
    encode_binary,
    parse_csv_packet,
    parse_jsbsim_packet,
)
from washout_sim.realtime.template import TextTemplate, ValueRanges
from washout_sim.realtime.udp import parse_udp_url


def independent_decode(data: bytes) -> dict:
    """The layout the README documents, field by field at its offsets (not our Struct)."""
    assert len(data) == 116
    return {
        "magic": data[0:4],
        "version": int.from_bytes(data[4:6], "little"),
        "flags": int.from_bytes(data[6:8], "little"),
        "seq": int.from_bytes(data[8:12], "little"),
        "t": struct.unpack_from("<d", data, 12)[0],
        "lengths": struct.unpack_from("<6d", data, 20),
        "pose": struct.unpack_from("<6d", data, 68),
    }


def test_binary_packet_has_the_documented_layout():
    c = Command(7, 1.25, (1.1, 1.2, 1.3, 1.4, 1.5, 1.6), (0.01, -0.02, -0.97, 0.1, -0.2, 0.3),
                PARKED | FAULT)  # fmt: skip
    d = independent_decode(encode_binary(c))
    assert d == {
        "magic": b"WSIM",
        "version": 1,
        "flags": 5,
        "seq": 7,
        "t": 1.25,
        "lengths": (1.1, 1.2, 1.3, 1.4, 1.5, 1.6),
        "pose": (0.01, -0.02, -0.97, 0.1, -0.2, 0.3),
    }
    assert (PARKED, LIMITED, FAULT) == (1, 2, 4)
    assert decode_binary(encode_binary(c)) == c


@given(st.binary(max_size=200))
def test_decoding_hostile_bytes_is_a_packet_error_or_a_command(data):
    try:
        c = decode_binary(data)
    except PacketError:
        return
    assert data[:4] == b"WSIM" and isinstance(c, Command)


def test_text_template_scales_to_the_user_range_and_parses_back():
    tpl = TextTemplate("L{l1:.1f},{l2:.1f},{l3:.1f},{l4:.1f},{l5:.1f},{l6:.1f}\\n",
                       ValueRanges((1.0, 1.5), 3.0, (0.0, 1000.0)))  # fmt: skip
    c = Command(0, 0.0, (1.0, 1.5, 1.25, 1.1, 1.4, 1.0005), (0.0,) * 6, 0)
    text = tpl.encode(c).decode()
    assert text.endswith("\n") and text.startswith("L")
    assert [float(v) for v in text[1:].split(",")] == [0.0, 1000.0, 500.0, 200.0, 800.0, 1.0]


def test_bad_templates_and_ranges_are_config_errors():
    with pytest.raises(ConfigError, match="--template"):
        TextTemplate("{l7}", ValueRanges((1.0, 1.5), 3.0))
    with pytest.raises(ConfigError, match="--template"):
        TextTemplate("{l1:.4q}", ValueRanges((1.0, 1.5), 3.0))
    with pytest.raises(ConfigError, match="--scale-range"):
        TextTemplate("{l1}", ValueRanges((1.0, 1.5), 3.0, (5.0, 5.0)))


def test_csv_packet_columns_and_units():
    s = parse_csv_packet(b"1.5,0.1,-0.2,-9.8,0.01,0.02,0.03\n")
    assert s.t_s == 1.5
    np.testing.assert_array_equal(s.f_A, [0.1, -0.2, -9.8])
    np.testing.assert_array_equal(s.w_A, [0.01, 0.02, 0.03])
    assert np.isnan(s.attitude).all()
    s = parse_csv_packet(b"2,0,0,-9.8,0,0,0,0.1,0.2,0.3")
    np.testing.assert_array_equal(s.attitude, [0.1, 0.2, 0.3])
    # a non-finite cue is a fault of the host (parks), not a malformed packet
    assert math.isnan(parse_csv_packet(b"3,nan,0,-9.8,0,0,0").f_A[0])
    for bad in (b"", b"1,2,3", b"t,f_x,f_y,f_z,p,q,r", b"nan,0,0,-9.8,0,0,0", b"\xff\xfe"):
        with pytest.raises(PacketError):
            parse_csv_packet(bad)


def test_jsbsim_packet_converts_feet_to_metres():
    # time, a-pilot x y z (ft/s^2), p q r (rad/s), phi theta psi (rad)
    s = parse_jsbsim_packet(b"0.5, 1, -2, -32.174, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03\n")
    np.testing.assert_allclose(s.f_A, [0.3048, -0.6096, -32.174 * 0.3048])
    np.testing.assert_array_equal(s.w_A, [0.1, 0.2, 0.3])
    with pytest.raises(PacketError):
        parse_jsbsim_packet(b"<LABELS>,Time,a-pilot-x")


@given(st.binary(max_size=300))
def test_hostile_input_packets_never_raise_anything_else(data):
    for parse in (parse_csv_packet, parse_jsbsim_packet):
        try:
            s = parse(data)
        except PacketError:
            continue
        assert isinstance(s, CueSample) and math.isfinite(s.t_s)


@pytest.mark.parametrize(
    "url", ["127.0.0.1:5000", "tcp://127.0.0.1:5000", "udp://127.0.0.1", "udp://:5000",
            "udp://127.0.0.1:99999", "udp://127.0.0.1:5000/x"],
)  # fmt: skip
def test_bad_udp_addresses_are_config_errors(url):
    with pytest.raises(ConfigError, match="--send"):
        parse_udp_url(url, "--send")


def test_udp_address():
    assert parse_udp_url("udp://127.0.0.1:4123", "--send") == ("127.0.0.1", 4123)
