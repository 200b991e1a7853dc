"""MPC motion cueing: the perceived cue error minimised over a horizon, the workspace hard.

Per loop step (:meth:`MpcCueing.step`), for each channel of :mod:`washout_sim.cueing.mpc.model`:

1. the references: the aircraft cue on the channel's axes, as a deviation from the sample
   the run started at (the trim, :meth:`MpcCueing.reset`); with a known future
   (:meth:`MpcCueing.set_preview`, a replay's) also its mean over each prediction step of
   the horizon;
2. when the channel's solve is due, a QP (:class:`~washout_sim.cueing.mpc.qp.CondensedQP`) from
   its model state gives a new plan: inputs over the horizon, in blocks. The channels'
   solves are spread over the loop steps: with ``n`` loop steps per solve, channel ``c``
   solves at the steps ``k`` with ``k = floor(c n / 4) (mod n)`` (at most one or two QPs
   a step instead of four every ``n`` steps; the first solve of a channel may come up to
   ``n - 1`` steps after the start);
3. the plan's input of this step drives the channel's model one loop step (exact for the
   held input), and the command is the model's platform state at the end of the step
   (its acceleration: the input).

A failed solve (infeasible, or the iteration cap reached) keeps the previous plan: the
model runs on along it (it is the plan shifted by the time since it was made), and an
event ``mpc_solve_failed`` says so (:meth:`MpcCueing.take_events`). Every plan ends at rest
inside its boxes (terminal constraint), and beyond its horizon the inputs are zero, so a
kept plan is safe however long solves keep failing. Nothing recorded depends on time:
the only solver cap is an iteration count.

Faulty input: a sample with a non-finite element, a body rate beyond
:data:`~washout_sim.cueing.base.MAX_BODY_RATE` or a specific force beyond
:data:`MAX_SPECIFIC_FORCE` is replaced by level flight (the cueing keeps running, towards
the level-flight cue) and flagged ``input_fault``. The platform's limiter and guard behind
the algorithm are unchanged: safety never depends on the solver.
"""

from __future__ import annotations

import math

import numpy as np

from washout_sim.cueing.base import MAX_BODY_RATE, MOTION_RECORD_FIELDS, CueingAlgorithm
from washout_sim.cueing.mpc.model import CHANNELS, ChannelModel, build_channels, trim_state
from washout_sim.cueing.mpc.params import MpcParams
from washout_sim.cueing.mpc.qp import CondensedQP, zoh
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import G
from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["MAX_SPECIFIC_FORCE", "MPC_LAYOUT", "MpcCueing"]

#: Specific force above this (m/s^2, about 100 g) at the pilot's head is a faulty sample.
MAX_SPECIFIC_FORCE = 1000.0

#: The output buffer of :class:`MpcCueing`.
MPC_LAYOUT = Layout(
    "mpc",
    [
        ("position_B", 3),  # m, displacement of {P} from neutral in {B} (z down)
        ("attitude", 3),  # rad, roll, pitch, yaw: tilt + rotational part
        ("velocity_B", 3),  # m/s
        ("acceleration_B", 3),  # m/s^2, the planned input of the step
        ("attitude_rate", 3),  # rad/s, Euler-angle rates
        ("attitude_rot", 3),  # rad, the rotational part (roll, pitch; yaw all of it)
        ("tilt", 2),  # rad, tilt coordination (roll, pitch)
        ("tilt_rate", 2),  # rad/s
        ("solver_iterations", ()),  # DAQP iterations of this step's solves (0: none)
        ("solver_failed", ()),  # 1 when a solve of this step failed (previous plan kept)
    ],
)


