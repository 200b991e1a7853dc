"""The fidelity claims of the ``mpc`` preset over the seven bundled scenarios (issue 16).

Every bundled scenario is flown once in JSBSim, then run with the MPC (through the platform
stage, :func:`washout_sim.mpc.library.run_mpc`) and with the classical ``paper`` and
``simona`` presets (``MotionLoop.run_block``); the cue metrics and the fidelity score are
deterministic numbers, so these are exact claims about this code, not about a machine.
``scripts/mpc_library.py`` prints the same comparison as a table.
"""

from __future__ import annotations

import glob
from pathlib import Path

import pytest

from washout_sim.mpc import MPC_PRESETS
from washout_sim.mpc.library import CLASSICAL, classical_doc, compare, mpc_doc
from washout_sim.platform import load_platform
from washout_sim.tune.library import fly_library

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def comparison():
    names = sorted(glob.glob(str(ROOT / "aircraft_scenarios" / "*.toml")))
    assert len(names) == 7
    lib = fly_library(names)
    geom = load_platform("default")
    mpc = [mpc_doc(sc, MPC_PRESETS["mpc"], geom) for sc in lib]
    classical = {p: [classical_doc(sc, p, geom) for sc in lib] for p in CLASSICAL}
    return compare(mpc, classical)


def test_beats_the_better_classical_preset_in_six_of_seven(comparison) -> None:
    assert comparison.n == 7
    assert comparison.wins >= 6, comparison.checks()[0][0]


def test_library_score_is_better_than_both_presets(comparison) -> None:
    s = comparison.scores
    assert s["mpc"] < min(s[p] for p in CLASSICAL), comparison.checks()[1][0]


@pytest.mark.xfail(
    strict=True,
    reason="not reached without a known future: the library score (geometric mean of the "
    "ratios to paper) is 0.833, 16.7 % below paper's (25.9 % with --preview); pull-up's and "
    "yaw-ramp's sustained load factor (f_z), which no platform holds, keep even an ideal "
    "drive far from 0 there (scripts/mpc_library.py --bound; see the preset's comment)",
)
def test_library_score_is_25_percent_better(comparison) -> None:
    assert comparison.gain >= 0.25, comparison.checks()[1][0]


def test_false_cue_time_is_not_higher(comparison) -> None:
    fc = comparison.false_cue_s
    assert fc["mpc"] <= fc[comparison.best], comparison.checks()[2][0]


def test_workspace_and_limiter(comparison) -> None:
    assert comparison.peak_use_pct <= 100.0
    lim = comparison.interventions
    assert lim["mpc"] <= lim[comparison.best], comparison.checks()[3][0]
    assert comparison.solve_failures == 0
