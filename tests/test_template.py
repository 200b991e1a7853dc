"""Text templates are data: a closed grammar checked at start-up, a packet length known
before any motion, never Python's format language at run time; hostile templates through
the CLI (``live`` and ``fly --realtime --send``) are one line and exit 2."""

from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT, run_cli
from washout_sim.infra.config_error import ConfigError
from washout_sim.platform import load_platform
from washout_sim.realtime.packets import Command
from washout_sim.realtime.template import (
    DEFAULT_TEMPLATE,
    FIELDS,
    MAX_DATAGRAM,
    MAX_PRECISION,
    MAX_WIDTH,
    T_MAX_S,
    TextTemplate,
    ValueRanges,
)
from washout_sim.record.reader import read_run

GEOM = load_platform("default")
RANGES = ValueRanges.of(GEOM)
RANGES_16BIT = ValueRanges.of(GEOM, (0.0, 65535.0))
RANGES_HUGE = ValueRanges.of(GEOM, (-1e308, 1e308))


def cmd(lengths=(1.1,) * 6, pose=(0.0,) * 6, seq=0, t=0.0, flags=0) -> Command:
    return Command(seq, t, tuple(lengths), tuple(pose), flags)


# -- what a template sends --------------------------------------------------------------


def test_the_default_template_is_the_documented_string():
    tpl = TextTemplate(DEFAULT_TEMPLATE, RANGES)
    assert tpl.encode(cmd((1.1, 1.2, 1.25, 1.15, 1.01, 1.29))) == (
        b"L1.1000,1.2000,1.2500,1.1500,1.0100,1.2900\n"
    )
    assert tpl.max_bytes == len("L") + 5 + 6 * len("-1.2910") + 1  # 6 fields, 5 commas, \n


def test_every_field_and_spec_kind_formats_as_python_would():
    tpl = TextTemplate("S{seq:08x}|{flags:#b}|{t:.3f}|{x:+.2e}|{y:>9.3f}|{z:=+10.4f}|"
                       "{roll:.3g}|{pitch}|{yaw:*^9.2f}|{l6:06.1f}\\r\\n", RANGES)  # fmt: skip
    c = cmd((1.1, 1.1, 1.1, 1.1, 1.1, 1.2), (0.01, -0.02, -1.1, 0.1, -0.25, 0.3), 255, 1.25, 5)
    got = tpl.encode(c).decode("ascii")
    want = (f"S{255:08x}|{5:#b}|{1.25:.3f}|{0.01:+.2e}|{-0.02:>9.3f}|{-1.1:=+10.4f}|"
            f"{0.1:.3g}|{-0.25}|{0.3:*^9.2f}|{1.2:06.1f}\r\n")  # fmt: skip
    assert got == want


def test_literal_braces_and_escapes():
    tpl = TextTemplate("{{{l1:.1f}}}\\t{{seq}}", RANGES)
    assert tpl.encode(cmd()) == b"{1.1}\t{seq}"


def test_values_outside_their_range_are_brought_inside():
    tpl = TextTemplate("{l1:.3f} {l2:.3f} {seq} {t:.0f} {x:.3f} {yaw:.4f} {flags}", RANGES)
    c = cmd((5.0, -3.0, 1.1, 1.1, 1.1, 1.1), (1e300, 0, 0, 0, 0, 2 * math.pi + 0.1), 2**32 + 3,
            1e300, 2**16 + 1)  # fmt: skip
    f = tpl.encode(c).decode().split()
    assert f[:2] == [f"{GEOM.max_length_m:.3f}", f"{GEOM.min_length_m:.3f}"]  # the stroke
    assert f[2] == "3" and f[6] == "1"  # seq modulo 2^32, flags modulo 2^16 (binary packet)
    assert float(f[3]) == T_MAX_S
    assert float(f[4]) == pytest.approx(RANGES.reach_m, abs=1e-3)
    assert f[5] == "0.1000"  # the same attitude: the principal angle
    # NaN is sent as nan (the rig sees garbage as garbage), inf clamped
    g = tpl.encode(cmd((math.nan, math.inf) + (1.1,) * 4)).decode().split()
    assert g[0] == "nan" and g[1] == f"{GEOM.max_length_m:.3f}"