class MpcBase(CueingAlgorithm):
    """The plumbing both MPCs share (:class:`MpcCueing`, the coupled
    :class:`~washout_sim.cueing.mpc.coupled.Mpc6Cueing`): the loop step and the horizon
    from the parameters, the output buffer, the trim sample, the solver's events and the
    known future's running sums. A subclass builds its model and QP(s) in ``__init__``
    between :meth:`_setup` and :meth:`_setup_buffers`, then calls :meth:`reset`.
    """

    uses_preview = True
    layout = MPC_LAYOUT
    record_fields = (
        *MOTION_RECORD_FIELDS,
        ("solver_iterations", "solver_iterations"),
        ("solver_failed", "solver_failed"),
    )

    def _setup(self, params, dt: float, geometry: PlatformGeometry) -> tuple[float, int]:
        """Check ``dt``, set the parameters, ``n_sub`` and ``solve_every``.

        Returns
        -------
        tuple of (float, int)
            The prediction step ``T`` (s) and the number of prediction steps.
        """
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
        return T, n_steps

    def _setup_buffers(self) -> None:
        """The output buffer and its views, the trim sample, the events, no preview."""
        self.out = self.layout.zeros()
        v = self.layout.view(self.out)
        self._v = {name: v[name] for name in self.layout.names if self.layout.shape(name)}
        self._i_iter = self.layout.at("solver_iterations")
        self._i_failed = self.layout.at("solver_failed")
        self._f0 = np.array([0.0, 0.0, -G])  # the trim sample
        self._w0 = np.zeros(3)
        self._k = 0
        self._events: list[tuple[int, str, str]] = []
        self._preview: np.ndarray | None = None  # cumulative sums of the known cues

    @staticmethod
    def _preview_rows(f_A: np.ndarray, w_A: np.ndarray) -> np.ndarray:
        """The known samples as ``(n, 6)`` rows ``f, w``, a faulty row level flight."""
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
        return rows

    def _store_preview(self, rows: np.ndarray, n_steps: int) -> None:
        """Keep the running sums of ``rows``, the last held beyond them over the horizon."""
        n_ahead = n_steps * self.n_sub
        rows = np.vstack([rows, np.repeat(rows[-1:], n_ahead + 1, axis=0)])
        self._preview = np.vstack([np.zeros((1, 6)), np.cumsum(rows, axis=0)])
        self._preview_starts = np.arange(n_steps) * self.n_sub

    def _preview_means(self, k: int) -> np.ndarray:
        """The known cues' mean over each prediction step from step ``k``, ``(N, 6)``."""
        cs = self._preview
        last = cs.shape[0] - 1 - self.n_sub
        lo = np.minimum(k + self._preview_starts, last)
        return (cs[lo + self.n_sub] - cs[lo]) / self.n_sub

    def _reset_sample(self, f_A: np.ndarray | None, w_A: np.ndarray | None) -> bool:
        """Step count and events cleared, the trim sample ``f_A``, ``w_A`` (level flight
        when none or faulty); whether it is the sample."""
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
        return at_sample

    def _deviations(
        self, f_A: np.ndarray, w_A: np.ndarray
    ) -> tuple[bool, float, float, float, float, float, float]:
        """A loop step's sample less the trim sample, ``(fault, fx, fy, fz, p, q, r)``: the
        references of this step (a faulty sample is level flight, :func:`_read_sample`)."""
        f0, w0 = self._f0, self._w0
        fault, fx, fy, fz, p, q, r = _read_sample(f_A, w_A)
        return fault, fx - f0[0], fy - f0[1], fz - f0[2], p - w0[0], q - w0[1], r - w0[2]

    def _solve_failed(self, k: int, res, who: str = "") -> None:
        """Say that step ``k``'s solve ``res`` failed (``who``: the channel, if any)."""
        why = "iteration cap reached" if res.exitflag == -4 else "no solution"
        self._events.append(
            (
                k,
                "mpc_solve_failed",
                f"{who}{why} (DAQP exit flag {res.exitflag}, {res.iterations} iterations);"
                " previous plan kept",
            )
        )

    def take_events(self) -> list[tuple[int, str, str]]:
        """The solver's events since the last call: ``(step index, kind, detail)``."""
        out = self._events
        self._events = []
        return out


def _limit_scale(scale: float) -> float:
    """The limiter's scale as anti-windup takes it: NaN and below 0 count as 0."""
    s = float(scale)
    if not s > 0.0:
        s = 0.0
    return s


def _plan_input(block_end: np.ndarray, age: int, plan: np.ndarray, u: np.ndarray) -> None:
    """Into ``u``: the input of a plan ``age`` loop steps old (zero beyond its horizon)."""
    j = int(np.searchsorted(block_end, age, side="right"))
    if j < block_end.size:
        u[:] = plan[j]
    else:
        u[:] = 0.0  # beyond the horizon: the plan ended at rest


class _Channel:
    """One channel's model state, QP and current plan."""

    def __init__(self, model: ChannelModel, qp: CondensedQP, dt: float, n_sub: int) -> None:
        self.model = model
        self.qp = qp
        self.Ad, self.Bd = zoh(model.A, model.B, dt)
        nx, nu = model.B.shape
        self.x = np.zeros(nx)  # deviation from the trim
        self.trim = np.zeros(nx)  # the trim's absolute platform state
        self.kin = np.array(model.kinematic, dtype=np.int64)
        # the last loop step (exclusive) of each plan block, counted from the solve
        self.block_end = (qp.starts[1:] * n_sub).astype(np.int64)
        self.plan = np.zeros((qp.nb, nu))
        self.age = 0  # loop steps since the plan was made
        self.u = np.zeros(nu)

    def reset(self, trim: np.ndarray) -> None:
        self.trim[:] = trim
        self.x[:] = 0.0
        self.plan[:] = 0.0
        self.age = 0
        self.u[:] = 0.0
        self.qp.set_offsets(self.model.con_C @ trim)

    def input_now(self) -> np.ndarray:
        _plan_input(self.block_end, self.age, self.plan, self.u)
        return self.u

    def advance(self) -> None:
        self.x[:] = self.Ad @ self.x + self.Bd @ self.u
        self.age += 1

    def absolute(self, state: str) -> float:
        i = self.model.index(state)
        return float(self.trim[i] + self.x[i])


