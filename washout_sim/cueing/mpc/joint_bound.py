"""The joint ideal-drive bound: each specific force solved with the rotation that tilts it.

Why: :mod:`.bound` bounds each perceived axis alone, so ``f_x`` may use the pitch angle as
a free tilt while ``w_pitch`` uses pitch again, independently, and each pose coordinate
ranges over the whole workspace's extremes at once. A drive has one pitch trajectory: the
tilt that gives a sustained ``f_x`` is a pitch rate the pilot feels, and a platform pitched
up cannot also surge to its full stroke. This module couples the axes that share a degree
of freedom, as one convex problem per pair:

* ``f_x`` with ``w_pitch`` (surge ``x`` and pitch ``theta``): ``f_x = y'' + G theta``,
  ``w_pitch = theta'``, the head's fore-aft excursion ``y = x - h theta``;
* ``f_y`` with ``w_roll`` (sway and roll ``phi``): ``f_y = y'' - G phi``, ``w_roll = phi'``,
  ``y = x + h phi``;
* ``f_z`` and ``w_yaw`` stay as :mod:`.bound` bounds them (alone, the envelope relaxed to
  the coordinates' extremes).

What is minimised is the pair's share of the score, ``a_f e_f + a_w e_w`` (``e`` the
perceived RMS error of each axis through the score's own vestibular models, ``a`` one over
the axis's threshold, 0 for an axis the score does not average), under either threshold
set. The pairs are bounded apart (each may use other poses of the remaining DOF), so their
sum with the ``f_z`` and ``w_yaw`` bounds is a bound on ``E`` and so on the score.

Relaxations and approximations (as :mod:`.bound`'s, except where said):

* Workspace. The ``(translation, angle)`` pairs reachable at stroke use ``<= u`` (any
  value of the four other DOF) form a 2-D region; it is replaced by an outer polygon, the
  half-planes ``n_k . (t, a) <= h_k`` of its support function in ``directions`` (48)
  directions (:func:`pair_region`: SLSQP over all six DOF from the neutral pose, then from
  each neighbouring direction's optimum, sweeping both ways round until nothing improves;
  each support value pushed out by ``margin``, 0.2 % of its direction's scale). A half-plane
  is valid where SLSQP's maximum is the global one; the test samples boundary poses (leg at
  its stroke end) and finds them all inside. The search is confined to ``|angle| <= 45
  deg``, ``|translation| <= 0.5 m`` about neutral: with leg lengths the only limit,
  poses far outside exist (pitch -74 deg with the platform raised 0.33 m, found by SLSQP
  from a point near neutral), a region no universal joint reaches; the bound holds for
  every drive inside that box (the MPCs' tilt limit is at most 30 deg). The continuation
  finds more than :func:`~.bound.workspace_ranges`' single start: surge back to 0.307 m
  (0.261 there) and pitch down to the box's 45 deg (27.7 there). The polygon is applied at
  the force knots (every ``knot_s``), between them only the angle's range (fewer
  constraints: on the safe side); the head's excursion is bounded by the translation range
  widened by the head's reach, as in :mod:`.bound`.
* Small angles: ``G sin theta`` as ``G theta``, the head's excursion ``h sin theta`` as
  ``h theta``, ``cos theta`` on the translational acceleration and the Euler-rate coupling
  dropped (the linearisation :mod:`.bound` and the MPCs use). Not on the safe side; the
  part the gravity term plays is measured on the bound's own optimal drive
  (:attr:`PairBound.small_angle`: the most ``G (theta - sin theta)`` changes its sum): over
  the library at most 4.8 % of a pair's share under the design thresholds (level-to-climb,
  7.4 % under the measured ones), most under 1 %.
* Time. The head's and the angle's accelerations are held over ``knot_s`` and
  ``rate_knot_s`` (both 0.1 s), so the rate is continuous (piecewise linear) and the
  gravity term follows the (piecewise quadratic) angle exactly; the error is measured at
  the loop's rate. A rate held per interval instead (as :mod:`.bound`'s rate axes) steps at
  every knot, and the canals' lead (``tau_lead`` 0.06 s) turns each step into a felt spike
  no smooth drive gives: a smooth 8 deg pitch-up in 2 s, which the platform can copy, was
  bounded at 0.095 (thresholds) with the rate held over 0.05 s, 0 with this grid.
  A grid restricts the drive (not on the safe side): halving the angle's grid to 0.05 s
  moves the pitch pair's bound 0.4 % on takeoff, under 0.1 % on turbulence-cruise and 6 %
  on touchdown (its impact is fast: 1.7 % of its bound, and not converged there), the roll
  pair's 1-5 %, at four times the time (the other four scenarios not measured).

Solution: the knot positions and angles are the variables (so every variable is bounded),
the objective ``a_f |r_f| + a_w |r_w|`` (``r`` the sampled perceived errors) is a sum of
norms, and it is bounded from weighted least squares: for any weight ``w`` every drive has
``w |r_f|^2 + (1 - w) |r_w|^2 >= q(w)``, ``q(w)`` a *certified* lower bound of that convex
QP's optimum (DAQP with a ridge of 1e-12 of H's mean diagonal, one step of iterative
refinement, the polygon's rows added as cutting planes where the solution breaks them; for
the convex ``f``, ``f* >= f(z) + min over P of grad f(z)' (y - z)``, and that minimum over
the polyhedron ``P`` is bounded below through the solver's multipliers ``lam >= 0``:
``min over the box of (grad + C' lam)' y - lam' d``, valid for any ``lam``; with the rows
used, a relaxation of the polygon's problem). A golden section over the weight, then
reweighting, finds the best drive; the inequalities of every weight visited cut out a
convex region of the squared norms ``(s_f, s_w)``, the concave ``a_f sqrt(s_f) + a_w
sqrt(s_w)`` takes its minimum over that region at a vertex, and that minimum is the bound
(exact in the region, so the bound is as valid as each ``q``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import daqp
import numpy as np
from scipy.optimize import minimize

from washout_sim.cueing.mpc.bound import (
    _held,
    _knot_map,
    _perceived,
    _shifted,
    _step_response,
    axis_bound,
    run_inputs,
    workspace_ranges,
)
from washout_sim.maths.frames import G
from washout_sim.perception import AXES
from washout_sim.platform.geometry import PlatformGeometry
from washout_sim.platform.kinematics import ik

__all__ = [
    "PAIRS",
    "PairRegion",
    "PairBound",
    "pair_bound",
    "pair_region",
    "scenario_bound_joint",
    "library_bound_joint",
    "ALONE",
]

_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")

#: The coupled pairs: force axis, rate axis, translation DOF, angle DOF, and the signs
#: ``(sigma, kappa)`` of ``f = y'' + sigma G a`` and ``y = t + kappa h a`` (x fwd, y right,
#: z down; pitch up tilts +f_x, roll right tilts -f_y; the head above the origin moves
#: back when pitching up, right when rolling right).
PAIRS: dict[str, tuple[str, str, str, str, float, float]] = {
    "pitch": ("f_x", "w_pitch", "surge", "pitch", 1.0, -1.0),
    "roll": ("f_y", "w_roll", "sway", "roll", -1.0, 1.0),
}

#: The box about neutral the region is searched in (see the module docstring).
_BOX_ANGLE = math.radians(45.0)
_BOX_TRANS = 0.5


@dataclass(frozen=True, eq=False)
class PairRegion:
    """An outer polygon of the reachable ``(translation, angle)`` pairs of one DOF pair.

    Attributes
    ----------
    dofs : tuple of str
        Translation and angle DOF names.
    normals : numpy.ndarray, shape ``(K, 2)``
        Outward normals ``n_k`` in SI units (1/m, 1/rad).
    offsets : numpy.ndarray, shape ``(K,)``
        ``h_k``: every reachable ``(t, a)`` (about neutral) has ``n_k . (t, a) <= h_k``.
    """

    dofs: tuple[str, str]
    normals: np.ndarray
    offsets: np.ndarray

    def contains(self, t: np.ndarray, a: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Whether each ``(t, a)`` is inside every half-plane (within ``tol``)."""
        v = np.outer(np.asarray(t, float).ravel(), self.normals[:, 0])
        v += np.outer(np.asarray(a, float).ravel(), self.normals[:, 1])
        return np.all(v <= self.offsets + tol, axis=1)

    def angle_range(self) -> tuple[float, float]:
        """The polygon's extremes of the angle (its rows along ``-a`` and ``+a``)."""
        return _extent(self, 1)

    def translation_range(self) -> tuple[float, float]:
        """The polygon's extremes of the translation."""
        return _extent(self, 0)


