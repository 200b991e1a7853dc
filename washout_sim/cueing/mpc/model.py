"""The MPC's prediction models and hard limits: four decoupled channels, in continuous time.

Channels (ARCHITECTURE sec. 2 frames and signs; ``h`` the height of the pilot's head above
the platform origin, ``-pilot_head_m[2]``):

* ``surge_pitch``: surge ``x`` and pitch, the pitch split into a tilt ``theta_t`` (its rate
  hard-limited below the rotation threshold: it holds sustained specific force) and a
  rotational part ``theta_r`` (free, washed out: it gives pitch-rate cues). Inputs: the
  surge acceleration ``a`` and the two angular accelerations. Specific force at the head,
  small angles: ``f_x = a - h theta_ddot + G theta``, ``theta = theta_t + theta_r``
  (pitching nose up gives ``f_x = +G sin theta``; the head, above the origin, moves back).
  Cab pitch rate: ``theta_dot``.
* ``sway_roll``: the same for sway and roll: ``f_y = a + h phi_ddot - G phi`` (rolling
  right gives ``f_y = -G sin phi``; the head moves right).
* ``heave``: ``z`` (+ down) alone; ``f_z + G = a``.
* ``yaw``: ``psi`` alone; cab yaw rate ``psi_dot`` (the head is on the yaw axis).

Each channel's state holds, after the platform's, the *perceived error* filters: the
otolith (:mod:`washout_sim.perception.otolith`) driven by the specific-force error
``r_f - f_cab`` and the semicircular canals (:mod:`washout_sim.perception.canals`) driven
by the rate error ``r_w - w_cab``, in a state-space form of the same transfer functions
(linearity: the filter of the difference is the difference of the two perceived cues). The
references ``r_f``, ``r_w`` (the aircraft cue) are states too: constant over the horizon
(the MPC assumes the aircraft's cue holds), or, with a DOF's ``reference_tau_s`` > 0,
decaying to the trim with that time constant (``r' = -r / tau``: the cues of a manoeuvre
are mostly transients, and a held reference makes the plan chase a sustained cue the
aircraft soon gives up). A replay knows the future: with
:meth:`~washout_sim.cueing.mpc.algorithm.MpcCueing.set_preview` (``replay --preview``) the QP sets
the references to the known cues at each prediction step instead
(:meth:`~washout_sim.cueing.mpc.qp.CondensedQP.solve_preview`; no decay then).
Everything is a deviation from the trim the run starts at (:func:`trim_state`).

Large tilt. The model's gravity term is linear, ``G theta``; the hard tilt limit
(``tilt.max_deg``, at most 30 deg) keeps it within ``1 - sin(theta) / theta`` = 4.7 % of
``G sin theta`` (2.0 % at 20 deg), on the side of slightly over-estimating the tilt's cue.
The start's sustained tilt is exact (``asin``); the platform stage computes the real cues.

Hard limits (:func:`dof_limits`): per DOF a box inside the single-DOF envelope, with the
platform's own definition of stroke use (the smooth limiter's): the range of the DOF alone
over which no leg's use exceeds ``1 - margin``, found by bisection on the inverse
kinematics; velocity and acceleration ``(1 - margin)`` times the guard's command limits
divided by the largest leg rate per unit of the DOF (the Jacobian at neutral). The MPC
plans each DOF inside ``share`` times its box. Combined motions add up in the legs: with
shares summing to at most 1 no leg leaves ``1 - margin`` of its stroke, to first order;
above that the limiter behind the MPC (unchanged) handles what the boxes do not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washout_sim.cueing.mpc.params import MpcParams
from washout_sim.maths.frames import G
from washout_sim.perception.canals import CanalParams
from washout_sim.perception.otolith import OtolithParams
from washout_sim.perception.thresholds import scoring_thresholds
from washout_sim.platform.geometry import PlatformGeometry
from washout_sim.platform.kinematics import Kinematics, ik
from washout_sim.platform.servo import linear_command_limits

__all__ = [
    "CHANNELS",
    "ChannelModel",
    "DofLimits",
    "QpModel",
    "build_channels",
    "dof_limits",
    "guard_command_limits",
    "state_space",
    "trim_state",
]

#: Channel names, in the order the algorithm steps and solves them.
CHANNELS: tuple[str, ...] = ("surge_pitch", "sway_roll", "heave", "yaw")
_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class DofLimits:
    """Hard limits of one DOF (m, m/s, m/s^2 or rad, rad/s, rad/s^2).

    Attributes
    ----------
    lo, hi : float
        Position box, ``lo < 0 < hi`` (heave: + down).
    rate : float
        Largest ``|velocity|``.
    accel : float
        Largest ``|acceleration|``.
    """

    lo: float
    hi: float
    rate: float
    accel: float

    def scaled(self, share: float) -> DofLimits:
        """These limits times ``share``."""
        return DofLimits(share * self.lo, share * self.hi, share * self.rate, share * self.accel)

    @property
    def half_width(self) -> float:
        """Half the position box, the natural scale of a position."""
        return 0.5 * (self.hi - self.lo)


def _stroke_use(geom: PlatformGeometry, poses: np.ndarray) -> np.ndarray:
    """The smooth limiter's stroke use of each pose (max over legs), shape ``(n,)``."""
    lo, hi = geom.usable_stroke_m
    L0 = geom.neutral_lengths_m
    L = ik(geom, poses[:, :3], poses[:, 3:])
    d = L - L0
    use = np.where(d >= 0.0, d / (hi - L0), -d / (L0 - lo))
    return use.max(axis=1)


