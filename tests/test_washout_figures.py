"""Figures: the seed paper's Figures 4-8 for its two cases, cue and tilt figures, overlays.

The seed paper's cases (REFERENCE.md, "Seed paper"): level flight to climb (Figs. 4-6) and
"yaw rate rising to 15 deg/s after about 10 s" (Figs. 7-8). They ship as prescribed aircraft
cues in ``aircraft_scenarios/paper-*.csv`` and are run here through ``washout-sim replay``.
"""

from __future__ import annotations

import math
import re
import runpy
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli
from washout_sim.cueing.classical import PRESETS, ClassicalWashout
from washout_sim.cueing.classical.figures import SEED_FIGURES, plot_seed_figures
from washout_sim.maths.frames import G
from washout_sim.record import read_recording
from washout_sim.run.cues_input import read_cues_csv

DT = 1.0 / 120.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
YAW_CSV = ROOT / "aircraft_scenarios" / "paper-yaw-rate-ramp.csv"
CLIMB_CSV = ROOT / "aircraft_scenarios" / "paper-level-to-climb.csv"
EXAMPLE_CSV = ROOT / "aircraft_scenarios" / "example-cues.csv"
CUE_PNGS = ("cues-specific-force.png", "cues-angular-velocity.png", "tilt.png")


def _pngs(d: Path) -> set[str]:
    return {p.name for p in d.glob("*.png")}


def _assert_png(p: Path) -> None:
    data = p.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 5000, p


# -- the seed figures as a function ------------------------------------------------------
def _seed_inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, 30.0, DT)
    f = np.zeros((len(t), 3))
    f[:, 2] = -G
    f[(t > 5.0) & (t < 8.0), 2] = -1.2 * G
    f[t > 5.0, 0] = 0.3
    w = np.zeros((len(t), 3))
    w[:, 2] = math.radians(15.0) * np.clip(t / 10.0, 0.0, 1.0)
    return t, f, w


def test_writes_the_chosen_seed_figures_one_run_or_several(tmp_path: Path) -> None:
    t, f, w = _seed_inputs()
    paper = ClassicalWashout(PRESETS["paper"], DT).run(f, w)
    simona = ClassicalWashout(PRESETS["simona"], DT).run(f, w)
    paths = plot_seed_figures(t, f, w, paper, tmp_path / "all")
    assert [p.name for p in paths] == [SEED_FIGURES[k] for k in (4, 5, 6, 7, 8)]
    for p in paths:
        _assert_png(p)
    two = plot_seed_figures(
        t, f, w, [paper, simona], tmp_path / "yaw", labels=["paper", "simona"], figures=(8, 7)
    )
    assert [p.name for p in two] == [SEED_FIGURES[7], SEED_FIGURES[8]]
    assert _pngs(tmp_path / "yaw") == {SEED_FIGURES[7], SEED_FIGURES[8]}


def test_seed_figures_refuse_mismatched_inputs(tmp_path: Path) -> None:
    t, f, w = _seed_inputs()
    res = ClassicalWashout(PRESETS["simona"], DT).run(f, w)
    with pytest.raises(ValueError):
        plot_seed_figures(t[:-1], f, w, res, tmp_path)
    with pytest.raises(ValueError, match="among"):
        plot_seed_figures(t, f, w, res, tmp_path, figures=(3,))
    with pytest.raises(ValueError, match="label"):
        plot_seed_figures(t, f, w, [res, res], tmp_path, labels=["one"])


# -- the paper's cases as CSV ----------------------------------------------------------
def test_yaw_csv_is_the_papers_case() -> None:
    """Body yaw rate 0 -> 15 deg/s linearly over 10 s, then held; wings level at 1 g."""
    s = read_cues_csv(YAW_CSV, 120.0)
    t, r = s.t, s.w_A[:, 2]
    ramp, hold = t <= 10.0, t >= 10.0
    np.testing.assert_allclose(r[ramp], math.radians(15.0) * t[ramp] / 10.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r[hold], math.radians(15.0), rtol=0, atol=1e-9)
    assert r[0] == 0.0 and t[-1] >= 30.0  # long enough to see the washout settle
    np.testing.assert_array_equal(s.w_A[:, :2], 0.0)
    np.testing.assert_allclose(s.f_A, np.tile([0.0, 0.0, -G], (t.size, 1)), atol=1e-5)


def test_climb_csv_is_the_level_to_climb_flight(flown, tmp_path: Path) -> None:
    """The committed CSV is what scripts/make_paper_cases.py writes from a level-to-climb
    flight of this checkout (so a change on the flight side shows up here)."""
    script = runpy.run_path(str(ROOT / "scripts" / "make_paper_cases.py"))
    out = script["write_level_to_climb"](tmp_path / "c.csv", recording=flown["level-to-climb"])
    assert out.read_text() == CLIMB_CSV.read_text()
    s = read_cues_csv(CLIMB_CSV, 120.0)
    level, climb = s.t < 10.0, s.t > 30.0
    # Level at 1 g before the climb (f_z = -g within 0.1 m/s^2); climbing after it: the
    # nose is up, so gravity's reaction gives f_x > 0 (f = a - g, x forward).
    assert np.abs(s.f_A[level, 2] + G).max() < 0.1
    assert np.abs(s.f_A[level, 0]).max() < 0.1 and s.f_A[climb, 0].mean() > 0.5
    assert (s.attitude[climb, 1] - s.attitude[level, 1].mean()).mean() > math.radians(3.0)


