"""The joint ideal-drive bound (washout_sim.cueing.mpc.joint_bound): its workspace polygon holds
the reachable poses, its certificate is below what the solver reached, it is zero where a
drive can copy the aircraft, above the axes-apart bound, and never above what real drives
(paper, the decoupled and the coupled MPC through the platform) reach."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from washout_sim.cueing.mpc import MPC_PRESETS
from washout_sim.cueing.mpc.bound import axis_bound, scenario_bound, workspace_ranges
from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS
from washout_sim.cueing.mpc.joint_bound import (
    PAIRS,
    _PairProblem,
    pair_bound,
    pair_region,
    scenario_bound_joint,
)
from washout_sim.maths.frames import G
from washout_sim.perception import AXES, scoring_thresholds
from washout_sim.platform import load_platform
from washout_sim.platform.kinematics import ik
from washout_sim.tune.library import FlownScenario
from washout_sim.tune.mpc_library import classical_doc, mpc_doc

GEOM = load_platform("default")
DT = 1.0 / 60.0
HEAD = -float(GEOM.pilot_head_m[2])
THR = dict(zip(AXES, scoring_thresholds().as_tuple(), strict=True))
DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@pytest.fixture(scope="module")
def regions():
    return {p: pair_region(GEOM, p) for p in PAIRS}


def _use(q: np.ndarray) -> np.ndarray:
    """Largest stroke use of each pose ``q`` (rows: surge .. yaw about neutral)."""
    lo, hi = GEOM.usable_stroke_m
    L0 = GEOM.neutral_lengths_m
    q = q + np.asarray(GEOM.neutral_pose, dtype=float)
    d = ik(GEOM, q[:, :3], q[:, 3:]) - L0
    return np.maximum(d / (hi - L0), -d / (L0 - lo)).max(axis=1)


def test_the_polygon_holds_every_sampled_reachable_pose(regions) -> None:
    """Poses on the workspace's boundary (a random 6-D direction scaled until a leg reaches
    its stroke end, by bisection) and inside it all lie in each pair's polygon."""
    rng = np.random.default_rng(31)
    m = 4000
    dirs = rng.normal(size=(m, 6)) * np.array([0.3, 0.3, 0.2, 0.5, 0.5, 0.5])
    dirs = dirs[_use(3.0 * dirs) > 1.0]  # scale 3 is beyond the workspace
    m = dirs.shape[0]
    lo, hi = np.zeros(m), np.full(m, 3.0)
    for _ in range(40):  # bisection on the scale: use(s d) = 1
        mid = 0.5 * (lo + hi)
        inside = _use(dirs * mid[:, None]) <= 1.0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    poses = np.vstack([dirs * lo[:, None], dirs * (lo * rng.uniform(size=m))[:, None]])
    assert np.all(_use(poses) <= 1.0)
    # the polygon's claim: within 45 deg and 0.5 m of neutral (the module docstring)
    poses = poses[(np.abs(poses[:, 3:]) <= math.radians(45.0)).all(axis=1)]
    poses = poses[(np.abs(poses[:, :3]) <= 0.5).all(axis=1)]
    assert poses.shape[0] > 4000
    for name, (_, _, t, a, _, _) in PAIRS.items():
        r = regions[name]
        inside = r.contains(poses[:, DOFS.index(t)], poses[:, DOFS.index(a)])
        assert inside.all(), (name, poses[~inside][:3])
    # and the polygon is tighter than the box of the coordinates' extremes: pitched fully up
    # the platform cannot also surge fully forward
    rg = workspace_ranges(GEOM, 1.0)
    p = regions["pitch"]
    assert not p.contains(np.array([rg["surge"].hi]), np.array([rg["pitch"].hi]))[0]


def _problem(f: np.ndarray, w: np.ndarray, region, pair: str = "pitch") -> _PairProblem:
    return _PairProblem(f, w, DT, pair, region, HEAD, 0.1, 0.1)


def test_the_certificate_is_below_the_solvers_objective(regions) -> None:
    rng = np.random.default_rng(5)
    n = 480
    f = np.convolve(rng.normal(0.0, 3.0, n), np.ones(30) / 30, mode="same")
    w = np.convolve(rng.normal(0.0, 0.3, n), np.ones(10) / 10, mode="same")
    prob = _problem(f, w, regions["pitch"])
    for wf in (0.2, 0.8, 0.99):
        q, z, _ = prob.solve(wf, 1.0 - wf)
        rf, rw = prob.residuals(z)
        obj = 0.5 * (wf * rf**2 + (1.0 - wf) * rw**2)
        assert 0.0 < q <= obj
        assert q >= 0.9 * obj  # and close to it: the certificate is not vacuous
        assert prob.violations(z).max() <= 1e-6  # the drive is inside the polygon
    (b,) = pair_bound(f, w, DT, "pitch", regions["pitch"], HEAD, [(1.0, 2.0)])
    assert 0.0 < b.value <= b.primal
    assert b.primal == pytest.approx(b.e_f + 2.0 * b.e_w)


