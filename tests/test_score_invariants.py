"""What any cue-fidelity score must get right, on every bundled scenario (issue 27).

Each flight is the session's ``flown`` recording; its aircraft cues are replayed with other
drives through the library (``MotionLoop.run_block``, what ``replay`` runs), the motionless
drive also through ``washout-sim replay`` with a washout file whose every gain is 0.
Checked under both threshold sets (``score``: design, ``score.measured``: Benson's).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, run_cli

from washout_sim.cues_input import read_cues_recording
from washout_sim.metrics import compute_metrics
from washout_sim.metrics.score import THRESHOLD_SETS
from washout_sim.mpc import MPC_PRESETS
from washout_sim.mpc.library import mpc_doc, scaled_washout
from washout_sim.platform import load_platform
from washout_sim.tune.library import FlownScenario, _replayed, scenario_metrics
from washout_sim.washout import load_washout

SCORES = tuple(THRESHOLD_SETS.values())  # "score", "score.measured"

#: A washout with every channel off: the platform holds its start pose, no cue at all.
STILL_TOML = """algorithm = "classical"
base = "paper"
[translational.x]
gain = 0.0
[translational.y]
gain = 0.0
[translational.z]
gain = 0.0
[tilt]
gain = 0.0
[rotational.roll]
gain = 0.0
[rotational.pitch]
gain = 0.0
[rotational.yaw]
gain = 0.0
"""


@pytest.fixture(scope="module")
def library(flown) -> dict[str, FlownScenario]:
    """The aircraft cues of every flown recording, as a replay reads them."""
    out = {}
    for name, path in flown.items():
        stream, _, _ = read_cues_recording(path)
        out[name] = FlownScenario(name, stream.rate_hz, stream.f_A, stream.w_A)
    return out


@pytest.fixture(scope="module")
def still(flown, tmp_path_factory) -> dict[str, dict]:
    """The motionless drive on every flight, through ``replay`` and ``metrics --json``."""
    d = tmp_path_factory.mktemp("still")
    toml = d / "still.toml"
    toml.write_text(STILL_TOML)
    out = {}
    for name, rec in flown.items():
        mcap = d / f"{name}.mcap"
        res = run_cli("replay", str(rec), "--washout", str(toml), "-o", str(mcap),
                      "--rerun", "off", "-q")  # fmt: skip
        assert res.returncode == 0, res.stderr
        res = run_cli("metrics", str(mcap), "--json")
        assert res.returncode == 0, res.stderr
        out[name] = json.loads(res.stdout)
    return out


def _metrics(flown, name: str) -> dict:
    res = run_cli("metrics", str(flown[name]), "--json")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _v(doc: dict, name: str) -> float:
    return doc["metrics"][name]["value"]


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_motionless_drive_is_motionless_and_scores_like_its_replay(library, still, name):
    doc = still[name]
    # no cue at all: the legs never move
    assert _v(doc, "velocity.peak_use_pct") < 1e-6
    assert _v(doc, "overall.perceived.false_cue_time_s") == 0.0
    # the library's replay of the same drive gives the same score as the CLI's
    ms = scenario_metrics(library[name], scaled_washout(load_washout("paper"), 0.0),
                          load_platform("default"))  # fmt: skip
    for s in SCORES:
        assert ms.value(s) == pytest.approx(_v(doc, s), rel=1e-9)


#: Where a preset is no better than no motion, by the perceived error itself (README,
#: "Cue metrics and the CI gate"), and under which threshold sets.
NOT_BETTER = {
    # simona starts takeoff at a trim beyond its limiter's knee (a 2.6 m/s^2 run-up): the
    # limiter scales the command to 0.24 from the first step and the cab stays near
    # neutral, so its perceived f_x error (5.00 thresholds) and pitch-rate error (0.45)
    # exceed the motionless drive's (4.90, 0.11), and it misses the same cues
    ("simona", "takeoff"): SCORES,
    # simona on turbulence-cruise: worse than no motion in f_z and pitch rate, better in
    # f_x and roll; a tie under the design thresholds (within 0.1 %), better under the
    # measured ones (its smaller cues are above them more often)
    ("simona", "turbulence-cruise"): ("score",),
}


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("drive", ["paper", "simona", "mpc"])
def test_the_motionless_drive_scores_worse_than_every_drive(flown, library, still, name, drive):
    geom = load_platform("default")
    sc = library[name]
    if drive == "paper":
        doc = _metrics(flown, name)  # the flight's own recording
    elif drive == "mpc":
        doc = mpc_doc(sc, MPC_PRESETS["mpc"], geom)
    else:
        ms = scenario_metrics(sc, load_washout(drive), geom)
        doc = {"metrics": {s: {"value": ms.value(s)} for s in SCORES}}
    # the aircraft's perceived cue moves in this scenario (else there is nothing to miss)
    assert _v(still[name], "overall.perceived.missing_cue_time_s") > 0.0
    for s in SCORES:
        drive_s, still_s = _v(doc, s), _v(still[name], s)
        if s in NOT_BETTER.get((drive, name), ()):
            # pinned, so that the README's exception is re-examined when it changes
            assert drive_s >= still_s and drive_s < 1.1 * still_s, (s, drive_s, still_s)
        else:
            assert drive_s < still_s, (s, drive_s, still_s)


#: The sweep's gain factors, 1 -> 0.
FACTORS = np.round(np.linspace(1.0, 0.0, 11), 10)

#: The error term's growth, in thresholds, from which a step of the sweep must not score
#: better (1 % of a threshold: below it the error is flat and a drive that gives fewer
#: false cues at the same error is rightly better).
GROWTH = 0.01


@pytest.mark.parametrize("name", SCENARIOS)
def test_scaling_paper_toward_zero_never_helps_once_its_errors_grow(library, name):
    """A common gain factor k = 1, 0.9, ..., 0 on every gain of ``paper``. Asserted, for
    each threshold set: (a) no factor below k*, the factor with the least error term E,
    scores lower than k* itself; (b) wherever one step down the sweep raises E by at least
    GROWTH, the score does not fall."""
    geom = load_platform("default")
    paper = load_washout("paper")
    runs = [scenario_metrics(library[name], scaled_washout(paper, k), geom) for k in FACTORS]
    for s in SCORES:
        score = np.array([ms.value(s) for ms in runs])
        err = np.array([ms.value(f"{s}.error_thr") for ms in runs])
        assert np.all(np.isfinite(score))
        best = int(np.argmin(err))
        tail = score[best:]
        assert np.all(tail[1:] >= tail[0]), (s, FACTORS[best], tail)
        for i in range(len(FACTORS) - 1):
            if err[i + 1] - err[i] >= GROWTH:
                assert score[i + 1] >= score[i], (s, FACTORS[i], FACTORS[i + 1], score)
        # the motionless end is the worst of the sweep
        assert score[-1] == score.max(), (s, score)


@pytest.mark.parametrize("name", SCENARIOS)
def test_a_perfect_cab_scores_zero(library, name):
    """The aircraft's cues replayed as the cab's: no error, no false and no missing cue."""
    sig = _replayed(library[name], load_washout("paper"), load_platform("default"))
    perfect = dataclasses.replace(sig, f_cab=sig.f_aircraft, w_cab=sig.w_aircraft)
    ms = compute_metrics(perfect)
    for s in SCORES:
        assert ms.value(f"{s}.error_thr") == 0.0
        assert ms.value(f"{s}.false_cue_fraction") == 0.0
        assert ms.value(f"{s}.missing_cue_fraction") == 0.0
        assert ms.value(s) == 0.0
    assert ms.value("overall.perceived.missing_cue_time_s") == 0.0
    # and any imperfection costs: the paper drive itself scores above 0
    assert compute_metrics(sig).value("score") > 0.0
    assert not math.isnan(compute_metrics(sig).value("score.measured"))


def test_a_still_toml_is_a_valid_washout_file(tmp_path: Path):
    """The test's motionless washout file is what ``scaled_washout(paper, 0)`` gives."""
    p = tmp_path / "still.toml"
    p.write_text(STILL_TOML)
    assert load_washout(str(p)) == scaled_washout(load_washout("paper"), 0.0)
