"""Classical washout (seed paper sec. 3; Reid & Nahon's classical algorithm).

One step, from the aircraft cues at the pilot's head (``f_A`` specific force, ``w_A`` body
rates) to the commanded platform motion in {B}:

1. Smooth input limit, per axis: ``d = soft_limit(f_A - f_level)`` with
   ``f_level = (0, 0, -G)``, so the limited specific force is ``f_s = f_level + d``. Taking
   the deviation from level flight (rather than ``f_A`` itself) keeps the heave channel from
   turning 1 g into a permanent acceleration demand; for x and y it is the same thing. The
   limit acts before both gains, on the aircraft's cue itself, so it serves the high-pass
   channel and the tilt alike: it bounds the sustained tilt (``atan(k2 L / G)``) and the
   demand for absurd inputs, and is the identity below its knee, where the gains are exact.
2. Tilt coordination (seed eq. 6, ``theta = k2 LP(s) arctan(a_x / g)``): the low-pass
   ``w^2/(s^2 + 2 zeta w s + w^2)`` of ``k2 d_x`` and ``k2 d_y`` -- the tilt gain ``k2``
   only, independent of the high-pass gain ``k1`` (seed eq. 5), so a channel's
   ``gain = 0`` never switches the tilt off -- is the sustained specific force to
   reproduce with gravity, turned into an angle by ``arctan(lp / G)`` as in eq. 6 (the
   filter acts on the force rather than the angle: the same thing to first order, and it
   keeps the tilt in its linear range). Pitching nose up by theta gives
   ``f_x = +G sin(theta)`` and rolling right by phi gives ``f_y = -G sin(phi)``
   (ARCHITECTURE sec. 2), so the target tilt is ``theta = atan(lp_x / G)``,
   ``phi = -atan(lp_y / G)``, followed by a rate limit (default 3 deg/s) so the tilt is not
   felt as rotation. A step ``s`` in ``f_x`` below the knee of the limit settles at
   ``atan(k2 s / G)``. Why ``atan`` (the seed's) rather than ``asin``: the tilted cab then
   feels the direction of the sustained specific force ``(k2 s, 0, -G)`` exactly, with
   ``f_x = G sin(theta) = k2 s / sqrt(1 + (k2 s / G)^2)`` (1.1 % short at 0.15 g); ``asin``
   would match ``f_x`` exactly and the direction not. The sustained surge demand of step 4
   is then ``k1 cos(theta) s (1 - k2)``, exactly zero for ``k2 = 1`` (the residual then
   being a second-order heave demand ``k1 (G - sqrt(G^2 + s^2))``), and the high-pass
   washes it out.
3. Rotational channel: ``k w_A`` through ``s^2/(s^2 + 2 zeta w s + w^2)`` (times
   ``s/(s + w_b)``), turned into Euler rates by seed eq. 4 at the previous step's
   commanded attitude (the current one is what is being computed; at 120 Hz the
   explicit choice changes the small cross terms by O(dt)), integrated by the trapezoidal
   rule (the Tustin integrator). Commanded attitude = these angles + the tilt (roll, pitch).
4. Translational channel (seed eq. 1-2, 5): ``a_B = k1 (R(beta) f_s + g_B)`` per axis, with
   the commanded attitude ``beta`` of this step -- it does not depend on the translational
   channel, so no one-step lag is needed; a lag would put a sample of delay on the tilt's
   gravity component and cost 1.8 % of surge gain at 6.3 rad/s with the paper set -- then
   position, velocity and acceleration through ``HP/s^2``, ``HP/s`` and ``HP`` (see
   :mod:`washout_sim.cueing.classical.filters`). The gain ``k1`` of each axis scales that axis's
   high-pass channel, as in seed eq. 5 (``x_h / x_i = k1 HP(s)``); nothing else reads its
   output, so ``gain = 0`` makes that axis's position, velocity, acceleration and demand
   exactly zero and leaves every other output bit for bit as it was. At neutral attitude
   and level input ``a_B = 0``.

Gains of 0. ``translational.<axis>.gain = 0``: that axis's translational outputs are zero,
everything else is unchanged (above). ``tilt.gain = 0``: tilt and tilt rate are zero; the
commanded attitude is the rotational channel's alone, and the translational demand, which
is computed at the commanded attitude (seed eq. 1-2), loses the tilt's gravity component.
``rotational.<axis>.gain = 0``: the washout's every output is bit for bit what it is with
that body rate absent from the input; the Euler angles of the other rotations still have
components on that axis (seed eq. 4 couples them: a pitched cab that yaws has an Euler
roll rate), as they must for the cab's body rates to be the high-passed ones.

Neutral state: every filter state, integrator and tilt at zero; level input ``(0, 0, -G)``
with zero rates keeps it there exactly. ``reset(f_A, w_A)`` starts instead at the steady
state of that sample held constant (a flight starts at trim, not in level flight): every
filter at its steady state for its constant input, the tilt at its sustained angle, the
angles of the rotational channel at zero (a constant body rate is washed out), so that
holding the sample gives no motion at all. It is kept in offset form: each filter runs
from zero state on its input minus the start's input ``u0`` and adds its steady output
``H(1) u0`` -- the same in real arithmetic as starting its state at the steady state for
``u0`` (linearity), but exact in floating point, where that state is not a fixed point of
the recursion (rounding would walk it by ~1e-17 a step). Anti-windup then scales the
deviation from that start, and a faulty sample (level flight) makes the washout converge
to the level-flight output as before. After motion, translation and tilt return to
neutral, and so does the attitude of single-axis rotations; combined rotations can leave
a small attitude residual, because the high-pass gives each body rate a zero integral but
rotations about different axes do not commute (inherent in integrating seed eq. 4).

Faulty input: a sample with a non-finite element, or a body rate beyond
:data:`~washout_sim.cueing.base.MAX_BODY_RATE` (physically meaningless, and the only way
to make the finite state overflow), is replaced by the level-flight input
(``f = (0, 0, -G)``, ``w = 0``): the washout keeps running and returns towards neutral;
the sample is flagged ``input_fault``.

Batch form: :meth:`ClassicalWashout.run` filters the open-loop bank (tilt low-pass and
rotational high-pass: their inputs do not depend on the washout's state) with ``lfilter``
over the whole array, loops (compiled) over the sequential nonlinear part (tilt rate
limit, Euler-rate transform and its integration, base-frame demand) with exactly the
per-step kernels, then runs the translational bank over the whole demand with ``lfilter``.
:func:`~washout_sim.maths.lti.bank_step` performs ``lfilter``'s operations in
``lfilter``'s order, so run() equals stepping bit for bit (the contract is 1e-12). That
matters more than it seems: the third-order direct-form filters amplify a one-ulp
difference in their input to about 1e-10 in their output.

Compiled kernels (``washout_sim.infra.jit`` convention): :func:`washout_step` and
:func:`washout_apply_limit` do the work of :meth:`ClassicalWashout.step` and
``apply_limit``; ``run()`` uses the same compiled attitude step and base-frame demand for
its sequential part. They take the washout's one record (:func:`washout_record` of
:attr:`ClassicalWashout.buffer`, laid out as :data:`WASHOUT`) and read it by name:

* ``par`` (constants): the fields of :data:`PAR`.
* ``st``: the fields of :data:`STATE` -- the state proper first (what anti-windup
  scales), then scratch overwritten every step, then the start offsets, constant over a
  run (zero from neutral, see ``reset``).
* ``out``: the output, :data:`OUTPUT`.
* ``ind``: the open-loop bank (tilt low-pass of ``d_y``, ``d_x``, then high-passed p, q,
  r), its coefficients and state in :func:`~washout_sim.maths.lti.bank_step`'s layout
  (:data:`IND_BANK`); ``run()`` filters from that state with the bank's
  :class:`~washout_sim.maths.lti.FilterBank` and puts the state back.
* ``trans``: the translational bank (position x y z, velocity x y z, acceleration x y z)
  likewise (:data:`TRANS_BANK`).
"""

