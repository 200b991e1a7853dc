"""The gate on real flights: a verdict by the score, regressions judged on key metrics only."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import run_cli

from washout_sim.metrics import compare, is_key_metric


def _metrics(rec: Path, out: Path) -> dict:
    res = run_cli("metrics", str(rec), "--json")
    assert res.returncode == 0, res.stderr
    out.write_text(res.stdout)
    return json.loads(res.stdout)


def test_paper_vs_simona_on_turbulence_is_judged_by_the_score(flown, tmp_path: Path):
    rec = flown["turbulence-cruise"]
    simona = tmp_path / "simona.mcap"
    res = run_cli("replay", str(rec), "--washout", "simona", "-o", str(simona), "--rerun",
                  "off", "-q")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[1].strip().startswith("score ")  # the headline: score first
    base = _metrics(rec, tmp_path / "paper.json")
    cand = _metrics(simona, tmp_path / "simona.json")
    c = compare(base, cand)
    score = c.row("score")
    # the verdict follows the score, whichever preset wins it (README table): lower is better
    want = "better" if score.candidate < score.baseline else "worse"
    assert score.baseline != score.candidate and score.status == want
    assert (
        cand["metrics"]["overall.perceived.false_cue_time_s"]["value"]
        < (base["metrics"]["overall.perceived.false_cue_time_s"]["value"])
    )
    # what regressed is a handful of key metrics (both scores, a few perceived errors and
    # its larger platform use), not dozens
    assert all(is_key_metric(m) for m in c.regressions)
    assert len(c.regressions) <= 10, c.regressions
    res = run_cli("compare", str(tmp_path / "paper.json"), str(tmp_path / "simona.json"))
    lines = res.stdout.splitlines()
    assert lines[0].startswith(("PASS", "FAIL"))
    assert lines[1].startswith("score (lower is better):") and want in lines[1]
    # a run compared with itself scores equal and passes
    same = run_cli("compare", str(tmp_path / "paper.json"), str(tmp_path / "paper.json"))
    assert same.returncode == 0 and "unchanged" in same.stdout.splitlines()[1]
