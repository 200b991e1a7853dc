"""``washout-sim table``: several runs side by side, the score first; the library score."""

from __future__ import annotations

import json
import math

import pytest
from conftest import run_cli
from test_metrics_compare import _signals

from washout_sim.metrics import compute_metrics, library_score, metrics_to_json, runs_table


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
    assert table["rows"][0]["metric"] == "score"
    assert [c["scenario"] for c in table["columns"]] == ["climb", "turn", "climb"]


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
    assert any(ln.startswith("library score paper") and "2 run(s)" in ln for ln in lines)
    md = run_cli("table", *paths, "--markdown")
    assert md.returncode == 0 and md.stdout.startswith("| metric | climb / paper |")
    assert "| score (lower is better) |" in md.stdout
    js = run_cli("table", *paths, "--json")
    assert js.returncode == 0
    doc = json.loads(js.stdout)
    assert doc["rows"][0]["values"] == [d["metrics"]["score"]["value"] for d in docs]
    bad = run_cli("table", paths[0], str(tmp_path / "absent.json"))
    assert bad.returncode == 2 and "absent.json" in bad.stderr and "Traceback" not in bad.stderr