from __future__ import annotations

import math
from dataclasses import make_dataclass

import numpy as np

from washout_sim.cueing.base import MAX_BODY_RATE
from washout_sim.cueing.classical.filters import rotational_tf, tilt_tf, translational_tfs
from washout_sim.cueing.classical.params import WashoutParams
from washout_sim.cueing.classical.softlimit import soft_limit, soft_limit_scalar
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.jit import njit
from washout_sim.infra.layout import KernelArrays, Layout
from washout_sim.maths.frames import G
from washout_sim.maths.lti import BankStepper, ContinuousTF, FilterBank, bank_step

__all__ = [
    "OUTPUT",
    "OUTPUT_FIELDS",
    "PAR",
    "STATE",
    "WashoutOutput",
    "WashoutRun",
    "ClassicalWashout",
    "WASHOUT",
    "washout_record",
    "washout_step",
    "washout_apply_limit",
]

#: The output buffer (what :class:`WashoutOutput` views; the fields are described there).
#: Position, velocity and acceleration come first: the translational bank writes them.
OUTPUT = Layout(
    "classical washout output",
    [
        # translational channel: displacement from neutral (m), velocity (m/s),
        # acceleration (m/s^2) of the platform in {B} (z down)
        ("position_B", 3),
        ("velocity_B", 3),
        ("acceleration_B", 3),
        ("attitude", 3),  # commanded (roll, pitch, yaw), rad: attitude_rot plus the tilt
        ("attitude_rate", 3),  # its rate: euler_rates plus tilt_rate (roll, pitch), rad/s
        ("attitude_rot", 3),  # rotational-channel part (integrated euler_rates), rad
        ("euler_rates", 3),  # rotational channel's Euler rates (seed eq. 4), rad/s
        ("body_rates_hp", 3),  # scaled and high-passed body rates (p, q, r), rad/s
        ("tilt", 2),  # tilt-coordination angles (roll_tilt, pitch_tilt), rad
        ("tilt_rate", 2),  # their rates, rad/s (|tilt_rate| <= the rate limit)
        # smoothly limited specific force f_s in {A}, m/s^2 (level: (0, 0, -G)), the input
        # of both the tilt and the translational channel (before their gains)
        ("f_scaled", 3),
        ("demand_B", 3),  # translational filters' input a_B = k1 (R(attitude) f_s + g_B)
    ],
)
#: Output fields and their widths, in buffer order.
OUTPUT_FIELDS: tuple[tuple[str, int], ...] = OUTPUT.widths()
#: The kernels' constants.
PAR = Layout(
    "classical washout constants",
    [
        ("dt", ()),  # loop step, s
        ("gain_f", 3),  # high-pass gains k1, x y z
        ("limit_f", 3),  # specific-force limits, m/s^2
        ("gain_w", 3),  # body-rate gains roll, pitch, yaw
        ("tilt_delta", ()),  # maximum tilt change per step, rad (0 = no limit)
        ("gain_tilt", ()),  # tilt gain k2
    ],
)
#: The kernels' state: the state proper, then scratch, then the start offsets.
STATE = Layout(
    "classical washout state",
    [
        ("attitude", 3),  # commanded attitude of the last step (roll, pitch, yaw), rad
        ("angles", 3),  # rotational-channel angles, rad
        ("euler_rates", 3),  # last Euler rates (the trapezoidal rule's memory), rad/s
        ("tilt", 2),  # rate-limited tilt (roll, pitch), rad
        ("ind_u", 5),  # scratch: input of the open-loop bank,
        ("ind_y", 5),  # its output,
        ("trans_u", 9),  # and the input of the translational bank,
        ("trans_y", 9),  # its output
        ("ind_u0", 5),  # start offsets: the open-loop bank's input,
        ("ind_y0", 5),  # its output,
        ("trans_u0", 9),  # the translational bank's input,
        ("trans_y0", 9),  # and its output
    ],
)
_ROT_AXES = ("roll", "pitch", "yaw")
#: The highest order of the washout's filters: a second-order high-pass times the optional
#: first-order ``s / (s + w_b)`` (:mod:`.filters`); a bank's buffer holds that many states.
MAX_ORDER = 3


