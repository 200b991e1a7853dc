"""SPACE.toml of ``washout-sim tune``: a good file reads back, bad ones are one line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from washout_sim.cueing.loader import load_cueing
from washout_sim.infra.config_error import ConfigError
from washout_sim.tune.space import apply_params, load_space

GOOD = """\
washout = "paper"

[parameters."translational.x.omega_hp"]
low = 0.5
high = 5.0
scale = "log"

[parameters."tilt.gain"]
low = 0.2
high = 1.2

[constraints]
max_stroke_use_pct = 90.0
max_limiter_interventions = 0
"""


def _write(tmp_path: Path, text: str, name: str = "space.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_space_reads_back(tmp_path):
    s = load_space(_write(tmp_path, GOOD))
    assert [p.name for p in s.parameters] == ["translational.x.omega_hp", "tilt.gain"]
    assert s.parameters[0].log and not s.parameters[1].log
    assert (s.parameters[0].low, s.parameters[0].high) == (0.5, 5.0)
    assert s.start == load_cueing("paper")
    assert dict(s.constraints.bounds) == {
        "max_stroke_use_pct": 90.0,
        "max_limiter_interventions": 0.0,
    }
    # a breach is positive, a met bound is not; an undefined metric is a breach
    v = s.constraints.violations(
        {
            "stroke.peak_use_pct": 95.0,
            "velocity.peak_use_pct": 1.0,
            "acceleration.peak_use_pct": 1.0,
            "limiter.interventions": float("nan"),
        }
    )
    assert v == [5.0, 1.0]


def test_start_from_a_washout_file_next_to_the_space(tmp_path):
    _write(tmp_path, 'base = "simona"\n[tilt]\ngain = 0.7\n', "start.toml")
    s = load_space(_write(tmp_path, GOOD.replace('"paper"', '"start.toml"')))
    assert s.start.base == "simona" and s.start.tilt.gain == 0.7


def test_apply_params_changes_only_the_named_keys():
    start = load_cueing("paper")
    p = apply_params(start, {"translational.y.omega_hp": 1.5, "tilt.rate_limit_deg_s": 4.0})
    assert p.translational.y.omega_hp == 1.5 and p.tilt.rate_limit_deg_s == 4.0
    assert p.translational.x == start.translational.x and p.rotational == start.rotational


BAD = [
    # (what to replace in GOOD, by what, the key, the line, a word of the reason)
    ('"translational.x.omega_hp"', '"translational.x.omega_hpp"',
     "parameters.translational.x.omega_hpp", 3, "unknown washout parameter"),
    ("high = 5.0", "high = 0.5", "parameters.translational.x.omega_hp.high", 5, "empty range"),
    ("low = 0.5", "low = 0.0", "parameters.translational.x.omega_hp.low", 4, "log range"),
    ("low = 0.5", "low = -1.0", "parameters.translational.x.omega_hp.low", 4, "log range"),
    ("high = 1.2", "high = 3.0", "parameters.tilt.gain.high", 10, "must be in"),
    ('scale = "log"', 'scale = "exp"', "parameters.translational.x.omega_hp.scale", 6, "one of"),
    ("high = 1.2", "high = 1.2\nstep = 0.1", "parameters.tilt.gain.step", 11, "unknown key"),
    ("max_stroke_use_pct = 90.0", "max_stroke_use_pct = -1.0",
     "constraints.max_stroke_use_pct", 13, ">= 0"),
    ("max_stroke_use_pct", "max_stroke_pct", "constraints.max_stroke_pct", 13, "unknown key"),
    ('washout = "paper"', 'washout = "papper"', "washout", 1, "unknown washout preset"),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "key", "line", "why"), BAD)
def test_bad_space_names_file_line_and_key(tmp_path, old, new, key, line, why):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as info:
        load_space(path)
    e = info.value
    assert (e.file, e.line, e.key) == (str(path), line, key), str(e)
    assert why in e.reason


def test_no_parameters_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="no parameter to tune"):
        load_space(_write(tmp_path, 'washout = "paper"\n'))


@pytest.mark.parametrize("case", [0, 1, 2])
def test_cli_bad_space_exits_2_with_one_line(tmp_path, case):
    old, new, key, line, _ = BAD[case]
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    study = tmp_path / "study"
    res = subprocess.run(
        [sys.executable, "-m", "washout_sim", "tune", str(path), "--study", str(study)],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert lines[0].startswith(f"washout-sim: error: {path}:{line}: {key}: "), lines[0]
    assert not study.exists()  # nothing made before the input was checked


@pytest.mark.parametrize("argv", [["--help"], ["tune", "--help"], ["scenarios"]])
def test_optuna_and_dask_stay_out_of_start_up(argv):
    code = (
        "import contextlib, io, sys\nfrom washout_sim.cli import main\n"
        "try:\n    with contextlib.redirect_stdout(io.StringIO()):\n"
        f"        main({argv!r})\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('optuna', 'dask', 'distributed') if m in sys.modules))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize(
    ("extra", "space_tail", "key"),
    [
        (["--scenarios", "no-such-scenario"], "", "--scenarios"),
        (["--trials", "0"], "", "--trials"),
        (["--scenarios", "level-to-climb"], '[objective]\nweights = { "pull-up" = 2.0 }\n',
         "objective.weights.pull-up"),
    ],
)  # fmt: skip
def test_cli_bad_options_exit_2_before_anything_is_made(tmp_path, extra, space_tail, key):
    path = _write(tmp_path, GOOD + space_tail)
    study = tmp_path / "study"
    res = subprocess.run(
        [sys.executable, "-m", "washout_sim", "tune", str(path), "--study", str(study), *extra],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{key}: " in lines[0], lines
    assert not study.exists()