class MpcCueing(MpcBase):
    """Model predictive motion cueing (module docstring; model in :mod:`.model`).

    Parameters
    ----------
    params : MpcParams
    dt : float
        Loop step, s.
    geometry : PlatformGeometry
        The platform: its limits give the hard constraints.

    Attributes
    ----------
    n_sub : int
        Loop steps per prediction step (``step_s`` rounded, at least 1).
    solve_every : int
        Loop steps per solve of a channel (``1 / solve_rate_hz`` rounded, at least 1).
    channels : tuple
        The channels' models and QPs (``channels[i].model``, ``.qp``), in
        :data:`~washout_sim.cueing.mpc.model.CHANNELS` order.

    Examples
    --------
    >>> from washout_sim.cueing.mpc.params import MPC_PRESETS
    >>> from washout_sim.platform import load_platform
    >>> mpc = MpcCueing(MPC_PRESETS["mpc"], 1 / 120, load_platform("default"))
    >>> mpc.reset(np.array([0.0, 0.0, -G]), np.zeros(3))
    True
    >>> mpc.step(np.array([0.0, 0.0, -G]), np.zeros(3))  # level flight: no fault, no motion
    False
    >>> float(np.abs(mpc.view()["position_B"]).max())
    0.0
    """

    name = "mpc"

    def __init__(self, params: MpcParams, dt: float, geometry: PlatformGeometry) -> None:
        T, n_steps = self._setup(params, dt, geometry)
        dt = self.dt
        models = build_channels(params, geometry, dt)
        self.channels = tuple(
            _Channel(
                m, CondensedQP(m, T, n_steps, params.blocks, params.max_iterations), dt, self.n_sub
            )  # fmt: skip
            for m in models
        )
        assert tuple(c.model.name for c in self.channels) == CHANNELS
        n = self.solve_every
        self._phase = tuple((c * n) // len(CHANNELS) for c in range(len(CHANNELS)))
        self._setup_buffers()
        self.reset()

    def set_preview(self, f_A: np.ndarray | None, w_A: np.ndarray | None = None) -> None:
        """Know the aircraft's cues ahead (a replay), or forget them (``None``).

        Row ``k`` is the sample of step ``k`` after :meth:`reset` (the loop's first sample is
        row 0). The QP then takes, instead of a held or decaying reference, the cue's mean over
        each prediction step of the horizon (:meth:`CondensedQP.solve_preview`); beyond the
        last row the last sample holds. A faulty row is level flight, as in :meth:`step`.
        """
        if f_A is None:
            self._preview = None
            return
        self._store_preview(self._preview_rows(f_A, w_A), self.channels[0].qp.N)
        for ch in self.channels:
            ch.qp.preview_matrices()  # now, not in the first step that solves

    def _preview_refs(self, k: int) -> tuple[np.ndarray, ...]:
        """Each channel's references over the horizon from step ``k`` (deviations)."""
        m = self._preview_means(k)
        m[:, :3] -= self._f0
        m[:, 3:] -= self._w0
        return (m[:, [0, 4]], m[:, [1, 3]], m[:, [2]], m[:, [5]])

    # -- state ------------------------------------------------------------------------------
    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool:
        """Back to neutral, or to the steady state of the sample ``f_A``, ``w_A`` held.

        The steady state of a held sample: the platform at rest, each pair tilted so that
        gravity gives the sample's sustained specific force (within the tilt limits), the
        references and every filter at zero deviation from that sample. Holding it from
        the first step then gives a zero QP gradient, hence a zero plan: no motion at all.

        Returns
        -------
        bool
            Whether the state is that of the sample (False: neutral, no or a faulty sample).
        """
        at_sample = self._reset_sample(f_A, w_A)
        f_dev = self._f0 + (0.0, 0.0, G)
        for ch, fd in zip(self.channels, (f_dev[0], f_dev[1], 0.0, 0.0), strict=True):
            ch.reset(trim_state(ch.model, float(fd)))
        self._write(0, False)
        return at_sample

    def apply_limit(self, scale: float) -> None:
        """Anti-windup: scale the platform state and the plan towards neutral.

        The limiter scaled this step's commanded deviation from neutral by ``scale``: the
        model's absolute platform state (positions, velocities, angles, rates, tilt
        included) and its plan are scaled by it, so the next steps continue from where the
        platform was taken (a scaled feasible plan stays feasible: every box contains
        neutral). The perception filters keep their memory (what was felt was felt).
        NaN counts as 0; ``scale >= 1`` changes nothing.
        """
        s = _limit_scale(scale)
        if s >= 1.0:
            return
        for ch in self.channels:
            k = ch.kin
            ch.x[k] = s * (ch.trim[k] + ch.x[k]) - ch.trim[k]
            ch.plan *= s

    # -- online -----------------------------------------------------------------------------
    def step(self, f_A: np.ndarray, w_A: np.ndarray) -> bool:
        """Advance one loop step; writes :attr:`out` (module docstring).

        Returns
        -------
        bool
            ``input_fault``: the sample was replaced by level flight.
        """
        fault, fx, fy, fz, p, q, r = self._deviations(f_A, w_A)
        refs = ((fx, q), (fy, p), (fz,), (r,))
        k = self._k
        iterations, failed = 0, False
        ahead = None
        for c, (ch, ref) in enumerate(zip(self.channels, refs, strict=True)):
            for i, value in zip(ch.model.ref, ref, strict=True):
                ch.x[i] = value
            if (k - self._phase[c]) % self.solve_every == 0:
                if self._preview is None:
                    res = ch.qp.solve(ch.x)
                else:
                    if ahead is None:
                        ahead = self._preview_refs(k)
                    res = ch.qp.solve_preview(ch.x, ahead[c])
                iterations += res.iterations
                if res.ok:
                    ch.plan[:] = res.inputs
                    ch.age = 0
                else:
                    failed = True
                    self._solve_failed(k, res, f"{ch.model.name}: ")
            ch.input_now()
            ch.advance()
        self._write(iterations, failed)
        self._k = k + 1
        return fault

    def _write(self, iterations: int, failed: bool) -> None:
        sp, sr, hv, yw = self.channels
        v = self._v
        v["position_B"][:] = (sp.absolute("pos"), sr.absolute("pos"), hv.absolute("pos"))
        v["velocity_B"][:] = (sp.absolute("vel"), sr.absolute("vel"), hv.absolute("vel"))
        v["acceleration_B"][:] = (sp.u[0], sr.u[0], hv.u[0])
        tilt = (sr.absolute("tilt"), sp.absolute("tilt"))
        tilt_rate = (sr.absolute("tilt_rate"), sp.absolute("tilt_rate"))
        rot = (sr.absolute("rot"), sp.absolute("rot"), yw.absolute("pos"))
        rot_rate = (sr.absolute("rot_rate"), sp.absolute("rot_rate"), yw.absolute("vel"))
        v["tilt"][:] = tilt
        v["tilt_rate"][:] = tilt_rate
        v["attitude_rot"][:] = rot
        v["attitude"][:] = (tilt[0] + rot[0], tilt[1] + rot[1], rot[2])
        v["attitude_rate"][:] = (
            tilt_rate[0] + rot_rate[0],
            tilt_rate[1] + rot_rate[1],
            rot_rate[2],
        )
        self.out[self._i_iter] = iterations
        self.out[self._i_failed] = 1.0 if failed else 0.0


def _faulty_values(fx: float, fy: float, fz: float, p: float, q: float, r: float) -> bool:
    for v in (fx, fy, fz, p, q, r):
        if not math.isfinite(v):
            return True
    if max(abs(p), abs(q), abs(r)) > MAX_BODY_RATE:
        return True
    return max(abs(fx), abs(fy), abs(fz)) > MAX_SPECIFIC_FORCE


def _read_sample(
    f_A: np.ndarray, w_A: np.ndarray
) -> tuple[bool, float, float, float, float, float, float]:
    """A loop step's sample as ``(fault, fx, fy, fz, p, q, r)``: level flight if faulty."""
    try:
        fx, fy, fz = float(f_A[0]), float(f_A[1]), float(f_A[2])
        p, q, r = float(w_A[0]), float(w_A[1]), float(w_A[2])
        fault = _faulty_values(fx, fy, fz, p, q, r)
    except (TypeError, ValueError, IndexError, OverflowError):
        fault = True
    if fault:
        return True, 0.0, 0.0, -G, 0.0, 0.0, 0.0
    return False, fx, fy, fz, p, q, r


def _faulty(f: np.ndarray, w: np.ndarray) -> bool:
    return _faulty_values(*(float(v) for v in f), *(float(v) for v in w))