def _bank_layout(name: str, n: int) -> Layout:
    """A filter bank of ``n`` channels in the washout's buffer: the sizes used of ``par``
    and ``st`` (the bank's order ``m``: ``n + 2 n m`` and ``n m``), and room for them."""
    return Layout(
        name,
        [("n_par", ()), ("n_st", ()), ("par", n + 2 * n * MAX_ORDER), ("st", n * MAX_ORDER)],
    )


#: The open-loop bank (tilt low-pass of ``d_y``, ``d_x``, then high-passed p, q, r) in
#: :func:`~washout_sim.maths.lti.bank_step`'s layout, and the translational one (position
#: x y z, velocity x y z, acceleration x y z).
IND_BANK, TRANS_BANK = _bank_layout("open-loop bank", 5), _bank_layout("translational bank", 9)
#: The washout's one buffer (:attr:`ClassicalWashout.buffer`), what its kernels take.
WASHOUT = Layout(
    "classical washout",
    [("par", PAR), ("st", STATE), ("out", OUTPUT), ("ind", IND_BANK), ("trans", TRANS_BANK)],
)
# what the kernels view their buffers as
_WASHOUT, _OUTPUT = WASHOUT.record_dtype, OUTPUT.record_dtype


#: One step's commanded platform motion: an array per :data:`OUTPUT` field (shape its
#: width; views of one preallocated buffer), and ``input_fault``: the input sample was
#: replaced by level flight (non-finite or absurd).
WashoutOutput = make_dataclass(
    "WashoutOutput",
    [*((name, np.ndarray) for name in OUTPUT.names), ("input_fault", bool, False)],
    eq=False,
)
WashoutOutput.__module__ = __name__  # Python 3.11's make_dataclass has no module=
WashoutOutput.__doc__ = "One step's commanded platform motion (:data:`OUTPUT`'s fields)."

