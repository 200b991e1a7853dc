"""The ideal drive's lower bound (washout_sim.cueing.mpc.bound): zero where the envelope suffices,
never above what a real drive (the MPC through the platform) reaches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from washout_sim.cueing.mpc import MPC_PRESETS
from washout_sim.cueing.mpc.bound import axis_bound, workspace_ranges
from washout_sim.cueing.mpc.model import dof_limits
from washout_sim.maths.frames import G
from washout_sim.perception import perceive, scoring_thresholds
from washout_sim.platform import load_platform
from washout_sim.tune.mpc_library import run_mpc

GEOM = load_platform("default")
DT = 1.0 / 60.0
HEAD = -float(GEOM.pilot_head_m[2])


@pytest.fixture(scope="module")
def ranges():
    return workspace_ranges(GEOM, 1.0)


def _step(value: float, n: int, start: int, stop: int | None = None) -> np.ndarray:
    x = np.zeros(n)
    x[start:stop] = value
    return x


def test_the_workspace_contains_the_single_dof_boxes_and_grows_with_use(ranges) -> None:
    half = workspace_ranges(GEOM, 0.5)
    for u, rg in ((1.0, ranges), (0.5, half)):
        single = dof_limits(GEOM, DT, 1.0 - u)
        for name, r in rg.items():
            assert r.lo <= single[name].lo + 1e-6 and r.hi >= single[name].hi - 1e-6, name
    for name in ranges:
        assert ranges[name].lo < half[name].lo < 0.0 < half[name].hi < ranges[name].hi
    # combined poses reach further than one DOF alone (the bound must allow them)
    assert ranges["pitch"].hi > dof_limits(GEOM, DT, 0.0)["pitch"].hi + math.radians(2.0)


def test_a_cue_within_the_tilt_range_has_a_zero_bound(ranges) -> None:
    n = 600
    f_x = _step(0.5 * G * math.sin(ranges["pitch"].hi), n, 60)
    assert axis_bound(f_x, DT, "f_x", ranges, HEAD) < 1e-6
    # a 10 deg yaw in 2 s, the rate a smooth pulse: inside the range, so what is left is
    # the grid's (the angular acceleration held over 0.025 s), far below the threshold
    t = np.arange(n) * DT
    w = math.radians(10.0) * np.where(
        (t >= 1.0) & (t <= 3.0), np.sin(0.5 * np.pi * (t - 1.0)) ** 2, 0.0
    )
    assert axis_bound(w, DT, "w_yaw", ranges, HEAD) < 0.01 * scoring_thresholds().w_yaw
    # a rate that steps (10 deg/s for 1 s) is not a drive of the grid's: its steps are felt
    # through the canals' lead, and the bound keeps what the held acceleration cannot follow
    step = _step(math.radians(10.0), n, 60, 120)
    assert axis_bound(step, DT, "w_yaw", ranges, HEAD) > axis_bound(w, DT, "w_yaw", ranges, HEAD)


def test_the_bound_is_positive_beyond_the_envelope_and_below_the_mpc(ranges) -> None:
    n = 900
    f = np.zeros((n, 3))
    f[:, 2] = -G
    f[60:, 0] = 6.0  # a sustained 6 m/s^2: more than any tilt gives
    f[60:, 2] = -G - 5.0  # and a sustained 0.5 g more load
    w = np.zeros((n, 3))
    run = run_mpc(MPC_PRESETS["mpc"], GEOM, DT, f, w)
    t = np.arange(n) * DT
    pa = perceive(t, f, w, DT)[0]
    pc = perceive(t, run.f_cab, run.w_cab, DT)[0]
    for axis, i in (("f_x", 0), ("f_z", 2)):
        achieved = float(np.sqrt(np.mean((pa[:, i] - pc[:, i]) ** 2)))
        b = axis_bound(f[:, i], DT, axis, ranges, HEAD)
        assert 0.05 < b < achieved, (axis, b, achieved)
