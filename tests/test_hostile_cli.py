"""The hostile-input campaign of issue 13 (items 2-5, 9, 10, 12, 13), kept as tests.

Every bad input or output path, through the CLI: exit code 2, one line
``washout-sim: error: file[:line]: key: reason``, no traceback, nothing created or
overwritten (the machinery of ``tests/test_bad_input.py``: each case runs in a directory of
its own and every file there is byte-identical afterwards). The inputs are the classes the
campaign found: files that are not MCAP recordings of ours, recordings with damaged
metadata or time stamps, absurd rates, unwritable or absurd output paths, deeply nested
TOML, degenerate platforms, CSV files with a tiny span or a huge cell, filter frequencies
the discretisation cannot take.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from tests.conftest import ROOT, run_cli
from tests.test_bad_input import _check, _snapshot
from washout_sim.cli import main
from washout_sim.infra.config_error import ConfigError
from washout_sim.platform.presets import DEFAULT_TOML
from washout_sim.record import partial_path_for, read_recording

EXAMPLE = str(ROOT / "aircraft_scenarios" / "example-cues.csv")
CSV_HEAD = "# cues\n# t in s\nt,f_x,f_y,f_z,p,q,r\n"  # the header row is line 3
RO = "{ro}"  # in an argv: the read-only directory


# -- recordings: one real replay, then damaged copies ---------------------------------------
def _rewrite(src: Path, dst: Path, *, run=None, topics=None, times=None, max_msgs=None):
    """Copy a recording message by message, with damage: ``run`` maps the ``run`` metadata
    (None drops the record when given as ``False``), ``topics`` keeps only those, ``times``
    maps (index, log time), ``max_msgs`` per channel."""
    with open(src, "rb") as f, open(dst, "wb") as g:
        r = make_reader(f)
        w = Writer(g)
        w.start()
        for m in r.iter_metadata():
            md = dict(m.metadata)
            if m.name == "run" and run is not None:
                if run is False:
                    continue
                md = run(md)
            w.add_metadata(m.name, md)
        sids: dict[int, int] = {}
        cids: dict[int, int] = {}
        counts: dict[int, int] = {}
        for schema, ch, msg in r.iter_messages():
            if topics is not None and ch.topic not in topics:
                continue
            if ch.id not in cids:
                if schema.id not in sids:
                    sids[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                cids[ch.id] = w.register_channel(
                    ch.topic, ch.message_encoding, sids[schema.id], dict(ch.metadata)
                )
            k = counts[ch.id] = counts.get(ch.id, -1) + 1
            if max_msgs is not None and k >= max_msgs:
                continue
            t = msg.log_time if times is None else times(k, msg.log_time)
            w.add_message(cids[ch.id], t, msg.data, t)
        w.finish()


def _set(**kv) -> Callable[[dict], dict]:
    return lambda md: {**md, **{k.replace("__", "."): v for k, v in kv.items()}}


def _drop(key: str) -> Callable[[dict], dict]:
    return lambda md: {k: v for k, v in md.items() if k != key}


DAMAGED = {
    "no-min-length": {"run": _drop("platform.min_length_m")},
    "string-for-number": {"run": _set(platform__max_length_m=json.dumps("long"))},
    "not-json": {"run": _set(platform__max_length_m="{{")},
    "no-run-record": {"run": False},
    "cues-only": {"topics": {"/aircraft/cues"}},
    "repeated-times": {"times": lambda k, t: 0},
    "single-step": {"max_msgs": 1},
    "rate-1e9": {"run": _set(rate_hz="1e9")},
    "rate-1e300": {"run": _set(rate_hz="1e300")},
    "name-escapes": {"run": _set(scenario=json.dumps("../../escaped"))},
    "name-absolute": {"run": _set(scenario=json.dumps("/abs/path"))},
    "name-250": {"run": _set(scenario=json.dumps("n" * 250))},
}


@pytest.fixture(scope="module")
def recs(tmp_path_factory) -> dict[str, Path]:
    """``ok`` (a real replay of the example CSV, with its ``.rrd``) and its damaged copies."""
    d = tmp_path_factory.mktemp("recs")
    ok = d / "ok.mcap"
    assert main(["replay", EXAMPLE, "-o", str(ok), "-q"]) == 0
    out = {"ok": ok, "ok.rrd": ok.with_suffix(".rrd")}
    for name, damage in DAMAGED.items():
        out[name] = d / f"{name}.mcap"
        _rewrite(ok, out[name], **damage)
    return out


@pytest.fixture(scope="module")
def ro(tmp_path_factory):
    """A directory nobody can write into (a read-only tmpfs for root, else mode 0555)."""
    d = tmp_path_factory.mktemp("ro")
    if os.geteuid() != 0:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
        return
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(d)],
                         capture_output=True)  # fmt: skip
    if res.returncode != 0:
        pytest.skip("root, and no read-only mount possible: no unwritable directory")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], check=False)


# -- the matrix ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One hostile input: files to put in the case's directory, the command, the line."""

    id: str
    argv: tuple[str, ...]
    expect: tuple[str, ...]
    files: dict[str, bytes | str] | None = None
    recs: dict[str, str] | None = None  # name in the case dir -> key of the ``recs`` fixture
    env_drop: tuple[str, ...] = ()