#: Outputs of :meth:`ClassicalWashout.run`: every :data:`OUTPUT` field over time,
#: ``(n, width)``, and ``input_fault``, ``(n,)`` bool.
WashoutRun = make_dataclass(
    "WashoutRun",
    [*((name, np.ndarray) for name in OUTPUT.names), ("input_fault", np.ndarray)],
    frozen=True,
    eq=False,
)
WashoutRun.__module__ = __name__
WashoutRun.__doc__ = "Outputs of :meth:`ClassicalWashout.run`: :data:`OUTPUT`'s fields over time."


@njit
def _base_demand(phi, theta, psi, dx, dy, dz):
    """``a_B = R f_s + g_B`` with ``f_s = (dx, dy, dz - G)``, written ``R d + G (e_z - R e_z)``.

    Seed eq. 1-2; exactly zero at neutral attitude for level input (``d = 0``).
    Returns the tuple ``(a_x, a_y, a_z)``, m/s^2.
    """
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    r02 = cp * st * cf + sp * sf
    r12 = sp * st * cf - cp * sf
    r22 = ct * cf
    return (
        cp * ct * dx + (cp * st * sf - sp * cf) * dy + r02 * dz - G * r02,
        sp * ct * dx + (cp * cf + sp * st * sf) * dy + r12 * dz - G * r12,
        -st * dx + ct * sf * dy + r22 * dz + G * (1.0 - r22),
    )


@njit
def _attitude_step(par, st, lp_y, lp_x, p, q, r, row):
    """Tilt rate limit, Euler rates at the last attitude, trapezoidal integration.

    The sequential nonlinear part, shared by step() and run(): updates the attitude, tilt,
    angle and Euler-rate state in ``st`` (a :data:`STATE` record; ``par`` a :data:`PAR`
    one) and writes the output fields ``attitude`` to ``tilt_rate`` of ``row`` (an
    :data:`OUTPUT` record).
    """
    dt = par.dt
    # Target tilt (seed eq. 6): pitch up for forward f_x, roll left (phi < 0) for rightward
    # f_y (f_y = -G sin(phi), ARCHITECTURE sec. 2).
    tgt_r = 0.0 - math.atan(lp_y / G)  # 0.0 - : no -0.0 at rest
    tgt_p = math.atan(lp_x / G)
    tilt = st.tilt
    prev_r, prev_p = tilt[0], tilt[1]
    m = par.tilt_delta
    d_r, d_p = tgt_r - prev_r, tgt_p - prev_p
    if m > 0.0:
        if d_r > m:
            d_r, tgt_r = m, prev_r + m
        elif d_r < -m:
            d_r, tgt_r = -m, prev_r - m
        if d_p > m:
            d_p, tgt_p = m, prev_p + m
        elif d_p < -m:
            d_p, tgt_p = -m, prev_p - m
    rate_r, rate_p = d_r / dt, d_p / dt
    tilt[0], tilt[1] = tgt_r, tgt_p

    # Seed eq. 4 (first row corrected, REFERENCE.md) at the last commanded attitude.
    att, rot, edot = st.attitude, st.angles, st.euler_rates
    phi, theta = att[0], att[1]
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.sin(theta) / ct
    e_r = p + sf * tt * q + cf * tt * r
    e_p = cf * q - sf * r
    e_y = (sf * q + cf * r) / ct
    h = 0.5 * dt
    a_r = rot[0] + h * (edot[0] + e_r)
    a_p = rot[1] + h * (edot[1] + e_p)
    a_y = rot[2] + h * (edot[2] + e_y)
    rot[0], rot[1], rot[2] = a_r, a_p, a_y
    edot[0], edot[1], edot[2] = e_r, e_p, e_y
    phi, theta, psi = a_r + tgt_r, a_p + tgt_p, a_y
    att[0], att[1], att[2] = phi, theta, psi
    o = row.attitude
    o[0], o[1], o[2] = phi, theta, psi
    o = row.attitude_rate
    o[0], o[1], o[2] = e_r + rate_r, e_p + rate_p, e_y
    o = row.attitude_rot
    o[0], o[1], o[2] = a_r, a_p, a_y
    o = row.euler_rates
    o[0], o[1], o[2] = e_r, e_p, e_y
    o = row.body_rates_hp
    o[0], o[1], o[2] = p, q, r
    row.tilt[0], row.tilt[1] = tgt_r, tgt_p
    row.tilt_rate[0], row.tilt_rate[1] = rate_r, rate_p


@njit
def _demand(par, row, dx, dy, dz):
    """Write ``f_scaled`` and ``demand_B`` of ``row`` from its attitude: the base-frame
    demand of seed eq. 1-2, times each axis's high-pass gain (eq. 5)."""
    att = row.attitude
    ax, ay, az = _base_demand(att[0], att[1], att[2], dx, dy, dz)
    k = par.gain_f
    row.f_scaled[0], row.f_scaled[1], row.f_scaled[2] = dx, dy, dz - G
    row.demand_B[0], row.demand_B[1] = k[0] * ax, k[1] * ay
    row.demand_B[2] = k[2] * az