# -- end to end through the CLI ----------------------------------------------------------
@pytest.fixture(scope="module")
def replays(tmp_path_factory) -> dict[str, Path]:
    """The paper's two cases (paper preset, and the yaw ramp with simona) and the example
    CSV, replayed through the CLI."""
    d = tmp_path_factory.mktemp("replays")
    jobs = {
        "yaw": (YAW_CSV, "paper"),
        "yaw-simona": (YAW_CSV, "simona"),
        "climb": (CLIMB_CSV, "paper"),
        "example": (EXAMPLE_CSV, "paper"),
    }
    out = {}
    for name, (csv, washout) in jobs.items():
        mcap = d / f"{name}.mcap"
        res = run_cli("replay", str(csv), "--washout", washout, "-o", str(mcap), "--rerun", "off")
        assert res.returncode == 0, (name, res.stderr)
        out[name] = mcap
    return out


@pytest.mark.parametrize(
    ("run", "case", "paper_figs"),
    [
        ("yaw", "paper-yaw-rate-ramp", (7, 8)),
        ("climb", "paper-level-to-climb", (4, 5, 6)),
        ("example", "example-cues", ()),
    ],
)
def test_figures_draw_the_paper_figures_only_for_their_case(
    replays, tmp_path: Path, run: str, case: str, paper_figs: tuple[int, ...]
) -> None:
    out = tmp_path / "figs"
    res = run_cli("figures", str(replays[run]), "-o", str(out))
    assert res.returncode == 0, res.stderr
    want = {f"{case}-{n}" for n in CUE_PNGS} | {SEED_FIGURES[k] for k in paper_figs}
    assert _pngs(out) == want
    assert {Path(line).name for line in res.stdout.split()} == want
    for p in out.glob("*.png"):
        _assert_png(p)


def test_the_jsbsim_yaw_ramp_is_not_the_papers_case(flown, tmp_path: Path) -> None:
    res = run_cli("figures", str(flown["yaw-ramp"]), "-o", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert _pngs(tmp_path) == {f"yaw-ramp-{n}" for n in CUE_PNGS}


def test_readme_reports_the_measured_peak_yaw_rate_of_yaw_ramp(flown) -> None:
    r = read_recording(flown["yaw-ramp"]).signals["/aircraft/cues"]["angular_velocity"][:, 2]
    row = next(x for x in (ROOT / "README.md").read_text().splitlines() if "| `yaw-ramp`" in x)
    stated = float(re.search(r"peak body yaw rate ([0-9.]+) deg/s", row).group(1))
    assert stated == pytest.approx(math.degrees(np.abs(r).max()), abs=0.1)


def test_figures_overlay_runs_of_one_input(replays, tmp_path: Path) -> None:
    out = tmp_path / "overlay"
    res = run_cli("figures", str(replays["yaw"]), str(replays["yaw-simona"]), "-o", str(out))
    assert res.returncode == 0, res.stderr
    single = tmp_path / "single"
    assert run_cli("figures", str(replays["yaw"]), "-o", str(single)).returncode == 0
    want = {*(f"paper-yaw-rate-ramp-{n}" for n in CUE_PNGS), SEED_FIGURES[7], SEED_FIGURES[8]}
    assert _pngs(out) == _pngs(single) == want
    for name in _pngs(out):  # the second run's traces are drawn too
        assert (out / name).read_bytes() != (single / name).read_bytes(), name


@pytest.mark.parametrize("other", ["climb", "example"])
def test_figures_refuse_runs_of_different_inputs(replays, tmp_path: Path, other: str) -> None:
    out = tmp_path / "refused"
    res = run_cli("figures", str(replays["yaw"]), str(replays[other]), "-o", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert f"{replays[other]}: input: not the same input as yaw.mcap" in lines[0]
    assert not out.exists()


def test_replayed_yaw_ramp_cab_yaw_rate_is_high_passed(replays) -> None:
    """Seed Figs. 7-8: the yaw rate through the high-pass rises with the onset of the ramp,
    in the aircraft's direction, then washes out toward zero although the aircraft's rate
    keeps rising to 15 deg/s and is held."""
    rec = read_recording(replays["yaw"])
    t = rec.log_time_ns["/platform/cues"] / 1e9
    r_cab = rec.signals["/platform/cues"]["angular_velocity"][:, 2]
    r_air = rec.signals["/aircraft/cues"]["angular_velocity"][:, 2]
    k_peak = int(np.argmax(np.abs(r_cab[t < 10.0])))
    peak = r_cab[k_peak]
    assert peak > math.radians(0.1) and 0.2 < t[k_peak] < 5.0  # rises, yaw right like r
    assert r_air[t > 10.0].min() > 0.99 * math.radians(15.0)
    assert abs(r_cab[np.searchsorted(t, 9.9)]) < 0.05 * peak  # washed out within the ramp
    assert np.abs(r_cab[t > 30.0]).max() < 0.01 * peak  # and after the hold