NOT_MCAP = {
    "zero-bytes": b"",
    "magic-only": b"\x89MCAP0\r\n",
    "random-bytes": np.random.default_rng(13).bytes(5000),
    "json": b'{"schema_version": 1, "metrics": {}}\n',
}
COMMANDS = {
    "recover": ("recover", "x.mcap", "-o", "fixed.mcap"),
    "metrics": ("metrics", "x.mcap"),
    "view-save": ("view", "x.mcap", "--save", "x-view.rrd"),
    "figures": ("figures", "x.mcap", "-o", "figs"),
}
DAMAGE_EXPECT = {
    "no-min-length": ("run.platform.min_length_m:", "missing"),
    "string-for-number": ("run.platform.max_length_m:", "number"),
    "not-json": ("run.platform.max_length_m:", "not JSON"),
    "no-run-record": ("'run' metadata",),
    "cues-only": ("missing /platform/cues",),
    "repeated-times": ("/aircraft/cues:", "repeats the time 0 s"),
    "single-step": ("/aircraft/cues:", "need at least two"),
}
#: figures draws cues only: it needs no platform metadata, so these are fine for it.
FIGURES_NEED_NO_RUN = ("no-min-length", "string-for-number", "not-json", "no-run-record")

DEEP = "x = " + "[" * 2000 + "]" * 2000 + "\n"
EQUAL_JOINTS = DEFAULT_TOML.replace(
    "base_radius_m = 1.034\n", "base_joints_m = " + json.dumps([[1.0, 0.0, 0.0]] * 6) + "\n"
).replace(
    "platform_radius_m = 0.553\n",
    "platform_joints_m = " + json.dumps([[0.5, 0.0, 0.0]] * 6) + "\n",
)
EQUAL_JOINTS = "\n".join(
    ln for ln in EQUAL_JOINTS.splitlines() if not ln.startswith(("base_half", "platform_half",
                                                                 "azimuth", "platform_joint_z"))
)  # fmt: skip
#: Distinct base joints, platform joints all on the platform's z axis (no joint radius).
ON_AXIS = EQUAL_JOINTS.replace(
    "base_joints_m = " + json.dumps([[1.0, 0.0, 0.0]] * 6),
    "base_joints_m = " + json.dumps([[np.cos(a), np.sin(a), 0.0] for a in np.arange(6.0)]),
).replace(json.dumps([[0.5, 0.0, 0.0]] * 6), json.dumps([[0.0, 0.0, 0.01 * i] for i in range(6)]))
OUT = ("-o", "keep.mcap")

