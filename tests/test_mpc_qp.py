"""The MPC's channel models and condensed QPs: against an independent KKT solve, and hard.

The KKT reference is built here from the channel's continuous model alone (discretised by
scipy.signal, not by the module's ``expm``), in the sparse form -- every predicted state a
variable, the dynamics and the terminal rest as equality constraints -- and solved with
numpy. With the inequality constraints inactive, the QP solver's plan must equal it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import cont2discrete

from washout_sim.cueing.mpc.model import (
    CHANNELS,
    build_channels,
    dof_limits,
    state_space,
    trim_state,
)
from washout_sim.cueing.mpc.params import MPC_PRESETS
from washout_sim.cueing.mpc.qp import CondensedQP, block_starts
from washout_sim.maths.frames import G
from washout_sim.perception.canals import CanalParams
from washout_sim.perception.otolith import OtolithParams
from washout_sim.platform import load_platform

DT = 1.0 / 120.0
P = MPC_PRESETS["mpc"]
GEOM = load_platform("default")
N_SUB = round(P.step_s / DT)
T = N_SUB * DT
N = round(P.horizon_s / T)


@pytest.fixture(scope="module")
def channels():
    models = build_channels(P, GEOM, DT)
    return {m.name: (m, CondensedQP(m, T, N, P.blocks, P.max_iterations)) for m in models}


def kkt_plan(model, x0: np.ndarray, N: int = N, T: float = T, blocks: int = P.blocks) -> np.ndarray:
    """The equality-constrained optimum in the sparse form, scaled inputs per block: ``N``
    prediction steps of ``T`` s in ``blocks`` move blocks (the coupled MPC's test uses it
    too, with its QP's)."""
    nx, nu = model.B.shape
    Ad, Bd, *_ = cont2discrete(
        (model.A, model.B, np.zeros((1, nx)), np.zeros((1, nu))), T, method="zoh"
    )
    starts = block_starts(N, blocks)
    nb = starts.size - 1
    nv = nb * nu
    blk = np.repeat(np.arange(nb), np.diff(starts))
    Bs = Bd * model.input_scale
    nz = nv + N * nx
    Pm = np.zeros((nz, nz))
    for k in range(N):  # y_(k+1) = C x_(k+1) + D u_k, u_k = scale * v_b(k)
        j = blk[k]
        Pm[j * nu : (j + 1) * nu, j * nu : (j + 1) * nu] += np.diag(2.0 * T * model.input_w)
        Lk = np.zeros((model.cost_C.shape[0], nz))
        Lk[:, nv + k * nx : nv + (k + 1) * nx] = model.cost_C
        Lk[:, j * nu : (j + 1) * nu] = model.cost_D * model.input_scale
        Pm += 2.0 * T * Lk.T @ np.diag(model.cost_w) @ Lk
    n_term = len(model.terminal)
    Aeq = np.zeros((N * nx + n_term, nz))
    beq = np.zeros(N * nx + n_term)
    for k in range(N):  # x_{k+1} - Ad x_k - Bs v_b(k) = 0
        r = k * nx
        s = nv + k * nx
        Aeq[r : r + nx, s : s + nx] = np.eye(nx)
        j = blk[k]
        Aeq[r : r + nx, j * nu : (j + 1) * nu] = -Bs
        if k == 0:
            beq[r : r + nx] = Ad @ x0
        else:
            Aeq[r : r + nx, s - nx : s] = -Ad
    last = nv + (N - 1) * nx
    for i, state in enumerate(model.terminal):
        Aeq[N * nx + i, last + state] = 1.0
    K = np.block([[Pm, Aeq.T], [Aeq, np.zeros((Aeq.shape[0], Aeq.shape[0]))]])
    sol = np.linalg.solve(K, np.concatenate([np.zeros(nz), beq]))
    return sol[:nv].reshape(nb, nu)


def _small_start(model) -> np.ndarray:
    """A small reference step (and a little motion): far from every inequality bound."""
    x0 = np.zeros(len(model.states))
    for i in model.ref:
        x0[i] = 0.02 if model.states[i] == "r_f" else 0.005
    x0[model.index("pos")] = 1e-3
    return x0


@pytest.mark.parametrize("name", CHANNELS)
def test_unconstrained_step_equals_the_kkt_solution(channels, name: str) -> None:
    model, qp = channels[name]
    x0 = _small_start(model)
    res = qp.solve(x0)
    assert res.ok
    plan_scaled = res.inputs / model.input_scale
    # the premise: no inequality is active (inputs and states well inside their bounds)
    assert np.abs(plan_scaled).max() < 0.5
    xs = qp.predict(x0, res.inputs)
    c = xs[1:] @ model.con_C.T
    assert (c < 0.5 * model.con_hi).all() and (c > 0.5 * model.con_lo).all()
    ref = kkt_plan(model, x0)
    np.testing.assert_allclose(plan_scaled, ref, rtol=0.0, atol=1e-6)
    assert np.abs(ref).max() > 1e-3  # the step does something: the comparison means something


@pytest.mark.parametrize("name", CHANNELS)
@pytest.mark.parametrize("g_steps", [10.0, -10.0])
def test_hard_constraints_hold_on_the_plan_for_large_inputs(channels, name, g_steps) -> None:
    """A 10 g reference step (and 5 rad/s): every planned state within its box, the plan
    ending at rest (to the solver's tolerance, 1e-6 of a bound)."""
    model, qp = channels[name]
    x = np.zeros(len(model.states))
    for i in model.ref:
        x[i] = g_steps * G if model.states[i] == "r_f" else 0.5 * g_steps
    res = qp.solve(x)
    assert res.ok
    assert np.abs(res.inputs / model.input_scale).max() <= 1.0 + 1e-9
    xs = qp.predict(x, res.inputs)
    c = xs[1:] @ model.con_C.T
    span = model.con_hi - model.con_lo
    assert (c <= model.con_hi + 1e-6 * span).all() and (c >= model.con_lo - 1e-6 * span).all()
    assert np.abs(xs[-1, list(model.terminal)]).max() < 1e-6 * np.abs(model.con_hi).max()
    assert (
        np.isclose(c, model.con_hi, rtol=1e-3).any() or np.isclose(c, model.con_lo, rtol=1e-3).any()
    )  # the step is large enough to press on a bound


def test_block_starts_grow_and_cover_the_horizon() -> None:
    for n, nb in [(50, 10), (10, 10), (7, 1), (100, 13)]:
        s = block_starts(n, nb)
        assert s[0] == 0 and s[-1] == n and s.size == nb + 1
        d = np.diff(s)
        assert (d >= 1).all() and (d[0] == 1 or nb == 1)
        assert (np.diff(d[:-1]) >= 0).all()  # growing (but for the last, clipped)
    with pytest.raises(ValueError):
        block_starts(5, 6)


@pytest.mark.parametrize(
    "tf", [OtolithParams().transfer_function(), CanalParams().transfer_function()]
)
def test_state_space_realises_the_perception_models(tf) -> None:
    A, B, C, D = state_space(tf.num, tf.den)
    w = np.array([0.01, 0.1, 1.0, 10.0, 100.0])
    H = [C @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B) + D for x in w]
    np.testing.assert_allclose(H, tf.freqresp(w), rtol=1e-10)


