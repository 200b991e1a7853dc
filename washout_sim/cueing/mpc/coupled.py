"""The coupled MPC: six degrees of freedom planned together against the actuators' limits.

Per loop step (:meth:`Mpc6Cueing.step`):

1. the references, as the decoupled MPC's (:mod:`washout_sim.cueing.mpc.algorithm`): the
   aircraft cue as a deviation from the trim sample;
2. when a solve is due (``solve_rate_hz``, whole loop steps), one QP over all six DOF
   (:class:`~washout_sim.cueing.mpc.coupled_qp.CoupledQP`), its leg rows linearised about
   the previous plan's poses shifted to now (at the checkpoints; the first solve, and one
   after a failure, about the present pose held), so the linearisation is renewed at each
   solve along the prediction;
3. the plan's input of this step drives the stacked model one loop step (exact for the
   held input); the command is the model's platform state at the end of the step.

A replay may give the future (:meth:`Mpc6Cueing.set_preview`, ``replay --preview``): the
references over the horizon are then the known cue's mean over each prediction step.

A failed solve keeps the previous plan (it ends at rest, beyond it the inputs are zero)
and says so in an ``mpc_solve_failed`` event. Faulty input is level flight, flagged
``input_fault``, as in the decoupled MPC. The platform's limiter and guard behind the
algorithm are unchanged: safety never depends on the solver.
"""

from __future__ import annotations

import math

import numpy as np

from washout_sim.cueing.mpc.algorithm import MpcBase, _limit_scale, _plan_input
from washout_sim.cueing.mpc.coupled_params import Mpc6Params
from washout_sim.cueing.mpc.coupled_qp import CoupledQP
from washout_sim.cueing.mpc.model import trim_state
from washout_sim.cueing.mpc.qp import zoh
from washout_sim.maths.frames import G
from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["Mpc6Cueing"]


