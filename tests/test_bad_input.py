"""Bad input, everywhere, through the CLI: exit code 2, one line ``file:line: key: reason``
(as much of it as applies), no traceback, and nothing lost.

"Nothing lost": each case runs in a directory of its own that already holds an output
(``keep.mcap`` and ``keep.rrd``, the names the run was told to write); after the failed
run every file there is byte-identical and nothing was added -- no recording, no ``.rrd``,
no ``.<name>.partial``, no ``runs/`` directory.

Every case runs through the CLI's entry point in-process (``main(argv)``: a stray
exception fails the test as a traceback would), and one case of each kind of input also as
a real ``washout-sim`` process (``run_cli``), where a traceback, a warning or a second
line on stderr would show. Those processes run together in one fixture (each costs
seconds of imports), so the module stays fast.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli
from washout_sim.cli import main
from washout_sim.infra.compile_notice import NOTICE
from washout_sim.platform.presets import DEFAULT_TOML

EXAMPLE = str(ROOT / "aircraft_scenarios" / "example-cues.csv")
SCENARIO_TEXT = (ROOT / "aircraft_scenarios" / "pull-up.toml").read_text()
CSV_HEAD = "# cues\n# t in s\nt,f_x,f_y,f_z,p,q,r\n"  # the header row is line 3
CSV_ROW = "{t},0.0,0.0,-9.80665,0.0,0.0,0.0\n"
OUT = ["-o", "keep.mcap"]


@dataclass(frozen=True)
class Case:
    """One bad input: files to write, the command, what the error line must contain."""

    id: str
    argv: tuple[str, ...]
    expect: tuple[str, ...]
    files: dict[str, bytes | str] | None = None
    prepare: Callable[[Path, Path], None] | None = None  # (case dir, a real recording)


def _line_of(text: str, starts: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith(starts))


def _sub(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _csv(*rows: str, head: str = CSV_HEAD) -> str:
    return head + "".join(rows)


def _ok_rows(*ts: float) -> str:
    return "".join(CSV_ROW.format(t=t) for t in ts)


def _truncated(d: Path, rec: Path) -> None:
    data = rec.read_bytes()
    (d / "half.mcap").write_bytes(data[: len(data) // 2])


def _copy_recording(d: Path, rec: Path) -> None:
    shutil.copyfile(rec, d / "keep.mcap")  # the input is the existing output here


def _no_cues(d: Path, rec: Path) -> None:
    from mcap.writer import Writer

    with open(d / "other.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        schema = b'{"type": "object", "properties": {"v": {"type": "number"}}}'
        sid = w.register_schema(name="v", encoding="jsonschema", data=schema)
        cid = w.register_channel(topic="/other", message_encoding="json", schema_id=sid)
        w.add_message(cid, log_time=0, data=b'{"v": 1.0}', publish_time=0)
        w.finish()


def _dirs(d: Path, rec: Path) -> None:
    (d / "cues.mcap").mkdir()
    (d / "outdir.mcap").mkdir()
    (d / "afile").write_text("not a directory\n")


S_SYNTAX = _sub(SCENARIO_TEXT, "duration_s = 22.0", "duration_s = 22.0 s")
S_TYPE = _sub(SCENARIO_TEXT, "duration_s = 22.0", 'duration_s = "22"')
S_BOOL = _sub(SCENARIO_TEXT, "altitude_ft = 15000.0", "altitude_ft = true")
S_RANGE = _sub(SCENARIO_TEXT, "duration_s = 22.0", "duration_s = -5.0")
S_UNKNOWN = _sub(SCENARIO_TEXT, "ramp_s = 8.0", "ramp_sec = 8.0")  # in the second segment
P_SYNTAX = _sub(DEFAULT_TOML, "max_length_m = 1.291", "max_length_m = 1.291.5")
P_TYPE = _sub(DEFAULT_TOML, "max_velocity_mps = 0.6", 'max_velocity_mps = "0.6"')
P_UNKNOWN = DEFAULT_TOML + "max_lenght_m = 1.3\n"
P_RANGE = _sub(DEFAULT_TOML, "max_acceleration_mps2 = 9.0", "max_acceleration_mps2 = -9.0")
N_P = len(DEFAULT_TOML.splitlines())

CASES = [
    # -- scenario TOML ----------------------------------------------------------------------
    Case("scenario-syntax", ("fly", "s.toml", *OUT), ("s.toml:4:", "invalid TOML"),
         {"s.toml": S_SYNTAX}),
    Case("scenario-wrong-type", ("fly", "s.toml", *OUT),
         ("s.toml:4:", "duration_s:", "must be a number"), {"s.toml": S_TYPE}),
    Case("scenario-bool-not-number", ("fly", "s.toml", *OUT),
         (f"s.toml:{_line_of(S_BOOL, 'altitude_ft')}:", "initial.altitude_ft:", "boolean"),
         {"s.toml": S_BOOL}),
    Case("scenario-out-of-range", ("fly", "s.toml", *OUT), ("s.toml:4:", "duration_s:", "-5"),
         {"s.toml": S_RANGE}),
    Case("scenario-unknown-key", ("fly", "s.toml", *OUT),
         (f"s.toml:{_line_of(S_UNKNOWN, 'ramp_sec')}:", "segment[1].ramp_sec:", "unknown key",
          "'ramp_s'"), {"s.toml": S_UNKNOWN}),
    Case("scenario-file-missing", ("fly", "nothere.toml", *OUT), ("nothere.toml:", "not found")),
    Case("scenario-unknown-name", ("fly", "no-such-flight", *OUT),
         ("scenario:", "unknown scenario 'no-such-flight'", "pull-up")),
    # -- washout TOML -----------------------------------------------------------------------
    Case("washout-syntax", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:1:", "invalid TOML"), {"w.toml": "[tilt\ngain = 0.5\n"}),
    Case("washout-unknown-key", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:3:", "tilt.bogus:", "unknown key"),
         {"w.toml": "[tilt]\ngain = 0.5\nbogus = 1\n"}),
    Case("washout-wrong-type", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:3:", "translational.y.omega_hp:", "must be a number"),
         {"w.toml": '# faster\n[translational.y]\nomega_hp = "fast"\n'}),
    Case("washout-out-of-range", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:2:", "rotational.yaw.zeta_hp:", "> 0"),
         {"w.toml": "[rotational.yaw]\nzeta_hp = -1.0\n"}),
    Case("washout-file-missing", ("replay", EXAMPLE, "--washout", "nothere.toml", *OUT),
         ("nothere.toml:", "not found")),
    Case("washout-unknown-preset", ("replay", EXAMPLE, "--washout", "nosuch", *OUT),
         ("--washout:", "'nosuch'", "paper")),
    # -- platform TOML ----------------------------------------------------------------------
    Case("platform-syntax", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         (f"p.toml:{_line_of(P_SYNTAX, 'max_length_m')}:", "invalid TOML"), {"p.toml": P_SYNTAX}),
    Case("platform-wrong-type", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         (f"p.toml:{_line_of(P_TYPE, 'max_velocity_mps')}:", "max_velocity_mps:", "number"),
         {"p.toml": P_TYPE}),
    Case("platform-unknown-key", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         (f"p.toml:{N_P + 1}:", "max_lenght_m:", "unknown key"), {"p.toml": P_UNKNOWN}),
    Case("platform-out-of-range", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         (f"p.toml:{_line_of(P_RANGE, 'max_acceleration_mps2')}:", "max_acceleration_mps2:"),
         {"p.toml": P_RANGE}),
    Case("platform-unknown-preset", ("replay", EXAMPLE, "--platform", "nosuch", *OUT),
         ("--platform:", "'nosuch'", "default")),
    # -- CSV ------------------------------------------------------------------------------------
    Case("csv-missing-columns", ("replay", "c.csv", *OUT), ("c.csv:3:", "header:", "q, r"),
         {"c.csv": "# cues\n\nt,f_x,f_y,f_z,p\n0,0,0,-9.8,0\n0.1,0,0,-9.8,0\n"}),
    Case("csv-non-numeric", ("replay", "c.csv"), ("c.csv:5:", "f_y:", "'abc'"),
         {"c.csv": _csv(_ok_rows(0.0), "0.01,0.0,abc,-9.8,0,0,0\n")}),  # no -o: no runs/ made
    Case("csv-non-monotonic", ("replay", "c.csv", *OUT), ("c.csv:6:", "t:", "increase"),
         {"c.csv": _csv(_ok_rows(0.0, 0.02, 0.01, 0.03))}),
    Case("csv-repeated-time", ("replay", "c.csv", *OUT), ("c.csv:5:", "t:", "increase"),
         {"c.csv": _csv(_ok_rows(0.0, 0.0, 0.01))}),
    Case("csv-time-not-finite", ("replay", "c.csv", *OUT), ("c.csv:5:", "t:", "finite"),
         {"c.csv": _csv(_ok_rows(0.0, float("nan"), 0.02))}),
    Case("csv-empty", ("replay", "c.csv", *OUT), ("c.csv:", "empty"), {"c.csv": ""}),
    Case("csv-comments-only", ("replay", "c.csv", *OUT), ("c.csv:", "empty"),
         {"c.csv": "# nothing\n# here\n"}),
    Case("csv-header-only", ("replay", "c.csv", *OUT), ("c.csv:3:", "no samples"),
         {"c.csv": CSV_HEAD}),
    Case("csv-one-sample", ("replay", "c.csv", *OUT), ("c.csv:3:", "one sample"),
         {"c.csv": _csv(_ok_rows(0.0))}),
    Case("csv-short-row", ("replay", "c.csv", *OUT), ("c.csv:5:", "7 cells, got 6"),
         {"c.csv": _csv(_ok_rows(0.0), "0.01,0,0,-9.8,0,0\n")}),
    Case("csv-partial-attitude", ("replay", "c.csv", *OUT), ("c.csv:1:", "header:", "pitch, yaw"),
         {"c.csv": "t,f_x,f_y,f_z,p,q,r,roll\n0,0,0,-9.8,0,0,0,0\n0.1,0,0,-9.8,0,0,0,0\n"}),
    Case("csv-binary", ("replay", "c.csv", *OUT), ("c.csv:", "not a text file"),
         {"c.csv": b"\xff\xfe\x00\x01garbage"}),
    Case("csv-t-in-ms", ("replay", "c.csv", *OUT), ("c.csv:", "t:", "is t in seconds"),
         {"c.csv": _csv(_ok_rows(0.0, 1e8))}),
    # -- MCAP -----------------------------------------------------------------------------------
    Case("mcap-truncated", ("replay", "half.mcap", *OUT), ("half.mcap:", "truncated"),
         prepare=_truncated),
    Case("mcap-garbage", ("replay", "junk.mcap", *OUT), ("junk.mcap:", "not an MCAP file"),
         {"junk.mcap": np.random.default_rng(7).bytes(4096)}),
    Case("mcap-empty", ("replay", "junk.mcap", *OUT), ("junk.mcap:", "not an MCAP file"),
         {"junk.mcap": b""}),
    Case("mcap-without-cues", ("replay", "other.mcap", *OUT), ("other.mcap:", "/aircraft/cues"),
         prepare=_no_cues),
    Case("input-missing", ("replay", "nothere.mcap", *OUT), ("nothere.mcap:", "not found")),
    Case("input-is-a-directory", ("replay", "cues.mcap", *OUT), ("cues.mcap:", "directory"),
         prepare=_dirs),
    # -- command-line values --------------------------------------------------------------------
    Case("rate-negative", ("replay", EXAMPLE, "--rate-hz", "-5", *OUT), ("--rate-hz:", "-5")),
    Case("rate-not-a-number", ("replay", EXAMPLE, "--rate-hz", "abc", *OUT),
         ("--rate-hz:", "'abc'")),
    Case("rate-nan", ("replay", EXAMPLE, "--rate-hz", "nan", *OUT), ("--rate-hz:", "nan")),
    Case("rate-too-high", ("replay", EXAMPLE, "--rate-hz", "1e6", *OUT), ("--rate-hz:", "1000")),
    Case("rerun-mode", ("replay", EXAMPLE, "--rerun", "bogus", *OUT), ("--rerun:", "'bogus'")),
    Case("pose-too-few", ("platform", "ik", "--pose", "0", "0", "0", "0", "0"),
         ("--pose:", "6")),
    Case("unknown-command", ("flyy",), ("COMMAND:", "'flyy'")),
    Case("output-is-a-directory", ("replay", EXAMPLE, "-o", "outdir.mcap"),
         ("outdir.mcap:", "directory"), prepare=_dirs),
    Case("output-not-mcap", ("replay", EXAMPLE, "-o", "keep.txt"), ("keep.txt:", ".mcap")),
    Case("output-under-a-file", ("replay", EXAMPLE, "-o", "afile/x.mcap"),
         ("afile/x.mcap:", "not a directory"), prepare=_dirs),
    Case("output-is-the-input", ("replay", "keep.mcap", *OUT), ("keep.mcap:", "overwrite"),
         prepare=_copy_recording),
    Case("recover-onto-existing", ("recover", "half.mcap", *OUT), ("keep.mcap:", "exists"),
         prepare=_truncated),
    Case("metrics-of-garbage", ("metrics", "junk.mcap"), ("junk.mcap:", "not an MCAP file"),
         {"junk.mcap": b"MCAP? no"}),
]  # fmt: skip


#: One case of each kind, also run as a real process.
IN_A_PROCESS = ("scenario-unknown-key", "washout-wrong-type", "platform-unknown-key",
                "csv-non-monotonic", "mcap-truncated", "rate-not-a-number",
                "output-is-a-directory")  # fmt: skip
BY_ID = {c.id: c for c in CASES}


def _snapshot(d: Path) -> dict[str, bytes | None]:
    """Every file (bytes) and directory (None) under ``d``, hidden ones included."""
    return {str(p.relative_to(d)): (None if p.is_dir() else p.read_bytes()) for p in d.rglob("*")}


def _setup(case: Case, d: Path, rec: Path) -> dict[str, bytes | None]:
    d.mkdir()
    (d / "keep.mcap").write_bytes(b"an earlier recording\n")
    (d / "keep.rrd").write_bytes(b"its rerun file\n")
    for name, data in (case.files or {}).items():
        p = d / name
        p.write_bytes(data) if isinstance(data, bytes) else p.write_text(data)
    if case.prepare:
        case.prepare(d, rec)
    return _snapshot(d)


def _check(case: Case, rc: int, stdout: str, stderr: str, before, after) -> None:
    assert rc == 2, (stdout, stderr)
    assert "Traceback" not in stderr
    # A cold kernel cache says it compiles (infra/compile_notice.py), whatever the input:
    # which case compiles first depends on the tests run before it in this process.
    lines = [ln for ln in stderr.strip().splitlines() if not ln.startswith(NOTICE)]
    assert len(lines) == 1, stderr
    msg = lines[0]
    assert msg.startswith("washout-sim") and ": error: " in msg, msg
    for piece in case.expect:
        assert piece in msg, (piece, msg)
    assert stdout == ""
    assert after == before  # byte-identical, nothing added (no .partial, .rrd, runs/)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_line_exit_2_and_loses_nothing(
    case: Case, flown, tmp_path: Path, monkeypatch, capsys
):
    before = _setup(case, tmp_path / "case", flown["pull-up"])
    monkeypatch.chdir(tmp_path / "case")
    try:
        rc = main(list(case.argv))
    except SystemExit as exc:  # argparse
        rc = exc.code
    out, err = capsys.readouterr()
    _check(case, rc, out, err, before, _snapshot(tmp_path / "case"))


@pytest.fixture(scope="module")
def processes(flown, tmp_path_factory):
    """Case id -> (CompletedProcess, snapshot before, snapshot after), for IN_A_PROCESS and
    ``"--debug"`` (a missing CSV with ``--debug``)."""
    root = tmp_path_factory.mktemp("bad")
    debug = Case("--debug", ("--debug", "replay", "nothere.csv", *OUT), ())

    def one(case: Case):
        before = _setup(case, root / case.id, flown["pull-up"])
        res = run_cli(*case.argv, cwd=root / case.id, timeout=120)
        return case.id, (res, before, _snapshot(root / case.id))

    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        return dict(pool.map(one, [*(BY_ID[i] for i in IN_A_PROCESS), debug]))


@pytest.mark.parametrize("case_id", IN_A_PROCESS)
def test_bad_input_in_a_real_process(processes, case_id: str):
    res, before, after = processes[case_id]
    _check(BY_ID[case_id], res.returncode, res.stdout, res.stderr, before, after)


def test_debug_shows_the_traceback(processes):
    res, before, after = processes["--debug"]
    assert res.returncode == 2  # bad input, with or without --debug
    assert "Traceback" in res.stderr and "ConfigError" in res.stderr
    assert "nothere.csv: file not found" in res.stderr
    assert after == before
