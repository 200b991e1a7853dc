"""Metrics JSON, tolerances and baseline comparison (the CI regression gate)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from washout_sim.infra.config_error import ConfigError
from washout_sim.maths.frames import G
from washout_sim.metrics import (
    CueSignals,
    compare,
    compute_metrics,
    default_tolerances,
    format_comparison,
    format_metrics_table,
    headline,
    load_metrics_json,
    load_tolerances,
    metric_names,
    metrics_to_json,
)

DT = 1.0 / 120.0


def _signals(cab_gain: float = 0.7) -> CueSignals:
    t = np.arange(0.0, 30.0, DT)
    n = t.size
    f = np.column_stack([0.6 * np.sin(0.7 * t), 0.4 * np.sin(1.2 * t), -G + np.sin(0.9 * t)])
    w = np.column_stack([0.1 * np.sin(0.6 * t), 0.08 * np.sin(1.4 * t), 0.05 * np.sin(0.4 * t)])
    f_c = cab_gain * f
    f_c[:, 2] = -G + cab_gain * (f[:, 2] + G)
    legs = 1.0 + 0.1 * np.sin(np.outer(t, np.arange(1, 7) * 0.3))
    return CueSignals(
        t,
        f,
        w,
        f_c,
        cab_gain * w,
        tilt=np.zeros((n, 2)),
        tilt_rate=np.zeros((n, 2)),
        tilt_rate_limit=0.05,
        leg_length=legs,
        leg_length_min=0.8,
        leg_length_max=1.2,
        leg_velocity=np.gradient(legs, DT, axis=0),
        leg_velocity_max=0.5,
        leg_acceleration=np.zeros((n, 6)),
        leg_acceleration_max=10.0,
        limiter_interventions=3,
        fk_residual=np.full(n, 1e-10),
    )


@pytest.fixture(scope="module")
def doc() -> dict:
    ms = compute_metrics(_signals())
    return metrics_to_json(ms, scenario="climb", algorithm="classical", params_hash="abc123")


def test_json_layout_and_round_trip(doc, tmp_path):
    assert doc["schema_version"] == 2
    assert list(doc["metrics"])[0] == "score"  # the score first
    assert (doc["scenario"], doc["algorithm"], doc["params_hash"]) == (
        "climb",
        "classical",
        "abc123",
    )
    assert list(doc["metrics"]) == list(metric_names())
    assert set(doc["metrics"]["f_x.correlation"]) == {"value", "unit", "better"}
    assert doc["metrics"]["tilt_rate.peak_over_limit"]["value"] == 0.0
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc, allow_nan=False))  # NaN-free: undefined values are null
    back = load_metrics_json(p)
    assert back == doc
    assert compare(doc, back).passed


def test_undefined_metric_is_null_in_json():
    sig = _signals()
    ms = compute_metrics(dataclasses.replace(sig, tilt_rate_limit=0.0))  # ratio undefined
    d = metrics_to_json(ms, scenario="s", algorithm="a", params_hash="h")
    assert d["metrics"]["tilt_rate.peak_over_limit"]["value"] is None
    json.dumps(d, allow_nan=False)


def test_compare_with_itself_has_no_regressions(doc):
    c = compare(doc, copy.deepcopy(doc))
    assert c.passed and c.regressions == ()
    assert {r.status for r in c.rows} == {"same"}
    text = format_comparison(c)
    assert text.splitlines()[0].startswith("PASS")
    score = c.row("score")
    assert score.status == "same" and score.delta == 0.0  # a run against itself scores equal
    assert "unchanged" in text.splitlines()[1]


def test_worse_candidate_regresses_on_key_metrics_only_and_names_them(doc):
    cand = copy.deepcopy(doc)
    m = cand["metrics"]
    m["f_x.correlation"]["value"] -= 0.2  # a diagnostic: worse, never a regression
    m["f_y.perceived.rms_error"]["value"] *= 2.0
    m["f_y.rms_error"]["value"] *= 2.0  # raw: a diagnostic
    m["w_yaw.perceived.correlation"]["value"] -= 0.01
    m["stroke.peak_use_pct"]["value"] += 5.0  # beyond +2 points
    m["velocity.peak_use_pct"]["value"] += 1.0  # within
    m["w_roll.gain"]["value"] = 1.0  # from 0.7: better
    m["score"]["value"] += 0.5
    c = compare(doc, cand)
    assert set(c.regressions) == {"score", "f_y.perceived.rms_error", "stroke.peak_use_pct"}
    rows = {r.metric: r for r in c.rows}
    assert rows["f_x.correlation"].status == "worse" and not rows["f_x.correlation"].regressed
    assert not rows["f_y.rms_error"].regressed and not rows["f_y.rms_error"].key
    assert rows["velocity.peak_use_pct"].status == "worse"
    assert not rows["velocity.peak_use_pct"].regressed
    assert rows["w_roll.gain"].status == "better"
    assert rows["f_x.correlation"].delta == pytest.approx(-0.2)
    text = format_comparison(c)
    lines = text.splitlines()
    # the verdict first: FAIL, the score and its change, then the regressions
    assert lines[0].startswith("FAIL: 3 regression")
    assert lines[1].startswith("score (lower is better):") and "+0.5" in lines[1]
    assert "worse" in lines[1]
    assert {ln.split(":")[1].strip() for ln in lines[2:5]} == set(c.regressions)
    assert "REGRESSION" in text
    assert "f_x.correlation" not in text  # diagnostics only with diagnostics=True
    assert "f_x.correlation" in format_comparison(c, diagnostics=True)
    assert "w_roll.gain" not in format_comparison(compare(doc, doc), only_changed=True)


def test_directions_closer_to_one_and_zero(doc):
    def with_values(**values):
        d = copy.deepcopy(doc)
        for k, v in values.items():
            d["metrics"][k.replace("__", ".")]["value"] = v
        return d

    base = with_values(f_x__gain=0.9, f_x__delay_s=0.01)
    # 0.9 -> 1.1 and 0.01 -> -0.01 are equally far from the ideal: same.
    c = compare(base, with_values(f_x__gain=1.1, f_x__delay_s=-0.01))
    rows = {r.metric: r for r in c.rows}
    assert rows["f_x.gain"].status == "same" and rows["f_x.delay_s"].status == "same"
    c = compare(base, with_values(f_x__gain=0.8, f_x__delay_s=-0.05))
    rows = {r.metric: r for r in c.rows}
    assert rows["f_x.gain"].status == "worse" and rows["f_x.delay_s"].status == "worse"
    assert not c.regressions  # gain and delay are diagnostics


def test_a_null_delay_is_not_comparable_never_better(doc):
    base = copy.deepcopy(doc)
    base["metrics"]["f_x.perceived.delay_s"]["value"] = 0.2
    cand = copy.deepcopy(doc)
    cand["metrics"]["f_x.perceived.delay_s"]["value"] = None  # no delay defined
    for b, c in ((base, cand), (cand, base)):
        row = compare(b, c).row("f_x.perceived.delay_s")
        assert row.status == "not comparable" and not row.regressed and row.delta is None


def test_missing_new_undefined_and_incompatible_metrics(doc):
    cand = copy.deepcopy(doc)
    del cand["metrics"]["f_z.rms_error"]
    cand["metrics"]["f_x.jerk_rms"] = {"value": 1.0, "unit": "m/s^3", "better": "lower"}
    cand["metrics"]["w_pitch.correlation"]["value"] = None  # turned undefined
    cand["metrics"]["fk.residual_max_m"]["unit"] = "mm"
    c = compare(doc, cand)
    rows = {r.metric: r for r in c.rows}
    assert rows["f_z.rms_error"].status == "missing" and rows["f_z.rms_error"].regressed
    assert rows["f_x.jerk_rms"].status == "new" and not rows["f_x.jerk_rms"].regressed
    assert rows["w_pitch.correlation"].status == "not comparable"
    assert not rows["w_pitch.correlation"].regressed
    assert rows["fk.residual_max_m"].status == "incompatible"
    assert set(c.regressions) == {"f_z.rms_error", "fk.residual_max_m"}
    # Undefined in the baseline and defined now is not comparable either.
    back = {r.metric: r for r in compare(cand, doc).rows}
    assert back["w_pitch.correlation"].status == "not comparable"
    assert not back["w_pitch.correlation"].regressed


def test_scenario_mismatch_is_noted(doc):
    other = copy.deepcopy(doc)
    other["scenario"] = "turn"
    assert any("different scenarios" in n for n in compare(doc, other).notes)


def test_default_tolerances_cover_every_metric():
    tol = default_tolerances()
    assert tol.for_metric("f_x.perceived.correlation").abs == 0.02
    assert tol.for_metric("w_yaw.rms_error").rel == 0.05
    assert tol.for_metric("overall.perceived.false_cue_time_s").abs == 0.1
    assert tol.for_metric("overall.raw_false_cue_time_s").abs == 0.1
    assert tol.for_metric("score").rel == 0.02
    assert tol.for_metric("stroke.peak_use_pct").abs == 2.0
    for name in metric_names():
        tol.for_metric(name)  # every metric resolves to a rule


def test_tolerance_file_overrides_defaults_exact_beats_pattern(doc, tmp_path):
    p = tmp_path / "tol.toml"
    p.write_text(
        '"*.perceived.rms_error" = { abs = 0.5 }\n'
        "f_y.perceived.rms_error = { abs = 0.0 }\n"  # a dotted bare key: nested TOML tables
        "[stroke]\npeak_use_pct = { abs = 10.0, rel = 0.0 }\n"
    )
    tol = load_tolerances(p)
    assert tol.for_metric("f_x.perceived.rms_error").abs == 0.5
    assert tol.for_metric("f_y.perceived.rms_error").abs == 0.0
    assert tol.for_metric("stroke.peak_use_pct").abs == 10.0
    assert tol.for_metric("f_x.rms_error").rel == 0.05  # from the defaults
    cand = copy.deepcopy(doc)
    cand["metrics"]["f_x.perceived.rms_error"]["value"] += 0.2
    cand["metrics"]["f_y.perceived.rms_error"]["value"] += 1e-6
    cand["metrics"]["stroke.peak_use_pct"]["value"] += 5.0
    assert compare(doc, cand, tol).regressions == ("f_y.perceived.rms_error",)


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ('"f_x.corelation" = { abs = 0.1 }\n', "f_x.corelation", "unknown metric"),
        ('"*.corelation" = { abs = 0.1 }\n', "*.corelation", "matches no metric"),
        ('"*.correlation" = { abs = 0.1, absolute = 1 }\n', "*.correlation", "unknown key"),
        ('"*.correlation" = { abs = -0.1 }\n', "*.correlation", ">= 0"),
        ('"*.correlation" = { abs = "big" }\n', "*.correlation", ">= 0"),
        ('"*.correlation" = 0.02\n', "*.correlation", "expected a table"),
        ('"*.correlation" = {}\n', "*.correlation", "empty"),
    ],
)
def test_bad_tolerance_files_raise_config_error(tmp_path, text, key, reason):
    p = tmp_path / "tol.toml"
    p.write_text("# tolerances\n" + text)
    with pytest.raises(ConfigError, match=reason) as exc:
        load_tolerances(p)
    assert exc.value.key == key and exc.value.file == str(p) and exc.value.line == 2
    assert str(exc.value).startswith(f"{p}:2: {key}: ")


def test_tolerance_toml_syntax_error(tmp_path):
    p = tmp_path / "tol.toml"
    p.write_text('"*.correlation" = { abs = 0.02 \n')
    with pytest.raises(ConfigError, match="TOML") as exc:
        load_tolerances(p)
    assert exc.value.file == str(p)


@pytest.mark.parametrize(
    ("text", "match", "key"),
    [
        ('{"schema_version": 1,\n "scenario": "s",,}', "invalid JSON", None),
        ("[1, 2]", "JSON object", None),
        (
            '{"schema_version": 2, "scenario": "s", "algorithm": "a", "metrics": {}}',
            "missing",
            "params_hash",
        ),
        (
            '{"schema_version": 1, "scenario": "s", "algorithm": "a", "params_hash": "h",'
            ' "metrics": {}}',
            "schema version",
            "schema_version",
        ),
        (
            '{"schema_version": 2, "scenario": "s", "algorithm": "a", "params_hash": "h",'
            ' "metrics": {"f_x.gain": {"value": NaN, "unit": "1", "better": "closer_to_1"}}}',
            "NaN",
            None,
        ),
        (
            '{"schema_version": 2, "scenario": "s", "algorithm": "a", "params_hash": "h",'
            ' "metrics": {"f_x.gain": {"value": 1, "unit": "1", "better": "up"}}}',
            "better",
            "metrics.f_x.gain",
        ),
        (
            '{"schema_version": 2, "scenario": "s", "algorithm": "a", "params_hash": "h",'
            ' "metrics": {"f_x.gain": {"value": 1, "unit": "1"}}}',
            "missing",
            "metrics.f_x.gain",
        ),
    ],
)
def test_bad_metrics_json_raises_config_error(tmp_path, text, match, key):
    p = tmp_path / "m.json"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        load_metrics_json(p)
    assert exc.value.file == str(p)
    assert exc.value.key == key


def test_bad_json_reports_its_line(tmp_path):
    p = tmp_path / "m.json"
    p.write_text('{"schema_version": 1,\n "scenario": "s",,}')
    with pytest.raises(ConfigError) as exc:
        load_metrics_json(p)
    assert exc.value.line == 2
    with pytest.raises(ConfigError, match="not found"):
        load_metrics_json(tmp_path / "absent.json")


def test_table_and_headline():
    ms = compute_metrics(_signals())
    table = format_metrics_table(ms)
    for group in ("[f_x]", "[w_yaw]", "[overall]", "[stroke]", "[limiter]"):
        assert group in table
    assert "perceived" in table.splitlines()[0]
    lines = headline(ms)
    assert 5 <= len(lines) <= 7
    assert lines[0].startswith(f"score {ms.value('score'):.4g}")
    assert all(len(line) < 100 for line in lines)
    text = "\n".join(lines)
    assert "correlation" in text and "false cues" in text and "stroke" in text
    assert "limiter interventions: 3" in text
    assert f"{ms.value('overall.correlation'):.4g}" in text
    assert not math.isnan(ms.value("overall.correlation"))
