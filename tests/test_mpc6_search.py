"""``scripts/mpc6_library.py --search``: its moves and its objective (issue 31).

The search tuned the ``mpc6`` preset; what it minimises decides which targets the preset
keeps, so the penalties are checked here on made-up metrics documents (no flight).
"""

from __future__ import annotations

import math
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS, Mpc6Params
from washout_sim.infra.config_error import ConfigError
from washout_sim.metrics.score import score_name

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import mpc6_library as m6  # noqa: E402

P = MPC6_PRESETS["mpc6"]


def _flat(p: Mpc6Params) -> dict[str, float]:
    out = {}
    for f in fields(p):
        v = getattr(p, f.name)
        if hasattr(v, "__dataclass_fields__"):
            out.update({f"{f.name}.{g.name}": getattr(v, g.name) for g in fields(v)})
        else:
            out[f.name] = v
    return out


def test_the_space_names_real_parameters_once() -> None:
    paths = [p for p, _, _ in m6.SPACE]
    assert len(paths) == len(set(paths))
    flat = _flat(P)
    assert set(paths) <= set(flat)
    assert {"trust_m", "trust_deg", "margin", "pitch.weight_rate", "heave.weight_position"} <= set(
        paths
    )
    assert not any(p.endswith("share") for p in paths)  # the shares stay
    for path, kind, bounds in m6.SPACE:
        assert kind in ("log", "lin")
        assert kind == "log" or bounds is not None, path


@given(seed=st.integers(0, 2**32 - 1), sigma=st.floats(0.1, 1.0))
def test_a_move_changes_one_to_four_parameters_within_their_ranges(seed, sigma) -> None:
    try:
        got, moved = m6.perturb(P, np.random.default_rng(seed), sigma)
    except ConfigError:  # a set out of the parameters' own ranges: the search skips it
        return
    assert isinstance(got, Mpc6Params)
    before, after = _flat(P), _flat(got)
    changed = {k for k in before if before[k] != after[k]}
    assert 1 <= len(moved) <= 4
    assert changed <= {p for p, _, _ in m6.SPACE}
    assert {m.split("=")[0] for m in moved} >= changed
    for path, kind, bounds in m6.SPACE:
        if bounds is not None and path in changed:
            assert bounds[0] <= after[path] <= bounds[1], path
        if kind == "log" and path in changed:
            assert after[path] > 0.0
    # deterministic: the same seed moves the same way
    again, moved_again = m6.perturb(P, np.random.default_rng(seed), sigma)
    assert again == got and moved_again == moved


def _doc(scenario, design, measured=None, *, cue=(0.0, 0.0), interventions=0, fails=0, stroke=50.0):
    m = {
        score_name("design"): {"value": design},
        score_name("measured"): {"value": design if measured is None else measured},
        "overall.perceived.false_cue_time_s": {"value": cue[0]},
        "overall.perceived.missing_cue_time_s": {"value": cue[1]},
        "limiter.interventions": {"value": interventions},
        "stroke.peak_use_pct": {"value": stroke},
    }
    return {"scenario": scenario, "metrics": m, "solve_failures": fails}


SCENARIOS = ("a", "b")
CLASSICAL = {
    "paper": [_doc(s, 1.0) for s in SCENARIOS],
    "simona": [_doc(s, 1.2) for s in SCENARIOS],
}
MPC = [_doc("a", 0.8, cue=(1.0, 4.0)), _doc("b", 0.9, cue=(0.0, 5.0))]  # 10 s of cue time


def test_a_set_that_keeps_every_target_scores_its_library_ratio() -> None:
    docs = [_doc("a", 0.7, cue=(0.5, 4.0)), _doc("b", 0.8, cue=(0.0, 5.0))]
    assert m6.objective(docs, MPC, CLASSICAL) == pytest.approx(math.sqrt(0.7 * 0.8))


def test_cue_time_above_the_decoupled_mpcs_costs_per_second() -> None:
    docs = [_doc("a", 0.7, cue=(2.5, 4.0)), _doc("b", 0.8, cue=(0.0, 6.0))]  # 12.5 s
    want = math.sqrt(0.7 * 0.8) + m6.CUE_PENALTY * 2.5
    assert m6.objective(docs, MPC, CLASSICAL) == pytest.approx(want)


def test_a_lost_scenario_a_worse_ratio_than_mpcs_and_the_limits_cost() -> None:
    base = math.sqrt(0.7 * 0.8)
    lost = [_doc("a", 0.7), _doc("b", 1.0, 0.8)]  # b ties paper under the design thresholds
    r = math.sqrt(0.7 * 1.0)
    assert m6.objective(lost, MPC, CLASSICAL) == pytest.approx(r + 0.2)
    worse = [_doc("a", 0.8), _doc("b", 0.9)]  # equal to mpc's ratio: not below it
    r = math.sqrt(0.8 * 0.9)
    assert m6.objective(worse, MPC, CLASSICAL) == pytest.approx(r + 2 * 5.0 * 0.002)
    limits = [_doc("a", 0.7, interventions=3), _doc("b", 0.8, fails=1, stroke=101.0)]
    assert m6.objective(limits, MPC, CLASSICAL) == pytest.approx(base + 0.6 + 0.2 + 10.0)