@njit
def _bank_step(bank, u, y):
    """:func:`~washout_sim.maths.lti.bank_step` on the used part of a bank's buffer."""
    bank_step(bank.par[: int(bank.n_par)], bank.st[: int(bank.n_st)], u, y)


@njit
def washout_record(buffer):
    """The washout's buffer (:attr:`ClassicalWashout.buffer`) as its :data:`WASHOUT`
    record: what the kernels below read and write by name."""
    return buffer.view(_WASHOUT)[0]


@njit
def washout_step(w, f_A, w_A):
    """One step of the classical washout (what :meth:`ClassicalWashout.step` does).

    Parameters
    ----------
    w : numpy.record
        The washout's record (:func:`washout_record`): its state and filter banks are
        updated, its ``out`` written.
    f_A : numpy.ndarray, shape ``(3,)``
        Specific force at the pilot's head, body axes, m/s^2.
    w_A : numpy.ndarray, shape ``(3,)``
        Body rates (p, q, r), rad/s.

    Returns
    -------
    bool
        ``input_fault``: the sample was replaced by level flight.
    """
    par, st, out = w.par, w.st, w.out
    fx, fy, fz = f_A[0], f_A[1], f_A[2]
    p, q, r = w_A[0], w_A[1], w_A[2]
    isf = math.isfinite
    fault = not (
        isf(fx) and isf(fy) and isf(fz) and isf(p) and isf(q) and isf(r)
        and abs(p) <= MAX_BODY_RATE and abs(q) <= MAX_BODY_RATE and abs(r) <= MAX_BODY_RATE
    )  # fmt: skip
    if fault:
        fx, fy, fz, p, q, r = 0.0, 0.0, -G, 0.0, 0.0, 0.0
    lim = par.limit_f
    dx = soft_limit_scalar(fx, lim[0])
    dy = soft_limit_scalar(fy, lim[1])
    dz = soft_limit_scalar(fz + G, lim[2])
    kw, k2 = par.gain_w, par.gain_tilt
    ui = st.ind_u
    ui[0], ui[1] = k2 * dy, k2 * dx
    ui[2], ui[3], ui[4] = kw[0] * p, kw[1] * q, kw[2] * r
    for j in range(5):  # the filters run on the deviation from the start's input
        ui[j] = ui[j] - st.ind_u0[j]
    yi = st.ind_y
    _bank_step(w.ind, ui, yi)
    for j in range(5):
        yi[j] = yi[j] + st.ind_y0[j]
    _attitude_step(par, st, yi[0], yi[1], yi[2], yi[3], yi[4], out)
    _demand(par, out, dx, dy, dz)
    ut, a = st.trans_u, out.demand_B
    for k in range(3):
        ut[3 * k], ut[3 * k + 1], ut[3 * k + 2] = a[0], a[1], a[2]
    for j in range(9):
        ut[j] = ut[j] - st.trans_u0[j]
    yt, y0 = st.trans_y, st.trans_y0
    _bank_step(w.trans, ut, yt)
    for c in range(3):  # position, velocity, acceleration x y z
        out.position_B[c] = yt[c] + y0[c]
        out.velocity_B[c] = yt[3 + c] + y0[3 + c]
        out.acceleration_B[c] = yt[6 + c] + y0[6 + c]
    return fault


@njit
def _scale_bank(bank, s):
    z = bank.st
    for i in range(int(bank.n_st)):
        z[i] *= s


@njit
def washout_apply_limit(w, scale):
    """Anti-windup (what :meth:`ClassicalWashout.apply_limit` does): scale the state.

    Parameters
    ----------
    w : numpy.record
        The washout's record (:func:`washout_record`): the state proper and the banks'
        states are scaled.
    scale : float
        Taken as 1 (no change) above 1, as 0 below 0 or NaN.
    """
    s = scale
    if not s > 0.0:  # NaN -> 0: the safe side is neutral
        s = 0.0
    elif 1.0 < s:
        s = 1.0
    if s == 1.0:
        return
    _scale_bank(w.trans, s)
    _scale_bank(w.ind, s)
    st = w.st  # the state proper: attitude, angles, Euler rates, tilt
    for c in range(3):
        st.attitude[c] *= s
        st.angles[c] *= s
        st.euler_rates[c] *= s
    st.tilt[0] *= s
    st.tilt[1] *= s


