"""A lower bound on the fidelity score of any drive: the ideal drive of the platform's envelope.

Why: the issue's 25 % target is a statement about the scenario library, and the score has
floors no algorithm can pass (a sustained 4 g is beyond any platform). This module computes,
per scenario and axis, the smallest perceived RMS error that *any* drive could reach under a
relaxed model, knowing the whole future, and from it a lower bound on the score
(:func:`scenario_bound`) and on the library score (:func:`library_bound`).

Relaxations (each enlarges the set of allowed drives, so each keeps the bound a bound):

* Envelope. For a peak stroke use ``u``, every pose with use ``<= u`` has each coordinate
  within that coordinate's extremes over the *whole* workspace at use ``<= u`` (found by
  SLSQP over all six DOF, :func:`workspace_ranges`; these exceed the single-DOF boxes the
  MPC plans in: pitch up 23.9 deg against 18.8 deg at ``u = 1``). No velocity or
  acceleration limit, no tilt-rate limit, no false-cue term.
* Axes apart. Each axis is bounded alone (the drive may differ per axis), the perceived
  error of the score's own vestibular models (:func:`~washout_sim.perception.perceive`,
  linear, so the perceived error is the filtered raw error):

  - ``f_x``: ``f = y'' + s`` with the gravity term ``s = G theta`` (``>= G sin theta``:
    the linear term over-states the tilt's cue) in ``G [theta_lo, theta_hi]`` and the
    head's fore-aft excursion ``y = x - h theta`` in ``[x_lo - h theta_hi, x_hi - h
    theta_lo]``; ``f_y`` likewise with roll (``f = y'' - G phi``, ``y = x + h phi``);
  - ``f_z``: ``f + G = y'' + d``, the tilt's share ``d = G (1 - cos phi cos theta)`` in
    ``[0, G (1 - cos phi_max cos theta_max)]``, the head's vertical excursion ``y`` within
    the heave range widened by the pitch's head drop and by ``sin(tilt_max)`` times the
    head's fore-aft range (first order: the horizontal acceleration seen on a tilted z axis);
  - rates: ``w = angle'`` with the angle in its range (Euler-rate coupling neglected).

* Time. The drive's accelerations are held over ``knot_s`` (0.1 s) on the force axes, its
  angular accelerations over ``rate_knot_s`` (0.025 s) on the rate axes (so the rate is
  continuous: a rate held per interval steps at every knot, and the canals' lead turns each
  step into a felt spike no smooth drive gives, which kept turbulence-cruise's bound at
  0.391 where it is 0.359); the error is measured at the loop's rate, as the metrics do.
  This grid *restricts* the drive a little (the one approximation not on the safe side):
  on pull-up and yaw-ramp, halving the force grid to 0.05 s moves the force bounds by less
  than 0.02 %; on yaw-ramp the rate bounds move 0.1-6 % from 0.1 to 0.025 s, on
  touchdown's impact is not harmless: w_pitch's bound falls from 0.0021 to 0.0010 rad/s
  from 0.025 to 1/60 s (2 % of a threshold, 8 % of touchdown's bound, which is that much
  too high).

:mod:`.joint_bound` solves ``f_x`` with ``w_pitch`` and ``f_y`` with ``w_roll`` together in
each pair's joint workspace (the tighter bound ``--bound`` reports); ``f_z`` and ``w_yaw``
stay as here.

Solution: with the knot positions (angles) as the variables every limit is a simple bound,
so each axis is a box-constrained least-squares problem, solved by DAQP (simple bounds
only) and *certified*: for the convex objective ``f``, ``f* >= f(z) + min over the box of
grad f(z)' (y - z)``, and that value, not ``f(z)``, is returned (every variable is bounded,
so the certificate is finite; at DAQP's optimum it equals ``f(z)`` to rounding).

The score's other terms (false and missing cues, :mod:`washout_sim.metrics.score`) are
bounded below by 0, so the error bound over the whole workspace bounds the score
(:func:`scenario_bound`), under either threshold set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import daqp
import numpy as np
from scipy.optimize import minimize

from washout_sim.maths.frames import G
from washout_sim.perception import AXES, PerceptionThresholds, perceive, scoring_thresholds
from washout_sim.platform.geometry import PlatformGeometry
from washout_sim.platform.kinematics import ik

__all__ = [
    "AxisRange",
    "axis_bound",
    "axis_bounds",
    "library_bound",
    "run_inputs",
    "scenario_bound",
    "workspace_ranges",
]

_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class AxisRange:
    """Extremes of one pose coordinate over the workspace (m or rad), ``lo <= 0 <= hi``."""

    lo: float
    hi: float


def workspace_ranges(geom: PlatformGeometry, use: float) -> dict[str, AxisRange]:
    """Each DOF's extremes over every pose whose stroke use is at most ``use``.

    Parameters
    ----------
    geom : PlatformGeometry
    use : float
        Largest stroke use of any leg, ``(0, 1]`` (the smooth limiter's definition).

    Returns
    -------
    dict
        DOF name (surge, sway, heave, roll, pitch, yaw) -> :class:`AxisRange`.
    """
    lo, hi = geom.usable_stroke_m
    L0 = geom.neutral_lengths_m
    q0 = np.asarray(geom.neutral_pose, dtype=float)

    def slack(q: np.ndarray) -> np.ndarray:
        d = ik(geom, q[None, :3], q[None, 3:])[0] - L0
        return use - np.concatenate([d / (hi - L0), -d / (L0 - lo)])

    out = {}
    for i, name in enumerate(_DOFS):
        ends = []
        for sign in (-1.0, 1.0):
            res = minimize(
                lambda q, i=i, sign=sign: -sign * (q[i] - q0[i]),
                q0.copy(),
                constraints=[{"type": "ineq", "fun": slack}],
                method="SLSQP",
                options={"maxiter": 500, "ftol": 1e-12},
            )
            # the optimiser's point is inside (up to its tolerance); pad the bound outwards
            ends.append(float(res.x[i] - q0[i]) + sign * 1e-4)
        out[name] = AxisRange(min(0.0, ends[0]), max(0.0, ends[1]))
    return out


def _step_response(dt: float, n: int, axis: int) -> np.ndarray:
    """The perceived-cue filter's response to a unit step of one axis, shape ``(n + 1,)``
    (``[0]`` = 0: before the step)."""
    step = np.zeros((n + 1, 3))
    step[1:, axis % 3] = 1.0
    t = np.arange(n + 1) * dt
    zero = np.zeros_like(step)
    f_p, w_p = perceive(t, step, zero, dt) if axis < 3 else perceive(t, zero, step, dt)
    return (f_p if axis < 3 else w_p)[:, axis % 3]


def _knot_map(K: int, T: float) -> np.ndarray:
    """Position at the end of interval ``j`` from unit accelerations held over intervals
    ``k <= j`` (from rest): ``(j - k + 1/2) T^2``."""
    j = np.arange(K)
    return np.where(j[None, :] <= j[:, None], (j[:, None] - j[None, :] + 0.5) * T * T, 0.0)


def _perceived(x: np.ndarray, S: np.ndarray) -> np.ndarray:
    """The perceived response (zero initial state) to the signal ``x``, from the filter's
    step response ``S`` (``S[0] = 0``)."""
    n = x.shape[0]
    return np.convolve(np.diff(x, prepend=0.0), S[1:])[:n]


def _shifted(p0: np.ndarray, m: int, K: int) -> np.ndarray:
    """``(n, K)``: column ``k`` is ``p0`` delayed by ``k m`` samples (an LTI response to
    interval ``k``'s input, interval 0's being ``p0``)."""
    n = p0.shape[0]
    idx = np.arange(n)[:, None] - np.arange(K)[None, :] * m
    return np.where(idx >= 0, p0[np.clip(idx, 0, n - 1)], 0.0)


def _held(S: np.ndarray, n: int, m: int) -> np.ndarray:
    """Perceived response to a unit held over each interval of ``m`` samples, ``(n, K)``
    (the last interval runs to the end), from the step response ``S``."""
    K = -(-n // m)
    idx = np.arange(n)[:, None] - np.arange(K)[None, :] * m
    PH = S[np.clip(idx + 1, 0, n)] - S[np.clip(idx + 1 - m, 0, n)]
    PH[:, -1] = S[np.clip(idx[:, -1] + 1, 0, n)]
    return PH


def _bounded_least_squares(
    AtA: np.ndarray, Atb: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """``argmin |A z - b|^2`` with ``lo <= z <= hi`` from ``A'A`` and ``A'b``: DAQP with simple
    bounds only (a ridge of 1e-12, larger if DAQP finds ``A'A`` singular, then one step of
    iterative refinement: the gradient the certificate uses is only as good as the solver's
    factorisation of a badly conditioned ``A'A``), L-BFGS-B if it fails (the caller
    certifies what either reached)."""
    n = Atb.size
    sense = np.zeros(n, np.int32)
    none = np.zeros((0, n))
    for ridge in (1e-12, 1e-10, 1e-8):
        H = AtA + ridge * np.eye(n)
        z, _, flag, _ = daqp.solve(H, -Atb, none, hi, lo, sense)
        if flag >= 1:
            z = np.asarray(z)
            dz, _, flag2, _ = daqp.solve(H, AtA @ z - Atb, none, hi - z, lo - z, sense)
            return np.clip(z + np.asarray(dz), lo, hi) if flag2 >= 1 else z

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        g = AtA @ z - Atb
        return 0.5 * float(z @ (g - Atb)), g

    res = minimize(
        fun, np.clip(np.zeros(n), lo, hi), jac=True, method="L-BFGS-B",
        bounds=list(zip(lo, hi, strict=True)),
        options={"maxiter": 3000, "maxfun": 6000, "ftol": 1e-15, "gtol": 1e-12},
    )  # fmt: skip
    return res.x


def axis_bounds(
    ref: np.ndarray,
    dt: float,
    axis: str,
    ranges: list[dict[str, AxisRange]],
    head_m: float,
    *,
    knot_s: float = 0.1,
    rate_knot_s: float = 0.025,
) -> list[float]:
    """Smallest perceived RMS error of one axis over a run (module docstring), SI, for each
    of several envelopes.

    Parameters
    ----------
    ref : numpy.ndarray, shape ``(n,)``
        The aircraft's raw cue of the axis (specific force m/s^2 or rate rad/s).
    dt : float
        Sample time, s.
    axis : str
        One of :data:`~washout_sim.perception.AXES`.
    ranges : list of dict
        Envelopes, each as :func:`workspace_ranges` gives it.
    head_m : float
        Height of the pilot's head above the platform origin, m.
    knot_s, rate_knot_s : float
        Hold time of the drive's accelerations (force axes) and of its rates (rate axes), s.

    Returns
    -------
    list of float
        One bound per envelope.
    """
    n = ref.shape[0]
    r = np.asarray(ref, dtype=float) - float(ref[0])  # the cab starts on the first sample's cue
    m = max(1, round((knot_s if axis.startswith("f_") else rate_knot_s) / dt))
    K = -(-n // m)
    T = m * dt
    S = _step_response(dt, n, AXES.index(axis))
    b = _perceived(r, S)  # the perceived reference
    if axis.startswith("f_"):
        # the perceived response to an acceleration held over interval k (a difference of
        # step responses), the position at the end of interval k from held accelerations
        PH = _held(S, n, m)
    else:
        # the angular acceleration is held (a held *rate* would step at every knot, and the
        # canals' lead makes each step a felt spike no smooth drive gives): the response to
        # the rate of a unit held over interval 0, shifted for interval k
        ti = (np.arange(n) + 1) * dt
        PH = _shifted(_perceived(np.clip(ti, 0.0, T), S), m, K)
    # change of variables: the constrained positions (angles) at the knots instead of the
    # held accelerations; the map is lower triangular and invertible, so every bound becomes
    # a simple bound and the problem a bounded least-squares one
    A = PH @ np.linalg.inv(_knot_map(K, T))
    if axis.startswith("f_"):
        A = np.hstack([A, _held(S, n, m)])  # and the held gravity term
    c = np.maximum(np.linalg.norm(A, axis=0), 1e-12)  # column scaling: units differ
    As = A / c
    AtA, Atb = As.T @ As, As.T @ b
    out = []
    for rg in ranges:
        lo, hi = _variable_bounds(axis, rg, head_m, K)
        lo_s, hi_s = lo * c, hi * c
        z = _bounded_least_squares(AtA, Atb, lo_s, hi_s)
        # certificate: a convex f has f* >= f(z) + min over the box of grad' (y - z), so
        # the bound holds however far the optimiser got (every variable is bounded)
        grad = AtA @ z - Atb
        gap = float(np.minimum(grad * (lo_s - z), grad * (hi_s - z)).sum())
        f = 0.5 * float(np.sum((b - As @ z) ** 2))
        out.append(math.sqrt(2.0 * max(0.0, f + gap) / n))
    return out


def _variable_bounds(axis: str, ranges: dict[str, AxisRange], head_m: float, K: int):
    """Bounds of the knot positions (angles) and, for a force, of the held gravity term."""
    tilt_p, tilt_r = ranges["pitch"], ranges["roll"]
    if axis in ("f_x", "f_y"):
        ang, tr = (tilt_p, ranges["surge"]) if axis == "f_x" else (tilt_r, ranges["sway"])
        sg = 1.0 if axis == "f_x" else -1.0
        s_lo, s_hi = sorted((sg * G * ang.lo, sg * G * ang.hi))
        reach = head_m * max(abs(ang.lo), abs(ang.hi))
        y_lo, y_hi = tr.lo - reach, tr.hi + reach
    elif axis == "f_z":
        p_max = max(abs(tilt_p.lo), abs(tilt_p.hi))
        r_max = max(abs(tilt_r.lo), abs(tilt_r.hi))
        tmax = max(p_max, r_max)
        s_lo, s_hi = 0.0, G * (1.0 - math.cos(r_max) * math.cos(p_max))
        side = math.sin(tmax) * (max(abs(ranges["surge"].lo), ranges["surge"].hi) + head_m * tmax)
        y_lo = ranges["heave"].lo - side
        y_hi = ranges["heave"].hi + head_m * (1.0 - math.cos(tmax)) + side
    else:
        rg = ranges[{"w_roll": "roll", "w_pitch": "pitch", "w_yaw": "yaw"}[axis]]
        return np.full(K, rg.lo), np.full(K, rg.hi)
    lo = np.concatenate([np.full(K, y_lo), np.full(K, s_lo)])
    hi = np.concatenate([np.full(K, y_hi), np.full(K, s_hi)])
    return lo, hi


def axis_bound(
    ref: np.ndarray,
    dt: float,
    axis: str,
    ranges: dict[str, AxisRange],
    head_m: float,
    **kw,
) -> float:
    """:func:`axis_bounds` for one envelope."""
    return axis_bounds(ref, dt, axis, [ranges], head_m, **kw)[0]


def run_inputs(sc, geom: PlatformGeometry) -> tuple[dict, float, float, np.ndarray]:
    """What a bound of one flown scenario starts from: the score's two threshold sets
    (``design``, ``measured``: axis -> threshold), the head's height above the platform
    origin (m), the loop step (s) and the aircraft's cues as ``(n, 6)`` in :data:`AXES`
    order."""
    thr = {
        "design": dict(zip(AXES, scoring_thresholds().as_tuple(), strict=True)),
        "measured": dict(zip(AXES, PerceptionThresholds().as_tuple(), strict=True)),
    }
    return thr, -float(geom.pilot_head_m[2]), 1.0 / sc.rate_hz, np.hstack([sc.f_A, sc.w_A])


def scenario_bound(
    sc, geom: PlatformGeometry, moving: list[str], **kw
) -> tuple[dict[str, float], dict[str, float]]:
    """Lower bound on one scenario's score under both threshold sets, and the per-axis
    error bounds.

    The score is ``E + F + M`` (:mod:`washout_sim.metrics.score`) with ``F, M >= 0``, so the
    bound on ``E`` at the whole workspace (use 1: the error bound cannot grow with the use)
    bounds the score.

    Parameters
    ----------
    sc : FlownScenario
        A kept flight (``f_A``, ``w_A``, ``rate_hz``).
    geom : PlatformGeometry
    moving : list of str
        The axes the score averages (those the aircraft moves in).
    **kw
        Passed to :func:`axis_bound`.

    Returns
    -------
    bounds : dict
        Threshold set (``design``, ``measured``) -> bound on the score under it.
    errors : dict
        Axis -> perceived RMS error bound, SI.
    """
    thr, head, dt, sig = run_inputs(sc, geom)
    rg = workspace_ranges(geom, 1.0)
    errors = {a: axis_bound(sig[:, AXES.index(a)], dt, a, rg, head, **kw) for a in moving}
    bounds = {k: float(np.mean([errors[a] / t[a] for a in moving])) for k, t in thr.items()}
    return bounds, errors


def library_bound(scenarios, geom: PlatformGeometry, moving: dict[str, list[str]], **kw):
    """Per scenario, :func:`scenario_bound`'s bounds (name -> threshold set -> bound)."""
    return {sc.name: scenario_bound(sc, geom, moving[sc.name], **kw)[0] for sc in scenarios}
