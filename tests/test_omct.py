"""OMCT through the whole chain: against the washout's continuous design, the servo's own
response, a limiter that acts, any registered algorithm, and the command line."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from washout_sim.cueing.classical import ALGORITHMS
from washout_sim.cueing.loader import load_cueing
from washout_sim.maths.frames import G
from washout_sim.omct import FREQUENCIES_RAD_S, TESTS, default_amplitudes, run_omct, run_point
from washout_sim.omct.analytic import servo_response, washout_response
from washout_sim.omct.report import parameter_hashes
from washout_sim.omct.signals import omct_input
from washout_sim.platform import load_platform
from washout_sim.run.loop import params_hash

DT = 1.0 / 120.0
GEOM = load_platform("default")
ALL = tuple(TESTS)


def _wrap_deg(x):
    return (np.asarray(x) + 180.0) % 360.0 - 180.0


def _measured(results):
    """{test number: complex response at the 12 frequencies}."""
    out = {}
    for r in results:
        g = np.array([p.gain for p in r.points])
        ph = np.radians([p.phase_deg for p in r.points])
        out[r.test.number] = g * np.exp(1j * ph)
    return out


@pytest.fixture(scope="module")
def runs():
    """Every test at the default amplitudes: ideal platform for both classical presets,
    real servo for both (each run once for the whole module)."""
    out = {}
    for preset in ("paper", "simona"):
        wp = load_cueing(preset)
        for ideal in (True, False):
            out[preset, ideal] = run_omct(wp, GEOM, tests=ALL, ideal_platform=ideal)
    return out


def test_frequencies_are_ten_to_the_k_over_5():
    # REFERENCE.md (ICAO 9625 OMCT): 0.100, 0.158, ... 15.85 rad/s
    ref = [0.100, 0.158, 0.251, 0.398, 0.631, 1.000, 1.585, 2.512, 3.981, 6.310, 10.00, 15.85]
    assert len(FREQUENCIES_RAD_S) == 12
    np.testing.assert_allclose(FREQUENCIES_RAD_S, ref, rtol=1e-4, atol=1e-3)  # 4 figures
    np.testing.assert_allclose(FREQUENCIES_RAD_S, 10.0 ** (np.arange(-5, 7) / 5), rtol=1e-15)
    assert sorted(TESTS) == list(range(1, 11))


@pytest.mark.parametrize("preset", ["paper", "simona"])
def test_ideal_platform_equals_continuous_design(runs, preset):
    """Measured gain and phase == scipy.signal.freqs of the washout's continuous design,
    within 0.1 dB and 0.5 deg at all 12 frequencies, all ten tests."""
    wp = load_cueing(preset)
    got = _measured(runs[preset, True])
    for n in ALL:
        ref = washout_response(wp, GEOM, n, FREQUENCIES_RAD_S)
        d_db = 20 * np.log10(np.abs(got[n]) / np.abs(ref))
        d_deg = _wrap_deg(np.degrees(np.angle(got[n] / ref)))
        assert np.abs(d_db).max() < 0.1, (n, d_db)
        assert np.abs(d_deg).max() < 0.5, (n, d_deg)


@pytest.mark.parametrize("preset", ["paper", "simona"])
@pytest.mark.parametrize("ideal", [True, False])
def test_default_amplitudes_make_no_limiter_or_guard_act(runs, preset, ideal):
    for r in runs[preset, ideal]:
        for p in r.points:
            assert p.interventions == (), (r.test.number, p.omega_rad_s, p.interventions)
            assert p.min_limiter_scale == 1.0
            # a linear response: the fit leaves less than 1e-3 of the output's harmonic
            # (measured: at most 1.5e-4, pitch through the real servo) wherever the output
            # is not 40 dB down (heave at 0.1 rad/s is -53 dB with SIMONA, -85 dB with
            # paper, and there the forward kinematics' convergence noise shows)
            assert p.residual < 1e-3 or p.gain < 1e-2, (r.test.number, p)


@pytest.mark.parametrize("preset", ["paper", "simona"])
def test_real_servo_differs_from_ideal_by_the_servo_response(runs, preset):
    ideal, real = _measured(runs[preset, True]), _measured(runs[preset, False])
    servo = servo_response(GEOM, FREQUENCIES_RAD_S, DT)
    # the servo is not transparent at the top frequencies: the check is not vacuous
    assert np.degrees(np.angle(servo[-1])) < -30.0
    for n in ALL:
        ratio = real[n] / ideal[n]
        d_db = 20 * np.log10(np.abs(ratio) / np.abs(servo))
        d_deg = _wrap_deg(np.degrees(np.angle(ratio / servo)))
        assert np.abs(d_db).max() < 0.1, (n, d_db)
        assert np.abs(d_deg).max() < 0.5, (n, d_deg)


def test_limiter_acting_is_reported_with_a_larger_residual():
    wp = load_cueing("paper")
    small = run_point(wp, GEOM, 1, 1.0, 0.02, DT)
    big = run_point(wp, GEOM, 1, 1.0, 1.0, DT)  # 1 rad/s of pitch rate: 0.6 rad of cab pitch
    assert small.interventions == ()
    assert any(e.startswith("limiter_scale") for e in big.interventions)
    assert big.min_limiter_scale < 0.99
    assert big.residual > 100 * small.residual and big.residual > 1e-3


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_runs_any_registered_algorithm_through_the_loop(algorithm, monkeypatch):
    from washout_sim.run import loop as pipeline

    calls = []
    real = pipeline.MotionLoop.run_block

    def spy(self, f_A, w_A, fresh=None):
        calls.append(self.cueing_params.algorithm)
        return real(self, f_A, w_A, fresh)

    monkeypatch.setattr(pipeline.MotionLoop, "run_block", spy)
    wp = dataclasses.replace(load_cueing("paper"), algorithm=algorithm)
    res = run_omct(wp, GEOM, tests=(2,), workers=1)
    assert calls == [algorithm] * 12
    assert all(np.isfinite(p.gain) and p.gain > 0 for p in res[0].points)


def test_results_do_not_depend_on_the_worker_count():
    wp = load_cueing("simona")
    one = run_omct(wp, GEOM, tests=(6, 10), workers=1)
    two = run_omct(wp, GEOM, tests=(6, 10), workers=2)
    assert one == two


def test_inputs_signs_and_whole_periods():
    amps = default_amplitudes()
    w = FREQUENCIES_RAD_S[7]
    inp = omct_input(TESTS[10], w, 0.1, DT)  # sway f_y -> roll: input -f_y / G
    k = inp.window.start + 5
    assert inp.reference[k] == pytest.approx(-inp.f_A[k, 1] / G)
    np.testing.assert_array_equal(inp.f_A[:, 2], -G)  # level trim on the other axes
    n = inp.window.stop - inp.window.start
    periods = n * DT * w / (2 * np.pi)
    assert abs(periods - round(periods)) * 2 * np.pi / w < DT
    assert inp.f_A[0, 1] == 0.0  # faded in from trim
    inp = omct_input(TESTS[7], w, amps[7][7], DT)  # pitch -> f_x: attitude amplitude
    att = inp.attitude[inp.window, 1]
    assert 0.5 * (att.max() - att.min()) == pytest.approx(amps[7][7], rel=1e-3)
    np.testing.assert_allclose(
        np.diff(inp.attitude[:, 1]) / DT, 0.5 * (inp.w_A[1:, 1] + inp.w_A[:-1, 1])
    )


def test_json_hash_is_the_metrics_hash():
    wp = load_cueing("paper")
    h = parameter_hashes(wp, GEOM)
    assert h["params_hash"] == params_hash(wp, GEOM)
    other = parameter_hashes(load_cueing("simona"), GEOM)
    assert (
        other["washout_hash"] != h["washout_hash"] and other["platform_hash"] == h["platform_hash"]
    )


def _cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "washout_sim", "omct", *args],
        capture_output=True, text=True, cwd=cwd,
    )  # fmt: skip


def test_cli_json_pngs_and_boundaries(tmp_path):
    b = tmp_path / "B.toml"
    lower = [-40.0] * 12
    lower[-1] = 10.0  # the top frequency cannot reach +10 dB: one point outside
    b.write_text(
        f"[test.9]\ngain_db_lower = {lower}\ngain_db_upper = [{', '.join(['5.0'] * 11)}, nan]\n"
    )
    r = _cli("--tests", "9", "--json", "--boundaries", str(b), "-o", str(tmp_path / "out"),
             cwd=tmp_path)  # fmt: skip
    assert r.returncode == 1, r.stderr
    assert "OUTSIDE BOUNDARIES: 9@15.8" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["schema_version"] == 1 and doc["kind"] == "omct"
    assert doc["params_hash"] == params_hash(load_cueing("paper"), GEOM)
    (t9,) = doc["tests"]
    assert t9["number"] == 9 and len(t9["points"]) == 12
    assert [p["inside"] for p in t9["points"]] == [True] * 11 + [False]
    png = tmp_path / "out" / "omct-specific-force-to-rotation.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("[test.11]\namplitude = 0.1\n", "A.toml:1: test.11: unknown test"),
        ("[test.4]\namplitude = [0.1, 0.2]\n", "A.toml:2: test.4.amplitude: must be a number or"),
        ("[test.4]\namplitude = -0.1\n", "A.toml:2: test.4.amplitude: value 1 must be in (0, 100]"),
        ("[test.4]\namplitud = 0.1\n", "A.toml:2: test.4.amplitud: unknown key"),
        ("[test.4]\namplitude = nan\n", "A.toml:2: test.4.amplitude: value 1 must be finite"),
    ],
)
def test_cli_bad_amplitudes_exit_2_one_line(tmp_path, text, where):
    (tmp_path / "A.toml").write_text(text)
    r = _cli("--tests", "4", "--amplitudes", "A.toml", "-o", "out", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_cli_bad_boundaries_and_tests(tmp_path):
    (tmp_path / "B.toml").write_text("[test.1]\ngain_db_lower = [1.0]\n")
    r = _cli("--boundaries", "B.toml", cwd=tmp_path)
    assert (
        r.returncode == 2 and "B.toml:2: test.1.gain_db_lower: must be an array of 12" in r.stderr
    )
    lo, hi = [1.0] * 12, [0.0] * 12
    (tmp_path / "B.toml").write_text(f"[test.1]\nphase_deg_lower = {lo}\nphase_deg_upper = {hi}\n")
    r = _cli("--boundaries", "B.toml", cwd=tmp_path)
    assert r.returncode == 2 and "test.1.phase_deg_upper: value 1 is below" in r.stderr
    r = _cli("--tests", "1,12", cwd=tmp_path)
    assert r.returncode == 2 and "--tests: unknown test '12'" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("tests", "reason"),
    [("1,,2", "empty entry"), ("1,1", "test 1 named twice"), (",", "empty entry"),
     ("1,\u0662", "unknown test")],
)  # fmt: skip
def test_cli_test_list_typed_wrongly_is_refused(tests, reason, tmp_path):
    """A list typed wrongly is exit 2, not another list (issue 26, I)."""
    r = _cli("--tests", tests, cwd=tmp_path)
    assert r.returncode == 2 and f"--tests: {reason}" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())
