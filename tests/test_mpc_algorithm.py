"""MpcCueing: the cueing interface, trim, signs, determinism, failures, hostile input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from washout_sim.cueing.base import REQUIRED_FIELDS, CueingAlgorithm
from washout_sim.frames import G
from washout_sim.mpc.algorithm import MPC_LAYOUT, MpcCueing
from washout_sim.mpc.library import run_mpc
from washout_sim.mpc.model import dof_limits
from washout_sim.mpc.params import MPC_PRESETS
from washout_sim.platform import load_platform

DT = 1.0 / 120.0
P = MPC_PRESETS["mpc"]
GEOM = load_platform("default")
LEVEL = np.array([0.0, 0.0, -G])
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def mpc() -> MpcCueing:
    return MpcCueing(P, DT, GEOM)


def _hold(m: MpcCueing, f, w, n: int) -> np.ndarray:
    rows = np.empty((n, m.layout.size))
    f, w = np.asarray(f, dtype=float), np.asarray(w, dtype=float)
    for k in range(n):
        assert not m.step(f, w)
        rows[k] = m.out
    return rows


def test_it_is_a_cueing_algorithm_with_the_required_fields(mpc) -> None:
    assert isinstance(mpc, CueingAlgorithm) and mpc.name == "mpc"
    for name, width in REQUIRED_FIELDS:
        assert mpc.layout.width(name) == width
    topics = dict(mpc.record_fields)
    assert set(topics) >= {
        "position", "velocity", "acceleration", "attitude", "attitude_rate", "tilt",
        "tilt_rate", "solver_iterations", "solver_failed",
    }  # fmt: skip
    assert all(field in mpc.layout.names for field in topics.values())
    assert mpc.out.shape == (MPC_LAYOUT.size,)
    assert mpc.params.tilt_rate_limit_rad_s == P.tilt_rate_limit_rad_s


def test_level_flight_from_neutral_moves_nothing(mpc) -> None:
    assert mpc.reset() is False
    rows = _hold(mpc, LEVEL, ZERO, 120)
    assert not rows[:, : MPC_LAYOUT.at("solver_iterations")].any()


@pytest.mark.parametrize(
    ("f", "w"),
    [
        ([1.5, -0.8, -G - 2.0], [0.01, -0.02, 0.05]),  # a trim with every channel off level
        ([0.19, 0.0, -9.78], [0.0, 0.0, 0.0]),  # the pull-up's start
        ([0.95 * G, 0.0, -G], [0.0, 0.0, 0.0]),  # a tilt beyond the limits: held at them
    ],
)
def test_reset_at_trim_gives_no_motion(mpc, f, w) -> None:
    """A constant sample held from t = 0 after reset(sample): the output never changes."""
    assert mpc.reset(np.array(f), np.array(w)) is True
    start = mpc.out.copy()
    rows = _hold(mpc, f, w, 240)
    motion = rows[:, : MPC_LAYOUT.at("solver_iterations")]
    np.testing.assert_array_equal(motion, np.broadcast_to(start[: motion.shape[1]], motion.shape))
    v = mpc.layout.view(start)
    assert not v["position_B"].any() and not v["tilt_rate"].any()
    tilt_max = min(
        math.radians(P.tilt.max_deg), P.pitch.share * dof_limits(GEOM, DT, P.margin)["pitch"].hi
    )
    assert v["tilt"][1] == pytest.approx(min(math.asin(f[0] / G), tilt_max))
    assert v["tilt"][0] == pytest.approx(-math.asin(f[1] / G))


def test_forward_step_accelerates_forward_and_tilts_nose_up(mpc) -> None:
    mpc.reset(LEVEL, ZERO)
    f = np.array([1.0, 0.0, -G])
    rows = _hold(mpc, f, ZERO, 10 * 120)
    v = MPC_LAYOUT.rows(rows)
    first = np.flatnonzero(v["acceleration_B"][:, 0])[0]
    assert v["acceleration_B"][first, 0] > 0.0 and first <= 1
    assert v["position_B"][:60, 0].max() > 0.0  # moves forward first
    assert v["tilt"][-1, 1] > 0.5 * math.asin(1.0 / G)  # sustained: pitched nose up
    assert v["attitude"][-1, 1] > 0.0
    # washed out: back at rest near neutral. The preset retuned on the score of issue 27
    # settles 2.3 cm forward under this sustained 1 m/s^2 (its surge position weight fell
    # from 10.9 to 1.07: an offset that gives no cue costs nothing in the score)
    assert abs(v["velocity_B"][-1, 0]) < 1e-4
    assert abs(v["position_B"][-1, 0]) < 0.03


def test_right_step_accelerates_right_and_rolls_left(mpc) -> None:
    """ARCHITECTURE sec. 2: rolling right by phi gives f_y = -G sin(phi)."""
    mpc.reset(LEVEL, ZERO)
    f = np.array([0.0, 1.0, -G])
    rows = _hold(mpc, f, ZERO, 10 * 120)
    v = MPC_LAYOUT.rows(rows)
    first = np.flatnonzero(v["acceleration_B"][:, 1])[0]
    assert v["acceleration_B"][first, 1] > 0.0
    assert v["position_B"][:60, 1].max() > 0.0
    assert v["tilt"][-1, 0] < -0.5 * math.asin(1.0 / G)
    assert v["attitude"][-1, 0] < 0.0


def test_tilt_rate_stays_below_its_limit(mpc) -> None:
    mpc.reset(LEVEL, ZERO)
    rows = _hold(mpc, [3.0, -3.0, -G], ZERO, 600)
    rate = MPC_LAYOUT.rows(rows)["tilt_rate"]
    assert np.abs(rate).max() <= P.tilt_rate_limit_rad_s * (1.0 + 1e-6)
    assert np.abs(rate).max() > 0.9 * P.tilt_rate_limit_rad_s  # it is used


def _stream(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = LEVEL + rng.normal(0.0, 2.0, (n, 3)).cumsum(axis=0) * 0.05
    w = rng.normal(0.0, 0.05, (n, 3)).cumsum(axis=0) * 0.05
    return f, w


def test_same_input_same_output() -> None:
    f, w = _stream(600, 1)
    a, b = MpcCueing(P, DT, GEOM), MpcCueing(P, DT, GEOM)
    for m in (a, b):
        m.reset(f[0], w[0])
    for k in range(f.shape[0]):
        a.step(f[k], w[k])
        b.step(f[k], w[k])
        assert a.out.tobytes() == b.out.tobytes()
    a.reset(f[0], w[0])  # and a reset object repeats itself
    first = []
    for k in range(120):
        a.step(f[k], w[k])
        first.append(a.out.copy())
    b.reset(f[0], w[0])
    for k in range(120):
        b.step(f[k], w[k])
        assert b.out.tobytes() == first[k].tobytes()


def test_a_capped_solve_keeps_the_plan_and_is_an_event() -> None:
    m = MpcCueing(replace(P, max_iterations=1), DT, GEOM)
    m.reset(LEVEL, ZERO)
    events, failed = [], 0
    prev = m.out.copy()
    for _ in range(240):
        m.step(np.array([30.0, -30.0, -G + 30.0]), np.array([1.0, -1.0, 1.0]))
        events += m.take_events()
        v = m.view()
        failed += int(m.out[MPC_LAYOUT.at("solver_failed")])
        step = np.abs(m.out[:3] - prev[:3]).max()  # the motion stays smooth
        assert step < 0.6 * DT
        prev = m.out.copy()
    assert events and failed
    k, kind, detail = events[0]
    assert kind == "mpc_solve_failed" and "previous plan kept" in detail
    assert 0 <= k < 240 and m.take_events() == []
    assert np.isfinite(v["position_B"]).all()


def test_apply_limit_scales_towards_neutral(mpc) -> None:
    mpc.reset(LEVEL, ZERO)
    _hold(mpc, [2.0, 2.0, -G - 2.0], [0.2, 0.2, 0.2], 120)
    x_before = [ch.x.copy() for ch in mpc.channels]
    mpc.apply_limit(1.0)  # no change
    assert all((ch.x == x).all() for ch, x in zip(mpc.channels, x_before, strict=True))
    mpc.apply_limit(math.nan)  # NaN: as 0, all the way to neutral
    for ch in mpc.channels:
        assert not (ch.trim[ch.kin] + ch.x[ch.kin]).any() and not ch.plan.any()
    assert any(ch.x[list(ch.model.ref)].any() for ch in mpc.channels)  # the cue is kept


finite = st.floats(-1e3, 1e3, allow_nan=False)
hostile = st.one_of(
    finite,
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 10 * G, -10 * G]),
)
sample = st.tuples(*(hostile,) * 6)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.tuples(sample, st.integers(1, 40)), min_size=1, max_size=8))
def test_hostile_input_never_raises_and_is_reported(mpc, segments) -> None:
    mpc.reset(LEVEL, ZERO)
    lim = dof_limits(GEOM, DT, P.margin)
    for values, n in segments:
        f, w = np.array(values[:3]), np.array(values[3:])
        bad = not (np.isfinite(f).all() and np.isfinite(w).all())
        bad = bad or np.abs(w).max() > 100.0 or np.abs(f).max() > 1000.0
        for _ in range(n):
            assert mpc.step(f, w) is bool(bad)
            assert np.isfinite(mpc.out).all()
            v = mpc.view()
            for i, dof in enumerate(("surge", "sway", "heave")):
                share = getattr(P, dof).share
                lo, hi = share * lim[dof].lo, share * lim[dof].hi
                tol = 0.02 * (hi - lo)  # motion between the QP's grid points, documented
                assert lo - tol <= v["position_B"][i] <= hi + tol


def test_the_platform_limits_hold_for_hostile_streams() -> None:
    """10 g steps, alternating extremes and NaN bursts through the real platform stage."""
    n = 6 * 120
    k = np.arange(n)
    f = np.tile(LEVEL, (n, 1))
    w = np.zeros((n, 3))
    f[(k // 60) % 2 == 1, 0] = 10 * G  # 10 g steps
    f[:, 1] = np.where((k // 7) % 2 == 0, 5 * G, -5 * G)  # alternating extremes
    w[:, 2] = np.where((k // 13) % 2 == 0, 3.0, -3.0)
    run = run_mpc(P, GEOM, DT, f, w)
    assert not run.input_fault.any()
    g = GEOM
    assert run.length.min() >= g.min_length_m and run.length.max() <= g.max_length_m
    assert np.abs(run.velocity).max() <= g.max_velocity_mps * (1 + 1e-9)
    assert np.abs(run.acceleration).max() <= g.max_acceleration_mps2 * (1 + 1e-9)
    f[300:320] = math.nan  # a NaN burst: a host fault, the platform parks
    run = run_mpc(P, GEOM, DT, f, w)
    assert run.input_fault[300:320].all() and not run.input_fault[:300].any()
    assert any(kind == "fault_nonfinite" for _, kind, _ in run.events)
    assert run.length.min() >= g.min_length_m and run.length.max() <= g.max_length_m
