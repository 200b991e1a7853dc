"""The coupled MPC's QP: all six degrees of freedom in one condensed problem, the legs hard.

Model: the four channel models of :mod:`washout_sim.cueing.mpc.model` (surge with pitch,
sway with roll, heave, yaw: the platform's positions, velocities and angles split into
tilt and rotational part, the otolith and canal filters of the perceived error, the
references) stacked into one state ``x`` and one input ``u`` (8: the three accelerations
of each pair, heave's, yaw's). The cost is the sum of the channels' costs, the perceived
error first (the vestibular models are in the state); what couples the degrees of freedom
is the workspace: the six legs, which every DOF moves at once.

Condensed as :mod:`washout_sim.cueing.mpc.qp` (zero-order hold over the prediction step
``T``, ``N`` steps, move blocking by :func:`~washout_sim.cueing.mpc.qp.block_starts`,
scaled inputs ``v``): ``J(v) = 1/2 v' H v + (F x_0)' v``, ``H`` and ``F`` fixed.

Constraints (rows renewed at every solve, :meth:`CoupledQP.solve`), on a grid of
*checkpoints*: the block ends and the middle of every block of three steps or more (a
position is quadratic within a block, a velocity linear: velocities are exact at the
block ends):

* ``-1 <= v <= 1`` (each DOF's acceleration within ``share`` of its single-DOF
  limit), and each pair's total angular acceleration likewise;
* leg lengths at the checkpoints, linearised about the predicted poses ``qb`` (the previous
  plan shifted, given by the caller) through the inverse kinematics' Jacobian
  (:mod:`washout_sim.cueing.mpc.legs`), tightened by the linearisation margin;
* a trust region ``|q - qb| <= delta`` per pose component at the checkpoints: what bounds
  the linearisation's error (``LinearisationBound``);
* leg velocities ``J(qb) q_dot`` at the block ends and leg accelerations ``J(qb) q_ddot``
  per block (at its start pose), within ``1 - margin`` of the guard's command limits;
* the tilt within ``tilt.max_deg`` at the checkpoints and its rate within the tilt-rate
  limit (below the rotation threshold) at the block ends;
* terminal rest: every velocity zero at ``N`` (a kept plan ends at rest).

Solver: DAQP, as the decoupled MPC (its module says why); the constraint matrix is passed
anew at every solve (``update(A=...)``), the working set kept (warm start); the only cap
is the iteration count, so the same inputs give the same plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

from washout_sim.cueing.mpc.legs import (
    LegLimits,
    LinearisationBound,
    batch_jacobian,
    leg_limits,
    linearisation_bound,
)
from washout_sim.cueing.mpc.model import (
    CHANNELS,
    ChannelModel,
    QpModel,
    build_channels,
    dof_limits,
)
from washout_sim.cueing.mpc.qp import (
    QpResult,
    _condense,
    _input_rows,
    _reference_map,
    block_starts,
)
from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["CoupledModel", "CoupledQP", "CoupledResult", "checkpoints"]

_EQUALITY = 5  # DAQP's sense flag of an equality constraint
_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def checkpoints(starts: np.ndarray) -> np.ndarray:
    """Prediction steps the positions are constrained at: block ends and long blocks' middles.

    Examples
    --------
    >>> checkpoints(np.array([0, 1, 2, 4, 8, 12])).tolist()
    [1, 2, 4, 6, 8, 10, 12]
    """
    out = set(int(s) for s in starts[1:])
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        if b - a >= 3:
            out.add(int(a + (b - a) // 2))
    return np.array(sorted(out), dtype=np.int64)


@dataclass(frozen=True, eq=False)
class CoupledModel(QpModel):
    """The four channels stacked (module docstring); deviations from the trim.

    The model and cost (:class:`~washout_sim.cueing.mpc.model.QpModel`) are the
    channels', block-diagonal; the rows map the state to the pose.

    Attributes
    ----------
    channels : tuple of ChannelModel
    x_at, u_at : tuple of int
        Each channel's first state and input index.
    pose_x : numpy.ndarray, shape ``(6, nx)``
        The pose deviation (x, y, z, roll, pitch, yaw) from the state.
    rate_x : numpy.ndarray, shape ``(6, nx)``
        The pose's rates (Euler-angle rates).
    acc_u : numpy.ndarray, shape ``(6, nu)``
        The pose's accelerations from the inputs.
    tilt_x, tilt_rate_x : numpy.ndarray, shape ``(2, nx)``
        Roll and pitch tilt and their rates.
    """

    channels: tuple[ChannelModel, ...]
    x_at: tuple[int, ...]
    u_at: tuple[int, ...]
    pose_x: np.ndarray
    rate_x: np.ndarray
    acc_u: np.ndarray
    tilt_x: np.ndarray
    tilt_rate_x: np.ndarray

    def index(self, channel: str, state: str) -> int:
        """Index in ``x`` of a channel's state."""
        c = CHANNELS.index(channel)
        return self.x_at[c] + self.channels[c].index(state)

    @classmethod
    def stack(cls, channels: tuple[ChannelModel, ...]) -> CoupledModel:
        """Stack the channel models (in :data:`CHANNELS` order)."""
        assert tuple(m.name for m in channels) == CHANNELS
        nxs = [m.B.shape[0] for m in channels]
        nus = [m.B.shape[1] for m in channels]
        x_at = tuple(int(v) for v in np.cumsum([0, *nxs[:-1]]))
        u_at = tuple(int(v) for v in np.cumsum([0, *nus[:-1]]))
        nx, nu = sum(nxs), sum(nus)
        nq = sum(m.cost_C.shape[0] for m in channels)
        ni = sum(m.input_con.shape[0] for m in channels)
        A, B = np.zeros((nx, nx)), np.zeros((nx, nu))
        Cq, Dq = np.zeros((nq, nx)), np.zeros((nq, nu))
        Gi = np.zeros((ni, nu))
        q = i = 0
        for m, xa, ua in zip(channels, x_at, u_at, strict=True):
            n, k = m.B.shape
            A[xa : xa + n, xa : xa + n] = m.A
            B[xa : xa + n, ua : ua + k] = m.B
            r = m.cost_C.shape[0]
            Cq[q : q + r, xa : xa + n] = m.cost_C
            Dq[q : q + r, ua : ua + k] = m.cost_D
            q += r
            r = m.input_con.shape[0]
            Gi[i : i + r, ua : ua + k] = m.input_con
            i += r
        sp, sr, hv, yw = channels
        X = dict(zip(CHANNELS, x_at, strict=True))
        U = dict(zip(CHANNELS, u_at, strict=True))

        def ix(ch: str, m: ChannelModel, s: str) -> int:
            return X[ch] + m.index(s)

        def iu(ch: str, m: ChannelModel, s: str) -> int:
            return U[ch] + m.inputs.index(s)

        pose, rate, acc = np.zeros((6, nx)), np.zeros((6, nx)), np.zeros((6, nu))
        for d, ch, m in ((0, "surge_pitch", sp), (1, "sway_roll", sr), (2, "heave", hv)):
            pose[d, ix(ch, m, "pos")] = 1.0
            rate[d, ix(ch, m, "vel")] = 1.0
            acc[d, iu(ch, m, "acc")] = 1.0
        for d, ch, m in ((3, "sway_roll", sr), (4, "surge_pitch", sp)):
            pose[d, [ix(ch, m, "tilt"), ix(ch, m, "rot")]] = 1.0
            rate[d, [ix(ch, m, "tilt_rate"), ix(ch, m, "rot_rate")]] = 1.0
            acc[d, [iu(ch, m, "tilt_acc"), iu(ch, m, "rot_acc")]] = 1.0
        pose[5, ix("yaw", yw, "pos")] = 1.0
        rate[5, ix("yaw", yw, "vel")] = 1.0
        acc[5, iu("yaw", yw, "acc")] = 1.0
        tilt, tilt_rate = np.zeros((2, nx)), np.zeros((2, nx))
        for r, ch, m in ((0, "sway_roll", sr), (1, "surge_pitch", sp)):
            tilt[r, ix(ch, m, "tilt")] = 1.0
            tilt_rate[r, ix(ch, m, "tilt_rate")] = 1.0
        return cls(
            channels=channels,
            x_at=x_at,
            u_at=u_at,
            A=A,
            B=B,
            input_scale=np.concatenate([m.input_scale for m in channels]),
            cost_C=Cq,
            cost_D=Dq,
            cost_w=np.concatenate([m.cost_w for m in channels]),
            input_w=np.concatenate([m.input_w for m in channels]),
            input_con=Gi,
            terminal=tuple(
                xa + t for m, xa in zip(channels, x_at, strict=True) for t in m.terminal
            ),
            kinematic=tuple(
                xa + t for m, xa in zip(channels, x_at, strict=True) for t in m.kinematic
            ),
            pose_x=pose,
            rate_x=rate,
            acc_u=acc,
            tilt_x=tilt,
            tilt_rate_x=tilt_rate,
        )