def test_a_pitch_the_platform_can_copy_has_a_zero_bound_and_a_tilt_without_rotation_not(
    regions,
) -> None:
    """The aircraft pitches up 8 deg in 2 s (a smooth ramp) and holds: its specific force
    gains G sin(theta),
    its pitch rate is theta'. The platform copies both (to the small-angle term): bound ~ 0.
    The same f_x without the rotation: the tilt that gives it is a pitch rate the pilot
    feels (or the f_x is missed), so the joint bound is well above 0, where the axes-apart
    bound (pitch free for f_x, pitch again for the rate) is ~ 0."""
    n = 600
    t = np.arange(n) * DT
    th = np.radians(8.0) * (0.5 - 0.5 * np.cos(np.pi * np.clip((t - 1.0) / 2.0, 0.0, 1.0)))
    w = np.gradient(th, DT)
    f = G * np.sin(th)
    a_f, a_w = 1.0 / THR["f_x"], 1.0 / THR["w_pitch"]
    (copy,) = pair_bound(f, w, DT, "pitch", regions["pitch"], HEAD, [(a_f, a_w)])
    # in the score's units (thresholds): what the grid leaves, and the small-angle term
    assert copy.value <= copy.primal < 0.02
    assert copy.small_angle < 0.02
    (tilt,) = pair_bound(f, 0.0 * w, DT, "pitch", regions["pitch"], HEAD, [(a_f, a_w)])
    rg = workspace_ranges(GEOM, 1.0)
    apart = a_f * axis_bound(f, DT, "f_x", rg, HEAD) + a_w * axis_bound(
        0 * w, DT, "w_pitch", rg, HEAD
    )
    assert apart < 0.01
    assert tilt.value > 0.1 > 10.0 * apart


def _scenario() -> FlownScenario:
    """A short hostile-free manoeuvre at 120 Hz: a surge push and a pitch-up, a roll with
    its side force, a heave bump and a yaw turn (every axis moves)."""
    rate = 120.0
    n = 1800
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    w = np.zeros((n, 3))
    f[:, 2] = -G
    bump = np.exp(-(((t - 5.0) / 1.5) ** 2))
    f[:, 0] = 2.5 * bump + 1.5 * (t > 9.0)
    w[:, 1] = np.radians(4.0) * np.exp(-(((t - 3.0) / 0.8) ** 2))
    w[:, 0] = np.radians(6.0) * np.exp(-(((t - 7.0) / 0.7) ** 2))
    f[:, 1] = -1.2 * np.exp(-(((t - 7.5) / 1.0) ** 2))
    f[:, 2] += -2.0 * np.exp(-(((t - 11.0) / 0.6) ** 2))
    w[:, 2] = np.radians(3.0) * (t > 12.0)
    return FlownScenario("joint-bound-check", rate, f, w)


@pytest.fixture(scope="module")
def short_runs():
    sc = _scenario()
    docs = {
        "paper": classical_doc(sc, "paper", GEOM),
        "mpc": mpc_doc(sc, MPC_PRESETS["mpc"], GEOM),
        "mpc6": mpc_doc(sc, MPC6_PRESETS["mpc6"], GEOM),
    }
    return sc, docs


def _moving(doc) -> list[str]:
    m = doc["metrics"]
    return [a for a in AXES if m[f"{a}.perceived.correlation"]["value"] is not None]


def test_the_joint_bound_is_above_the_axes_apart_one_and_below_real_drives(
    short_runs, regions
) -> None:
    sc, docs = short_runs
    moving = _moving(docs["paper"])
    assert {"f_x", "w_pitch", "f_y", "w_roll"} <= set(moving)
    joint, parts = scenario_bound_joint(sc, GEOM, moving, regions=regions)
    apart, _ = scenario_bound(sc, GEOM, moving)
    for ts in ("design", "measured"):
        assert joint[ts] > apart[ts], ts
        for name, d in docs.items():
            key = "score" if ts == "design" else "score.measured"
            # the error term alone: the bound is on E (F, M >= 0)
            e = d["metrics"][f"{key}.error_thr"]["value"]
            assert joint[ts] <= e, (ts, name, joint[ts], e)
        # each pair's certified part is below the drive it found
        for p in PAIRS:
            assert parts[ts][p] <= parts["solver"][f"{p}.{ts}.primal"] + 1e-12


def test_the_library_harness_computes_and_writes_the_joint_bound(tmp_path) -> None:
    """``scripts/mpc_library.py --bound`` (its ``bounds``, ``write_bounds``): the joint bound
    by default, over the axes paper's document says move, and the file says which bound."""
    import sys

    from washout_sim.metrics.table import read_bounds

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    import mpc_library as ml

    full = _scenario()
    k = 480  # the first 4 s: the wiring, not the numbers
    sc = FlownScenario("short", full.rate_hz, full.f_A[:k], full.w_A[:k])
    moving = ["f_x", "f_z", "w_pitch"]
    paper = {
        "metrics": {
            f"{a}.perceived.correlation": {"value": 0.5 if a in moving else None} for a in AXES
        }
    }
    got = ml.bounds([sc], {"paper": [paper]}, "joint", jobs=1)
    want, parts = scenario_bound_joint(sc, GEOM, moving)
    assert set(parts["design"]) == {"pitch", "f_z"}  # the roll pair does not move
    assert set(got) == {"short"}
    assert got["short"] == pytest.approx(want, rel=1e-9)
    p = tmp_path / "bounds.json"
    ml.write_bounds(str(p), "joint", got)
    assert read_bounds(p) == ("joint", got)
