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

from washout_sim.cueing.base import MAX_BODY_RATE, MOTION_RECORD_FIELDS, CueingAlgorithm
from washout_sim.cueing.mpc.algorithm import (
    MAX_SPECIFIC_FORCE,
    MPC_LAYOUT,
    _faulty,
    _faulty_values,
)
from washout_sim.cueing.mpc.coupled_params import Mpc6Params
from washout_sim.cueing.mpc.coupled_qp import CoupledQP
from washout_sim.cueing.mpc.model import trim_state
from washout_sim.cueing.mpc.qp import zoh
from washout_sim.maths.frames import G
from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["Mpc6Cueing"]


class Mpc6Cueing(CueingAlgorithm):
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
    >>> mpc.reset(np.array([0.0, 0.0, -G]), np.zeros(3))
    True
    >>> mpc.step(np.array([0.0, 0.0, -G]), np.zeros(3))
    False
    >>> float(np.abs(mpc.view()["position_B"]).max())
    0.0
    """

    name = "mpc6"
    uses_preview = True
    layout = MPC_LAYOUT
    record_fields = (
        *MOTION_RECORD_FIELDS,
        ("solver_iterations", "solver_iterations"),
        ("solver_failed", "solver_failed"),
    )

    def __init__(self, params: Mpc6Params, dt: float, geometry: PlatformGeometry) -> None:
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive and finite (got {dt})")
        self.params = params
        self.dt = dt
        self.geometry = geometry
        self.n_sub = max(1, round(params.step_s / dt))
        T = self.n_sub * dt
        n_steps = max(params.blocks, round(params.horizon_s / T))
        self.solve_every = max(1, round(1.0 / (params.solve_rate_hz * dt)))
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
        self.out = self.layout.zeros()
        v = self.layout.view(self.out)
        self._v = {name: v[name] for name in self.layout.names if self.layout.shape(name)}
        self._i_iter = self.layout.at("solver_iterations")
        self._i_failed = self.layout.at("solver_failed")
        self._f0 = np.array([0.0, 0.0, -G])
        self._w0 = np.zeros(3)
        self._k = 0
        self._events: list[tuple[int, str, str]] = []
        self._preview: np.ndarray | None = None  # cumulative sums of the known cues
        self.reset()

    def set_preview(self, f_A: np.ndarray | None, w_A: np.ndarray | None = None) -> None:
        """Know the aircraft's cues ahead (a replay), or forget them (``None``): as
        :meth:`MpcCueing.set_preview` (row ``k`` the sample of step ``k`` after
        :meth:`reset`; each prediction step's reference is the cue's mean over it; beyond
        the last row the last holds; a faulty row is level flight)."""
        if f_A is None:
            self._preview = None
            return
        f = np.array(f_A, dtype=float).reshape(-1, 3)
        w = np.array(w_A, dtype=float).reshape(-1, 3)
        if f.shape != w.shape or f.shape[0] == 0:
            raise ValueError(f"f_A and w_A must both be (n, 3), n > 0; got {f.shape}, {w.shape}")
        rows = np.column_stack([f, w])
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(rows).all(axis=1)
            bad |= np.abs(np.nan_to_num(w)).max(axis=1) > MAX_BODY_RATE
            bad |= np.abs(np.nan_to_num(f)).max(axis=1) > MAX_SPECIFIC_FORCE
        rows[bad] = (0.0, 0.0, -G, 0.0, 0.0, 0.0)
        rows = rows[:, [0, 4, 1, 3, 2, 5]]  # the references' order: f_x, q, f_y, p, f_z, r
        n_ahead = self.qp.N * self.n_sub
        rows = np.vstack([rows, np.repeat(rows[-1:], n_ahead + 1, axis=0)])
        self._preview = np.vstack([np.zeros((1, 6)), np.cumsum(rows, axis=0)])
        self._preview_starts = np.arange(self.qp.N) * self.n_sub
        self.qp.preview_gradient()  # now, not in the first step that solves

    def _preview_refs(self, k: int) -> np.ndarray:
        """The references over the horizon from step ``k`` (deviations), ``(N, 6)``."""
        cs = self._preview
        last = cs.shape[0] - 1 - self.n_sub
        lo = np.minimum(k + self._preview_starts, last)
        m = (cs[lo + self.n_sub] - cs[lo]) / self.n_sub
        f0, w0 = self._f0, self._w0
        m -= (f0[0], w0[1], f0[1], w0[0], f0[2], w0[2])
        return m

    # -- state ------------------------------------------------------------------------------
    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool:
        """Back to neutral, or to the steady state of the sample held (as the decoupled MPC:
        each pair tilted to give the sustained specific force, within the tilt limits)."""
        self._k = 0
        self._events.clear()
        at_sample = False
        self._f0[:] = (0.0, 0.0, -G)
        self._w0[:] = 0.0
        if f_A is not None:
            f = np.array(f_A, dtype=float).reshape(3)
            w = np.zeros(3) if w_A is None else np.array(w_A, dtype=float).reshape(3)
            if not _faulty(f, w):
                self._f0[:], self._w0[:] = f, w
                at_sample = True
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
        s = float(scale)
        if not s > 0.0:
            s = 0.0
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
        """Advance one loop step; writes :attr:`out`.

        Returns
        -------
        bool
            ``input_fault``: the sample was replaced by level flight.
        """
        f0, w0 = self._f0, self._w0
        try:
            fx, fy, fz = float(f_A[0]), float(f_A[1]), float(f_A[2])
            p, q, r = float(w_A[0]), float(w_A[1]), float(w_A[2])
            fault = _faulty_values(fx, fy, fz, p, q, r)
        except (TypeError, ValueError, IndexError, OverflowError):
            fault = True
        if fault:
            fx, fy, fz, p, q, r = 0.0, 0.0, -G, 0.0, 0.0, 0.0
        refs = self._refs
        refs[:] = (fx - f0[0], q - w0[1], fy - f0[1], p - w0[0], fz - f0[2], r - w0[2])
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
                why = "iteration cap reached" if res.exitflag == -4 else "no solution"
                self._events.append(
                    (
                        k,
                        "mpc_solve_failed",
                        f"{why} (DAQP exit flag {res.exitflag}, {res.iterations} iterations);"
                        " previous plan kept",
                    )
                )
        j = int(np.searchsorted(self.block_end, self.age, side="right"))
        if j < self.block_end.size:
            self.u[:] = self.plan[j]
        else:
            self.u[:] = 0.0
        np.dot(self.Ad, self.x, out=self._xn)
        np.dot(self.Bd, self.u, out=self._bu)
        np.add(self._xn, self._bu, out=self.x)
        self.age += 1
        self._write(iterations, failed)
        self._k = k + 1
        return fault

    def take_events(self) -> list[tuple[int, str, str]]:
        """The solver's events since the last call: ``(step index, kind, detail)``."""
        out = self._events
        self._events = []
        return out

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
