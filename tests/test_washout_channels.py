"""Each gain acts on its own channel (issue 12, items 1-2): seed eq. 5 (k1) and eq. 6 (k2).

A gain of 0, in any section, is accepted and switches exactly that channel off; the tilt
follows seed eq. 6, ``theta = k2 LP(s) arctan(a_x / g)``, whatever the high-pass gain k1.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, run_cli
from washout_sim.cueing.classical import OUTPUT_FIELDS, PRESETS, ClassicalWashout
from washout_sim.maths.frames import G, specific_force_body
from washout_sim.record import read_recording

DT = 1.0 / 120.0
PAPER = PRESETS["paper"]
AXES = "xyz"
ROT = ("roll", "pitch", "yaw")
TRANS_FIELDS = ("position_B", "velocity_B", "acceleration_B", "demand_B")


def rich_input(seconds: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """Every channel excited at once (sums of sines), below the limits' knees."""
    t = np.arange(0.0, seconds, DT)
    f = np.empty((t.size, 3))
    f[:, 0] = 1.2 * np.sin(0.7 * t) + 0.4 * np.sin(3.1 * t)
    f[:, 1] = -0.9 * np.sin(0.5 * t + 0.3) + 0.3 * np.sin(4.3 * t)
    f[:, 2] = -G + 1.1 * np.sin(1.3 * t + 1.0)
    w = np.empty((t.size, 3))
    w[:, 0] = 0.15 * np.sin(1.1 * t)
    w[:, 1] = 0.10 * np.sin(0.9 * t + 0.5)
    w[:, 2] = 0.20 * np.sin(0.4 * t + 1.5)
    return f, w


def with_gain(section: str, gain: float):
    """PAPER with ``section`` (e.g. ``translational.x``, ``tilt``) at ``gain``."""
    if section == "tilt":
        return replace(PAPER, tilt=replace(PAPER.tilt, gain=gain))
    group, axis = section.split(".")
    g = getattr(PAPER, group)
    return replace(PAPER, **{group: replace(g, **{axis: replace(getattr(g, axis), gain=gain)})})


def run(params, f, w):
    return ClassicalWashout(params, DT).run(f, w)


def step_all(params, f, w) -> dict[str, np.ndarray]:
    wo = ClassicalWashout(params, DT)
    out = {name: np.empty((f.shape[0], n)) for name, n in OUTPUT_FIELDS}
    for k in range(f.shape[0]):
        o = wo.step(f[k], w[k])
        for name, _ in OUTPUT_FIELDS:
            out[name][k] = getattr(o, name)
    return out


@pytest.mark.parametrize("axis", range(3))
def test_translational_gain_zero_switches_exactly_that_axis_off(axis: int) -> None:
    f, w = rich_input()
    base = run(PAPER, f, w)
    off = run(with_gain(f"translational.{AXES[axis]}", 0.0), f, w)
    for name, _ in OUTPUT_FIELDS:
        a, b = getattr(base, name), getattr(off, name)
        if name in TRANS_FIELDS:
            assert not b[:, axis].any(), name  # identically zero
            assert np.abs(a[:, axis]).max() > 1e-3, name  # ... and on in the base run
            others = [c for c in range(3) if c != axis]
            np.testing.assert_array_equal(b[:, others], a[:, others], err_msg=name)
        else:
            np.testing.assert_array_equal(b, a, err_msg=name)  # tilt included


def test_tilt_gain_zero_switches_the_tilt_off() -> None:
    f, w = rich_input()
    base, off = run(PAPER, f, w), run(with_gain("tilt", 0.0), f, w)
    assert np.abs(base.tilt).max() > 1e-3
    assert not off.tilt.any() and not off.tilt_rate.any()
    for name in ("body_rates_hp", "f_scaled"):
        np.testing.assert_array_equal(getattr(off, name), getattr(base, name), err_msg=name)
    # Without rotation input the commanded attitude is then exactly neutral.
    res = run(with_gain("tilt", 0.0), f, np.zeros_like(w))
    assert not res.attitude.any() and not res.attitude_rate.any()
    assert np.abs(res.position_B).max() > 1e-3  # the high-pass channel still moves


@pytest.mark.parametrize("axis", range(3))
def test_rotational_gain_zero_is_that_body_rate_absent(axis: int) -> None:
    f, w = rich_input()
    off = run(with_gain(f"rotational.{ROT[axis]}", 0.0), f, w)
    w_absent = w.copy()
    w_absent[:, axis] = 0.0
    absent = run(PAPER, f, w_absent)
    assert not off.body_rates_hp[:, axis].any()
    for name, _ in OUTPUT_FIELDS:
        np.testing.assert_array_equal(getattr(off, name), getattr(absent, name), err_msg=name)
    # That rate alone then gives no rotation at all.
    only = np.zeros_like(w)
    only[:, axis] = w[:, axis]
    res = run(with_gain(f"rotational.{ROT[axis]}", 0.0), np.tile([0.0, 0.0, -G], (len(f), 1)), only)
    assert not res.attitude.any() and not res.euler_rates.any()
    assert np.abs(run(PAPER, res.f_scaled, only).attitude[:, axis]).max() > 1e-3


@pytest.mark.parametrize(
    "section", [*(f"translational.{a}" for a in AXES), "tilt", *(f"rotational.{r}" for r in ROT)]
)
def test_gain_zero_steps_as_it_runs(section: str) -> None:
    f, w = rich_input(3.0)
    p = with_gain(section, 0.0)
    stepped, batch = step_all(p, f, w), run(p, f, w)
    for name, _ in OUTPUT_FIELDS:
        np.testing.assert_array_equal(stepped[name], getattr(batch, name), err_msg=name)