@dataclass
class CoupledResult(QpResult):
    """One solve: the plan (or why there is none); the fields of :class:`QpResult`."""


class CoupledQP:
    """The coupled condensed problem (module docstring).

    Parameters
    ----------
    params : MpcParams
        The channels' weights and limits (``share``: the input boxes and cost scales).
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    T : float
        Prediction step, s.
    n_steps, n_blocks : int
    max_iterations : int
    delta : numpy.ndarray, shape ``(6,)``
        The trust region, m and rad.
    tilt_max, tilt_rate : float
        rad, rad/s.

    Attributes
    ----------
    legs : LegLimits
        The legs' limits before the linearisation margin.
    bound : LinearisationBound
        The linearisation's error bound; ``bound.length`` tightens the length rows.
    ck : numpy.ndarray of int
        The checkpoints (prediction steps).
    """

    def __init__(
        self,
        params,
        geom: PlatformGeometry,
        dt: float,
        T: float,
        n_steps: int,
        n_blocks: int,
        max_iterations: int,
        delta: np.ndarray,
        tilt_max: float,
        tilt_rate: float,
    ) -> None:
        self.geom = geom
        self.model = m = CoupledModel.stack(build_channels(params, geom, dt))
        self.T = float(T)
        self.N = N = int(n_steps)
        self.starts = block_starts(N, int(n_blocks))
        self.nb = nb = self.starts.size - 1
        nx, nu = m.B.shape
        self.nx, self.nu = nx, nu
        self.nv = nv = nu * nb
        c = _condense(m, self.T, N, self.starts)
        self.Ad, self.Bd, self.blk, self.H, self.F = c.Ad, c.Bd, c.blk, c.H, c.F
        S, Phi, L, W = c.S, c.Phi, c.L, c.W

        # the pose over the whole grid (the plan's prediction) and at the checkpoints
        self.pose_S = np.einsum("di,kiv->kdv", m.pose_x, S)  # (N + 1, 6, nv)
        self.pose_Phi = np.einsum("di,kix->kdx", m.pose_x, Phi)
        self.ck = ck = checkpoints(self.starts)
        ends = self.starts[1:]
        self._end_in_ck = np.searchsorted(ck, ends)  # block ends are checkpoints
        self._Gq, self._Mq = self.pose_S[ck], self.pose_Phi[ck]
        self._Gr = np.einsum("di,kiv->kdv", m.rate_x, S[ends])
        self._Mr = np.einsum("di,kix->kdx", m.rate_x, Phi[ends])
        Ga = np.zeros((nb, 6, nv))
        sc = m.acc_u * m.input_scale
        for j in range(nb):
            Ga[j][:, j * nu : (j + 1) * nu] = sc
        self._Ga = Ga
        K = ck.size

        lim = dof_limits(geom, dt, 0.0)
        box = np.array([[lim[d].lo, lim[d].hi] for d in _DOFS])
        self.legs: LegLimits = leg_limits(geom, dt, params.margin)
        rates = np.array([lim[d].rate for d in _DOFS])
        accs = np.array([lim[d].accel for d in _DOFS])
        self.delta = np.asarray(delta, dtype=float).reshape(6)
        self.bound: LinearisationBound = linearisation_bound(geom, box, self.delta, rates, accs)
        self._len_lo = self.legs.lo + self.bound.length
        self._len_hi = self.legs.hi - self.bound.length

        # H = R' R: in w = R v the cost is 1/2 |w|^2 + (Ri' F x_0)' w, and DAQP, given a
        # diagonal Hessian, renews its constraint factor in O(rows n) instead of O(rows n^2)
        # (every row is premultiplied here once: the leg rows are J(qb) times fixed maps)
        R = np.linalg.cholesky(self.H).T
        self.Ri = Ri = np.linalg.solve(R, np.eye(nv))  # v = Ri w
        self._Ft = Ri.T @ self.F
        self._Gq_w = self._Gq @ Ri
        self._Gr_w = self._Gr @ Ri
        self._Ga_w = self._Ga @ Ri

        # fixed rows: input boxes, tilt at the checkpoints, tilt rate at block ends, input
        # rows, terminal
        tilt_rows = np.einsum("ri,kiv->krv", m.tilt_x, S[ck]).reshape(-1, nv)
        self._tilt_M = np.einsum("ri,kix->krx", m.tilt_x, Phi[ck]).reshape(-1, nx)
        trate_rows = np.einsum("ri,kiv->krv", m.tilt_rate_x, S[ends]).reshape(-1, nv)
        self._trate_M = np.einsum("ri,kix->krx", m.tilt_rate_x, Phi[ends]).reshape(-1, nx)
        in_rows = _input_rows(m.input_con, nb, nu)
        term = list(m.terminal)
        te_rows = S[N][term]
        self._te_M = Phi[N][term]
        blocks = [
            ("box", np.eye(nv)),
            ("len", 6 * K),
            ("trust", self._Gq.reshape(-1, nv)),
            ("vel", 6 * nb),
            ("acc", 6 * nb),
            ("tilt", tilt_rows),
            ("trate", trate_rows),
            ("input", in_rows),
            ("term", te_rows),
        ]
        sizes = [b if isinstance(b, int) else b.shape[0] for _, b in blocks]
        edges = np.cumsum([0, *sizes])
        self._sl = {
            name: slice(int(a), int(b))
            for (name, _), a, b in zip(blocks, edges[:-1], edges[1:], strict=True)
        }
        self.A_con = np.zeros((int(edges[-1]), nv))  # over w
        for name, b in blocks:
            if not isinstance(b, int):
                self.A_con[self._sl[name]] = b @ Ri
        mtot = int(edges[-1])
        self._hi = np.ones(mtot)
        self._lo = -np.ones(mtot)
        self._sense = np.zeros(mtot, dtype=np.int32)
        self._sense[self._sl["term"]] = _EQUALITY
        self._tilt_max, self._tilt_rate = float(tilt_max), float(tilt_rate)
        self._trim_tilt = np.zeros(2)
        self.max_iterations = int(max_iterations)
        self._daqp = None
        self._eye = np.eye(nv)
        self._L, self._W, self._Ad0 = L, W, None
        self._Ft_z: np.ndarray | None = None  # the gradient with a known future: on first use
        self._Lrows = self.A_con[self._sl["len"]].reshape(K, 6, nv)
        self._Vrows = self.A_con[self._sl["vel"]].reshape(nb, 6, nv)
        self._Arows = self.A_con[self._sl["acc"]].reshape(nb, 6, nv)

    @property
    def n_constraints(self) -> int:
        """Rows of the problem: simple bounds and general rows."""
        return self._hi.size

    def set_trim(self, trim_tilt: np.ndarray) -> None:
        """The trim's absolute roll and pitch tilt, rad (the tilt boxes are absolute)."""
        self._trim_tilt[:] = trim_tilt
        self._daqp = None

    def preview_gradient(self) -> np.ndarray:
        """The gradient map over ``z = [x_0 (references zeroed), r_0 .. r_(N-1)]``, ``r_j``
        the references held over prediction step ``j`` (a known future), in the ``w``
        variables: as the decoupled QP's ``preview_matrices``. Only the gradient changes:
        no reference drives a platform state, so every constraint map stays (built on the
        first call, a few milliseconds: :meth:`Mpc6Cueing.set_preview` calls it)."""
        if self._Ft_z is not None:
            return self._Ft_z
        m = self.model
        ref = []
        for c, ch in enumerate(m.channels):
            ref += [m.x_at[c] + i for i in ch.ref]
        Z, F = _reference_map(m, ref, self.T, self.N, self._L, self._W)
        self._ref = np.array(ref, dtype=np.int64)
        self._z = np.zeros(Z.shape[2])
        self._Ft_z = self.Ri.T @ F
        return self._Ft_z

    def solve(
        self,
        x0: np.ndarray,
        q_trim: np.ndarray,
        qb: np.ndarray,
        refs: np.ndarray | None = None,
    ) -> CoupledResult:
        """Solve from the (deviation) state ``x0``.

        Parameters
        ----------
        x0 : numpy.ndarray, shape ``(nx,)``
        q_trim : numpy.ndarray, shape ``(6,)``
            The trim's absolute pose (neutral plus the trim tilt), what ``x0`` deviates from.
        qb : numpy.ndarray, shape ``(1 + len(ck), 6)``
            The linearisation poses (absolute): now, then at each checkpoint.
        refs : numpy.ndarray, shape ``(N, 6)``, optional
            A known future: the references (deviations, in the state's order of the
            references) held over each prediction step; ``x0``'s references are then
            ignored.

        Returns
        -------
        CoupledResult
            ``inputs`` the plan's physical inputs per block, shape ``(blocks, nu)``.
        """
        sl, K = self._sl, self.ck.size
        Lb, Jb = batch_jacobian(self.geom, qb)
        Jc, Lc = Jb[1:], Lb[1:]
        hi, lo = self._hi, self._lo
        # lengths: l(qb) + J (q_free + G v - qb) within the tightened limits
        q_free = q_trim + self._Mq @ x0  # (K, 6)
        dq = qb[1:] - q_free
        off = Lc - np.matmul(Jc, dq[:, :, None])[:, :, 0]
        np.matmul(Jc, self._Gq_w, out=self._Lrows)
        hi[sl["len"]] = (self._len_hi - off).ravel()
        lo[sl["len"]] = (self._len_lo - off).ravel()
        # trust region about qb
        d = dq.ravel()
        dl = np.tile(self.delta, K)
        hi[sl["trust"]] = d + dl
        lo[sl["trust"]] = d - dl
        # leg velocities at the block ends, accelerations per block at its start pose
        Je = Jc[self._end_in_ck]
        np.matmul(Je, self._Gr_w, out=self._Vrows)
        voff = np.matmul(Je, (self._Mr @ x0)[:, :, None]).ravel()
        v = self.legs.rate
        hi[sl["vel"]] = v - voff
        lo[sl["vel"]] = -v - voff
        Js = np.concatenate([Jb[:1], Je[:-1]])
        np.matmul(Js, self._Ga_w, out=self._Arows)
        hi[sl["acc"]] = self.legs.accel
        lo[sl["acc"]] = -self.legs.accel
        # tilt and tilt rate (absolute), terminal rest
        t = (self._tilt_M @ x0).reshape(K, 2) + self._trim_tilt
        hi[sl["tilt"]] = (self._tilt_max - t).ravel()
        lo[sl["tilt"]] = (-self._tilt_max - t).ravel()
        tr = self._trate_M @ x0
        hi[sl["trate"]] = self._tilt_rate - tr
        lo[sl["trate"]] = -self._tilt_rate - tr
        te = self._te_M @ x0
        hi[sl["term"]] = -te
        lo[sl["term"]] = -te
        if refs is None:
            f = self._Ft @ x0
        else:
            Fz, z = self.preview_gradient(), self._z
            z[: self.nx] = x0
            z[self._ref] = 0.0
            z[self.nx :] = np.ravel(refs)
            f = Fz @ z
        A = self.A_con
        if self._daqp is None:
            dq_ = daqp.Model()
            flag, _ = dq_.setup(self._eye, f, A, hi, lo, self._sense)
            if flag < 0:
                return CoupledResult(False, np.zeros((self.nb, self.nu)), 0, int(flag))
            dq_.settings = {"iter_limit": self.max_iterations}
            self._daqp = dq_
        else:
            self._daqp.update(f=f, A=A, bupper=hi, blower=lo)
        w, _, flag, info = self._daqp.solve()
        it = int(info["iterations"])
        ok = flag >= 1 and bool(np.isfinite(w).all())
        if not ok:
            self._daqp = None  # a clean working set next time
            return CoupledResult(False, np.zeros((self.nb, self.nu)), it, int(flag))
        u = (self.Ri @ np.asarray(w)).reshape(self.nb, self.nu) * self.model.input_scale
        return CoupledResult(True, u, it, int(flag))

    def scaled(self, inputs: np.ndarray) -> np.ndarray:
        """The scaled variables ``v`` of a plan's physical inputs (blocks, nu)."""
        return (np.asarray(inputs) / self.model.input_scale).ravel()

    def plan_poses(self, x0: np.ndarray, q_trim: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Absolute poses along a plan over the prediction grid, shape ``(N + 1, 6)``."""
        v = self.scaled(inputs)
        # einsum, not matmul: numpy hands a contiguous stack to one BLAS gemv, which at this
        # size OpenBLAS runs on threads whose spinning then delays the loop (measured)
        return (
            q_trim
            + np.einsum("kdx,x->kd", self.pose_Phi, x0)
            + np.einsum("kdv,v->kd", self.pose_S, v)
        )
