"""The MPC with a known future (``set_preview``, ``replay --preview``).

The preview QP is checked against an optimum built here without its condensed matrices:
the channel's model stepped explicitly (the references overwritten at each prediction
step), the cost of each basis plan summed, the equality-constrained least squares solved
with numpy. A constant future must give the held reference's plan; a known step must be
anticipated; faulty rows are level flight; the platform limits hold.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from washout_sim.cueing.mpc.algorithm import MPC_LAYOUT, MpcCueing
from washout_sim.cueing.mpc.model import CHANNELS, build_channels
from washout_sim.cueing.mpc.params import MPC_PRESETS
from washout_sim.cueing.mpc.qp import CondensedQP, block_starts, zoh
from washout_sim.maths.frames import G
from washout_sim.metrics.cue import rms_error
from washout_sim.perception import perceive
from washout_sim.platform import load_platform
from washout_sim.tune.mpc_library import run_mpc

DT = 1.0 / 120.0
GEOM = load_platform("default")
P = MPC_PRESETS["mpc"]
# the held reference of the comparison: no decay (the preview never decays a reference)
_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
P_HELD = replace(P, **{d: replace(getattr(P, d), reference_tau_s=0.0) for d in _DOFS})
N_SUB = round(P.step_s / DT)
T = N_SUB * DT
N = round(P.horizon_s / T)
LEVEL = np.array([0.0, 0.0, -G])


@pytest.fixture(scope="module")
def channels():
    models = build_channels(P, GEOM, DT)  # decaying references: the preview must ignore it
    return {m.name: (m, CondensedQP(m, T, N, P.blocks, P.max_iterations)) for m in models}


def _explicit_plan(model, x0: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """The unconstrained optimum (terminal rest kept) by explicit simulation, scaled inputs."""
    nx, nu = model.B.shape
    A0 = model.A.copy()
    ref = list(model.ref)
    A0[ref, ref] = 0.0
    Ad, Bd = zoh(A0, model.B, T)
    starts = block_starts(N, P.blocks)
    nb = starts.size - 1
    blk = np.repeat(np.arange(nb), np.diff(starts))
    nv = nb * nu

    def outputs(v: np.ndarray, x_start: np.ndarray, r: np.ndarray):
        """Weighted cost residuals and the terminal velocities of plan ``v``."""
        x = x_start.copy()
        res = []
        for k in range(N):
            x[ref] = r[k]  # the known reference over step k
            u = v[blk[k] * nu : (blk[k] + 1) * nu] * model.input_scale
            x = Ad @ x + Bd @ u
            y = model.cost_C @ x + model.cost_D @ u
            res.append(np.sqrt(2.0 * T * model.cost_w) * y)
            res.append(np.sqrt(2.0 * T * model.input_w) * v[blk[k] * nu : (blk[k] + 1) * nu])
        return np.concatenate(res), x[list(model.terminal)]

    r0, t0 = outputs(np.zeros(nv), x0, refs)
    cols = [outputs(e, np.zeros(nx), np.zeros_like(refs)) for e in np.eye(nv)]
    Ares = np.column_stack([c[0] for c in cols])
    Ate = np.column_stack([c[1] for c in cols])
    # min |Ares v + r0|^2 / 2 subject to Ate v + t0 = 0
    H = Ares.T @ Ares
    K = np.block([[H, Ate.T], [Ate, np.zeros((Ate.shape[0], Ate.shape[0]))]])
    sol = np.linalg.solve(K, -np.concatenate([Ares.T @ r0, t0]))
    return sol[:nv].reshape(nb, nu)


def _small_future(model) -> np.ndarray:
    """A small reference that changes over the horizon: a ramp and a sign change."""
    s = np.linspace(0.0, 1.0, N)
    cols = []
    for i in model.ref:
        scale = 0.05 if model.states[i] == "r_f" else 0.005
        cols.append(scale * (0.3 + np.sin(3.0 * s) - 0.8 * s))
    return np.column_stack(cols)


@pytest.mark.parametrize("name", CHANNELS)
def test_the_preview_plan_equals_the_explicit_optimum(channels, name: str) -> None:
    model, qp = channels[name]
    x0 = np.zeros(len(model.states))
    x0[model.index("pos")] = 1e-3
    refs = _small_future(model)
    res = qp.solve_preview(x0, refs)
    assert res.ok
    plan = res.inputs / model.input_scale
    assert np.abs(plan).max() < 0.5  # the premise: no bound is active
    ref = _explicit_plan(model, x0, refs)
    np.testing.assert_allclose(plan, ref, rtol=0.0, atol=1e-6)
    assert np.abs(ref).max() > 1e-3
    # the future matters: holding its first value gives another plan (by far more than the
    # tolerance of the comparison above)
    held = qp.solve_preview(x0, np.repeat(refs[:1], N, axis=0))
    assert np.abs(held.inputs / model.input_scale - ref).max() > 1e-4


@pytest.mark.parametrize("name", CHANNELS)
def test_a_constant_future_is_the_held_reference(name: str) -> None:
    model = next(m for m in build_channels(P_HELD, GEOM, DT) if m.name == name)
    a = CondensedQP(model, T, N, P.blocks, P.max_iterations)
    b = CondensedQP(model, T, N, P.blocks, P.max_iterations)
    rng = np.random.default_rng(7)
    x0 = 0.01 * rng.standard_normal(len(model.states))
    held = a.solve(x0)
    known = b.solve_preview(x0, np.tile(x0[list(model.ref)], (N, 1)))
    assert held.ok and known.ok
    np.testing.assert_allclose(known.inputs, held.inputs, rtol=0.0, atol=1e-9)


def _step_stream(n: int, k_step: int, f_x: float) -> tuple[np.ndarray, np.ndarray]:
    f = np.tile(LEVEL, (n, 1))
    f[k_step:, 0] = f_x
    f[k_step + 240 :, 0] = 0.0  # a 2 s pulse
    return f, np.zeros((n, 3))


def test_a_known_step_is_anticipated_and_followed_better() -> None:
    n, k_step = 6 * 120, 2 * 120
    f, w = _step_stream(n, k_step, 1.5)
    held = run_mpc(P, GEOM, DT, f, w)
    known = run_mpc(P, GEOM, DT, f, w, preview=True)
    x = [MPC_LAYOUT.rows(r.command)["position_B"][:, 0] for r in (held, known)]
    assert np.abs(x[0][:k_step]).max() == 0.0  # without the future nothing moves before it
    assert np.abs(x[1][k_step - 60 : k_step]).max() > 1e-4  # with it the cab moves ahead
    t = np.arange(n) * DT
    pa = perceive(t, f, w, DT)[0][:, 0]
    err = [rms_error(pa, perceive(t, r.f_cab, r.w_cab, DT)[0][:, 0]) for r in (held, known)]
    assert err[1] < 0.9 * err[0]


def test_faulty_future_rows_are_level_flight() -> None:
    n = 4 * 120
    f, w = _step_stream(n, 120, 1.0)
    clean = MpcCueing(P, DT, GEOM)
    dirty = MpcCueing(P, DT, GEOM)
    fd, wd = f.copy(), w.copy()
    fd[200:230] = math.nan  # NaN burst, absurd values: replaced by level flight
    wd[300:310, 1] = 1e6
    fc, wc = f.copy(), w.copy()
    fc[200:230] = LEVEL
    fc[300:310] = LEVEL
    wc[300:310] = 0.0
    clean.set_preview(fc, wc)
    dirty.set_preview(fd, wd)
    clean.reset(f[0], w[0])
    dirty.reset(f[0], w[0])
    for k in range(n):
        clean.step(fc[k], wc[k])
        dirty.step(fd[k], wd[k])
        np.testing.assert_array_equal(dirty.out, clean.out)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        clean.set_preview(f[:, :2], w)
    clean.set_preview(None)  # forgotten: the held reference again, as a fresh MPC's
    fresh = MpcCueing(P, DT, GEOM)
    for m in (clean, fresh):
        m.reset(f[0], w[0])
    for k in range(200):
        clean.step(f[k], w[k])
        fresh.step(f[k], w[k])
        np.testing.assert_array_equal(clean.out, fresh.out)


def test_the_platform_limits_hold_with_a_hostile_future() -> None:
    n = 6 * 120
    k = np.arange(n)
    f = np.tile(LEVEL, (n, 1))
    w = np.zeros((n, 3))
    f[(k // 60) % 2 == 1, 0] = 10 * G
    f[:, 1] = np.where((k // 7) % 2 == 0, 5 * G, -5 * G)
    w[:, 2] = np.where((k // 13) % 2 == 0, 3.0, -3.0)
    f[300:320] = math.nan
    run = run_mpc(P, GEOM, DT, f, w, preview=True)
    g = GEOM
    assert run.input_fault[300:320].all()
    assert run.length.min() >= g.min_length_m and run.length.max() <= g.max_length_m
    assert np.abs(run.velocity).max() <= g.max_velocity_mps * (1 + 1e-9)
    assert np.abs(run.acceleration).max() <= g.max_acceleration_mps2 * (1 + 1e-9)
