"""The fidelity claims of the coupled ``mpc6`` preset over the seven scenarios (issue 31).

Every bundled scenario is flown once in JSBSim, then run with the coupled MPC, the
decoupled ``mpc`` preset (both through the platform stage, as ``fly`` runs them) and the
classical ``paper`` and ``simona`` presets; the scores are deterministic numbers, so these
are claims about this code, not about a machine (``scripts/mpc6_library.py`` prints the
same comparison as a table; the README's table is its output).
"""

from __future__ import annotations

import glob
from pathlib import Path

import pytest

from washout_sim.cueing.mpc import MPC_PRESETS
from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS
from washout_sim.cueing.mpc.joint_bound import scenario_bound_joint
from washout_sim.metrics.score import library_ratio, score_name, shares_closed
from washout_sim.metrics.table import read_bounds
from washout_sim.perception import AXES
from washout_sim.platform import load_platform
from washout_sim.tune.library import fly_library
from washout_sim.tune.mpc_library import CLASSICAL, classical_doc, mpc_doc

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
THRESHOLDS = ("design", "measured")


@pytest.fixture(scope="module")
def lib():
    names = sorted(glob.glob(str(ROOT / "aircraft_scenarios" / "*.toml")))
    assert len(names) == 7
    return fly_library(names)


@pytest.fixture(scope="module")
def docs(lib):
    geom = load_platform("default")
    out = {p: [classical_doc(sc, p, geom) for sc in lib] for p in CLASSICAL}
    for preview in (False, True):
        tag = "+preview" if preview else ""
        out["mpc6" + tag] = [mpc_doc(sc, MPC6_PRESETS["mpc6"], geom, preview=preview) for sc in lib]
        out["mpc" + tag] = [mpc_doc(sc, MPC_PRESETS["mpc"], geom, preview=preview) for sc in lib]
    return out


def _paper(docs):
    return {d["scenario"]: d for d in docs["paper"]}


def _score(d, ts):
    return d["metrics"][score_name(ts)]["value"]


BOUNDS = ROOT / "aircraft_scenarios" / "baselines" / "bounds.json"
APART = ROOT / "aircraft_scenarios" / "baselines" / "bounds-axes-apart.json"


def _bounds(ts, path=BOUNDS, kind="joint"):
    k, b = read_bounds(path)
    assert k == kind
    return {s: v[ts] for s, v in b.items()}


def _moving(doc) -> list[str]:
    m = doc["metrics"]
    return [a for a in AXES if m[f"{a}.perceived.correlation"]["value"] is not None]


def test_the_committed_joint_bound_is_this_codes(lib, docs) -> None:
    """pull-up (the shortest flight) recomputed: the file holds what the code gives."""
    sc = next(s for s in lib if s.name == "pull-up")
    paper = _paper(docs)[sc.name]
    got, _ = scenario_bound_joint(sc, load_platform("default"), _moving(paper))
    for ts in THRESHOLDS:
        assert got[ts] == pytest.approx(_bounds(ts)[sc.name], rel=1e-6)


@pytest.mark.parametrize("ts", THRESHOLDS)
def test_the_joint_bound_is_below_every_drive_and_above_the_axes_apart_one(docs, ts) -> None:
    joint, apart = _bounds(ts), _bounds(ts, APART, "axes-apart")
    assert set(joint) == set(apart) == {d["scenario"] for d in docs["paper"]}
    for sc in joint:
        assert joint[sc] > apart[sc], sc  # tighter
    key = f"{score_name(ts)}.error_thr"
    for name, run in docs.items():
        for d in run:  # the error term alone: the bound is on E (F, M >= 0)
            assert joint[d["scenario"]] <= d["metrics"][key]["value"], (name, d["scenario"])


@pytest.mark.parametrize("ts", THRESHOLDS)
def test_wins_every_scenario_against_the_better_classical_preset(docs, ts) -> None:
    for a, b, c in zip(docs["mpc6"], *(docs[p] for p in CLASSICAL), strict=True):
        assert _score(a, ts) < min(_score(b, ts), _score(c, ts)), a["scenario"]


@pytest.mark.parametrize("ts", THRESHOLDS)
@pytest.mark.parametrize("tag", ["", "+preview"])
def test_library_ratio_is_below_the_decoupled_mpcs(docs, ts, tag) -> None:
    paper = _paper(docs)
    r6 = library_ratio(docs["mpc6" + tag], paper, thresholds=ts)
    r = library_ratio(docs["mpc" + tag], paper, thresholds=ts)
    assert r6 < r


def test_no_failed_solve_and_no_limiter_intervention(docs) -> None:
    """margin 0.211 >= 0.2 = 1 - the limiter's knee: no planned leg reaches the knee."""
    for d in docs["mpc6"] + docs["mpc6+preview"]:
        assert d["solve_failures"] == 0, d["scenario"]
        assert d["metrics"]["limiter.interventions"]["value"] == 0, d["scenario"]
        assert d["metrics"]["stroke.peak_use_pct"]["value"] <= 100.0


def _cue_time(docs) -> float:
    names = ("overall.perceived.false_cue_time_s", "overall.perceived.missing_cue_time_s")
    return sum(d["metrics"][n]["value"] for d in docs for n in names)


def test_no_more_false_or_missing_cue_time_than_the_decoupled_mpc(docs) -> None:
    """168.9 s against 169.0 s (README, Coupled MPC): the preset was searched with the
    decoupled preset's cue time as a penalty (scripts/mpc6_library.py --search)."""
    assert _cue_time(docs["mpc6"]) <= _cue_time(docs["mpc"])


@pytest.mark.xfail(
    strict=True,
    reason="without a known future the coupled MPC's library ratio is 0.78 (design): the "
    "bound knows the whole future (touchdown's impact, takeoff's rotation), the MPC's held "
    "or decaying reference does not (README, Coupled MPC)",
)
def test_library_ratio_at_most_0_70(docs) -> None:
    assert library_ratio(docs["mpc6"], _paper(docs)) <= 0.70


@pytest.mark.xfail(
    strict=True,
    reason="the coupled MPC closes 41 % of paper's distance to the joint bound over the "
    "library (measured thresholds 48 %; the decoupled MPC 32 %): the bound knows the whole "
    "future, touchdown's impact and turbulence-cruise's gusts (with --preview 51 %; README, "
    "Coupled MPC)",
)
def test_half_the_distance_to_the_bound_closed(docs) -> None:
    sh = shares_closed(docs["mpc6"], _paper(docs), _bounds("design"))
    assert sum(sh.values()) / len(sh) >= 0.5


@pytest.mark.xfail(
    strict=True,
    reason="turbulence-cruise 20 % of paper's distance to the joint bound closed, below 25 % "
    "(every other scenario >= 34 %; with --preview every one >= 45 %; README, Coupled MPC)",
)
def test_a_quarter_of_the_distance_closed_on_every_scenario(docs) -> None:
    sh = shares_closed(docs["mpc6"], _paper(docs), _bounds("design"))
    assert min(sh.values()) >= 0.25, sh


def test_the_joint_bound_closes_more_of_the_distance_than_the_decoupled_mpc(docs) -> None:
    """Measured against the same joint bound in the same run, the coupled MPC closes more of
    paper's distance over the library than the decoupled one (41 % against 32 %)."""
    b, paper = _bounds("design"), _paper(docs)
    six = shares_closed(docs["mpc6"], paper, b)
    dec = shares_closed(docs["mpc"], paper, b)
    assert sum(six.values()) > sum(dec.values())
