"""``washout-sim table``: several runs side by side, the score first; the library score."""

from __future__ import annotations

import json
import math

import pytest
from conftest import run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_metrics_compare import _signals

from washout_sim.config_error import ConfigError
from washout_sim.metrics import (
    compute_metrics,
    format_runs_table,
    library_ratio,
    library_score,
    load_bounds,
    metrics_to_json,
    runs_table,
    shares_closed,
)
from washout_sim.metrics.score import score_name, score_ratios


def _doc(gain: float, scenario: str, algorithm: str) -> dict:
    ms = compute_metrics(_signals(cab_gain=gain))
    return metrics_to_json(ms, scenario=scenario, algorithm=algorithm, params_hash=algorithm * 3)


@pytest.fixture(scope="module")
def docs() -> list[dict]:
    return [
        _doc(0.7, "climb", "paper"),
        _doc(0.5, "turn", "paper"),
        _doc(0.9, "climb", "simona"),
    ]


def test_library_score_is_the_mean_of_the_runs_scores(docs):
    scores = [d["metrics"]["score"]["value"] for d in docs[:2]]
    assert library_score(docs[:2]) == pytest.approx(sum(scores) / 2, rel=1e-12)
    assert math.isnan(library_score([]))
    table = runs_table(docs)
    libs = {g["algorithm"]: g for g in table["library_scores"]}
    assert libs["paper"]["runs"] == 2 and libs["simona"]["runs"] == 1
    assert libs["paper"]["score"] == pytest.approx(library_score(docs[:2]))
    assert libs["paper"]["measured"]["mean"] == pytest.approx(
        library_score(docs[:2], thresholds="measured")
    )
    assert table["rows"][0]["metric"] == "score"
    assert [c["scenario"] for c in table["columns"]] == ["climb", "turn", "climb"]


def test_library_ratio_is_the_geometric_mean_of_the_ratios_to_paper(docs):
    paper = {d["scenario"]: d for d in docs[:2]}
    assert library_ratio(docs[:2], paper) == pytest.approx(1.0, rel=1e-12)  # paper itself
    ratio = docs[2]["metrics"]["score"]["value"] / docs[0]["metrics"]["score"]["value"]
    assert score_ratios(docs[2:], paper) == {"climb": pytest.approx(ratio)}
    assert library_ratio(docs[2:], paper) == pytest.approx(ratio)
    # two scenarios: the geometric mean, so a scenario ten times harder weighs the same
    other = metrics_to_json(
        compute_metrics(_signals(cab_gain=0.95)), scenario="turn", algorithm="simona",
        params_hash="s",
    )  # fmt: skip
    r2 = other["metrics"]["score"]["value"] / docs[1]["metrics"]["score"]["value"]
    assert library_ratio([docs[2], other], paper) == pytest.approx(math.sqrt(ratio * r2))
    for t in ("design", "measured"):
        doubled = [json.loads(json.dumps(d)) for d in docs[:2]]
        for d in doubled:
            d["metrics"][score_name(t)]["value"] *= 10.0
        assert library_ratio(doubled, paper, thresholds=t) == pytest.approx(10.0)
    assert math.isnan(library_ratio(docs[2:], {}))  # no paper run on that scenario
    with pytest.raises(ValueError, match="design, measured"):
        library_ratio(docs, paper, thresholds="other")
    table = runs_table(docs)
    libs = {g["algorithm"]: g for g in table["library_scores"]}
    assert libs["paper"]["design"]["ratio"] == pytest.approx(1.0)
    assert libs["simona"]["design"]["ratio"] == pytest.approx(ratio)
    assert libs["simona"]["design"]["closed"] == {}  # no bounds given


def test_share_closed_of_papers_distance_to_the_bound(docs):
    paper = {d["scenario"]: d for d in docs[:2]}
    p = docs[0]["metrics"]["score"]["value"]
    c = docs[2]["metrics"]["score"]["value"]
    bound = 0.25 * p
    share = shares_closed(docs[2:], paper, {"climb": bound})["climb"]
    assert share == pytest.approx((p - c) / (p - bound))
    assert (share > 0) == (c < p)
    assert shares_closed(docs[:1], paper, {"climb": bound})["climb"] == 0.0  # paper itself
    assert math.isnan(shares_closed(docs[2:], paper, {})["climb"])  # no bound
    assert math.isnan(shares_closed(docs[2:], paper, {"climb": p})["climb"])  # paper at it
    bounds = {"climb": {"design": bound, "measured": 0.0}, "turn": {"design": 0.0,
                                                                     "measured": 0.0}}  # fmt: skip
    table = runs_table(docs, bounds)
    libs = {g["algorithm"]: g for g in table["library_scores"]}
    assert libs["simona"]["design"]["closed"]["climb"] == pytest.approx(share)
    text = format_runs_table(table)
    assert "share of paper's distance to the bound closed: climb" in text