def guard_command_limits(geom: PlatformGeometry, dt: float) -> tuple[float, float]:
    """The guard's leg velocity and acceleration command limits (m/s, m/s^2) at the step ``dt``.

    The servo model's (:func:`~washout_sim.platform.servo.linear_command_limits`) for this
    platform's servo and leg limits: what the guard behind either MPC holds each leg to.
    """
    return linear_command_limits(
        geom.servo_omega_rad_s,
        geom.servo_zeta,
        dt,
        geom.max_velocity_mps,
        geom.max_acceleration_mps2,
    )


def dof_limits(geom: PlatformGeometry, dt: float, margin: float) -> dict[str, DofLimits]:
    """Each DOF's hard limits, alone (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s (the guard's command limits depend on it).
    margin : float
        Fraction of the stroke use, leg velocity and acceleration kept free, ``[0, 1)``.

    Returns
    -------
    dict
        DOF name (surge, sway, heave, roll, pitch, yaw) -> :class:`DofLimits`.
    """
    use_max = 1.0 - margin
    q0 = geom.neutral_pose
    kin = Kinematics(geom)
    kin.lengths(*q0.tolist())
    kin.jacobian()
    J = kin.pose_jacobian()  # dl / dpose at neutral, m/m and m/rad
    v_cmd, a_cmd = guard_command_limits(geom, dt)
    out = {}
    for d, name in enumerate(_DOFS):
        span = 1.0 if d < 3 else math.pi / 2.0 - 1e-6  # m or rad: beyond any real stroke
        ends = []
        for sign in (-1.0, 1.0):
            grid = np.linspace(0.0, span, 401)
            poses = np.tile(q0, (grid.size, 1))
            poses[:, d] += sign * grid
            bad = _stroke_use(geom, poses) > use_max
            if not bad.any():
                ends.append(sign * span)
                continue
            i = int(np.argmax(bad))
            a, b = float(grid[i - 1]), float(grid[i])  # inside at a, outside at b
            while b - a > 1e-9:
                m = 0.5 * (a + b)
                p = q0.copy()
                p[d] += sign * m
                if _stroke_use(geom, p[None, :])[0] <= use_max:
                    a = m
                else:
                    b = m
            ends.append(sign * a)
        c = float(np.abs(J[:, d]).max())
        out[name] = DofLimits(ends[0], ends[1], use_max * v_cmd / c, use_max * a_cmd / c)
    return out