def test_limits_lie_inside_the_single_dof_envelope() -> None:
    from washout_sim.platform.envelope import envelope

    env = envelope(GEOM)
    lim = dof_limits(GEOM, DT, 0.2)
    for dof, (lo, hi) in env.items():
        assert lo < lim[dof].lo < 0.0 < lim[dof].hi < hi
        assert lim[dof].rate > 0.0 and lim[dof].accel > 0.0
    wider = dof_limits(GEOM, DT, 0.0)
    assert wider["pitch"].hi > lim["pitch"].hi and wider["surge"].rate > lim["surge"].rate


def test_the_pair_models_have_the_documented_signs(channels) -> None:
    """Pitching nose up gives f_x = +G theta; rolling right f_y = -G phi (ARCHITECTURE
    sec. 2): the otolith error falls (the cab gives more of a positive reference)."""
    for name, sign in (("surge_pitch", 1.0), ("sway_roll", -1.0)):
        model, _ = channels[name]
        x = np.zeros(len(model.states))
        x[model.index("tilt")] = 0.1
        dz = model.A @ x  # the error filter's input is r - f_cab = -f_cab
        b = model.A[model.index("oto0")] @ np.eye(len(model.states))[model.index("r_f")]
        assert np.sign(dz[model.index("oto0")]) == -sign * np.sign(b)
        assert abs(dz[model.index("oto0")]) == pytest.approx(abs(b) * G * 0.1)


def test_trim_tilt_is_the_exact_sustained_angle(channels) -> None:
    sp, _ = channels["surge_pitch"]
    sr, _ = channels["sway_roll"]
    assert trim_state(sp, 0.1 * G)[sp.index("tilt")] == pytest.approx(math.asin(0.1))
    assert trim_state(sr, 0.1 * G)[sr.index("tilt")] == pytest.approx(-math.asin(0.1))
    big = trim_state(sp, 0.9 * G)[sp.index("tilt")]  # beyond the limits: at the limit
    lim = min(
        math.radians(P.tilt.max_deg), dof_limits(GEOM, DT, P.margin)["pitch"].hi * P.pitch.share
    )
    assert big == pytest.approx(lim)
    heave, _ = channels["heave"]
    assert not trim_state(heave, 3.0).any()


def test_a_decaying_reference_is_in_the_model_and_asks_for_less_tilt() -> None:
    """``reference_tau_s``: the reference state decays with it; a held reference (0) makes
    the plan tilt further for the same sustained cue than one expected to fade."""
    tilt_end = {}
    for tau in (0.0, 1.0):
        p = replace(P, surge=replace(P.surge, reference_tau_s=tau), pitch=P.pitch)
        model = build_channels(p, GEOM, DT)[0]
        i_r = model.index("r_f")
        assert model.A[i_r, i_r] == (-1.0 / tau if tau else 0.0)
        assert not np.delete(model.A[i_r], i_r).any()
        qp = CondensedQP(model, T, N, p.blocks, p.max_iterations)
        x0 = np.zeros(len(model.states))
        x0[i_r] = 1.0  # a 1 m/s^2 forward cue
        res = qp.solve(x0)
        assert res.ok
        tilt_end[tau] = qp.predict(x0, res.inputs)[-1, model.index("tilt")]
    assert tilt_end[0.0] > 0.0 and tilt_end[1.0] < 0.5 * tilt_end[0.0]