def test_table_cli_text_markdown_and_json(docs, tmp_path):
    paths = []
    for i, d in enumerate(docs):
        p = tmp_path / f"m{i}.json"
        p.write_text(json.dumps(d))
        paths.append(str(p))
    res = run_cli("table", *paths)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].split()[0] == "metric" and "climb / paper" in lines[0]
    assert lines[2].startswith("score")  # the score first, under the header and rule
    lib = [ln for ln in lines if ln.startswith("library paper")]
    assert len(lib) == 1 and "2 run(s)" in lib[0] and "ratio to paper 1 " in lib[0]
    # the ideal drive's bounds: a share closed per scenario; a bad bounds file is refused
    bounds = tmp_path / "bounds.json"
    bounds.write_text(json.dumps({"climb": {"design": 0.1, "measured": 0.2}}))
    res = run_cli("table", *paths, "--bounds", str(bounds))
    assert res.returncode == 0, res.stderr
    assert "\nlibrary simona (" in res.stdout and "bound closed: climb" in res.stdout
    for bad, why in (
        ('{"climb": {"design": -1, "measured": 0}}', "climb.design"),
        ('{"climb": {"design": 1}}', "climb"),
        ("[1, 2]", "object"),
        ('{"climb": ', "not JSON"),
    ):
        bounds.write_text(bad)
        res = run_cli("table", *paths, "--bounds", str(bounds))
        assert res.returncode == 2, bad
        assert why in res.stderr and str(bounds) in res.stderr, res.stderr
        assert "Traceback" not in res.stderr
    md = run_cli("table", *paths, "--markdown")
    assert md.returncode == 0 and md.stdout.startswith("| metric | climb / paper |")
    assert "| score (lower is better) |" in md.stdout
    js = run_cli("table", *paths, "--json")
    assert js.returncode == 0
    doc = json.loads(js.stdout)
    assert doc["rows"][0]["values"] == [d["metrics"]["score"]["value"] for d in docs]
    bad = run_cli("table", paths[0], str(tmp_path / "absent.json"))
    assert bad.returncode == 2 and "absent.json" in bad.stderr and "Traceback" not in bad.stderr


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda children: st.lists(children, max_size=3)
    | st.dictionaries(st.sampled_from(["design", "measured", "climb", "x"]), children,
                      max_size=3),
    max_leaves=10,
)  # fmt: skip


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=_JSON)
def test_a_hostile_bounds_file_is_read_or_refused_with_a_config_error(tmp_path, data):
    p = tmp_path / "bounds.json"
    p.write_text(json.dumps(data))
    try:
        out = load_bounds(p)
    except ConfigError as exc:
        assert exc.file == str(p)
        return
    for b in out.values():
        assert set(b) == {"design", "measured"}
        assert all(math.isfinite(v) and v >= 0.0 for v in b.values())


def test_a_file_based_on_paper_is_not_the_reference(flown, tmp_path):
    """A tuned file with ``base = "paper"`` is labelled by its own name, so the library
    score's reference (1.0) is the ``paper`` preset's run, not the file's (the worked
    example of the README's tuning section labelled both ``paper``)."""
    (tmp_path / "tuned.toml").write_text('base = "paper"\n[tilt]\ngain = 0.5\n')
    for w, out in (("paper", "p.mcap"), ("tuned.toml", "t.mcap")):
        res = run_cli("replay", str(flown["level-to-climb"]), "--washout", w, "-o", out,
                      "--rerun", "off", "-q", cwd=tmp_path)  # fmt: skip
        assert res.returncode == 0, res.stderr
    # the file's run first: the reference must not be "the first run whose base is paper"
    res = run_cli("table", "--json", "t.mcap", "p.mcap", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    table = json.loads(res.stdout)
    assert [c["washout"] for c in table["columns"]] == ["tuned.toml", "paper"]
    libs = {g["washout"]: g for g in table["library_scores"]}
    assert libs["paper"]["design"]["ratio"] == 1.0
    scores = table["rows"][0]["values"]  # the score row: tuned, paper
    assert libs["tuned.toml"]["design"]["ratio"] == pytest.approx(scores[0] / scores[1])
    assert scores[0] != scores[1]