def state_space(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A proper SISO transfer function in controllable canonical form.

    Parameters
    ----------
    num, den : sequence of float
        Coefficients in descending powers of ``s``, ``len(num) <= len(den)``.

    Returns
    -------
    A : numpy.ndarray, shape ``(n, n)``
    B : numpy.ndarray, shape ``(n,)``
    C : numpy.ndarray, shape ``(n,)``
    D : float
        With ``x' = A x + B u``, ``y = C x + D u`` and ``n = len(den) - 1``.
    """
    den = np.asarray(den, dtype=float)
    num = np.asarray(num, dtype=float)
    a = den[1:] / den[0]
    n = a.size
    b = np.zeros(n + 1)
    b[n + 1 - num.size :] = num / den[0]
    D = float(b[0])
    A = np.zeros((n, n))
    A[0, :] = -a
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros(n)
    B[0] = 1.0
    C = b[1:] - D * a
    return A, B, C, D


@dataclass(frozen=True, eq=False)
class QpModel:
    """A continuous model and its quadratic cost: what a condensed QP is built of.

    One channel's (:class:`ChannelModel`), or the four stacked
    (:class:`~washout_sim.cueing.mpc.coupled_qp.CoupledModel`); deviations from the trim.

    Attributes
    ----------
    A : numpy.ndarray, shape ``(nx, nx)``
    B : numpy.ndarray, shape ``(nx, nu)``
        ``x' = A x + B u`` (the references are states: held, or decaying, see above).
    input_scale : numpy.ndarray, shape ``(nu,)``
        Each input's limit: the QP's variables are the inputs divided by it (so within
        ``[-1, 1]``).
    cost_C : numpy.ndarray, shape ``(nq, nx)``
    cost_D : numpy.ndarray, shape ``(nq, nu)``
        Cost outputs ``y = cost_C x + cost_D u``, each already divided by its scale (the
        QP pairs the state at the end of a prediction step with that step's input).
    cost_w : numpy.ndarray, shape ``(nq,)``
        Their weights (per second of horizon).
    input_w : numpy.ndarray, shape ``(nu,)``
        Weights of the scaled inputs (per second).
    input_con : numpy.ndarray, shape ``(ni, nu)``
        General input rows (on the scaled inputs), bounded by ``[-1, 1]``.
    terminal : tuple of int
        States that must be zero at the end of the horizon (the velocities: the plan ends
        at rest, so that keeping it after a failed solve is safe).
    kinematic : tuple of int
        The platform's states (positions, velocities, angles, rates): what the limiter's
        anti-windup scales.
    """

    A: np.ndarray
    B: np.ndarray
    input_scale: np.ndarray
    cost_C: np.ndarray
    cost_D: np.ndarray
    cost_w: np.ndarray
    input_w: np.ndarray
    input_con: np.ndarray
    terminal: tuple[int, ...]
    kinematic: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class ChannelModel(QpModel):
    """One channel's continuous model, its cost (:class:`QpModel`) and its hard limits.

    Attributes
    ----------
    name : str
        One of :data:`CHANNELS`.
    states, inputs : tuple of str
        Names of the state and input components.
    ref : tuple of int
        State indices of the references, in the order :meth:`MpcCueing.step` sets them
        (``r_f`` then ``r_w`` for a pair).
    con_C : numpy.ndarray, shape ``(nc, nx)``
        Constrained state outputs, absolute limits ``con_lo <= con_C x_abs <= con_hi``.
    con_lo, con_hi : numpy.ndarray, shape ``(nc,)``
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    ref: tuple[int, ...]
    con_C: np.ndarray
    con_lo: np.ndarray
    con_hi: np.ndarray

    def index(self, state: str) -> int:
        """Index of the state ``state``."""
        return self.states.index(state)


class _Builder:
    """Assemble a channel's continuous model block by block."""

    def __init__(self, states: list[str], inputs: list[str]) -> None:
        self.states = states
        self.inputs = inputs
        n, m = len(states), len(inputs)
        self.A = np.zeros((n, n))
        self.B = np.zeros((n, m))

    def i(self, name: str) -> int:
        return self.states.index(name)

    def j(self, name: str) -> int:
        return self.inputs.index(name)

    def integrator(self, pos: str, vel: str, acc_input: str) -> None:
        self.A[self.i(pos), self.i(vel)] = 1.0
        self.B[self.i(vel), self.j(acc_input)] = 1.0

    def filter(self, prefix: str, tf, signal_x: np.ndarray, signal_u: np.ndarray):
        """States ``prefix0..`` filter ``signal = signal_x . x + signal_u . u``; returns the
        filter output as ``(row over x, row over u)``."""
        A, B, C, D = state_space(tf.num, tf.den)
        idx = [self.i(f"{prefix}{k}") for k in range(A.shape[0])]
        for r, ir in enumerate(idx):
            for c, ic in enumerate(idx):
                self.A[ir, ic] += A[r, c]
            self.A[ir, :] += B[r] * signal_x
            self.B[ir, :] += B[r] * signal_u
        out_x = np.zeros(len(self.states))
        out_x[idx] = C
        return out_x + D * signal_x, D * signal_u


def _decay(b: _Builder, ref: str, tau_s: float) -> None:
    """The reference ``ref`` decays to the trim with ``tau_s`` (0: held constant)."""
    if tau_s > 0.0:
        b.A[b.i(ref), b.i(ref)] = -1.0 / tau_s


def _unit(n: int, i: int) -> np.ndarray:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _single_dof_channel(
    name: str,
    dof,
    lim: DofLimits,
    motion_weights: tuple[float, float],
    *,
    organ: str,
    tf,
    ref: str,
    threshold: float,
    cab_state: str | None,
    err_u: np.ndarray,
) -> ChannelModel:
    """A channel of one DOF, one organ and no tilt: heave (otolith) or yaw (canals).

    Parameters
    ----------
    name : str
        The channel (``heave``, ``yaw``).
    dof : MpcTranslation or MpcRotation
        Its parameters (the error weights, ``weight_input``, ``reference_tau_s``).
    lim : DofLimits
        The DOF's box, scaled by its share.
    motion_weights : tuple of 2 float
        Weights of its position and velocity (of a rotation: angle and rate).
    organ : str
        The prefix of the perception filter's states (``oto``, ``can``).
    tf : ContinuousTF
        The organ's transfer function.
    ref : str
        The reference state (``r_f``, ``r_w``).
    threshold : float
        The perception threshold that scales the errors.
    cab_state : str or None
        The state that is the cab cue (yaw: ``vel``), or None where it is the input.
    err_u : numpy.ndarray, shape ``(1,)``
        The input part of the error ``ref - cab`` (heave: ``-1``, the cab cue is ``a``).
    """
    n_filter = len(tf.den) - 1
    b = _Builder(["pos", "vel", *(f"{organ}{k}" for k in range(n_filter)), ref], ["acc"])
    nx = len(b.states)
    b.integrator("pos", "vel", "acc")
    err_x = _unit(nx, b.i(ref))
    if cab_state is not None:
        err_x = err_x - _unit(nx, b.i(cab_state))
    e = b.filter(organ, tf, err_x, err_u)
    _decay(b, ref, dof.reference_tau_s)
    return ChannelModel(
        name=name,
        states=tuple(b.states),
        inputs=tuple(b.inputs),
        A=b.A,
        B=b.B,
        ref=(b.i(ref),),
        input_scale=np.array([lim.accel]),
        cost_C=np.array(
            [
                e[0] / threshold,
                err_x / threshold,
                _unit(nx, b.i("pos")) / lim.half_width,
                _unit(nx, b.i("vel")) / lim.rate,
            ]
        ),
        cost_D=np.array([[0.0], err_u / threshold, [0.0], [0.0]]),
        cost_w=np.array([dof.weight_error, dof.weight_raw_error, *motion_weights]),
        input_w=np.array([dof.weight_input]),
        con_C=np.array([_unit(nx, b.i("pos")), _unit(nx, b.i("vel"))]),
        con_lo=np.array([lim.lo, -lim.rate]),
        con_hi=np.array([lim.hi, lim.rate]),
        input_con=np.zeros((0, 1)),
        terminal=(b.i("vel"),),
        kinematic=(b.i("pos"), b.i("vel")),
    )


def build_channels(
    params: MpcParams,
    geom: PlatformGeometry,
    dt: float,
    *,
    otolith: OtolithParams | None = None,
    canals: CanalParams | None = None,
) -> tuple[ChannelModel, ...]:
    """The four channel models of :data:`CHANNELS` for a parameter set and a platform.

    Parameters
    ----------
    params : MpcParams
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    otolith, canals : OtolithParams, CanalParams, optional
        Vestibular models (default: those the metrics use).

    Returns
    -------
    tuple of ChannelModel
    """
    oto = (otolith or OtolithParams()).transfer_function()
    can = (canals or CanalParams()).transfer_function()
    n_oto, n_can = len(oto.den) - 1, len(can.den) - 1
    thr = scoring_thresholds()
    lim = dof_limits(geom, dt, params.margin)
    h = -float(geom.pilot_head_m[2])
    tilt_max = math.radians(params.tilt.max_deg)
    tilt_rate = params.tilt_rate_limit_rad_s
    out = []
    pairs = (
        ("surge_pitch", "surge", "pitch", +1.0, thr.f_x, thr.w_pitch),
        ("sway_roll", "sway", "roll", -1.0, thr.f_y, thr.w_roll),
    )
    for name, tdof, rdof, sg, thr_f, thr_w in pairs:
        tp, rp = getattr(params, tdof), getattr(params, rdof)
        lt, lr = lim[tdof].scaled(tp.share), lim[rdof].scaled(rp.share)
        oto_s = [f"oto{k}" for k in range(n_oto)]
        can_s = [f"can{k}" for k in range(n_can)]
        b = _Builder(
            ["pos", "vel", "tilt", "tilt_rate", "rot", "rot_rate", *oto_s, *can_s, "r_f", "r_w"],
            ["acc", "tilt_acc", "rot_acc"],
        )
        nx = len(b.states)
        b.integrator("pos", "vel", "acc")
        b.integrator("tilt", "tilt_rate", "tilt_acc")
        b.integrator("rot", "rot_rate", "rot_acc")
        # f_cab = a + sg (G angle - h angle_ddot): pitch sg = +1, roll sg = -1 (docstring)
        f_x = sg * G * (_unit(nx, b.i("tilt")) + _unit(nx, b.i("rot")))
        f_u = np.array([1.0, -sg * h, -sg * h])
        e_f = b.filter("oto", oto, _unit(nx, b.i("r_f")) - f_x, -f_u)
        w_x = _unit(nx, b.i("tilt_rate")) + _unit(nx, b.i("rot_rate"))
        e_w = b.filter("can", can, _unit(nx, b.i("r_w")) - w_x, np.zeros(3))
        assert not e_f[1].any() and not e_w[1].any()  # both errors are outputs of states
        _decay(b, "r_f", tp.reference_tau_s)
        _decay(b, "r_w", rp.reference_tau_s)
        nu0 = np.zeros(3)
        cost = [
            (e_f[0] / thr_f, nu0, tp.weight_error),
            ((_unit(nx, b.i("r_f")) - f_x) / thr_f, -f_u / thr_f, tp.weight_raw_error),
            (e_w[0] / thr_w, nu0, rp.weight_error),
            ((_unit(nx, b.i("r_w")) - w_x) / thr_w, nu0, rp.weight_raw_error),
            (_unit(nx, b.i("pos")) / lt.half_width, nu0, tp.weight_position),
            (_unit(nx, b.i("vel")) / lt.rate, nu0, tp.weight_velocity),
            (_unit(nx, b.i("tilt")) / tilt_max, nu0, params.tilt.weight_angle),
            (_unit(nx, b.i("rot")) / lr.half_width, nu0, rp.weight_angle),
            (_unit(nx, b.i("rot_rate")) / lr.rate, nu0, rp.weight_rate),
        ]
        angle = _unit(nx, b.i("tilt")) + _unit(nx, b.i("rot"))
        cons = [
            (_unit(nx, b.i("pos")), lt.lo, lt.hi),
            (_unit(nx, b.i("vel")), -lt.rate, lt.rate),
            (angle, lr.lo, lr.hi),
            (w_x, -lr.rate, lr.rate),
            (_unit(nx, b.i("tilt")), -tilt_max, tilt_max),
            (_unit(nx, b.i("tilt_rate")), -tilt_rate, tilt_rate),
        ]
        out.append(
            ChannelModel(
                name=name,
                states=tuple(b.states),
                inputs=tuple(b.inputs),
                A=b.A,
                B=b.B,
                ref=(b.i("r_f"), b.i("r_w")),
                input_scale=np.array([lt.accel, lr.accel, lr.accel]),
                cost_C=np.array([c for c, _, _ in cost]),
                cost_D=np.array([d for _, d, _ in cost]),
                cost_w=np.array([w for _, _, w in cost]),
                input_w=np.array([tp.weight_input, params.tilt.weight_input, rp.weight_input]),
                con_C=np.array([c for c, _, _ in cons]),
                con_lo=np.array([lo for _, lo, _ in cons]),
                con_hi=np.array([hi for _, _, hi in cons]),
                input_con=np.array([[0.0, 1.0, 1.0]]),  # the total angular acceleration
                terminal=(b.i("vel"), b.i("tilt_rate"), b.i("rot_rate")),
                kinematic=tuple(
                    b.i(s) for s in ("pos", "vel", "tilt", "tilt_rate", "rot", "rot_rate")
                ),
            )
        )

    # heave: f_z + G = a (z down), the cab cue is the input; yaw: psi_dot, a state
    tp, rp = params.heave, params.yaw
    out.append(_single_dof_channel(
        "heave", tp, lim["heave"].scaled(tp.share), (tp.weight_position, tp.weight_velocity),
        organ="oto", tf=oto, ref="r_f", threshold=thr.f_z, cab_state=None, err_u=-np.ones(1),
    ))  # fmt: skip
    out.append(_single_dof_channel(
        "yaw", rp, lim["yaw"].scaled(rp.share), (rp.weight_angle, rp.weight_rate),
        organ="can", tf=can, ref="r_w", threshold=thr.w_yaw, cab_state="vel", err_u=np.zeros(1),
    ))  # fmt: skip
    return tuple(out)


def trim_state(model: ChannelModel, f_dev: float) -> np.ndarray:
    """The channel's absolute platform state at the steady state of a held sample.

    Parameters
    ----------
    model : ChannelModel
    f_dev : float
        The sample's sustained specific force on the channel's axis, as a deviation from
        level flight (x: ``f_x``, y: ``f_y``, heave: ``f_z + G``), m/s^2.

    Returns
    -------
    numpy.ndarray, shape ``(nx,)``
        Zero but for a pair's tilt: the angle whose gravity gives ``f_dev`` exactly
        (``asin``), within the tilt and attitude limits. A sustained rate is washed out
        (canals: zero static gain), a sustained heave cannot be held: both trim at rest.
    """
    x = np.zeros(len(model.states))
    if "tilt" not in model.states:
        return x
    sg = 1.0 if model.name == "surge_pitch" else -1.0
    angle = sg * math.asin(min(1.0, max(-1.0, f_dev / G)))
    lo, hi = -math.inf, math.inf
    for row, a, b in zip(model.con_C, model.con_lo, model.con_hi, strict=True):
        nz = np.flatnonzero(row[: model.index("rot_rate") + 1])
        if set(nz) <= {model.index("tilt"), model.index("rot")} and row[model.index("tilt")]:
            lo, hi = max(lo, a), min(hi, b)  # the tilt and the total-angle boxes
    x[model.index("tilt")] = min(hi, max(lo, angle))
    return x