def test_scale_range_maps_the_stroke_exactly_at_both_ends_even_near_1e308():
    lo, hi = GEOM.min_length_m, GEOM.max_length_m
    for rng, ends in ((RANGES_16BIT, ("0", "65535")), (RANGES_HUGE, ("-1e+308", "1e+308"))):
        tpl = TextTemplate("{l1:.0f} {l2:.0f} {l3:g} {l4:g}", rng)
        out = tpl.encode(cmd((lo, hi, lo, hi, lo, lo))).decode().split()
        assert out[2:] == list(ends)
    tpl = TextTemplate("{l1:.6e}", RANGES_HUGE)
    mid = float(tpl.encode(cmd(((lo + hi) / 2,) * 6)))
    assert abs(mid) < 1e294  # the middle of the stroke is near 0, not inf or nan
    # a reversed range counts down
    tpl = TextTemplate("{l1:.0f}", ValueRanges.of(GEOM, (4095.0, 0.0)))
    assert tpl.encode(cmd((hi,) * 6)) == b"0"


# -- what a template may not be ----------------------------------------------------------

HOSTILE = {
    "{l1.__class__}": "attribute access",
    "{l1.real.hex}": "attribute access",
    "{l1[0]}": "indexing",
    "{l1.__class__.__init__.__globals__}": "attribute access",
    "{l1:{l2}}": "nested field",
    "{l1!r}": "conversion",
    "{}": "named, not positional",
    "{0}": "named, not positional",
    "{l7}": "unknown field",
    "{l1:.999999999f}": f"precision '999999999' is above {MAX_PRECISION}",
    "{x:>99999999}": f"width '99999999' is above {MAX_WIDTH}",
    "{l1:>70000}": f"width '70000' is above {MAX_WIDTH}",
    "{l1:,}": "is not [[fill]align]",
    "{l1:%}": "is not [[fill]align]",
    "{l1:n}": "is not [[fill]align]",
    "{l1:c}": "is not [[fill]align]",
    "{l1:s}": "is not [[fill]align]",
    "{l1:d}": "'d' is for the integers",
    "{seq:.3d}": "Precision not allowed",
    "{l1": "expected '}'",
    "}{l1}": "Single '}'",
    "": "is empty",
    "L1,2,3\\n": "has no field",
    "\u00b5{l1}": "non-ASCII character",
    "{l1:\u00b9}": "non-ASCII character",
    "a" * (MAX_DATAGRAM + 1) + "{l1}": f"more than {MAX_DATAGRAM} bytes",
    "{l1:>32}" * 2100: f"more than {MAX_DATAGRAM} bytes",
}


@pytest.mark.parametrize("template", HOSTILE, ids=lambda t: t[:40])
def test_hostile_templates_are_config_errors_naming_the_reason(template):
    with pytest.raises(ConfigError) as exc:
        TextTemplate(template, RANGES)
    msg = str(exc.value)
    assert msg.startswith("--template: ") and HOSTILE[template] in msg, msg
    assert "\n" not in msg and len(msg) < 300  # one line, never the template echoed whole


def test_a_10_mb_template_is_refused_without_parsing_it_all():
    for big in ("x" * 10_000_000, "{l1}" * 2_500_000, "{l1:" + "9" * 10_000_000 + "}"):
        with pytest.raises(ConfigError, match="--template"):
            TextTemplate(big, RANGES)


def test_the_longest_template_under_the_limit_is_taken_and_stays_under_it():
    n = MAX_DATAGRAM // MAX_WIDTH
    tpl = TextTemplate("{l1:>32}" * n, RANGES)
    assert tpl.max_bytes == n * MAX_WIDTH <= MAX_DATAGRAM
    assert len(tpl.encode(cmd((math.nan,) * 6))) == tpl.max_bytes
    # f over a 1e308 range: 309 integer digits a field, counted
    tpl = TextTemplate("{l1:.17f}", RANGES_HUGE)
    assert tpl.max_bytes == 1 + 309 + 1 + 17
    assert len(tpl.encode(cmd((GEOM.min_length_m,) * 6))) == tpl.max_bytes


# -- hypothesis: whatever the template, a clean error or a bounded packet ----------------

WEIRD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7976931348623157e308, 5e-324, -0.0,
         -5e-324, 1e-300, 9.9999999e99, -123456.789]  # fmt: skip
