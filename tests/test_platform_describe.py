"""Describing a rig's platform: ``platform show`` prints a complete file that loads back to
the same platform; a new file's missing keys are reported at once; a run's metrics name
the platform it was made on (name and hash)."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_cli
from washout_sim.infra.config_error import ConfigError
from washout_sim.platform import load_platform
from washout_sim.platform.geometry import PlatformGeometry, platform_from_toml, platform_to_dict
from washout_sim.platform.identity import platform_hash


def test_platform_show_prints_every_key_and_loads_back_equal(tmp_path):
    res = run_cli("platform", "show")
    assert res.returncode == 0, res.stderr
    text = res.stdout
    keys = {f.name for f in PlatformGeometry.__dataclass_fields__.values()}
    for key in keys:
        assert f"\n{key} = " in text, key
    f = tmp_path / "mine.toml"
    f.write_text(text)
    assert load_platform(f) == load_platform("default")
    # and a file of one's own, edited, shown again: the edit is kept
    f.write_text(text.replace("max_velocity_mps = 0.6", "max_velocity_mps = 0.4"))
    res = run_cli("platform", "show", "--platform", str(f))
    assert res.returncode == 0 and "\nmax_velocity_mps = 0.4  #" in res.stdout


def test_every_missing_key_is_reported_at_once():
    with pytest.raises(ConfigError) as exc:
        platform_from_toml('base_radius_m = 1.0\nname = "x"\n', file="new.toml")
    msg = str(exc.value)
    for key in ("platform_radius_m", "base_half_angle_deg", "platform_half_angle_deg",
                "neutral_height_m", "pilot_head_m", "min_length_m", "max_length_m",
                "max_velocity_mps", "max_acceleration_mps2"):  # fmt: skip
        assert key in msg, key
    assert msg.startswith("new.toml: platform_radius_m: required keys are missing: ")
    assert "platform show" in msg


def test_with_stroke_m_the_lengths_are_not_missing():
    with pytest.raises(ConfigError) as exc:
        platform_from_toml("stroke_m = 0.3\nbase_radius_m = 1.0\n", file="new.toml")
    assert "min_length_m" not in str(exc.value) and "neutral_height_m" in str(exc.value)


def test_metrics_json_names_the_platform_and_its_hash(tmp_path):
    from tests.test_live import Live, send_for

    out = tmp_path / "l.mcap"
    live = Live(out, "csv", 1.0)
    try:
        send_for(live, 0.0, 1.5)
    finally:
        code, _, err = live.finish()
    assert code == 0, err
    res = run_cli("metrics", str(out), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    g = load_platform("default")
    d = platform_to_dict(g)
    # the hash: 16 hex digits of SHA-256 over the sorted JSON of the complete platform
    import hashlib

    want = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
    assert doc["platform"] == {"name": "default", "hash": want} and want == platform_hash(d)
    other = dict(d, max_velocity_mps=0.5)
    assert platform_hash(other) != want


def test_the_readme_table_of_the_default_legs_is_true():
    """README, Platform: the azimuth of each leg's joints in the default preset."""
    import re

    import numpy as np

    from tests.conftest import ROOT

    text = (ROOT / "README.md").read_text()
    rows = re.findall(r"^\| l(\d) \| ([\d.]+) deg \| ([\d.]+) deg \|$", text, re.M)
    assert [int(r[0]) for r in rows] == [1, 2, 3, 4, 5, 6]
    g = load_platform("default")
    for i, b, p in rows:
        bj, pj = g.base_joints_m[int(i) - 1], g.platform_joints_m[int(i) - 1]
        assert math_az(bj) == pytest.approx(float(b), abs=0.006)
        assert math_az(pj) == pytest.approx(float(p), abs=0.006)
    assert np.allclose(g.base_joints_m[:, 2], 0.0)


def math_az(v) -> float:
    import math

    return math.degrees(math.atan2(v[1], v[0])) % 360.0