def _extent(region: PairRegion, i: int) -> tuple[float, float]:
    from scipy.optimize import linprog

    out = []
    for s in (-1.0, 1.0):
        c = np.zeros(2)
        c[i] = -s
        res = linprog(c, A_ub=region.normals, b_ub=region.offsets, bounds=[(None, None)] * 2)
        out.append(float(res.x[i]))
    return out[0], out[1]


def pair_region(
    geom: PlatformGeometry,
    pair: str,
    use: float = 1.0,
    *,
    directions: int = 48,
    margin: float = 2e-3,
) -> PairRegion:
    """The support-function polygon of one pair's reachable ``(translation, angle)``.

    Parameters
    ----------
    geom : PlatformGeometry
    pair : str
        A key of :data:`PAIRS` (``pitch``: surge with pitch; ``roll``: sway with roll).
    use : float
        Largest stroke use of any leg, ``(0, 1]``.
    directions : int
        Number of half-planes, evenly spread in angle on the coordinates scaled by the
        single-coordinate extremes (:func:`~.bound.workspace_ranges`).
    margin : float
        Each support value is pushed outwards by this fraction of its direction's scale.

    Returns
    -------
    PairRegion
    """
    t_name, a_name = PAIRS[pair][2], PAIRS[pair][3]
    it, ia = _DOFS.index(t_name), _DOFS.index(a_name)
    rg = workspace_ranges(geom, use)
    st = max(-rg[t_name].lo, rg[t_name].hi)
    sa = max(-rg[a_name].lo, rg[a_name].hi)
    lo, hi = geom.usable_stroke_m
    L0 = geom.neutral_lengths_m
    q0 = np.asarray(geom.neutral_pose, dtype=float)
    box = [(q0[i] - _BOX_TRANS, q0[i] + _BOX_TRANS) for i in range(3)]
    box += [(q0[i] - _BOX_ANGLE, q0[i] + _BOX_ANGLE) for i in range(3, 6)]

    def slack(q: np.ndarray) -> np.ndarray:
        d = ik(geom, q[None, :3], q[None, 3:])[0] - L0
        return use - np.concatenate([d / (hi - L0), -d / (L0 - lo)])

    ang = np.arange(directions) * (2.0 * math.pi / directions)
    dirs = np.stack([np.cos(ang) / st, np.sin(ang) / sa], axis=1)  # SI normals

    def solve(d: np.ndarray, start: np.ndarray) -> tuple[float, np.ndarray]:
        res = minimize(
            lambda q: -(d[0] * (q[it] - q0[it]) + d[1] * (q[ia] - q0[ia])),
            start,
            jac=lambda q: -_unit(6, it, d[0]) - _unit(6, ia, d[1]),
            bounds=box,
            constraints=[{"type": "ineq", "fun": slack}],
            method="SLSQP",
            options={"maxiter": 500, "ftol": 1e-12},
        )
        ok = bool(np.all(slack(res.x) >= -1e-9))
        return (-float(res.fun) if ok else -math.inf), res.x

    best = np.full(directions, -math.inf)
    poses = [q0.copy() for _ in range(directions)]
    for k in range(directions):
        best[k], poses[k] = solve(dirs[k], q0.copy())
    # continuation: each direction from its neighbour's optimum, a sweep each way round,
    # until a round improves nothing
    for _ in range(3):
        improved = False
        for order, step in ((range(directions), -1), (range(directions - 1, -1, -1), 1)):
            for k in order:
                v, q = solve(dirs[k], poses[(k + step) % directions].copy())
                if v > best[k] + 1e-9:
                    best[k], poses[k], improved = v, q, True
        if not improved:
            break
    if not np.all(np.isfinite(best)):
        raise RuntimeError(f"the {pair} pair's support was not found in every direction")
    return PairRegion((t_name, a_name), dirs, best + margin)