values = st.one_of(st.floats(), st.sampled_from(WEIRD), st.floats(-2.0, 2.0))
commands = st.builds(
    Command,
    st.integers(-(2**70), 2**70),
    values,
    st.tuples(*[values] * 6),
    st.tuples(*[values] * 6),
    st.integers(0, 2**40),
)
digits = st.one_of(st.integers(0, 40).map(str), st.just("99999999"), st.just("0070000"))
grammar = st.tuples(
    st.sampled_from(["", "<", ">", "^", "=", "*<", "0=", "{<", " >", "\x00<"]),
    st.sampled_from(["", "+", "-", " "]),
    st.sampled_from(["", "z"]),
    st.sampled_from(["", "#"]),
    st.sampled_from(["", "0"]),
    st.one_of(st.just(""), digits),
    st.one_of(st.just(""), digits.map(lambda d: "." + d)),
    st.sampled_from(list("eEfFgGdxXob") + ["", "n", "%", "s", "c", ",", "_f"]),
).map("".join)
specs = st.one_of(
    *[grammar] * 3,  # mostly near the grammar, inside it or just outside
    st.text(max_size=12),
    st.sampled_from(["{l2}", "{}", ".{l1}f", ">{seq}"]),
)
names = st.one_of(
    st.sampled_from(FIELDS), st.sampled_from(FIELDS), st.sampled_from(FIELDS),
    st.sampled_from(["l1.real", "l1.__class__", "l1[0]", "seq.bit_length", "0", "", "l7"]),
    st.text(max_size=8),
)  # fmt: skip
fields = st.tuples(names, st.sampled_from(["", "", "", "", "", "!r", "!s", "!a"]), specs).map(
    lambda f: "{" + f[0] + f[1] + (":" + f[2] if f[2] else "") + "}"
)
valid_specs = st.tuples(
    st.sampled_from(["", "<", ">", "=", "^", "x>", "0="]),
    st.sampled_from(["", "+", "-", " "]),
    st.sampled_from(["", "z"]),
    st.sampled_from(["", "#"]),
    st.sampled_from(["", "0"]),
    st.one_of(st.just(""), st.integers(0, MAX_WIDTH).map(str)),
    st.one_of(st.just(""), st.integers(0, MAX_PRECISION).map(lambda p: f".{p}")),
    st.sampled_from(list("eEfFgG") + [""]),
).map("".join)
valid_fields = st.tuples(st.sampled_from(FIELDS), valid_specs).map(
    lambda f: "{" + f[0] + (":" + f[1] if f[1] else "") + "}"
)
ascii_text = st.text(st.characters(max_codepoint=127, exclude_characters="{}"), max_size=10)
templates = st.one_of(
    st.text(max_size=200),
    st.lists(st.one_of(fields, st.text(max_size=10)), max_size=20).map("".join),
    st.lists(st.one_of(fields, ascii_text, st.sampled_from(["{{", "}}", "\\n"])), min_size=1,
             max_size=30).map("".join),
    st.lists(st.one_of(valid_fields, ascii_text, st.just("{{")), min_size=1,
             max_size=30).map("".join),
)  # fmt: skip


def _check(template: str, ranges: ValueRanges, cs: list[Command]) -> None:
    try:
        tpl = TextTemplate(template, ranges)
    except ConfigError as exc:
        assert str(exc).startswith("--template: ") and "\n" not in str(exc)
        return
    assert 0 < tpl.max_bytes <= MAX_DATAGRAM
    for c in cs:
        data = tpl.encode(c)
        assert isinstance(data, bytes) and len(data) <= tpl.max_bytes, (template, c, data)
        data.decode("ascii")


@settings(max_examples=300, deadline=None)
@given(templates, st.lists(commands, min_size=1, max_size=5))
def test_any_template_is_a_clean_error_or_encodes_within_its_bound(template, cs):
    _check(template, RANGES, cs)


@settings(max_examples=200, deadline=None)
@given(fields, st.sampled_from([RANGES, RANGES_16BIT, RANGES_HUGE]), st.lists(commands, min_size=1,
       max_size=5))  # fmt: skip
def test_any_single_field_is_a_clean_error_or_within_its_bound(field, ranges, cs):
    _check(field, ranges, cs)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(FIELDS), valid_specs, st.sampled_from([RANGES, RANGES_16BIT, RANGES_HUGE]),
       commands)  # fmt: skip