@njit
def _sequential(buffer, y_ind, d, flat):
    """run()'s sequential part: per row of the open-loop bank's output ``y_ind`` (n, 5) and
    the limited input ``d`` (n, 3), the attitude step and demand into ``flat`` (n rows of
    :data:`OUTPUT`), from the state of the washout's buffer."""
    w = washout_record(buffer)
    rows = flat.view(_OUTPUT)
    for k in range(flat.shape[0]):
        row = rows[k, 0]
        _attitude_step(w.par, w.st, y_ind[k, 0], y_ind[k, 1], y_ind[k, 2], y_ind[k, 3],
                       y_ind[k, 4], row)  # fmt: skip
        _demand(w.par, row, d[k, 0], d[k, 1], d[k, 2])


def _dc_gains(bank: FilterBank) -> np.ndarray:
    """Each channel's steady-state gain ``H(s = 0)`` of the continuous design (Tustin maps
    it to ``z = 1`` exactly): 0 for a high-pass, 1 for the tilt low-pass, ``1 / w^2`` for a
    second-order position filter; ``sum(b) / sum(a)`` would carry the coefficients'
    rounding (~1e-13 for the low-pass)."""
    return np.array([tf.num[-1] / tf.den[-1] for tf in bank.tfs])


def _split(flat: np.ndarray) -> dict[str, np.ndarray]:
    """Views of an :data:`OUTPUT` buffer (or of rows of them) per output field."""
    return {name: flat[..., OUTPUT.slice(name)] for name in OUTPUT.names}