def _unit(n: int, i: int, v: float) -> np.ndarray:
    e = np.zeros(n)
    e[i] = v
    return e


@dataclass(frozen=True)
class PairBound:
    """One pair's certified bound and what the search found.

    Attributes
    ----------
    value : float
        Lower bound of ``a_f e_f + a_w e_w`` over every drive (SI errors).
    primal : float
        The same sum at the best drive the search found (an upper bound of the relaxed
        problem's optimum: ``value <= primal``).
    e_f, e_w : float
        That drive's perceived RMS errors, SI.
    solves : int
        Weighted least-squares problems solved.
    small_angle : float
        ``a_f`` times the perceived RMS of ``G (theta - sin theta)`` on that drive: the most
        the exact gravity term changes its sum (the small-angle approximation's measure).
    """

    value: float
    primal: float
    e_f: float
    e_w: float
    solves: int
    small_angle: float


class _PairProblem:
    """The weighted least-squares problems of one pair over one run (module docstring)."""

    def __init__(
        self,
        ref_f: np.ndarray,
        ref_w: np.ndarray,
        dt: float,
        pair: str,
        region: PairRegion,
        head_m: float,
        knot_s: float,
        rate_knot_s: float,
    ) -> None:
        f_axis, w_axis, _, _, sigma, kappa = PAIRS[pair]
        n = ref_f.shape[0]
        self.n = n
        mf = max(1, round(knot_s / dt))
        mr = max(1, round(rate_knot_s / dt))
        if mf % mr:
            raise ValueError("knot_s must be a multiple of rate_knot_s")
        self.every = mf // mr  # rate knots per force knot
        Kf, Kr = -(-n // mf), -(-n // mr)
        self.Kf, self.Kr = Kf, Kr
        rf = np.asarray(ref_f, float) - float(ref_f[0])
        rw = np.asarray(ref_w, float) - float(ref_w[0])
        Sf = _step_response(dt, n, AXES.index(f_axis))
        Sw = _step_response(dt, n, AXES.index(w_axis))
        self.Sf, self.mr, self.dt = Sf, mr, dt
        bf, bw = _perceived(rf, Sf), _perceived(rw, Sw)
        # The head's acceleration and the angle's acceleration are held over their grids
        # (so the rate is continuous, piecewise linear: a rate that steps at every knot would
        # be felt through the canals' lead as a spike no smooth drive gives). Perceived
        # responses to a unit held over interval k (shifted copies of interval 0's).
        Tf, Tr = mf * dt, mr * dt
        ti = (np.arange(n) + 1) * dt  # each sample's value at its end
        ramp = np.clip(ti, 0.0, Tr)  # the rate from a unit angular acceleration over [0, Tr)
        ang = np.where(ti < Tr, 0.5 * ti**2, 0.5 * Tr**2 + Tr * (ti - Tr))
        PHf = _held(Sf, n, mf)  # f from the head's acceleration
        PHfa = _shifted(_perceived(ang, Sf), mr, Kr)  # f from the angle (gravity)
        PHw = _shifted(_perceived(ramp, Sw), mr, Kr)  # w from the rate
        # knot positions (angles) from held accelerations, at rest before: lower triangular
        # and invertible, so the positions (angles) are the variables and bounds are simple
        Mf_inv = np.linalg.inv(_knot_map(Kf, Tf))
        Mr_inv = np.linalg.inv(_knot_map(Kr, Tr))
        self.Mr_inv = Mr_inv
        self.ang_basis = _shifted(ang, mr, Kr)
        Af = np.hstack([PHf @ Mf_inv, sigma * G * (PHfa @ Mr_inv)])
        Aw = np.hstack([np.zeros((n, Kf)), PHw @ Mr_inv])
        self.bf, self.bw = bf, bw
        self.cf, self.cw = float(bf @ bf), float(bw @ bw)
        # variable bounds (SI, then scaled): the angle within the polygon's range, the head
        # within the translation range widened by the head's reach
        a_lo, a_hi = region.angle_range()
        t_lo, t_hi = region.translation_range()
        reach = head_m * max(-a_lo, a_hi)
        lo = np.concatenate([np.full(Kf, t_lo - reach), np.full(Kr, a_lo)])
        hi = np.concatenate([np.full(Kf, t_hi + reach), np.full(Kr, a_hi)])
        # column scaling: the units differ (m, rad), and DAQP factorises a unit-diagonal H best
        c = np.maximum(np.sqrt((Af**2).sum(axis=0) + (Aw**2).sum(axis=0)), 1e-12)
        self.c = c
        Af /= c
        Aw /= c
        self.Af, self.Aw = Af, Aw
        self.Gf, self.Gw = Af.T @ Af, Aw.T @ Aw
        self.gf, self.gw = Af.T @ bf, Aw.T @ bw
        self.lo, self.hi = lo * c, hi * c
        # the polygon's rows at force knot k on (y_k, a at the same time): t = y - kappa h a
        N = region.normals
        self.rows_y = N[:, 0]  # coefficient of y
        self.rows_a = N[:, 1] - kappa * head_m * N[:, 0]  # coefficient of a
        self.offsets = region.offsets
        # the rate knot at each force knot's end; a last, partial force interval ends after
        # the run (its knot is no pose of the run), so it gets no polygon rows
        self.full = n // mf
        self.knot_a = np.minimum((np.arange(Kf) + 1) * self.every - 1, Kr - 1)

    def angle_samples(self, z: np.ndarray) -> np.ndarray:
        """The angle at every sample of the drive ``z`` (rad): its held rates integrated."""
        alpha = self.Mr_inv @ (z[self.Kf :] / self.c[self.Kf :])
        return self.ang_basis @ alpha

    def small_angle_rms(self, z: np.ndarray) -> float:
        """Perceived RMS of ``G (theta - sin theta)`` on the drive ``z`` (m/s^2)."""
        th = self.angle_samples(z)
        d = G * (th - np.sin(th))
        return float(np.sqrt(np.mean(_perceived(d, self.Sf) ** 2)))

    def residuals(self, z: np.ndarray) -> tuple[float, float]:
        """``|r_f|``, ``|r_w|`` at scaled variables ``z``."""
        return (
            float(np.linalg.norm(self.Af @ z - self.bf)),
            float(np.linalg.norm(self.Aw @ z - self.bw)),
        )

    def _rows(self, cuts: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        nv = self.Kf + self.Kr
        C = np.zeros((len(cuts), nv))
        d = np.empty(len(cuts))
        for i, (k, j) in enumerate(cuts):
            C[i, k] = self.rows_y[j] / self.c[k]
            C[i, self.Kf + self.knot_a[k]] = self.rows_a[j] / self.c[self.Kf + self.knot_a[k]]
            d[i] = self.offsets[j]
        return C, d

    def violations(self, z: np.ndarray) -> np.ndarray:
        """Per force knot and half-plane, how far the solution breaks it (SI)."""
        y = z[: self.Kf] / self.c[: self.Kf]
        a = z[self.Kf + self.knot_a] / self.c[self.Kf + self.knot_a]
        v = np.outer(y, self.rows_y) + np.outer(a, self.rows_a) - self.offsets
        v[self.full :] = -np.inf
        return v

    def solve(
        self, wf: float, ww: float, tol: float = 1e-6, refine: int = 1
    ) -> tuple[float, np.ndarray, int]:
        """Certified lower bound of ``min 1/2 (wf |r_f|^2 + ww |r_w|^2)`` over the polygon's
        drives, the best point and the number of DAQP calls."""
        nv = self.Kf + self.Kr
        H = wf * self.Gf + ww * self.Gw
        g0 = wf * self.gf + ww * self.gw
        cc = 0.5 * (wf * self.cf + ww * self.cw)
        # a small ridge so DAQP can factorise H (badly conditioned: a slow head motion and the
        # tilt that cancels it in f are nearly free); the certificate below uses H itself
        ridge = 1e-12 * np.trace(H) / nv
        cuts: list[tuple[int, int]] = []
        seen: set[tuple[int, int]] = set()
        z = np.clip(np.zeros(nv), self.lo, self.hi)
        lam = np.zeros(0)
        calls = 0
        for _ in range(40):
            C, d = self._rows(cuts)
            m = len(cuts)
            bu = np.concatenate([self.hi, d])
            bl = np.concatenate([self.lo, np.full(m, -1e30)])
            for _try in range(3):  # a larger ridge if DAQP finds H singular
                Hs = H + ridge * np.eye(nv)
                x, _, flag, info = daqp.solve(Hs, -g0, C, bu, bl, np.zeros(nv + m, np.int32))
                calls += 1
                if flag >= 1:
                    break
                ridge *= 100.0
            if flag < 1:
                break
            z = np.asarray(x)
            lam = np.asarray(info["lam"])[nv:]
            viol = self.violations(z)
            new = [(int(k), int(j)) for k, j in zip(*np.nonzero(viol > tol), strict=True)]
            new = [kj for kj in new if kj not in seen]
            if not new:
                break
            # the most violated row per knot first: few rows, each a real cut
            per_knot: dict[int, tuple[float, int]] = {}
            for k, j in new:
                if viol[k, j] > per_knot.get(k, (-1.0, -1))[0]:
                    per_knot[k] = (float(viol[k, j]), j)
            for k, (_, j) in per_knot.items():
                cuts.append((k, j))
                seen.add((k, j))
        # certificate on the problem with the rows used (a relaxation of the polygon's)
        C, d = self._rows(cuts)
        if lam.shape[0] != C.shape[0]:
            lam = np.zeros(C.shape[0])
        # iterative refinement: the problem again about z, its gradient computed afresh (the
        # certificate loses |grad_j| times variable j's range on every free variable, and the
        # solver's own gradient is only as good as its factorisation of a badly conditioned H)
        m = C.shape[0]
        for _ in range(refine):
            grad = H @ z - g0
            bu = np.concatenate([self.hi - z, d - C @ z])
            bl = np.concatenate([self.lo - z, np.full(m, -1e30)])
            dz, _, flag, info = daqp.solve(Hs, grad, C, bu, bl, np.zeros(nv + m, np.int32))
            calls += 1
            if flag < 1:
                break
            z = np.clip(z + np.asarray(dz), self.lo, self.hi)
            lam = np.asarray(info["lam"])[nv:]
        lam = np.maximum(lam, 0.0)  # only upper rows: any lam >= 0 gives a valid bound
        grad = H @ z - g0
        f = 0.5 * float(z @ (H @ z)) - float(g0 @ z) + cc
        gl = grad + C.T @ lam
        lin = float(np.minimum(gl * self.lo, gl * self.hi).sum()) - float(lam @ d)
        cert = f - float(grad @ z) + lin
        return max(0.0, cert), z, calls


def _search(
    at, af: float, aw: float, prob: _PairProblem, iterations: int, norms: dict
) -> tuple[float, float]:
    """The residual norms of the best drive found for ``a_f |r_f| + a_w |r_w|``.

    Along the weighted problems' optima (the Pareto curve of the two norms) that sum is
    unimodal in the log of the weight ratio: a golden section over it, then the
    reweighting ``w = a / |r|`` from the best point (the sum of norms' optimum is the
    weighted problem's at those weights: their gradients agree there).
    """
    # the bracket does not depend on the weights, so the threshold sets share solves
    scale = math.sqrt(prob.cw / prob.cf) if prob.cf > 0.0 and prob.cw > 0.0 else 1.0
    rho0 = math.log(scale)
    found: dict[float, tuple[float, float, float]] = {}

    def val(rho: float) -> float:
        if rho not in norms:
            wf = 1.0 / (1.0 + math.exp(-rho))
            norms[rho] = at(wf, 1.0 - wf)
        rf, rw = norms[rho]
        found[rho] = (af * rf + aw * rw, rf, rw)
        return found[rho][0]

    lo, hi = rho0 - 16.0, rho0 + 16.0
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
    f1, f2 = val(x1), val(x2)
    for _ in range(max(0, iterations - 2)):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - gr * (hi - lo)
            f1 = val(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + gr * (hi - lo)
            f2 = val(x2)
    for _ in range(3):  # reweighting from the best point, while it improves
        v, rf, rw = min(found.values())
        if rf <= 0.0 or rw <= 0.0:
            break
        rho = math.log((af / rf) / (aw / rw))
        if rho in found or abs(rho) > 700.0:
            break
        if val(rho) >= v:
            break
    _, rf, rw = min(found.values())
    return rf, rw


def _vertex_min(af: float, aw: float, cuts: list[tuple[float, float, float]], n: int) -> float:
    """``min a_f sqrt(s_f / n) + a_w sqrt(s_w / n)`` over ``s >= 0`` with ``u s_f + v s_w >= q``
    for each ``(u, v, q)``: at a vertex of that convex region (the objective is concave)."""
    return _vertex(af, aw, cuts, n)[0]


def _vertex(
    af: float, aw: float, cuts: list[tuple[float, float, float]], n: int
) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
    """:func:`_vertex_min` and the two lines ``(u, v, q)`` meeting at its vertex (an axis
    is ``(1, 0, 0)`` or ``(0, 1, 0)``)."""
    lines = [(u, v, q) for u, v, q in cuts if q > 0.0] + [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
    pts = []
    for i in range(len(lines)):
        for j in range(i + 1, len(lines)):
            (u1, v1, q1), (u2, v2, q2) = lines[i], lines[j]
            det = u1 * v2 - u2 * v1
            if abs(det) < 1e-300:
                continue
            sf = (q1 * v2 - q2 * v1) / det
            sw = (u1 * q2 - u2 * q1) / det
            pts.append(((sf, sw), (lines[i], lines[j])))
    best, where = math.inf, (lines[-2], lines[-1])
    for (sf, sw), pair in pts:
        if sf < -1e-12 * (1 + abs(sf)) or sw < -1e-12 * (1 + abs(sw)):
            continue
        sf, sw = max(sf, 0.0), max(sw, 0.0)
        # feasible (tolerance relative: the vertex lies on two of the lines)
        if all(u * sf + v * sw >= q * (1 - 1e-12) for u, v, q in lines):
            v = af * math.sqrt(sf / n) + aw * math.sqrt(sw / n)
            if v < best:
                best, where = v, pair
    return best, where[0], where[1]


def pair_bound(
    ref_f: np.ndarray,
    ref_w: np.ndarray,
    dt: float,
    pair: str,
    region: PairRegion,
    head_m: float,
    weights: list[tuple[float, float]],
    *,
    knot_s: float = 0.1,
    rate_knot_s: float = 0.1,
    iterations: int = 10,
    refine_cuts: int = 8,
    rel_gap: float = 2e-3,
) -> list[PairBound]:
    """Lower bounds of ``a_f e_f + a_w e_w`` (module docstring), one per weight pair.

    Parameters
    ----------
    ref_f, ref_w : numpy.ndarray, shape ``(n,)``
        The aircraft's raw cues of the pair's force axis (m/s^2) and rate axis (rad/s).
    dt : float
        Sample time, s.
    pair : str
        A key of :data:`PAIRS`.
    region : PairRegion
        The pair's workspace polygon (:func:`pair_region`).
    head_m : float
        Height of the pilot's head above the platform origin, m.
    weights : list of (float, float)
        ``(a_f, a_w)`` per bound wanted (one over each axis's threshold, 0 for an axis the
        score does not average).
    knot_s, rate_knot_s : float
        Hold times of the head's acceleration and of the angle's rate, s.
    iterations : int
        Golden-section steps per weight pair (then up to three reweighting steps).
    refine_cuts, rel_gap : int, float
        Up to ``refine_cuts`` more weights per weight pair, each between the two whose lines
        meet at the bound's vertex, while the bound is more than ``rel_gap`` below the best
        drive found.

    Returns
    -------
    list of PairBound
    """
    prob = _PairProblem(ref_f, ref_w, dt, pair, region, head_m, knot_s, rate_knot_s)
    n = prob.n
    cuts: list[tuple[float, float, float]] = []  # (u, v, q): u s_f + v s_w >= q
    solves = 0
    drives: dict[tuple[float, float], np.ndarray] = {}
    norms: dict[float, tuple[float, float]] = {}  # log weight ratio -> residual norms

    def at(wf: float, ww: float) -> tuple[float, float]:
        """Solve with weights ``wf``, ``ww`` on ``|r_f|^2``, ``|r_w|^2``; record its cut."""
        nonlocal solves
        q, z, _ = prob.solve(wf, ww)
        solves += 1
        cuts.append((wf, ww, 2.0 * q))
        rf, rw = prob.residuals(z)
        drives[(rf, rw)] = z
        return rf, rw

    out = []
    for af, aw in weights:
        if aw == 0.0 or af == 0.0:
            rf, rw = at(1.0 if af else 0.0, 1.0 if aw else 0.0)
        else:
            rf, rw = _search(at, af, aw, prob, iterations, norms)
        primal = (af * rf + aw * rw) / math.sqrt(n)
        out.append((primal, rf, rw))
    res = []
    for (af, aw), (primal, rf, rw) in zip(weights, out, strict=True):
        b, l1, l2 = _vertex(af, aw, cuts, n)
        # the bound's vertex lies between the lines of two weights: a cut between them
        # (in the log of the weight ratio; beside the other line if one is an axis) takes
        # it off, until the bound is within ``rel_gap`` of the best drive
        for _ in range(refine_cuts if af > 0.0 and aw > 0.0 else 0):
            if b >= primal * (1.0 - rel_gap):
                break
            r = [math.log(u / v) if u > 0.0 and v > 0.0 else None for u, v, _ in (l1, l2)]
            if r[0] is None and r[1] is None:
                break
            if r[0] is None or r[1] is None:
                known = r[1] if r[0] is None else r[0]
                axis = l1 if r[0] is None else l2
                rho = known + (4.0 if axis[0] == 1.0 else -4.0)  # toward that axis
            else:
                rho = 0.5 * (r[0] + r[1])
            if rho in norms:
                break
            wf = 1.0 / (1.0 + math.exp(-rho))
            norms[rho] = at(wf, 1.0 - wf)
            cand = (af * norms[rho][0] + aw * norms[rho][1]) / math.sqrt(n)
            if cand < primal:
                primal, (rf, rw) = cand, norms[rho]
            b, l1, l2 = _vertex(af, aw, cuts, n)
        sa = af * prob.small_angle_rms(drives[(rf, rw)])
        res.append(
            PairBound(min(b, primal), primal, rf / math.sqrt(n), rw / math.sqrt(n), solves, sa)
        )
    return res


#: The axes bounded alone, as :mod:`.bound` does.
ALONE = ("f_z", "w_yaw")


def scenario_bound_joint(
    sc,
    geom: PlatformGeometry,
    moving: list[str],
    *,
    regions: dict[str, PairRegion] | None = None,
    knot_s: float = 0.1,
    rate_knot_s: float = 0.1,
) -> tuple[dict[str, float], dict[str, dict[str, float]]]:
    """Lower bound on one scenario's score under both threshold sets, the pairs joint.

    ``E`` is the mean over the moving axes of ``e_a / t_a``: its pairs' share is bounded by
    :func:`pair_bound`, ``f_z`` and ``w_yaw`` by :func:`~.bound.axis_bound` (alone), and
    ``F, M >= 0`` (as :func:`~.bound.scenario_bound`).

    Parameters
    ----------
    sc : FlownScenario
        A kept flight (``f_A``, ``w_A``, ``rate_hz``).
    geom : PlatformGeometry
    moving : list of str
        The axes the score averages.
    regions : dict, optional
        Pair name -> :class:`PairRegion` (computed at use 1 if not given).
    knot_s, rate_knot_s : float
        The drive's hold times (:func:`pair_bound`); ``f_z`` and ``w_yaw`` keep
        :func:`~.bound.axis_bound`'s defaults.

    Returns
    -------
    bounds : dict
        Threshold set (``design``, ``measured``) -> bound on the score.
    parts : dict
        Threshold set -> each group's share of ``E`` before the mean (pair name, or axis:
        ``e_a / t_a``), and ``"solver"`` -> the pairs' solver figures (primal value per set,
        ``small_angle`` per set: the change the exact gravity term would make to the best
        drive's sum).
    """

    thr, head, dt, sig = run_inputs(sc, geom)
    parts: dict[str, dict[str, float]] = {ts: {} for ts in thr}
    solver: dict[str, float] = {}
    for name, (fa, wa, *_rest) in PAIRS.items():
        if fa not in moving and wa not in moving:
            continue
        region = (regions or {}).get(name) or pair_region(geom, name)
        weights = [
            (1.0 / t[fa] if fa in moving else 0.0, 1.0 / t[wa] if wa in moving else 0.0)
            for t in thr.values()
        ]
        res = pair_bound(
            sig[:, AXES.index(fa)], sig[:, AXES.index(wa)], dt, name, region, head, weights,
            knot_s=knot_s, rate_knot_s=rate_knot_s,
        )  # fmt: skip
        for ts, r in zip(thr, res, strict=True):
            parts[ts][name] = r.value
            solver[f"{name}.{ts}.primal"] = r.primal
            solver[f"{name}.{ts}.small_angle"] = r.small_angle
    rg = workspace_ranges(geom, 1.0)
    for a in ALONE:
        if a in moving:
            e = axis_bound(sig[:, AXES.index(a)], dt, a, rg, head)
            for ts, t in thr.items():
                parts[ts][a] = e / t[a]
    n = max(1, len(moving))
    bounds = {ts: float(sum(p.values()) / n) for ts, p in parts.items()}
    return bounds, {**parts, "solver": solver}


def library_bound_joint(
    scenarios, geom: PlatformGeometry, moving: dict[str, list[str]], **kw
) -> dict[str, dict[str, float]]:
    """Per scenario, :func:`scenario_bound_joint`'s bounds (name -> threshold set -> bound);
    the pair regions computed once."""
    regions = {p: pair_region(geom, p) for p in PAIRS}
    return {
        sc.name: scenario_bound_joint(sc, geom, moving[sc.name], regions=regions, **kw)[0]
        for sc in scenarios
    }