class Mpc6Cueing(MpcBase):
    """Coupled model predictive motion cueing (module docstring).

    Parameters
    ----------
    params : Mpc6Params
    dt : float
        Loop step, s.
    geometry : PlatformGeometry

    Attributes
    ----------
    qp : CoupledQP
    n_sub : int
        Loop steps per prediction step.
    solve_every : int
        Loop steps per solve.

    Examples
    --------
    >>> from washout_sim.cueing.mpc.coupled_params import MPC6_PRESETS
    >>> from washout_sim.platform import load_platform
    >>> mpc = Mpc6Cueing(MPC6_PRESETS["mpc6"], 1 / 120, load_platform("default"))
    >>> f_A = np.array([1.0, 0.0, -G])  # a sustained surge cue, held from the start
    >>> mpc.reset(f_A, np.zeros(3)), mpc.step(f_A, np.zeros(3))  # no input fault
    (True, False)
    >>> pitch = float(mpc.view()["attitude"][1])  # tilted to give it, not moved
    >>> round(pitch, 4), round(math.asin(1.0 / G), 4), float(mpc.view()["position_B"][0])
    (0.1021, 0.1021, 0.0)
    """

    name = "mpc6"

    def __init__(self, params: Mpc6Params, dt: float, geometry: PlatformGeometry) -> None:
        T, n_steps = self._setup(params, dt, geometry)
        dt = self.dt
        core = params.core
        t = math.radians(params.trust_deg)
        self.qp = qp = CoupledQP(
            core,
            geometry,
            dt,
            T,
            n_steps,
            params.blocks,
            params.max_iterations,
            np.array([params.trust_m] * 3 + [t] * 3),
            math.radians(params.tilt.max_deg),
            params.tilt_rate_limit_rad_s,
        )
        m = qp.model
        self.model = m
        self.Ad, self.Bd = zoh(m.A, m.B, dt)
        nx = m.A.shape[0]
        self.x = np.zeros(nx)
        self.trim = np.zeros(nx)
        self.kin = np.array(m.kinematic, dtype=np.int64)
        self.block_end = (qp.starts[1:] * self.n_sub).astype(np.int64)
        self.plan = np.zeros((qp.nb, qp.nu))
        self.u = np.zeros(qp.nu)
        self.age = 0
        self.q_trim = geometry.neutral_pose.copy()
        self._pred: np.ndarray | None = None  # absolute poses along the plan, (N + 1, 6)
        self._grid = np.arange(qp.N + 1, dtype=float)
        self._at = np.concatenate([[0.0], qp.ck.astype(float)])  # now, then the checkpoints
        self._qb = np.zeros((self._at.size, 6))
        ref = {}
        for c, ch in enumerate(m.channels):
            ref[ch.name] = [m.x_at[c] + i for i in ch.ref]
        # the references' state indices, in the order step() sets them
        self._ref_idx = np.array(
            [*ref["surge_pitch"], *ref["sway_roll"], *ref["heave"], *ref["yaw"]], dtype=np.int64
        )
        self._refs = np.zeros(self._ref_idx.size)
        ix = m.index
        self._i = {
            "pos": [ix("surge_pitch", "pos"), ix("sway_roll", "pos"), ix("heave", "pos")],
            "vel": [ix("surge_pitch", "vel"), ix("sway_roll", "vel"), ix("heave", "vel")],
            "tilt": [ix("sway_roll", "tilt"), ix("surge_pitch", "tilt")],
            "tilt_rate": [ix("sway_roll", "tilt_rate"), ix("surge_pitch", "tilt_rate")],
            "rot": [ix("sway_roll", "rot"), ix("surge_pitch", "rot"), ix("yaw", "pos")],
            "rot_rate": [
                ix("sway_roll", "rot_rate"),
                ix("surge_pitch", "rot_rate"),
                ix("yaw", "vel"),
            ],
        }
        self._i = {k: np.array(v, dtype=np.int64) for k, v in self._i.items()}
        self._i_acc = np.array([m.u_at[0], m.u_at[1], m.u_at[2]], dtype=np.int64)
        self._abs = np.zeros(nx)
        self._xn = np.zeros(nx)
        self._bu = np.zeros(nx)
        self._setup_buffers()
        self.reset()

    def set_preview(self, f_A: np.ndarray | None, w_A: np.ndarray | None = None) -> None:
        """Know the aircraft's cues ahead (a replay), or forget them (``None``): as
        :meth:`MpcCueing.set_preview` (row ``k`` the sample of step ``k`` after
        :meth:`reset`; each prediction step's reference is the cue's mean over it; beyond
        the last row the last holds; a faulty row is level flight)."""
        if f_A is None:
            self._preview = None
            return
        rows = self._preview_rows(f_A, w_A)
        rows = rows[:, [0, 4, 1, 3, 2, 5]]  # the references' order: f_x, q, f_y, p, f_z, r
        self._store_preview(rows, self.qp.N)
        self.qp.preview_gradient()  # now, not in the first step that solves

    def _preview_refs(self, k: int) -> np.ndarray:
        """The references over the horizon from step ``k`` (deviations), ``(N, 6)``."""
        m = self._preview_means(k)
        f0, w0 = self._f0, self._w0
        m -= (f0[0], w0[1], f0[1], w0[0], f0[2], w0[2])
        return m

    # -- state ------------------------------------------------------------------------------
    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool:
        """Back to neutral, or to the steady state of the sample held (as the decoupled MPC:
        each pair tilted to give the sustained specific force, within the tilt limits)."""
        at_sample = self._reset_sample(f_A, w_A)
        f_dev = self._f0 + (0.0, 0.0, G)
        m = self.model
        self.trim[:] = 0.0
        for c, (ch, fd) in enumerate(zip(m.channels, (f_dev[0], f_dev[1], 0.0, 0.0), strict=True)):
            ts = trim_state(ch, float(fd))
            self.trim[m.x_at[c] : m.x_at[c] + ts.size] = ts
        self.q_trim[:] = self.geometry.neutral_pose + m.pose_x @ self.trim
        self.qp.set_trim(m.tilt_x @ self.trim)
        self.x[:] = 0.0
        self.plan[:] = 0.0
        self.u[:] = 0.0
        self.age = 0
        self._pred = None
        self._write(0, False)
        return at_sample

    def apply_limit(self, scale: float) -> None:
        """Anti-windup: the platform state, the plan and its predicted poses scaled towards
        neutral by ``scale`` (NaN counts as 0; ``scale >= 1`` changes nothing)."""
        s = _limit_scale(scale)
        if s >= 1.0:
            return
        k = self.kin
        self.x[k] = s * (self.trim[k] + self.x[k]) - self.trim[k]
        self.plan *= s
        if self._pred is not None:
            q0 = self.geometry.neutral_pose
            self._pred[:] = q0 + s * (self._pred - q0)

    # -- online -----------------------------------------------------------------------------
    def _linearisation_poses(self) -> np.ndarray:
        """The previous plan's poses shifted to now (at now and each checkpoint), or, with
        none, the present pose held."""
        qb = self._qb
        if self._pred is None:
            qb[:] = self.q_trim + self.model.pose_x @ self.x
            return qb
        at = self._at + self.age / self.n_sub
        for d in range(6):
            qb[:, d] = np.interp(at, self._grid, self._pred[:, d])
        return qb

    def step(self, f_A: np.ndarray, w_A: np.ndarray) -> bool:
        """Advance one loop step; writes :attr:`out`; returns ``input_fault`` (as
        :meth:`MpcCueing.step`)."""
        fault, fx, fy, fz, p, q, r = self._deviations(f_A, w_A)
        refs = self._refs
        refs[:] = (fx, q, fy, p, fz, r)
        self.x[self._ref_idx] = refs
        k = self._k
        iterations, failed = 0, False
        if k % self.solve_every == 0:
            qb = self._linearisation_poses()
            ahead = None if self._preview is None else self._preview_refs(k)
            res = self.qp.solve(self.x, self.q_trim, qb, ahead)
            iterations = res.iterations
            if res.ok:
                self.plan[:] = res.inputs
                self.age = 0
                self._pred = self.qp.plan_poses(self.x, self.q_trim, self.plan)
            else:
                failed = True
                self._solve_failed(k, res)
        _plan_input(self.block_end, self.age, self.plan, self.u)
        np.dot(self.Ad, self.x, out=self._xn)
        np.dot(self.Bd, self.u, out=self._bu)
        np.add(self._xn, self._bu, out=self.x)
        self.age += 1
        self._write(iterations, failed)
        self._k = k + 1
        return fault

    def _write(self, iterations: int, failed: bool) -> None:
        a = self._abs
        np.add(self.trim, self.x, out=a)  # into buffers: the loop step allocates nothing here
        i, v = self._i, self._v
        np.take(a, i["pos"], out=v["position_B"])
        np.take(a, i["vel"], out=v["velocity_B"])
        np.take(self.u, self._i_acc, out=v["acceleration_B"])
        np.take(a, i["tilt"], out=v["tilt"])
        np.take(a, i["tilt_rate"], out=v["tilt_rate"])
        np.take(a, i["rot"], out=v["attitude_rot"])
        np.take(a, i["rot"], out=v["attitude"])
        v["attitude"][:2] += v["tilt"]
        np.take(a, i["rot_rate"], out=v["attitude_rate"])
        v["attitude_rate"][:2] += v["tilt_rate"]
        self.out[self._i_iter] = iterations
        self.out[self._i_failed] = 1.0 if failed else 0.0