class ClassicalWashout(KernelArrays):
    """Classical washout stage (see the module docstring for the algorithm).

    Parameters
    ----------
    params : WashoutParams
    dt : float
        Loop sample time, s.

    Attributes
    ----------
    output : WashoutOutput
        The last step's output; :meth:`step` overwrites it in place and returns it.
    buffer : numpy.ndarray, shape ``(WASHOUT.size,)``
        The washout's one buffer (:data:`WASHOUT`): constants, state, output and both
        filter banks' coefficients and states, so that
        ``washout_step(washout_record(wo.buffer), f_A, w_A)`` in a fused loop is
        ``wo.step(f_A, w_A)`` without the Python call (``input_fault`` is its return
        value). Never rebound.
    par, st : numpy.ndarray
        Its constants (:data:`PAR`) and state (:data:`STATE`), views of :attr:`buffer`.

    Examples
    --------
    >>> from washout_sim.cueing import load_cueing
    >>> wo = ClassicalWashout(load_cueing("paper"), dt=1 / 120)
    >>> out = wo.step(np.array([0.0, 0.0, -G]), np.zeros(3))  # level flight: neutral
    >>> float(abs(out.position_B).max()), float(abs(out.attitude).max())
    (0.0, 0.0)
    """

    def __init__(self, params: WashoutParams, dt: float) -> None:
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive and finite (got {dt})")
        self.params = params
        self.dt = dt
        tr, ti, ro = params.translational, params.tilt, params.rotational
        axes = (tr.x, tr.y, tr.z)
        rots = (ro.roll, ro.pitch, ro.yaw)
        nyquist = math.pi / dt
        warps = {f"translational.{n}.omega_hp": getattr(tr, n).omega_hp for n in "xyz"}
        warps["tilt.omega_lp"] = ti.omega_lp
        warps.update({f"rotational.{n}.omega_hp": getattr(ro, n).omega_hp for n in _ROT_AXES})
        for key, w in warps.items():
            if w >= nyquist:  # Tustin pre-warping needs the warp frequency below Nyquist
                raise ConfigError(
                    f"{w:g} rad/s is not below the Nyquist frequency pi/dt = {nyquist:g} rad/s",
                    key=key,
                )

        tfs = [translational_tfs(a) for a in axes]
        # Channel order: position x y z, velocity x y z, acceleration x y z.
        trans: list[ContinuousTF] = [tfs[a][kind] for kind in range(3) for a in range(3)]
        self._trans = FilterBank(trans, dt)
        # Open-loop bank: tilt low-pass of k2 d_y (roll) and k2 d_x (pitch), then p, q, r.
        lp = tilt_tf(ti)
        self._ind = FilterBank([lp, lp, *(rotational_tf(a) for a in rots)], dt)
        ind = BankStepper(self._ind)  # its coefficients in the kernel's layout, its state

        self._buffer = buf = WASHOUT.zeros()
        self._par = WASHOUT.part(buf, "par")
        par = PAR.view(self._par)
        par["dt"] = dt
        par["gain_f"] = [a.gain for a in axes]
        par["limit_f"] = [a.limit_mps2 for a in axes]
        par["gain_w"] = [a.gain for a in rots]
        par["tilt_delta"] = math.radians(ti.rate_limit_deg_s) * dt  # max tilt change per step
        par["gain_tilt"] = ti.gain
        self._st = WASHOUT.part(buf, "st")
        self._flat = WASHOUT.part(buf, "out")
        # the banks' coefficients and states live in the buffer; the FilterBanks filter
        # whole arrays in run(), from and back into those states
        self._z: dict[str, np.ndarray] = {}  # each bank's used state, in the buffer
        self._banks = {"ind": self._ind, "trans": self._trans}
        for name, bank, stepper in (
            ("ind", self._ind, ind),
            ("trans", self._trans, BankStepper(self._trans)),
        ):
            b = WASHOUT.view(buf)[name]
            assert bank.order <= MAX_ORDER
            b["n_par"], b["n_st"] = stepper.par.size, bank.z_flat.size
            b["par"][: stepper.par.size] = stepper.par
            self._z[name] = b["st"][: bank.z_flat.size]
        self._record = WASHOUT.record(buf)[0]
        self.output = WashoutOutput(**_split(self._flat))
        self.reset()

    @property
    def buffer(self) -> np.ndarray:
        """The washout's one buffer (:data:`WASHOUT`), what its kernels take."""
        return self._buffer

    @property
    def flat(self) -> np.ndarray:
        """The output buffer (an :data:`OUTPUT` buffer) that
        :attr:`output`'s arrays view; :func:`washout_step`'s ``out``."""
        return self._flat

    # -- state ----------------------------------------------------------------------------
    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool:
        """Back to a steady state: of level flight, or of the sample ``f_A``, ``w_A`` held.

        Without a sample: neutral, the steady state for level flight ``f = (0, 0, -G)``,
        ``w = 0``: every filter state, the angle integrators and the tilt are zero; so is
        the output. With a sample: the state that this sample, held constant, keeps
        unchanged (module docstring), so that a run starting at trim starts without a
        transient; :attr:`output` is then the output of holding it. A faulty sample
        (non-finite, or a rate beyond :data:`MAX_BODY_RATE`) gives neutral: the first step
        flags it as usual.

        Parameters
        ----------
        f_A : array_like, shape ``(3,)``, optional
            Specific force, body axes, m/s^2.
        w_A : array_like, shape ``(3,)``, optional
            Body rates, rad/s (zero if only ``f_A`` is given).

        Returns
        -------
        bool
            Whether the state is that of the sample (False: neutral).
        """
        self._st[:] = 0.0
        self._z["ind"][:] = 0.0
        self._z["trans"][:] = 0.0
        self._flat[:] = 0.0
        self.output.input_fault = False
        if f_A is None:
            return False
        f = np.array(f_A, dtype=float).reshape(3)
        w = np.zeros(3) if w_A is None else np.array(w_A, dtype=float).reshape(3)
        if not (np.isfinite(f).all() and np.isfinite(w).all()):
            return False
        if np.abs(w).max() > MAX_BODY_RATE:
            return False
        par, st = PAR.view(self.par), STATE.view(self.st)
        lim = par["limit_f"]
        d = [soft_limit_scalar(float(f[0]), lim[0]), soft_limit_scalar(float(f[1]), lim[1])]
        d.append(soft_limit_scalar(float(f[2]) + G, lim[2]))
        k2, kw = par["gain_tilt"], par["gain_w"]
        u_ind = np.array([k2 * d[1], k2 * d[0], *(kw * w)])
        y_ind = u_ind * _dc_gains(self._ind)  # the tilt's sustained force; rates: 0
        st["ind_u0"] = u_ind
        st["ind_y0"] = y_ind
        # What the first step computes from them: the sustained tilt, no rotation.
        tilt_r, tilt_p = 0.0 - math.atan(y_ind[0] / G), math.atan(y_ind[1] / G)
        st["tilt"] = tilt_r, tilt_p
        st["attitude"] = tilt_r, tilt_p, 0.0
        k1 = par["gain_f"]
        u_trans = np.tile(k1 * np.array(_base_demand(tilt_r, tilt_p, 0.0, d[0], d[1], d[2])), 3)
        st["trans_u0"] = u_trans
        st["trans_y0"] = u_trans * _dc_gains(self._trans)
        washout_step(self._record, f, w)  # the output of holding it
        self._z["ind"][:] = 0.0
        self._z["trans"][:] = 0.0
        st["tilt"] = tilt_r, tilt_p
        st["attitude"] = tilt_r, tilt_p, 0.0
        st["angles"] = st["euler_rates"] = 0.0
        return True

    def apply_limit(self, scale: float) -> None:
        """Anti-windup: the safety limiter scaled the commanded deviation by ``scale``.

        Multiplies the washout's whole state -- every filter state (translational
        position/velocity/acceleration filters, tilt low-pass, rotational high-pass), the
        angle integrators, the trapezoidal-rule memory, the rate-limited tilt and the
        attitude used for the next step -- by ``scale``. The neutral state is zero, so this
        moves the washout a fraction ``1 - scale`` of the way to neutral, consistently
        across position, velocity and acceleration: from the next step the output is
        ``scale`` times the response it would have had plus ``1 - scale`` times the
        response from neutral to the same input. Nothing winds up, and position still
        washes out (no integrator is left with an offset). After a start at a sample
        (``reset(f_A, w_A)``) the filter states are deviations from that start's steady
        state, so their part moves towards the start instead (the attitude and tilt still
        towards zero). The last :attr:`output` is left as it was (it is the command before
        the limiter).

        Parameters
        ----------
        scale : float
            In ``[0, 1]``; values above 1 are taken as 1 (no change), below 0 or NaN as 0.
        """
        washout_apply_limit(self._record, float(scale))

    # -- online -----------------------------------------------------------------------------
    def step(self, f_A: np.ndarray, w_A: np.ndarray) -> WashoutOutput:
        """Advance one sample.

        Parameters
        ----------
        f_A : array_like, shape ``(3,)``
            Specific force at the pilot's head, body axes, m/s^2 (level: ``(0, 0, -G)``).
        w_A : array_like, shape ``(3,)``
            Body rates (p, q, r), rad/s.

        Returns
        -------
        WashoutOutput
            :attr:`output`, overwritten in place (copy what you keep).
        """
        if type(f_A) is not np.ndarray or f_A.dtype != np.float64:
            f_A = np.asarray(f_A, dtype=float)  # a list, or other dtypes: one conversion
        if type(w_A) is not np.ndarray or w_A.dtype != np.float64:
            w_A = np.asarray(w_A, dtype=float)
        self.output.input_fault = washout_step(self._record, f_A, w_A)
        return self.output

    # -- batch ------------------------------------------------------------------------------
    def run(self, f_A: np.ndarray, w_A: np.ndarray) -> WashoutRun:
        """Process whole arrays from the current state (and advance it), as stepping would.

        Parameters
        ----------
        f_A : array_like, shape ``(n, 3)``
            Specific force, body axes, m/s^2.
        w_A : array_like, shape ``(n, 3)``
            Body rates, rad/s.

        Returns
        -------
        WashoutRun
            Arrays of shape ``(n, width)``; equal to stepping to 1e-12. Afterwards
            :attr:`output` holds the last sample, as after stepping.
        """
        f = np.array(f_A, dtype=float)  # copies: faulty rows are overwritten below
        w = np.array(w_A, dtype=float)
        if f.ndim != 2 or f.shape[1] != 3 or f.shape != w.shape:
            raise ValueError(f"f_A and w_A must both be (n, 3), got {f.shape} and {w.shape}")
        n = f.shape[0]
        if n == 0:  # lfilter returns an undefined final state for an empty input
            return WashoutRun(
                **{k: np.empty((0, wd)) for k, wd in OUTPUT_FIELDS},
                input_fault=np.zeros(0, dtype=bool),
            )
        with np.errstate(invalid="ignore"):
            fault = ~(np.isfinite(f).all(axis=1) & np.isfinite(w).all(axis=1))
            fault |= (np.abs(w) > MAX_BODY_RATE).any(axis=1)
        f[fault] = (0.0, 0.0, -G)
        w[fault] = 0.0

        par = PAR.view(self.par)
        limit_f, k2 = par["limit_f"], par["gain_tilt"]
        d = np.empty((n, 3))
        for i in range(3):
            d[:, i] = soft_limit(f[:, i] + G if i == 2 else f[:, i], float(limit_f[i]))
        ui = np.empty((n, 5))
        ui[:, 0], ui[:, 1] = k2 * d[:, 1], k2 * d[:, 0]
        ui[:, 2:] = w * par["gain_w"]
        st = STATE.view(self.st)  # the start offsets (reset), as washout_step applies them
        yi = self._filter("ind", ui - st["ind_u0"]) + st["ind_y0"]

        # The sequential part, with exactly the per-step (compiled) arithmetic.
        flat = np.empty((n, OUTPUT.size))
        _sequential(self._buffer, yi, d, flat)
        rows = OUTPUT.rows(flat)
        y = self._filter("trans", np.tile(rows["demand_B"], 3) - st["trans_u0"]) + st["trans_y0"]
        for i, name in enumerate(("position_B", "velocity_B", "acceleration_B")):
            rows[name] = y[:, 3 * i : 3 * i + 3]

        self._flat[:] = flat[-1]
        self.output.input_fault = bool(fault[-1])
        fields = {k: np.ascontiguousarray(v) for k, v in _split(flat).items()}
        return WashoutRun(**fields, input_fault=fault)

    def _filter(self, name: str, u: np.ndarray) -> np.ndarray:
        """Bank ``name``'s ``FilterBank.run`` from the state in the buffer, leaving the
        state stepping would have left there."""
        bank, z = self._banks[name], self._z[name]
        bank.z_flat[:] = z
        y = bank.run(u)
        z[:] = bank.z_flat
        return y