def test_envelope_is_on_the_guarded_stroke_with_rates_and_moog_only_when_asked():
    import re

    import numpy as np

    from washout_sim.platform.kinematics import ik

    g = load_platform("default")
    res = run_cli("platform", "envelope")
    assert res.returncode == 0, res.stderr
    assert "Moog" not in res.stdout and "guarded stroke [1.015, 1.281] m" in res.stdout
    row = re.search(r"^heave \(z, \+ down\)\s+([-+.\d]+) m\s+([-+.\d]+) m\s+([.\d]+) m/s\s+"
                    r"([.\d]+) m/s\^2$", res.stdout, re.M)  # fmt: skip
    assert row, res.stdout
    up, down, v, a = map(float, row.groups())
    lo, hi = g.min_length_m + g.guard_margin_m, g.max_length_m - g.guard_margin_m
    # at the printed heave excursions a leg is at the guarded stroke's end (to print rounding)
    for dz, end in ((up, hi), (down, lo)):
        L = ik(g, g.neutral_p_BP_B + [0.0, 0.0, dz], np.zeros(3))
        assert min(abs(L - end)) < 2e-3
    # heave at v m/s moves the fastest leg at the leg limit: dl/dz by central differences
    h = 1e-6
    dl = (ik(g, g.neutral_p_BP_B + [0, 0, h], np.zeros(3))
          - ik(g, g.neutral_p_BP_B - [0, 0, h], np.zeros(3))) / (2 * h)  # fmt: skip
    assert np.max(np.abs(dl)) * v == pytest.approx(g.max_velocity_mps, rel=2e-3)
    assert np.max(np.abs(dl)) * a == pytest.approx(g.max_acceleration_mps2, rel=2e-3)
    res = run_cli("platform", "envelope", "--moog")
    assert res.returncode == 0 and "Moog 6DOF2000E" in res.stdout and "ratio" in res.stdout


def test_ik_stroke_use_is_in_percent():
    res = run_cli("platform", "ik", "--pose", "0", "0", "0.05", "0", "0", "0", "--json")
    doc = json.loads(res.stdout)
    assert doc["stroke_use_pct"] == pytest.approx([100 * u for u in doc["stroke_use"]])
    text = run_cli("platform", "ik", "--pose", "0", "0", "0.05", "0", "0", "0").stdout
    assert "stroke use %" in text and f"{doc['stroke_use_pct'][0]:+.1f}" in text


def test_table_labels_runs_on_two_platforms_apart():
    from tests.test_metrics_compare import _signals
    from washout_sim.metrics import compute_metrics, format_runs_table, metrics_to_json, runs_table

    ms = compute_metrics(_signals(cab_gain=0.7))

    def doc(name: str, h: str) -> dict:
        return metrics_to_json(ms, scenario="climb", algorithm="classical", params_hash=h,
                               washout="paper", platform={"name": name, "hash": h * 4})  # fmt: skip

    two = format_runs_table(runs_table([doc("default", "aaaa"), doc("hobby", "bbbb")]))
    head = two.splitlines()[0]
    assert (
        "climb / paper @ default (aaaaaaaa)" in head and "climb / paper @ hobby (bbbbbbbb)" in head
    )
    one = format_runs_table(runs_table([doc("default", "aaaa"), doc("default", "aaaa")]))
    assert "@" not in one.splitlines()[0]
    assert runs_table([doc("hobby", "bbbb")])["columns"][0]["platform"] == {
        "name": "hobby", "hash": "bbbb" * 4}  # fmt: skip


def test_a_study_refuses_to_resume_on_another_platform(tmp_path):
    from tests.test_tune_journal import SETTINGS, SPACE
    from washout_sim.tune.journal import hold_study
    from washout_sim.tune.space import load_space
    from washout_sim.tune.study import JOURNAL, open_study

    sp = tmp_path / "space.toml"
    sp.write_text(SPACE)
    space = load_space(sp)
    a = {"name": "default", "hash": "a" * 16}
    with hold_study(tmp_path, JOURNAL):
        open_study(tmp_path, space, SETTINGS, platform=a)
    with hold_study(tmp_path, JOURNAL):
        open_study(tmp_path, space, SETTINGS, platform=a)  # the same platform: resumed
    with hold_study(tmp_path, JOURNAL), pytest.raises(ConfigError) as exc:
        open_study(tmp_path, space, SETTINGS, platform={"name": "hobby", "hash": "b" * 16})
    assert "made on platform 'default' (hash aaaaaaaaaaaaaaaa), not 'hobby'" in str(exc.value)
    assert exc.value.key == "--study"


def test_best_toml_names_the_platform(tmp_path):
    from types import SimpleNamespace

    from tests.test_tune_journal import SPACE
    from washout_sim.tune.results import write_best
    from washout_sim.tune.space import load_space

    sp = tmp_path / "space.toml"
    sp.write_text(SPACE)
    space = load_space(sp)
    trial = SimpleNamespace(
        number=3, value=0.5, params={"tilt.gain": 0.7, "translational.x.omega_hp": 1.5}
    )
    path = write_best(tmp_path, space, trial, platform={"name": "hobby", "hash": "c" * 16})
    text = path.read_text()
    assert "# tuned on platform 'hobby' (hash cccccccccccccccc)" in text
    from washout_sim.cueing.loader import load_cueing

    assert load_cueing(path).algorithm  # still a washout file fly reads
