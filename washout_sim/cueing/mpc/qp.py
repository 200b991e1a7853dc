"""One channel's MPC as a condensed QP: fixed matrices, vector updates only, DAQP.

Discretisation: the channel's continuous model (:class:`~washout_sim.cueing.mpc.model.ChannelModel`)
is discretised exactly for inputs held over a step (zero-order hold, ``expm`` of the
augmented matrix), once for the prediction step ``T`` and once for the loop step ``dt``
(the algorithm advances its model state with the latter, so that the plan the loop runs
is the plan the QP made). ``T`` is a whole number of loop steps.

Prediction: ``N`` steps of ``T``; the inputs are held over ``blocks`` blocks whose lengths
grow (move blocking: the first block is one step, fine where it matters, the tail coarse),
see :func:`block_starts`. With ``x_k`` the state after ``k`` steps and ``v`` the stacked
scaled inputs of the blocks (input divided by its limit)::

    x_k = Phi_k x_0 + S_k v,                   k = 1 .. N
    y_k = C x_k + D u_(k-1) = C Phi_k x_0 + L_k v   (the cost outputs)
    J(v) = T sum_k |y_k|_W^2 + T sum_j |v_b(j)|_R^2 = 1/2 v' H v + (F x_0)' v + const

``H = 2 T (sum_k L_k' W L_k + sum_j E_j' R E_j)`` and ``F = 2 T sum_k L_k' W C Phi_k`` are
fixed; a solve only computes ``F x_0`` and the constraint bounds. With the references known
over the horizon (:meth:`CondensedQP.solve_preview`) ``x_0`` is extended by them and ``F``
and the bound maps by their columns; ``H`` stays. Constraints, on the same
grid:

* simple bounds ``-1 <= v <= 1`` (each input within its limit);
* general input rows (the total angular acceleration of a pair), in ``[-1, 1]``;
* state boxes ``lo <= Cc x_k <= hi`` at every ``k`` (between grid points the motion within
  one prediction step can pass a box a little: under hostile input the tests allow 2 % of
  the box on the loop's grid, and the margin left to the limiter's knee covers it);
* terminal rest, equalities: the velocities zero at ``k = N``. A plan therefore ends at
  rest inside its boxes, and keeping it when a later solve fails is safe.

Solver: DAQP (dual active-set, Arnström et al. 2022), chosen over OSQP by measurement. On the
``surge_pitch`` QP of the first (hand-set) preset along the benchmark's turbulence stream (600
solves, warm started), DAQP took 39 us per solve (median; 1 iteration, 12 at most) and gives
the exact solution of the active set it finds, so an unconstrained step equals the KKT
solution to rounding; OSQP 1.1 (condensed form, fixed matrices, vector updates, warm start,
``adaptive_rho`` off, ``rho = 1``, tolerances 1e-4) ran into its 4000-iteration cap on every
solve (about 0.3 s each) and was still 3e-2 off DAQP's plan: the condensed Hessian's
condition number (about 1e8, from weights and scales that span decades) is what ADMM handles
worst, and to which an active-set method, solving each working set's KKT system directly, is
far less sensitive. DAQP's only cap used here is its iteration count, which is
deterministic, so the same inputs give the same plan; a time cap would not be: none is set.
Warm start: DAQP keeps its working set from one solve to the next.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import daqp
import numpy as np
from scipy.linalg import expm

from washout_sim.cueing.mpc.model import ChannelModel

__all__ = ["CondensedQP", "QpResult", "block_starts", "zoh"]

_EQUALITY = 5  # DAQP's sense flag of an equality constraint


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``x' = A x + B u`` for ``u`` held over ``T`` seconds."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * T)
    return E[:n, :n], E[:n, n:]


def block_starts(n_steps: int, n_blocks: int) -> np.ndarray:
    """First prediction step of each input block, and ``n_steps`` at the end.

    Block ``i`` ends at ``round(n_steps (i / n_blocks)^2)``: the lengths grow linearly, the
    first block is one step (made so when the rounding gives less), every block at least
    one step.

    Examples
    --------
    >>> block_starts(50, 10).tolist()
    [0, 1, 2, 4, 8, 12, 18, 24, 32, 40, 50]
    """
    if not 1 <= n_blocks <= n_steps:
        raise ValueError(f"need 1 <= blocks <= steps, got {n_blocks} blocks, {n_steps} steps")
    ends = [0]
    for i in range(1, n_blocks + 1):
        e = round(n_steps * (i / n_blocks) ** 2)
        e = max(e, ends[-1] + 1)
        e = min(e, n_steps - (n_blocks - i))
        ends.append(e)
    return np.array(ends, dtype=np.int64)


class _Condensed(NamedTuple):
    """The condensed cost of a model over the prediction grid (:func:`_condense`)."""

    Ad: np.ndarray  # the model discretised over T
    Bd: np.ndarray
    S: np.ndarray  # (N + 1, nx, nv): x_k's map of the scaled inputs
    Phi: np.ndarray  # (N + 1, nx, nx): x_k's map of x_0
    blk: np.ndarray  # the block of each prediction step
    L: np.ndarray  # (N, nq, nv): the cost outputs' map of the scaled inputs
    W: np.ndarray  # the cost outputs' weights 2 T w
    R: np.ndarray  # the scaled inputs' weights 2 T R
    H: np.ndarray  # (nv, nv), symmetric
    F: np.ndarray  # (nv, nx): gradient F x_0


def _condense(model, T: float, N: int, starts: np.ndarray) -> _Condensed:
    """Condense ``model`` (a channel's, or the coupled stack) over ``N`` steps of ``T`` with
    the input blocks ``starts``: ``J(v) = 1/2 v' H v + (F x_0)' v`` in the scaled inputs."""
    Ad, Bd = zoh(model.A, model.B, T)
    nx, nu = model.B.shape
    nb = starts.size - 1
    nv = nu * nb
    Bs = Bd * model.input_scale  # scaled inputs
    # S_k, Phi_k for k = 1..N by recursion: x_k = Ad x_{k-1} + Bs v_b(k-1)
    S = np.zeros((N + 1, nx, nv))
    Phi = np.zeros((N + 1, nx, nx))
    Phi[0] = np.eye(nx)
    blk = np.repeat(np.arange(nb), np.diff(starts))  # block of each step
    for k in range(1, N + 1):
        Phi[k] = Ad @ Phi[k - 1]
        S[k] = Ad @ S[k - 1]
        j = blk[k - 1]
        S[k][:, j * nu : (j + 1) * nu] += Bs
    W = 2.0 * T * model.cost_w
    R = 2.0 * T * model.input_w
    L = np.einsum("qi,kiv->kqv", model.cost_C, S[1:])
    Ds = model.cost_D * model.input_scale
    for k in range(1, N + 1):
        j = blk[k - 1]
        L[k - 1][:, j * nu : (j + 1) * nu] += Ds
    CPhi = np.einsum("qi,kix->kqx", model.cost_C, Phi[1:])
    lengths = np.diff(starts)
    H = np.einsum("kqv,q,kqw->vw", L, W, L)
    H[np.diag_indices(nv)] += np.repeat(lengths, nu) * np.tile(R, nb)
    H = 0.5 * (H + H.T)
    F = np.einsum("kqv,q,kqx->vx", L, W, CPhi)
    return _Condensed(Ad, Bd, S, Phi, blk, L, W, R, H, F)


def _input_rows(gi: np.ndarray, nb: int, nu: int) -> np.ndarray:
    """The general input rows ``gi`` repeated for each of ``nb`` blocks, over ``v``."""
    rows = np.zeros((gi.shape[0] * nb, nu * nb))
    for j in range(nb):
        rows[j * gi.shape[0] : (j + 1) * gi.shape[0], j * nu : (j + 1) * nu] = gi
    return rows


def _reference_map(
    model, ref: list[int], T: float, N: int, L: np.ndarray, W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """With the references ``ref`` (state indices) known over the horizon: the states'
    map ``Z`` of ``z = [x_0 (references zeroed), r_0 .. r_(N-1)]``, ``(N + 1, nx, nz)``,
    and the gradient's ``F`` (:meth:`CondensedQP.preview_matrices` says how)."""
    nx = model.A.shape[0]
    nr = len(ref)
    A0 = model.A.copy()
    A0[ref, ref] = 0.0  # a known reference holds within a step: no decay
    Ad0, _ = zoh(A0, model.B, T)
    P = np.zeros((nx, nr))
    P[ref, np.arange(nr)] = 1.0
    M = Ad0 @ (np.eye(nx) - P @ P.T)
    AP = Ad0 @ P
    nz = nx + N * nr
    Z = np.zeros((N + 1, nx, nz))  # x_k over z = [x_0 (references zeroed), r_0 .. r_(N-1)]
    Z[0, :, :nx] = np.eye(nx)
    for k in range(1, N + 1):
        Z[k] = M @ Z[k - 1]
        Z[k][:, nx + (k - 1) * nr : nx + k * nr] += AP
    CZ = np.einsum("qi,kiz->kqz", model.cost_C, Z[1:])
    F = np.einsum("kqv,q,kqz->vz", L, W, CZ)
    return Z, F


@dataclass
class QpResult:
    """One solve: the plan (or why there is none)."""

    ok: bool
    inputs: np.ndarray  # (blocks, nu) physical inputs; undefined when not ok
    iterations: int
    exitflag: int


class CondensedQP:
    """The condensed MPC problem of one channel (see the module docstring).

    Parameters
    ----------
    model : ChannelModel
    T : float
        Prediction step, s.
    n_steps : int
        Prediction steps ``N``.
    n_blocks : int
        Input blocks.
    max_iterations : int
        DAQP's iteration cap.

    Attributes
    ----------
    Ad, Bd : numpy.ndarray
        The model discretised over ``T`` (physical inputs).
    starts : numpy.ndarray of int, shape ``(blocks + 1,)``
        :func:`block_starts`.
    H : numpy.ndarray, shape ``(nv, nv)``
    F : numpy.ndarray, shape ``(nv, nx)``
        Gradient ``F x_0``.
    R : numpy.ndarray, shape ``(nu,)``
        The scaled-input weight ``2 T R`` per prediction step.
    """

    def __init__(
        self, model: ChannelModel, T: float, n_steps: int, n_blocks: int, max_iterations: int
    ) -> None:
        self.model = model
        self.T = float(T)
        self.N = int(n_steps)
        self.starts = block_starts(self.N, int(n_blocks))
        nb = self.starts.size - 1
        nx, nu = model.B.shape
        self.nx, self.nu, self.nb = nx, nu, nb
        nv = nu * nb
        c = _condense(model, self.T, self.N, self.starts)
        self.Ad, self.Bd, self.R, self.H, self.F = c.Ad, c.Bd, c.R, c.H, c.F
        S, Phi, L, W = c.S, c.Phi, c.L, c.W

        # constraints: general input rows per block, state boxes per step, terminal rest
        rows_in = _input_rows(model.input_con, nb, nu)
        Cc = model.con_C
        rows_st = np.einsum("ci,kiv->kcv", Cc, S[1:]).reshape(-1, nv)
        self._M_st = np.einsum("ci,kix->kcx", Cc, Phi[1:]).reshape(-1, nx)
        term = list(model.terminal)
        rows_te = S[self.N][term]
        self._M_te = Phi[self.N][term]
        self.A_con = np.vstack([rows_in, rows_st, rows_te])
        n_in, n_st, n_te = rows_in.shape[0], rows_st.shape[0], rows_te.shape[0]
        self._sl_st = slice(nv + n_in, nv + n_in + n_st)
        self._sl_te = slice(nv + n_in + n_st, nv + n_in + n_st + n_te)
        m = nv + n_in + n_st + n_te
        self._hi = np.ones(m)
        self._lo = -np.ones(m)
        self._hi_st_abs = np.tile(model.con_hi, self.N)
        self._lo_st_abs = np.tile(model.con_lo, self.N)
        self._sense = np.zeros(m, dtype=np.int32)
        self._sense[self._sl_te] = _EQUALITY
        self._f = np.zeros(nv)
        self.max_iterations = int(max_iterations)
        self._daqp = None
        self._preview = None  # (F, M_st, M_te) over [x_0 without references, R]: on first use
        self._L, self._W, self._Cc = L, W, Cc

    @property
    def n_constraints(self) -> int:
        """Rows of the problem: simple bounds, input rows, state boxes, terminal."""
        return self._hi.size

    def _setup(self) -> None:
        d = daqp.Model()
        self._hi[self._sl_st] = self._hi_st_abs
        self._lo[self._sl_st] = self._lo_st_abs
        self._hi[self._sl_te] = 0.0
        self._lo[self._sl_te] = 0.0
        flag, _ = d.setup(self.H, self._f, self.A_con, self._hi, self._lo, self._sense)
        if flag < 0:
            raise RuntimeError(f"DAQP setup failed (exit flag {flag})")
        d.settings = {"iter_limit": self.max_iterations}
        self._daqp = d

    def set_offsets(self, con_offset: np.ndarray) -> None:
        """Set the state boxes relative to a trim: ``con_C x_trim`` is ``con_offset``.

        The QP's state is the deviation from the trim, so its boxes are the absolute limits
        minus the trim's constrained outputs, shape ``(nc,)``.
        """
        off = np.tile(np.asarray(con_offset, dtype=float), self.N)
        self._hi_st_abs = np.tile(self.model.con_hi, self.N) - off
        self._lo_st_abs = np.tile(self.model.con_lo, self.N) - off
        self._daqp = None  # a new working set: the old one belonged to another trim

    def solve(self, x0: np.ndarray) -> QpResult:
        """Solve from the (deviation) state ``x0``, shape ``(nx,)``.

        Returns
        -------
        QpResult
            ``inputs`` the plan's physical inputs per block, shape ``(blocks, nu)``.
        """
        return self._solve(self.F @ x0, self._M_st @ x0, self._M_te @ x0)

    def _solve(self, f: np.ndarray, st: np.ndarray, te: np.ndarray) -> QpResult:
        if self._daqp is None:
            self._setup()
        hi, lo = self._hi, self._lo
        hi[self._sl_st] = self._hi_st_abs - st
        lo[self._sl_st] = self._lo_st_abs - st
        hi[self._sl_te] = -te
        lo[self._sl_te] = -te
        d = self._daqp
        d.update(f=f, bupper=hi, blower=lo)
        v, _, flag, info = d.solve()
        it = int(info["iterations"])
        ok = flag >= 1 and bool(np.isfinite(v).all())
        if not ok:
            self._daqp = None  # start the next solve from a clean working set
            return QpResult(False, np.zeros((self.nb, self.nu)), it, int(flag))
        u = np.asarray(v).reshape(self.nb, self.nu) * self.model.input_scale
        return QpResult(True, u, it, int(flag))

    def preview_matrices(self):
        """The gradient and bound maps of :meth:`solve_preview` (built on the first call,
        a few milliseconds: :meth:`MpcCueing.set_preview` calls it, not a loop step).

        With the references known over the horizon (``r_j`` held over prediction step
        ``j``, ``j = 0 .. N - 1``) the reference states stop being states: at the start of
        each step they are set to ``r_j``, ``x_k = M x_(k-1) + Ad0 P r_(k-1) + Bs v`` with
        ``P`` the reference columns, ``Ad0`` the model discretised without the references'
        decay and ``M = Ad0 (I - P P')``. The inputs' map ``S_k`` is unchanged (no input
        drives a reference), so ``H`` is the held problem's.

        Returns
        -------
        F : numpy.ndarray, shape ``(nv, nx + N nr)``
        M_st : numpy.ndarray, shape ``(N nc, nx + N nr)``
        M_te : numpy.ndarray, shape ``(len(terminal), nx + N nr)``
            Gradient, state-box and terminal maps of ``z = [x_0, r_0, .., r_(N-1)]`` (the
            reference components of ``x_0`` zeroed).
        """
        if self._preview is not None:
            return self._preview
        m = self.model
        N = self.N
        Z, F = _reference_map(m, list(m.ref), self.T, N, self._L, self._W)
        nz = Z.shape[2]
        M_st = np.einsum("ci,kiz->kcz", self._Cc, Z[1:]).reshape(-1, nz)
        M_te = Z[N][list(m.terminal)]
        self._preview = (F, M_st, M_te)
        self._z = np.zeros(nz)
        return self._preview

    def solve_preview(self, x0: np.ndarray, refs: np.ndarray) -> QpResult:
        """Solve from ``x0`` with the references known over the horizon.

        Parameters
        ----------
        x0 : numpy.ndarray, shape ``(nx,)``
            The (deviation) state; its reference components are ignored.
        refs : numpy.ndarray, shape ``(N, nr)``
            The references (deviations, in the order of ``model.ref``) held over each
            prediction step.

        Returns
        -------
        QpResult
            As :meth:`solve`.
        """
        F, M_st, M_te = self.preview_matrices()
        z = self._z
        z[: self.nx] = x0
        z[self.nx :] = np.ravel(refs)
        z[list(self.model.ref)] = 0.0
        return self._solve(F @ z, M_st @ z, M_te @ z)

    def predict(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """States over the horizon of the plan ``inputs`` (blocks, nu), shape ``(N + 1, nx)``
        (row 0 is ``x0``): the grid the constraints hold on."""
        xs = np.empty((self.N + 1, self.nx))
        xs[0] = x0
        blk = np.repeat(np.arange(self.nb), np.diff(self.starts))
        for k in range(1, self.N + 1):
            xs[k] = self.Ad @ xs[k - 1] + self.Bd @ inputs[blk[k - 1]]
        return xs