CASES = [
    # -- item 2: one way to open an input, for every command -------------------------------
    Case("metrics-missing", ("metrics", "NOFILE.mcap"), ("NOFILE.mcap:", "file not found")),
    Case("figures-missing", ("figures", "NOFILE.mcap"), ("NOFILE.mcap:", "file not found")),
    Case("view-missing", ("view", "NOFILE.mcap"), ("NOFILE.mcap:", "file not found")),
    Case("recover-missing", ("recover", "NOFILE.mcap", "-o", "f.mcap"),
         ("NOFILE.mcap:", "file not found")),
    Case("metrics-a-directory", ("metrics", "adir.mcap"), ("adir.mcap:", "is a directory"),
         {"adir.mcap/x": "x"}),
    Case("figures-a-directory", ("figures", "adir.mcap"), ("adir.mcap:", "is a directory"),
         {"adir.mcap/x": "x"}),
    Case("view-rrd-save", ("view", "rec.rrd", "--save", "y.rrd"),
         ("rec.rrd:", "already an .rrd"), recs={"rec.rrd": "ok.rrd"}),
    Case("fly-spawn-no-display", ("fly", "--rerun", "spawn", *OUT),
         ("--rerun:", "'spawn' needs a display"), env_drop=("DISPLAY", "WAYLAND_DISPLAY")),
    Case("compare-mcap-as-json", ("compare", "rec.mcap", "m.json"),
         ("rec.mcap:", "not a metrics JSON file"), recs={"rec.mcap": "ok"}),
    # -- item 3: files that are not MCAP recordings of ours --------------------------------
    *(Case(f"{cmd}-{kind}", argv, ("x.mcap:", "not an MCAP file"), {"x.mcap": data})
      for kind, data in NOT_MCAP.items() for cmd, argv in COMMANDS.items()),
    *(Case(f"{cmd}-renamed-rrd", argv, ("x.mcap:", "not an MCAP file"), recs={"x.mcap": "ok.rrd"})
      for cmd, argv in COMMANDS.items()),
    # -- item 3: recordings with damaged metadata or time stamps ---------------------------
    *(Case(f"{cmd}-{dmg}", argv, ("x.mcap:", *exp), recs={"x.mcap": dmg})
      for dmg, exp in DAMAGE_EXPECT.items() for cmd, argv in COMMANDS.items()
      if cmd != "recover" and not (cmd == "figures" and dmg in FIGURES_NEED_NO_RUN)),
    # -- item 3: sizes derived from input are bounded before anything is allocated ---------
    Case("replay-rate-1e9", ("replay", "x.mcap", *OUT, "--rerun", "off"),
         ("x.mcap:", "run.rate_hz:", "1e+09 Hz is outside"), recs={"x.mcap": "rate-1e9"}),
    Case("replay-rate-1e300", ("replay", "x.mcap", *OUT, "--rerun", "off"),
         ("x.mcap:", "run.rate_hz:", "1e+300 Hz is outside"), recs={"x.mcap": "rate-1e300"}),
    # -- item 3: output paths ---------------------------------------------------------------
    Case("figures-onto-a-file", ("figures", "rec.mcap", "-o", "afile"),
         ("afile:", "not a directory"), {"afile": "x"}, recs={"rec.mcap": "ok"}),
    Case("figures-read-only", ("figures", "rec.mcap", "-o", f"{RO}/figs"),
         ("/figs:", "cannot write into"), recs={"rec.mcap": "ok"}),
    Case("recover-read-only", ("recover", "rec.mcap", "-o", f"{RO}/f.mcap"),
         ("/f.mcap:", "cannot write into"), recs={"rec.mcap": "ok"}),
    Case("recover-read-only-missing-dir", ("recover", "rec.mcap", "-o", f"{RO}/new/f.mcap"),
         ("/new/f.mcap:", "cannot write into"), recs={"rec.mcap": "ok"}),
    Case("view-save-read-only", ("view", "rec.mcap", "--save", f"{RO}/v.rrd"),
         ("/v.rrd:", "cannot write into"), recs={"rec.mcap": "ok"}),
    Case("replay-read-only", ("replay", EXAMPLE, "-o", f"{RO}/r.mcap"),
         ("/r.mcap:", "cannot write into")),
    Case("recover-name-too-long", ("recover", "rec.mcap", "-o", "n" * 250 + ".mcap"),
         ("name too long",), recs={"rec.mcap": "ok"}),
    Case("replay-name-too-long", ("replay", EXAMPLE, "-o", "n" * 250 + ".mcap"),
         ("name too long",)),
    # -- item 3: configuration files and CSV -----------------------------------------------
    Case("washout-nested-too-deeply", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:", "nested too deeply"), {"w.toml": DEEP}),
    Case("scenario-nested-too-deeply", ("fly", "s.toml", *OUT),
         ("s.toml:", "nested too deeply"), {"s.toml": DEEP}),
    Case("platform-equal-joints", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         ("p.toml:", "base_joints_m:", "all six joints are one point"),
         {"p.toml": EQUAL_JOINTS}),
    Case("platform-joints-on-the-axis", ("replay", EXAMPLE, "--platform", "p.toml", *OUT),
         ("p.toml:", "platform_joints_m:", "vertical axis"), {"p.toml": ON_AXIS}),
    Case("csv-tiny-span", ("replay", "c.csv", *OUT), ("c.csv:", "t:", "less than one step"),
         {"c.csv": CSV_HEAD + "0,0,0,-9.8,0,0,0\n1e-6,0,0,-9.8,0,0,0\n"}),
    Case("csv-huge-cell", ("replay", "c.csv", *OUT), ("c.csv:5:", "field larger than"),
         {"c.csv": CSV_HEAD + "0,0,0,-9.8,0,0,0\n0.1,0,0,-9.8,0,0," + "9" * 140_000 + "\n"}),
    Case("tilt-omega-lp-tiny", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:2:", "tilt.omega_lp:", ">= 0.001"), {"w.toml": "[tilt]\nomega_lp = 1e-300\n"}),
    # -- item 12: the Nyquist bound names the file and line like every other bad key -------
    Case("nyquist-omega-hp", ("replay", EXAMPLE, "--washout", "w.toml", *OUT),
         ("w.toml:3:", "translational.x.omega_hp:", "Nyquist"),
         {"w.toml": "# fast\n[translational.x]\nomega_hp = 1e300\n"}),
    # -- item 4: different scenarios are not compared silently -----------------------------
    Case("compare-different-scenarios", ("compare", "a.json", "b.json"),
         ("b.json:", "scenario:", "--allow-different-scenarios")),
]  # fmt: skip


def _metrics_json(rec: Path, scenario: str) -> str:
    from washout_sim.metrics.recording import recording_metrics

    _, doc = recording_metrics(rec)
    return json.dumps({**doc, "scenario": scenario})


def _setup(case: Case, d: Path, recs: dict[str, Path]) -> dict:
    d.mkdir()
    (d / "keep.mcap").write_bytes(b"an earlier recording\n")
    (d / "keep.rrd").write_bytes(b"its rerun file\n")
    for name, data in (case.files or {}).items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data) if isinstance(data, bytes) else p.write_text(data)
    for name, key in (case.recs or {}).items():
        shutil.copyfile(recs[key], d / name)
    if case.id == "compare-different-scenarios":
        (d / "a.json").write_text(_metrics_json(recs["ok"], "pull-up"))
        (d / "b.json").write_text(_metrics_json(recs["ok"], "takeoff"))
    return _snapshot(d)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_input_is_one_line_exit_2_and_touches_nothing(
    case: Case, recs, ro, tmp_path: Path, monkeypatch, capsys
):
    d = tmp_path / "case"
    before = _setup(case, d, recs)
    ro_before = _snapshot(ro)
    for var in case.env_drop:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.chdir(d)
    argv = [a.replace(RO, str(ro)) for a in case.argv]
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    _check(case, rc, out, err, before, _snapshot(d))
    assert _snapshot(ro) == ro_before


# -- beyond the matrix ---------------------------------------------------------------------
def test_compare_of_different_scenarios_runs_when_allowed(recs, tmp_path: Path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(_metrics_json(recs["ok"], "pull-up"))
    b.write_text(_metrics_json(recs["ok"], "takeoff"))
    assert main(["compare", str(a), str(b), "--allow-different-scenarios"]) == 0
    assert "REGRESSED" not in capsys.readouterr().err


@pytest.mark.parametrize(("pose", "rc"), [("0 0 0 0 0 0", 0), ("0 0 0.5 0 0 0", 1)])
def test_platform_ik_outside_the_stroke_is_a_failed_check(pose, rc, capsys):
    assert main(["platform", "ik", "--pose", *pose.split()]) == rc
    out = capsys.readouterr().out
    assert ("OUTSIDE the stroke limits" in out) == (rc == 1)


@pytest.mark.parametrize(
    "argv",
    [
        ["--debug", "metrics", "NOFILE.mcap"],
        ["metrics", "NOFILE.mcap", "--debug"],
        ["metrics", "--debug", "NOFILE.mcap"],
        ["platform", "ik", "--debug", "--pose", "0", "0", "0", "0", "0", "nan"],
    ],
)
def test_debug_is_accepted_before_and_after_the_command(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    # --debug adds the traceback; bad input is still exit 2 (issue 26, I)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "ConfigError" in err
    assert err.rstrip().splitlines()[-1].startswith("washout-sim: error: ")


def test_debug_after_the_command_shows_the_traceback_in_a_process(tmp_path: Path):
    res = run_cli("metrics", "NOFILE.mcap", "--debug", cwd=tmp_path, timeout=120)
    assert res.returncode == 2
    assert "Traceback" in res.stderr and "NOFILE.mcap: file not found" in res.stderr
    res = run_cli("metrics", "NOFILE.mcap", cwd=tmp_path, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip() == "washout-sim: error: NOFILE.mcap: file not found"


@pytest.mark.parametrize("what", ["replay", "fly"])
def test_a_run_failing_after_its_rename_puts_back_the_files_it_replaced(
    what, recs, tmp_path: Path, tmp_path_factory, monkeypatch
):
    """Item 9: whatever fails after the recorder renamed its files (here: the summary's
    metrics, computed while the file syncs and raised once it is renamed, in the forked
    motion process or not), the recording and ``.rrd`` that were there before are back,
    byte for byte."""
    import os

    import washout_sim.metrics as metrics

    keep = tmp_path / "existing.mcap"
    shutil.copyfile(recs["ok"], keep)
    shutil.copyfile(recs["ok.rrd"], keep.with_suffix(".rrd"))
    before = _snapshot(tmp_path)
    renamed = tmp_path_factory.mktemp("marks") / "renamed"  # seen from the motion process too
    replace = os.replace

    def noting_replace(src, dst, *a, **k):
        replace(src, dst, *a, **k)
        if Path(dst) == keep:
            renamed.write_text("the new recording was in place")

    def boom(signals):
        raise RuntimeError("the summary failed")

    monkeypatch.setattr(os, "replace", noting_replace)
    monkeypatch.setattr(metrics, "compute_metrics", boom)
    monkeypatch.chdir(tmp_path)
    argv = (
        ["replay", EXAMPLE, "-o", str(keep), "-q"]
        if what == "replay"
        else ["fly", str(_short_scenario(tmp_path)), "-o", str(keep), "-q"]
    )
    before = _snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="the summary failed"):
        main(argv)
    assert renamed.exists()  # the failure came after the rename
    assert _snapshot(tmp_path) == before  # same bytes, no .previous or .partial left


def _short_scenario(d: Path) -> Path:
    text = (ROOT / "aircraft_scenarios" / "level-to-climb.toml").read_text()
    p = d / "short.toml"
    p.write_text(text.replace("duration_s = ", "duration_s = 1.0 # ", 1))
    return p


@pytest.mark.parametrize(
    ("rec", "expect"),
    [
        ("name-escapes", "runs/escaped-replay.mcap"),
        ("name-absolute", "runs/abs-path-replay.mcap"),
        ("name-250", f"runs/{'n' * 120}-replay.mcap"),
    ],
)
def test_default_output_name_is_sanitised_inside_runs(rec, expect, recs, tmp_path, monkeypatch):
    """Items 3 and 10: a scenario's name is input; its default output stays in ``runs/``."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    shutil.copyfile(recs[rec], work / "in.mcap")
    monkeypatch.chdir(work)
    assert main(["replay", "in.mcap", "-q", "--rerun", "off"]) == 0
    made = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert made == ["a/b/in.mcap", f"a/b/{expect}"]  # nothing beside runs/, nothing above


def test_recover_finds_the_partial_a_killed_run_left(recs, tmp_path: Path, monkeypatch, capsys):
    """Item 13: ``recover NAME.mcap`` reads ``.NAME.mcap.partial`` when NAME.mcap is absent."""
    data = recs["ok"].read_bytes()
    partial = partial_path_for(tmp_path / "run.mcap")
    partial.write_bytes(data[: len(data) * 2 // 3])  # a run killed two thirds of the way in
    monkeypatch.chdir(tmp_path)
    assert main(["recover", "run.mcap", "-o", "fixed.mcap"]) == 0
    out, err = capsys.readouterr()
    assert partial.name in err and "recovered" in out
    rec = read_recording(tmp_path / "fixed.mcap")
    assert rec.log_time_ns["/aircraft/cues"].size > 10
    assert partial.exists()  # evidence kept


def test_a_late_error_about_an_inherited_key_names_the_file(tmp_path: Path):
    """Item 12: a key the file does not set (from its base preset) gets the file, no line."""
    from washout_sim.cueing.loader import located_at

    w = tmp_path / "w.toml"
    w.write_text("[translational.y]\nomega_hp = 2.0\n")
    with pytest.raises(ConfigError) as e, located_at(w):
        raise ConfigError("too high", key="translational.x.omega_hp")
    assert str(e.value) == f"{w}: translational.x.omega_hp: too high (from the base preset)"
    with pytest.raises(ConfigError) as e, located_at(w):
        raise ConfigError("too high", key="translational.y.omega_hp")
    assert str(e.value) == f"{w}:2: translational.y.omega_hp: too high"
    with pytest.raises(ConfigError) as e, located_at("paper"):
        raise ConfigError("too high", key="translational.y.omega_hp")
    assert str(e.value) == "translational.y.omega_hp: too high"


@pytest.mark.parametrize("cmd", ["recover", "view-save", "figures"])
def test_outputs_into_a_missing_directory_are_made(cmd, recs, tmp_path, monkeypatch, capsys):
    """Item 3: a missing output directory is created (as ``fly``/``replay`` do), not a
    traceback."""
    shutil.copyfile(recs["ok"], tmp_path / "x.mcap")
    monkeypatch.chdir(tmp_path)
    argv = {
        "recover": ["recover", "x.mcap", "-o", "new/dir/f.mcap"],
        "view-save": ["view", "x.mcap", "--save", "new/dir/v.rrd"],
        "figures": ["figures", "x.mcap", "-o", "new/dir"],
    }[cmd]
    assert main(argv) == 0
    assert "new/dir" in capsys.readouterr().out
    assert any((tmp_path / "new" / "dir").iterdir())


@pytest.mark.parametrize("cmd", [["table", "--json"], ["metrics", "--json"], ["table"]])
def test_a_reader_that_left_is_no_traceback(cmd, recs, tmp_path: Path):
    """``table --json r*.mcap | head -c 1`` (issue 26, G): the pipe's reader is gone before
    the command writes, so every write and the flush at exit meet EPIPE."""
    r, w = os.pipe()
    os.close(r)  # the reader has left before anything is written
    try:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        res = subprocess.run(
            [sys.executable, "-m", "washout_sim", *cmd, str(recs["ok"])],
            stdout=w, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env, timeout=120,
        )  # fmt: skip
    finally:
        os.close(w)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


def test_absurd_cues_replay_without_numpy_warnings(tmp_path: Path):
    """1e300 cues (issue 26, I): the run holds the limits and reports n/a where the metrics
    overflow; numpy's "RuntimeWarning: overflow" does not reach the user's terminal."""
    lines = ["t,f_x,f_y,f_z,p,q,r"]
    for i in range(400):
        v = "1e300" if 100 < i < 200 else "0"
        lines.append(f"{i * 0.01:.2f},{v},0,-9.80665,{v},0,0")
    (tmp_path / "huge.csv").write_text("\n".join(lines) + "\n")
    res = run_cli("replay", "huge.csv", "-o", "huge.mcap", "--rerun", "off", "-q", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "Warning" not in res.stderr, res.stderr
    assert "score n/a" in res.stdout
    rec = read_recording(tmp_path / "huge.mcap")
    assert rec.log_time_ns["/aircraft/cues"].size > 0
