"""Rig output formats (FlyPT/SimTools strings, MOOG 6DOF2000E): their bytes against
decoders written here from the public descriptions (REFERENCE.md, "Rig and simulator wire
formats"), never the package's own; the MOOG command sequence; hostile bytes into every
new decoder."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from washout_sim.infra.config_error import ConfigError
from washout_sim.platform import load_platform
from washout_sim.realtime.names import SEND_FORMATS
from washout_sim.realtime.outputs import FORMATS, make_output
from washout_sim.realtime.packets import Command, PacketError
from washout_sim.realtime.rig.spec import parse_format_spec

GEOM = load_platform("default")
# the guarded stroke: the platform's limits less the guard's margin (platform/guard.py)
LO = GEOM.min_length_m + GEOM.guard_margin_m
HI = GEOM.max_length_m - GEOM.guard_margin_m


def cmd(lengths, pose=None, seq=0, flags=0) -> Command:
    pose = tuple(GEOM.neutral_pose) if pose is None else pose
    return Command(seq, 0.0, tuple(lengths), tuple(pose), flags)


def encoder(fmt: str, template: str | None = None, rate_hz: float | None = None):
    spec = parse_format_spec(fmt, FORMATS)
    return FORMATS[spec.name](spec, template, None, GEOM, rate_hz)


def test_the_cli_lists_exactly_the_registered_formats():
    assert tuple(SEND_FORMATS) == tuple(FORMATS)


# -- FlyPT / SimTools ------------------------------------------------------------------
def _counts(lengths, bits):
    """Actuator positions over the usable stroke, 0 .. 2^bits - 1 (REFERENCE.md)."""
    top = 2**bits - 1
    return [min(top, max(0, round((v - LO) / (HI - LO) * top))) for v in lengths]


def test_flypt_default_is_two_255_bytes_then_six_16_bit_big_endian_positions():
    L = [LO, HI, 0.5 * (LO + HI), LO + 0.25 * (HI - LO), LO - 1.0, HI + 1.0]
    data = encoder("flypt").encode(cmd(L))
    assert len(data) == 2 + 6 * 2
    assert data[:2] == b"\xff\xff"
    got = [int.from_bytes(data[2 + 2 * i : 4 + 2 * i], "big") for i in range(6)]
    assert got == [0, 65535, round(0.5 * 65535), round(0.25 * 65535), 0, 65535]


@pytest.mark.parametrize("bits", [8, 10, 12, 16, 20, 24])
@pytest.mark.parametrize("order", ["big", "little"])
def test_flypt_bit_widths_and_byte_orders(bits, order):
    rng = np.random.default_rng(bits)
    L = rng.uniform(LO, HI, 6)
    data = encoder(f"flypt:bits={bits},order={order}").encode(cmd(L))
    width = (bits + 7) // 8
    assert len(data) == 2 + 6 * width
    got = [int.from_bytes(data[2 + width * i : 2 + width * (i + 1)], order) for i in range(6)]
    assert got == _counts(L, bits)


def test_simtools_style_string_with_letters_and_10_bit_values():
    s = "[A<Axis1a>][B<Axis2a>][C<Axis3a>][D<Axis4a>][E<Axis5a>][F<Axis6a>]"
    L = np.linspace(LO, HI, 6)
    data = encoder("flypt:bits=10", template=s).encode(cmd(L))
    want = _counts(L, 10)
    # per axis: '[' letter, two bytes high first, ']'
    assert len(data) == 6 * 5
    for i in range(6):
        blk = data[5 * i : 5 * i + 5]
        assert blk[0:1] == b"[" and blk[1:2] == "ABCDEF"[i].encode() and blk[4:5] == b"]"
        assert (blk[2] << 8) | blk[3] == want[i]


def test_motion4sim_24_bit_string_with_trailing_text_and_line_end():
    s = "<255><255><Axis1a><Axis2a><Axis3a><Axis4a><Axis5a><Axis6a>000000<10><13>"
    L = np.linspace(LO, HI, 6)[::-1]
    data = encoder("flypt:bits=24", template=s).encode(cmd(L))
    assert data[:2] == b"\xff\xff" and data[-8:] == b"000000\n\r" and len(data) == 2 + 18 + 8
    got = [int.from_bytes(data[2 + 3 * i : 5 + 3 * i], "big") for i in range(6)]
    assert got == _counts(L, 24)


def test_flypt_decimal_values_are_ascii_digits():
    L = np.linspace(LO, HI, 6)
    data = encoder("flypt:values=decimal,bits=12,string=X<Axis1a>,<Axis6a>\\n").encode(cmd(L))
    want = _counts(L, 12)
    assert data == f"X{want[0]},{want[5]}\n".encode("ascii")


def test_flypt_pose_axes_are_displacements_over_the_pose_range():
    from washout_sim.platform.envelope import DOFS, envelope

    env = envelope(GEOM, margin_m=GEOM.guard_margin_m)
    r = [max(-env[d][0], env[d][1]) for d in DOFS]
    d = [0.5 * r[0], -r[1], 0.0, 2 * r[3], -0.25 * r[4], 0.0]
    pose = np.asarray(GEOM.neutral_pose) + d
    data = encoder("flypt:axes=pose").encode(cmd(GEOM.neutral_lengths_m, pose))
    got = [int.from_bytes(data[2 + 2 * i : 4 + 2 * i], "big") for i in range(6)]
    want = [min(65535, max(0, round((d[i] + r[i]) / (2 * r[i]) * 65535))) for i in range(6)]
    assert got == want
    assert got[2] == got[5] == round(0.5 * 65535)  # neutral is the middle


def test_flypt_inverted_axes_count_from_the_top():
    L = np.linspace(LO, HI, 6)
    data = encoder("flypt:bits=12,invert=1/4").encode(cmd(L))
    got = [int.from_bytes(data[2 + 2 * i : 4 + 2 * i], "big") for i in range(6)]
    want = _counts(L, 12)
    assert got == [4095 - want[0], *want[1:3], 4095 - want[3], *want[4:]]
    with pytest.raises(ConfigError, match="invert: must be axis numbers 1..6"):
        encoder("flypt:invert=1/7")


def test_flypt_a_non_finite_value_repeats_the_last_one_sent():
    enc = encoder("flypt")
    L = np.linspace(LO, HI, 6)
    first = enc.encode(cmd(L))
    assert enc.encode(cmd([math.nan] * 6)) == first


@pytest.mark.parametrize(
    ("fmt", "template", "why"),
    [
        ("flypt", "<256><Axis1a>", "not a byte"),
        ("flypt", "<Axis7a>", "neither <N>"),
        ("flypt", "<255><255>", "no axis token"),
        ("flypt", "é<Axis1a>", "printable ASCII"),
        ("flypt:bits=7", None, "bits: must be within 8..24"),
        ("flypt:bits=25", None, "bits: must be within 8..24"),
        ("flypt:order=middle", None, "order: must be one of big, little"),
        ("flypt:speed=1", None, "unknown option"),
        ("flypt:bits", None, "is not key=value"),
        ("nope", None, "unknown format"),
        ("moog:mode=pose", None, "mode: must be one of dof, length"),
        ("moog", "<Axis1a>", "only with --send-format text or flypt"),
    ],
)
def test_bad_formats_are_one_config_error_at_start_up(fmt, template, why):
    with pytest.raises(ConfigError, match=why):
        make_output("udp://127.0.0.1:9", fmt, template, None, GEOM, 120.0)


def test_a_format_without_send_and_a_bad_listen_format_are_refused():
    from washout_sim.realtime.rig.decoders import listen_decoder

    with pytest.raises(ConfigError, match="needs --send"):
        make_output(None, "moog", None, None, GEOM, 120.0)
    assert make_output(None, None, None, None, GEOM, 120.0) is None
    with pytest.raises(ConfigError, match="--format: unknown format 'nope'"):
        listen_decoder("nope")


def test_a_rig_rate_must_divide_the_loop_rate():
    out = make_output("udp://127.0.0.1:9", "flypt:rate=60", None, None, GEOM, 120.0)
    assert out.every == 2
    out.close()
    with pytest.raises(ConfigError, match="rate 50 Hz is not the loop's 120 Hz divided"):
        make_output("udp://127.0.0.1:9", "flypt:rate=50", None, None, GEOM, 120.0)
    # the MOOG's own 60 Hz by default: a 100 Hz loop cannot be decimated to it
    with pytest.raises(ConfigError, match="rate 60 Hz is not the loop's 100 Hz divided"):
        make_output("udp://127.0.0.1:9", "moog", None, None, GEOM, 100.0)
    out = make_output("udp://127.0.0.1:9", "moog:rate=50", None, None, GEOM, 100.0)
    assert out.every == 2 and out.rig_rate_hz == 50.0
    out.sender.close()


# -- MOOG 6DOF2000E ----------------------------------------------------------------------
# REFERENCE.md: command words and the 32-byte big-endian packet
WORD = {"DISABLE": 220, "PARK": 210, "ENGAGE": 180, "LENGTH_MODE": 172, "DOF_MODE": 170,
        "NEW_POSITION": 130}  # fmt: skip


def moog_decode(data: bytes):
    """uint32 command word, six float32, a spare 32-bit field: big-endian, 32 bytes."""
    assert len(data) == 32
    word = int.from_bytes(data[0:4], "big")
    vals = [struct.unpack(">f", data[4 + 4 * i : 8 + 4 * i])[0] for i in range(6)]
    return word, vals, data[28:32]


def feedback(state: int) -> bytes:
    return state.to_bytes(4, "big") + bytes(36)


def test_moog_dof_mode_packet_axis_order_and_units():
    enc = encoder("moog:feedback=off", rate_hz=60.0)
    pose = np.asarray(GEOM.neutral_pose) + [0.05, -0.03, 0.02, 0.1, -0.2, 0.3]
    packets = [enc.encode(cmd(GEOM.neutral_lengths_m, pose)) for _ in range(3)]
    words = [moog_decode(p)[0] for p in packets]
    assert words == [WORD["DOF_MODE"], WORD["ENGAGE"], WORD["NEW_POSITION"]]
    _, v, spare = moog_decode(packets[2])
    # roll, pitch, heave, surge, yaw, lateral; rad and m; heave from neutral (z down)
    want = np.float32([0.1, -0.2, 0.02, 0.05, 0.3, -0.03])
    np.testing.assert_array_equal(np.float32(v), want)
    assert spare == bytes(4)
    assert moog_decode(packets[1])[1] == [0.0] * 6  # engage at neutral


def test_moog_length_mode_sends_extensions_above_the_stroke_bottom():
    enc = encoder("moog:mode=length,feedback=off", rate_hz=60.0)
    L = np.linspace(LO, HI, 6)
    words, vals = zip(*[moog_decode(enc.encode(cmd(L)))[:2] for _ in range(3)], strict=True)
    assert words == (WORD["LENGTH_MODE"], WORD["ENGAGE"], WORD["NEW_POSITION"])
    np.testing.assert_array_equal(np.float32(vals[2]), np.float32(L - GEOM.min_length_m))


def test_moog_sequence_waits_for_engaged_and_parks_until_idle():
    enc = encoder("moog", rate_hz=60.0)
    c = cmd(GEOM.neutral_lengths_m)
    w = [moog_decode(enc.encode(c))[0] for _ in range(3)]
    assert w == [WORD["DOF_MODE"], WORD["ENGAGE"], WORD["ENGAGE"]]  # no answer: no motion
    enc.feedback(feedback(1))  # idle
    assert moog_decode(enc.encode(c))[0] == WORD["ENGAGE"]
    enc.feedback(feedback(3))  # engaged
    assert [moog_decode(enc.encode(c))[0] for _ in range(2)] == [WORD["NEW_POSITION"]] * 2
    closing = enc.closing()
    assert [moog_decode(next(closing))[0] for _ in range(3)] == [WORD["PARK"]] * 3
    enc.feedback(feedback(1))  # idle: parked
    assert [moog_decode(p)[0] for p in closing] == [WORD["DISABLE"]]
    assert enc.failure() is None


def test_moog_a_fault_reported_stops_new_positions():
    enc = encoder("moog", rate_hz=60.0)
    c = cmd(GEOM.neutral_lengths_m)
    enc.encode(c), enc.feedback(feedback(3))
    assert moog_decode(enc.encode(c))[0] == WORD["NEW_POSITION"]
    enc.feedback(feedback(8))
    assert {moog_decode(enc.encode(c))[0] for _ in range(5)} == {WORD["PARK"]}
    assert "fault" in enc.failure()


def test_moog_never_engaged_is_a_failure_named():
    enc = encoder("moog", rate_hz=60.0)
    for _ in range(5):
        enc.encode(cmd(GEOM.neutral_lengths_m))
    assert "never reported itself engaged" in enc.failure()
    # a rig that never answered is not waited on for its idle state: one second of PARK
    words = [moog_decode(p)[0] for p in enc.closing()]
    assert words == [WORD["PARK"]] * 60 + [WORD["DISABLE"]]


# -- hostile bytes into every new decoder --------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80))
def test_hostile_bytes_into_the_rig_decoders_raise_only_packet_errors(data):
    from washout_sim.realtime.rig.decoders import listen_decoder

    for fmt in ("flypt", "flypt:values=decimal,string=[A<Axis1a>]", "moog", "moog:mode=length"):
        dec = listen_decoder(fmt)
        try:
            dec.row(0.0, data)
        except PacketError:
            pass
    enc = encoder("moog", rate_hz=60.0)
    enc.feedback(data)  # a malformed answer is counted, never raised
    assert enc.malformed_feedback + enc.feedback_packets == 1


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_hostile_flypt_strings_are_a_config_error_or_a_bounded_encoder(text):
    try:
        enc = encoder("flypt", template=text)
    except ConfigError:
        return
    data = enc.encode(cmd(GEOM.neutral_lengths_m))
    assert len(data) <= enc.max_bytes