# -- seed eq. 6 ------------------------------------------------------------------------------

STEP = 1.5  # m/s^2: below the knee of every preset's limit (3 m/s^2)


@pytest.mark.parametrize("k1", [0.0, 0.5, 0.9, 1.7])
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_sustained_surge_tilts_by_atan_k2_s_over_g_whatever_k1(preset: str, k1: float) -> None:
    """Seed eq. 6: the tilt's gain is k2 alone; k1 (eq. 5) scales the high-pass channel."""
    p0 = PRESETS[preset]
    p = replace(p0, translational=replace(p0.translational, x=replace(p0.translational.x, gain=k1)))
    assert STEP <= 0.5 * p.translational.x.limit_mps2
    t = np.arange(0.0, 60.0, DT)
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    f[t >= 1.0, 0] += STEP
    res = run(p, f, np.zeros_like(f))
    theta = math.atan(p.tilt.gain * STEP / G)
    on = np.flatnonzero(t >= 1.0)[0]
    assert res.tilt[on + 12, 1] > 0.0  # forward f_x: nose up
    assert res.tilt[-1, 1] == pytest.approx(theta, abs=1e-12)
    assert res.attitude[-1, 1] == pytest.approx(theta, abs=1e-12)
    # The tilted cab feels the direction of the sustained specific force (k2 s, 0, -G).
    f_cab = specific_force_body(res.attitude[-1], np.zeros(3))
    assert f_cab[0] / -f_cab[2] == pytest.approx(p.tilt.gain * STEP / G, rel=1e-9)
    assert f_cab[0] > 0.0
    # Seed eq. 5: k1 scales the surge high-pass channel and nothing else (k1 = 0: no surge).
    unit = replace(
        p, translational=replace(p.translational, x=replace(p.translational.x, gain=1.0))
    )
    res1 = run(unit, f, np.zeros_like(f))
    assert res1.acceleration_B[on, 0] > 0.0
    for name in ("position_B", "velocity_B", "acceleration_B"):
        got, want = getattr(res, name)[:, 0], k1 * getattr(res1, name)[:, 0]
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_array_equal(res.tilt, res1.tilt)


@pytest.mark.parametrize("k1", [0.0, 0.9])
def test_sustained_sway_rolls_by_minus_atan_k2_s_over_g(k1: float) -> None:
    """f_y = -G sin(phi) (ARCHITECTURE sec. 2): rightward f_y > 0 rolls the cab left."""
    p = replace(
        PAPER, translational=replace(PAPER.translational, y=replace(PAPER.translational.y, gain=k1))
    )
    t = np.arange(0.0, 60.0, DT)
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    f[t >= 1.0, 1] += STEP
    res = run(p, f, np.zeros_like(f))
    phi = -math.atan(p.tilt.gain * STEP / G)
    assert phi < 0.0 and res.tilt[-1, 0] == pytest.approx(phi, abs=1e-12)
    f_cab = specific_force_body(res.attitude[-1], np.zeros(3))
    assert f_cab[1] > 0.0  # the cab feels f_y > 0, as the aircraft does
    assert f_cab[1] / -f_cab[2] == pytest.approx(p.tilt.gain * STEP / G, rel=1e-9)


def test_paper_tilt_is_k2_not_k1_k2() -> None:
    """The issue's case: 'paper' tilted by k1 k2 = 0.81 of the demand instead of k2 = 0.9."""
    t = np.arange(0.0, 60.0, DT)
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    f[:, 0] += STEP
    res = run(PAPER, f, np.zeros_like(f))
    assert math.tan(res.tilt[-1, 1]) * G / STEP == pytest.approx(PAPER.tilt.gain, rel=1e-9)


# -- through the CLI -------------------------------------------------------------------------

SECTIONS = {
    "translational.x": "[translational.x]\ngain = 0.0\n",
    "translational.y": "[translational.y]\ngain = 0.0\n",
    "translational.z": "[translational.z]\ngain = 0.0\n",
    "tilt": "[tilt]\ngain = 0.0\n",
    "rotational.roll": "[rotational.roll]\ngain = 0.0\n",
    "rotational.pitch": "[rotational.pitch]\ngain = 0.0\n",
    "rotational.yaw": "[rotational.yaw]\ngain = 0.0\n",
}


@pytest.fixture(scope="module")
def replays(tmp_path_factory) -> dict[str, tuple[object, Path]]:
    d = tmp_path_factory.mktemp("zero-gain")
    csv = ROOT / "aircraft_scenarios" / "example-cues.csv"

    def one(name: str):
        toml = d / f"{name}.toml"
        toml.write_text('base = "paper"\n' + SECTIONS[name])
        out = d / f"{name}.mcap"
        res = run_cli("replay", str(csv), "--washout", str(toml), "-o", str(out), "-q")
        return name, (res, out)

    with ThreadPoolExecutor(2) as ex:
        return dict(ex.map(one, SECTIONS))


@pytest.mark.parametrize("section", list(SECTIONS))
def test_replay_with_a_gain_of_zero(replays, section: str) -> None:
    res, out = replays[section]
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    cmd = read_recording(out).signals["/washout/command"]
    meta = read_recording(out).metadata["run"]
    assert meta[f"washout.{section}.gain"] == "0.0"
    if section.startswith("translational."):
        i = AXES.index(section[-1])
        for field in ("position", "velocity", "acceleration"):
            assert not cmd[field][:, i].any()
    elif section == "tilt":
        assert not cmd["tilt"].any() and not cmd["tilt_rate"].any()
    # the example's roll manoeuvre moves the platform in every other case
    assert np.abs(cmd["position"]).max() > 1e-3
