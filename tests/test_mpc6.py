"""The coupled MPC (``mpc6``): its QP against an independent KKT solve, the legs hard, hostile
input, determinism, and the algorithm selectable through the CLI.

The KKT reference is built here from the stacked continuous model alone (discretised by
scipy.signal, not by the module's ``expm``), in the sparse form (every predicted state a
variable, the dynamics and the terminal rest as equalities) and solved with numpy; with no
inequality active the QP's plan must equal it.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_cueing_interface import _assert_within_limits
from test_replay import MOTION_TOPICS, _messages

from tests.test_mpc_qp import kkt_plan
from washout_sim.cueing.base import REQUIRED_FIELDS, CueingAlgorithm
from washout_sim.cueing.loader import load_cueing
from washout_sim.cueing.mpc.coupled import Mpc6Cueing
from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS, mpc6_from_dict
from washout_sim.cueing.mpc.legs import batch_jacobian
from washout_sim.infra.config_error import ConfigError
from washout_sim.maths.frames import G
from washout_sim.platform import load_platform
from washout_sim.platform.kinematics import ik, pose_jacobian
from washout_sim.record import read_recording
from washout_sim.tune.mpc_library import run_mpc

DT = 1.0 / 120.0
P = MPC6_PRESETS["mpc6"]
GEOM = load_platform("default")
LEVEL = np.array([0.0, 0.0, -G])
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def mpc() -> Mpc6Cueing:
    return Mpc6Cueing(P, DT, GEOM)


def _refs(mpc: Mpc6Cueing, values) -> np.ndarray:
    """A state with the references ``values`` (f_x, q, f_y, p, f_z, r deviations)."""
    x = np.zeros(mpc.qp.nx)
    x[mpc._ref_idx] = values
    return x


def _held(mpc: Mpc6Cueing, x: np.ndarray) -> np.ndarray:
    return np.tile(mpc.q_trim + mpc.model.pose_x @ x, (1 + mpc.qp.ck.size, 1))


def test_batch_jacobian_is_the_kinematics_jacobian() -> None:
    rng = np.random.default_rng(3)
    poses = GEOM.neutral_pose + rng.uniform(-0.1, 0.1, (5, 6))
    L, J = batch_jacobian(GEOM, poses)
    for q, l_, j in zip(poses, L, J, strict=True):
        np.testing.assert_allclose(l_, ik(GEOM, q[:3], q[3:]), atol=1e-12)
        np.testing.assert_allclose(j, pose_jacobian(GEOM, q), atol=1e-12)


def test_unconstrained_step_equals_the_kkt_solution() -> None:
    # the preset's trust region (4.95 mm, 0.833 deg) is reached by this step from rest; the
    # claim is about the step no row limits, so with the earlier, wider region
    mpc = Mpc6Cueing(replace(P, trust_m=0.02, trust_deg=1.2), DT, GEOM)
    mpc.reset(LEVEL, ZERO)
    qp = mpc.qp
    x0 = _refs(mpc, (0.02, 0.005, -0.02, 0.004, 0.02, 0.003))
    res = qp.solve(x0, mpc.q_trim, _held(mpc, x0))
    assert res.ok
    v = res.inputs / qp.model.input_scale
    # the premise: no inequality is active (every row well inside its bounds)
    w = np.linalg.solve(qp.Ri, v.ravel())
    rows = qp.A_con @ w
    ineq = qp._sense == 0
    span = (qp._hi - qp._lo)[ineq]
    assert (rows[ineq] < qp._hi[ineq] - 0.05 * span).all()
    assert (rows[ineq] > qp._lo[ineq] + 0.05 * span).all()
    ref = kkt_plan(qp.model, x0, qp.N, qp.T, qp.nb)
    np.testing.assert_allclose(v, ref, rtol=0.0, atol=1e-6)
    assert np.abs(ref).max() > 1e-3  # the step does something


def _check_plan_legs(mpc: Mpc6Cueing) -> float:
    """The plan's legs at the checkpoints (the real inverse kinematics) within the limits;
    returns the largest use of the tightened range (>= 1 - tiny: a leg constraint active)."""
    qp = mpc.qp
    poses = mpc._pred[qp.ck]
    L = ik(GEOM, poses[:, :3], poses[:, 3:])
    legs = qp.legs
    assert (L >= legs.lo - 1e-9).all() and (L <= legs.hi + 1e-9).all()
    L0 = GEOM.neutral_lengths_m
    hi, lo = qp._len_hi, qp._len_lo
    return float(np.maximum((L - L0) / (hi - L0), (L0 - L) / (L0 - lo)).max())


def test_planned_legs_hold_their_limits_with_active_leg_constraints() -> None:
    """Sustained 1 g surge and sway steps, pitch and roll rates: the legs press on their
    tightened limits, and along every plan the real leg lengths at the checkpoints stay
    within the limits (the linearised ones within the limits less the margin)."""
    m = Mpc6Cueing(P, DT, GEOM)
    m.reset(LEVEL, ZERO)
    n = 4 * 120
    k = np.arange(n)
    f = np.tile(LEVEL, (n, 1))
    f[:, 0] = np.where((k // 90) % 2 == 0, G, -G)
    f[:, 1] = np.where((k // 70) % 2 == 0, 0.8 * G, -0.8 * G)
    w = np.zeros((n, 3))
    w[:, 0] = 0.3 * np.sin(k * DT * 3.0)
    w[:, 2] = 0.4
    use = 0.0
    for i in range(n):
        m.step(f[i], w[i])
        assert m.out[m._i_failed] == 0.0
        if i % m.solve_every == 0:
            use = max(use, _check_plan_legs(m))
    assert use > 0.999  # the leg rows were active: the claim was tested where it matters


def test_the_margin_covers_the_second_order_term(mpc) -> None:
    """Within the trust region about any sampled pose, the linearised legs err by at most
    the stated margin (the bound is an upper bound over the region's corners)."""
    qp = mpc.qp
    rng = np.random.default_rng(5)
    q0 = GEOM.neutral_pose + rng.uniform(-0.08, 0.08, (40, 6))
    L0, J = batch_jacobian(GEOM, q0)
    worst = 0.0
    for _ in range(20):
        d = rng.choice([-1.0, 1.0], size=(40, 6)) * qp.delta * rng.uniform(0.5, 1.0, (40, 6))
        q = q0 + d
        err = ik(GEOM, q[:, :3], q[:, 3:]) - L0 - np.einsum("nij,nj->ni", J, d)
        worst = max(worst, float(np.abs(err).max()))
    assert 0.0 < worst <= qp.bound.length
    assert qp.bound.length < 0.05 * (qp.legs.hi - qp.legs.lo).min()  # a margin, not the stroke


def test_it_is_a_cueing_algorithm_and_level_flight_moves_nothing(mpc) -> None:
    assert isinstance(mpc, CueingAlgorithm)
    for name, n in REQUIRED_FIELDS:
        assert mpc.layout.shape(name) == (n,)
    for f0 in (LEVEL, np.array([1.5, -1.0, -G])):  # reset at a trim: no motion
        assert mpc.reset(f0, ZERO)
        first = mpc.view()["attitude"].copy()
        for _ in range(60):
            assert not mpc.step(f0, ZERO)
        np.testing.assert_allclose(mpc.view()["position_B"], 0.0, atol=1e-9)
        np.testing.assert_allclose(mpc.view()["attitude"], first, atol=1e-9)


def test_forward_step_accelerates_forward_and_tilts_nose_up(mpc) -> None:
    mpc.reset(LEVEL, ZERO)
    f = np.array([2.0, 0.0, -G])
    acc, pitch = [], []
    for _ in range(120):
        mpc.step(f, ZERO)
        acc.append(mpc.view()["acceleration_B"][0])
        pitch.append(mpc.view()["tilt"][1])
    assert acc[0] > 0.0 and max(pitch) > 0.0
    rate = math.radians(P.tilt.rate_limit_deg_s)
    tr = np.abs(mpc.view()["tilt_rate"]).max()
    assert tr <= rate * (1 + 1e-6)


def test_same_input_same_output() -> None:
    n = 600
    rng = np.random.default_rng(7)
    f = LEVEL + rng.normal(0.0, 1.5, (n, 3))
    w = rng.normal(0.0, 0.2, (n, 3))
    a = run_mpc(P, GEOM, DT, f, w)
    b = run_mpc(P, GEOM, DT, f, w)
    assert np.array_equal(a.command, b.command) and np.array_equal(a.length, b.length)


hostile = st.one_of(
    st.floats(-30.0, 30.0),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 10 * G, -10 * G]),
)


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.tuples(st.tuples(*(hostile,) * 6), st.integers(1, 40)), min_size=1, max_size=6))
def test_hostile_input_never_raises_and_holds_the_legs(mpc, segments) -> None:
    mpc.reset(LEVEL, ZERO)
    legs = mpc.qp.legs
    for values, n in segments:
        f, w = np.array(values[:3]), np.array(values[3:])
        bad = not (np.isfinite(f).all() and np.isfinite(w).all())
        bad = bad or np.abs(w).max() > 100.0 or np.abs(f).max() > 1000.0
        for _ in range(n):
            assert mpc.step(f, w) is bool(bad)
            assert np.isfinite(mpc.out).all()
            v = mpc.view()
            q = GEOM.neutral_pose + np.concatenate([v["position_B"], v["attitude"]])
            L = ik(GEOM, q[:3], q[3:])
            tol = 0.02 * (legs.hi - legs.lo)  # motion between the checkpoints
            assert (L >= legs.lo - tol).all() and (L <= legs.hi + tol).all()