def test_every_valid_numeric_spec_is_taken_and_bounded(name, spec, ranges, c):
    field = "{" + name + ":" + spec + "}"
    if name in ("seq", "flags") and spec[-1:] not in tuple("eEfFgG") and set(".z") & set(spec):
        with pytest.raises(ConfigError, match="not allowed in integer format specifier"):
            TextTemplate(field, ranges)  # Python's rule: no precision, no z for an integer
        return
    tpl = TextTemplate(field, ranges)  # within the grammar: taken
    assert len(tpl.encode(c)) <= tpl.max_bytes


# -- through the CLI: before any motion, nothing written -----------------------------------

CLI_HOSTILE = [
    "{l1.__class__}",
    "{l1.real.hex}",
    "{l1[0]}",
    "{l1.__class__.__init__.__globals__}",
    "{l1:{l2}}",
    "{l1:.999999999f}",
    "{x:>99999999}",
    "{l1:>70000}",
    "",
    "x" * 120_000,  # as long as one argument can be (Linux: 128 KiB); 10 MB: below
]


def _one_line_exit_2(res, out, needle: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert re.match(r"washout-sim( \w+)?: error: ", lines[0]) and needle in lines[0], lines[0]
    assert not out.exists() and not list(out.parent.glob("*.partial")), "nothing written"


@pytest.fixture
def short_scenario(tmp_path):
    text = (ROOT / "aircraft_scenarios" / "level-to-climb.toml").read_text()
    path = tmp_path / "short.toml"
    path.write_text(re.sub(r"(?m)^duration_s = .*$", "duration_s = 1.0", text))
    return path


def _fly(scenario, out, *send):
    return run_cli("fly", str(scenario), "--realtime", "-o", str(out), "--rerun", "off", "-q",
                   *send, cwd=out.parent, timeout=120)  # fmt: skip


def _live(out, *send):
    return run_cli("live", "--listen", "udp://127.0.0.1:0", "--input", "csv", "--duration", "2",
                   "-o", str(out), "--rerun", "off", "-q", *send, cwd=out.parent,
                   timeout=120)  # fmt: skip


@pytest.mark.parametrize("template", CLI_HOSTILE, ids=lambda t: t[:40] or "empty")
@pytest.mark.parametrize("command", ["live", "fly"])
def test_hostile_templates_through_the_cli_exit_2_before_any_motion(
    template, command, short_scenario, tmp_path
):
    out = tmp_path / "run.mcap"
    send = ("--send", "udp://127.0.0.1:9", "--send-format", "text", "--template", template)
    res = _live(out, *send) if command == "live" else _fly(short_scenario, out, *send)
    _one_line_exit_2(res, out, "--template: ")


def test_a_10_mb_template_through_the_cli_parser(tmp_path, capsys):
    from washout_sim.cli import main

    out = tmp_path / "run.mcap"
    big = "L{l1:.4f}" + "x" * 10_000_000
    code = main(["live", "--listen", "udp://127.0.0.1:0", "--input", "csv", "-o", str(out),
                 "--send", "udp://127.0.0.1:9", "--send-format", "text",
                 "--template", big])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and f"more than {MAX_DATAGRAM} bytes" in err[0]
    assert not out.exists()


@pytest.mark.parametrize(
    ("send", "needle"),
    [
        (("--send", "udp://127.0.0.1:0"),
         "--send: 'udp://127.0.0.1:0': port 0 is not a destination"),
        (("--send", "udp://127.0.0.1:9", "--template", "{l1}"),
         "--template: only with --send-format text"),
        (("--send", "udp://127.0.0.1:9", "--scale-range", "0", "1"),
         "--scale-range: only with --send-format text"),
        (("--send", "udp://127.0.0.1:9", "--send-format", "text", "--scale-range", "-inf", "1"),
         "--scale-range: needs two finite different values, got -inf 1"),
        (("--send", "udp://127.0.0.1:9", "--send-format", "text", "--scale-range", "5", "5e0"),
         "--scale-range: needs two finite different values, got 5 5"),
        (("--send", "udp://127.0.0.1:9", "--send-format", "text", "--scale-range", "1_0", "5"),
         "argument --scale-range: not a number: '1_0'"),
    ],
)  # fmt: skip
@pytest.mark.parametrize("command", ["live", "fly"])
def test_bad_send_options_through_the_cli(send, needle, command, short_scenario, tmp_path):
    out = tmp_path / "run.mcap"
    res = _live(out, *send) if command == "live" else _fly(short_scenario, out, *send)
    _one_line_exit_2(res, out, needle)


def test_scale_range_near_1e308_is_taken_by_the_cli_and_sent(short_scenario, tmp_path):
    from tests.test_realtime_fly import Listener

    heard = tmp_path / "heard.csv"
    lis = Listener(heard, "text")
    try:
        res = _fly(short_scenario, tmp_path / "rt.mcap", "--send", lis.url, "--send-format",
                   "text", "--template", "{seq} {l1:.17e} {l6:.17e}", "--scale-range", "-1e308",
                   "1e308")  # fmt: skip
    finally:
        lis.finish()
    assert res.returncode == 0, res.stderr
    L = read_run(tmp_path / "rt.mcap", ("/platform/actuators",)).signals["/platform/actuators"][
        "commanded_length"
    ]
    u = (L - GEOM.min_length_m) / (GEOM.max_length_m - GEOM.min_length_m)
    want = -1e308 * (1.0 - u) + 1e308 * u
    rows = [r["text"].split() for r in csv.DictReader(heard.open())]
    assert [int(r[0]) for r in rows] == list(range(L.shape[0]))
    got = np.array([[float(r[1]), float(r[2])] for r in rows])
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, want[:, [0, 5]], rtol=1e-15, atol=1e293)