def test_the_platform_limits_hold_for_hostile_streams() -> None:
    """10 g steps, alternating extremes and NaN bursts through the real platform stage."""
    n = 5 * 120
    k = np.arange(n)
    f = np.tile(LEVEL, (n, 1))
    w = np.zeros((n, 3))
    f[(k // 60) % 2 == 1, 0] = 10 * G
    f[:, 1] = np.where((k // 7) % 2 == 0, 5 * G, -5 * G)
    w[:, 2] = np.where((k // 13) % 2 == 0, 3.0, -3.0)
    g = GEOM
    for burst in (False, True):
        if burst:
            f[300:320] = math.nan
        run = run_mpc(P, GEOM, DT, f, w)
        assert run.input_fault[300:320].all() == burst
        assert run.length.min() >= g.min_length_m and run.length.max() <= g.max_length_m
        assert np.abs(run.velocity).max() <= g.max_velocity_mps * (1 + 1e-9)
        assert np.abs(run.acceleration).max() <= g.max_acceleration_mps2 * (1 + 1e-9)


def test_parameters_read_validate_and_name_the_key(tmp_path) -> None:
    p = mpc6_from_dict({"algorithm": "mpc6", "trust_m": 0.01, "surge": {"share": 0.9}})
    assert p.trust_m == 0.01 and p.surge.share == 0.9 and p.core.algorithm == "mpc"
    for bad, key in (({"trust_m": 0.0}, "trust_m"), ({"horizon_s": 20.0}, "horizon_s")):
        with pytest.raises(ConfigError) as e:
            mpc6_from_dict({"algorithm": "mpc6", **bad})
        assert key in str(e.value)
    assert load_cueing("mpc6") == P


def test_fly_and_replay_with_mpc6_through_the_cli(tmp_path) -> None:
    """``fly --washout mpc6``: selectable, its fields recorded, the limits held, the same
    flight the same recording message for message, its replay the same motion; with
    ``--preview`` another plan, as deterministic, within the same limits."""
    a, b, r = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "replay.mcap"
    for out in (a, b):
        res = run_cli("fly", "pull-up", "--washout", "mpc6", "-o", str(out), "--rerun", "off",
                      "-q")  # fmt: skip
        assert res.returncode == 0, res.stderr
    res = run_cli("replay", str(a), "--washout", "mpc6", "-o", str(r), "--rerun", "off", "-q")
    assert res.returncode == 0, res.stderr
    rec = read_recording(a)
    cmd = rec.signals["/washout/command"]
    assert (cmd["solver_failed"] == 0.0).all() and cmd["solver_iterations"].max() > 0
    assert rec.metadata["run"]["washout.algorithm"] == '"mpc6"'
    assert rec.metadata["run"]["washout_label"] == '"mpc6"'
    _assert_within_limits(rec, GEOM)
    fa, fb, rr = _messages(a), _messages(b), _messages(r)
    assert fa == fb  # deterministic: the same flight, the same recording
    for topic in MOTION_TOPICS:
        assert rr[topic] == fa[topic], topic
    p1, p2 = tmp_path / "p1.mcap", tmp_path / "p2.mcap"
    for out in (p1, p2):
        res = run_cli("replay", str(a), "--washout", "mpc6", "--preview", "-o", str(out),
                      "--rerun", "off", "-q")  # fmt: skip
        assert res.returncode == 0, res.stderr
    _assert_within_limits(read_recording(p1), GEOM)
    m1, m2 = _messages(p1), _messages(p2)
    assert m1 == m2 and m1["/washout/command"] != fa["/washout/command"]
    res = run_cli("metrics", str(a), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["algorithm"] == "mpc6" and doc["washout"] == "mpc6"


def test_a_known_future_moves_the_platform_before_the_step() -> None:
    """With the cues known ahead (replay --preview) the plan anticipates a surge step: the
    platform moves before it arrives; without, it holds still until then."""
    n = 240
    f = np.tile(LEVEL, (n, 1))
    f[120:, 0] = 2.0
    w = np.zeros((n, 3))
    before = {}
    for preview in (False, True):
        m = Mpc6Cueing(P, DT, GEOM)
        m.reset(f[0], w[0])
        if preview:
            m.set_preview(f, w)
        moved = 0.0
        for k in range(120):
            m.step(f[k], w[k])
            moved = max(moved, float(np.abs(m.view()["position_B"]).max()))
        before[preview] = moved
    assert before[False] == 0.0 and before[True] > 1e-3