def test_a_run_whose_rig_got_nothing_is_no_success(short_scenario, tmp_path, monkeypatch, capsys):
    from washout_sim.cli import main
    from washout_sim.realtime import udp

    def refused(self, data: bytes) -> bool:  # what the OS does with a datagram it refuses
        self.failed += 1
        return False

    monkeypatch.setattr(udp.Sender, "send", refused)
    out = tmp_path / "rt.mcap"
    code = main(["fly", str(short_scenario), "--realtime", "--send", "udp://127.0.0.1:9", "-o",
                 str(out), "--rerun", "off", "-q"])  # fmt: skip
    cap = capsys.readouterr()
    assert code == 1
    n = int(re.search(r"sent: 0 commands \((\d+) refused by the OS\)", cap.out).group(1))
    assert n > 120  # the flight and the park, every one refused
    err = cap.err.strip().splitlines()
    assert err == [f"washout-sim: error: --send: the rig got nothing: all {n} commands were "
                   f"refused by the OS (recording kept: {out})"]  # fmt: skip
    assert read_run(out, ("/platform/actuators",)).signals["/platform/actuators"][
        "commanded_length"].shape[0] == n  # fmt: skip


def test_a_live_run_whose_rig_got_nothing_is_no_success(tmp_path, monkeypatch, capsys):
    import socket
    import threading
    import time

    from washout_sim.cli import main
    from washout_sim.realtime import udp

    def refused(self, data: bytes) -> bool:
        self.failed += 1
        return False

    monkeypatch.setattr(udp.Sender, "send", refused)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a free port for live
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    stop = threading.Event()

    def stream() -> None:  # the simulator: level flight at 100 Hz until live has ended
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            k = 0
            while not stop.is_set():
                tx.sendto(f"{k / 100},0,0,-9.80665,0,0,0\n".encode(), ("127.0.0.1", port))
                k += 1
                time.sleep(0.01)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    out = tmp_path / "live.mcap"
    try:
        code = main(["live", "--listen", f"udp://127.0.0.1:{port}", "--input", "csv",
                     "--duration", "1", "--send", "udp://127.0.0.1:9", "-o", str(out),
                     "--rerun", "off", "-q"])  # fmt: skip
    finally:
        stop.set()
        th.join(5)
    cap = capsys.readouterr()
    assert code == 1, cap.err
    n = int(re.search(r"sent: 0 commands \((\d+) refused by the OS\)", cap.out).group(1))
    assert n > 0
    assert cap.err.strip().splitlines()[-1] == (
        f"washout-sim: error: --send: the rig got nothing: all {n} commands were refused by "
        f"the OS (recording kept: {out})"
    )
    assert out.exists()
