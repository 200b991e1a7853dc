"""Classical washout (seed paper sec. 3; Reid & Nahon's classical algorithm).

One step, from the aircraft cues at the pilot's head (``f_A`` specific force, ``w_A`` body
rates) to the commanded platform motion in {B}:

1. Input scaling and smooth limit, per axis: ``d = soft_limit(k (f_A - f_level))`` with
   ``f_level = (0, 0, -G)``, so the scaled specific force is ``f_s = f_level + d``. Scaling
   the deviation from level flight (rather than ``f_A`` itself) keeps the heave gain from
   turning 1 g into a permanent acceleration demand; for x and y it is the same thing.
2. Tilt coordination (seed eq. 6): the low-pass ``k2 w^2/(s^2 + 2 zeta w s + w^2)`` of
   ``d_x`` and ``d_y`` is the sustained specific force to reproduce with gravity. Pitching
   nose up by theta gives ``f_x = +G sin(theta)`` and rolling right by phi gives
   ``f_y = -G sin(phi)`` (ARCHITECTURE sec. 2), so the target tilt is
   ``theta = asin(lp_x / G)``, ``phi = -asin(lp_y / G)`` (argument clipped to [-1, 1]),
   followed by a rate limit (default 3 deg/s) so the tilt is not felt as rotation.
   A step ``s`` in ``f_x`` below the knee of the limit settles at ``asin(k2 k s / G)``.
3. Rotational channel: ``k w_A`` through ``s^2/(s^2 + 2 zeta w s + w^2)`` (times
   ``s/(s + w_b)``), turned into Euler rates by seed eq. 4 at the previous step's
   commanded attitude (the current one is what is being computed; at 120 Hz the
   explicit choice changes the small cross terms by O(dt)), integrated by the trapezoidal
   rule (the Tustin integrator). Commanded attitude = these angles + the tilt (roll, pitch).
4. Translational channel (seed eq. 1-2, 5): ``a_B = R(beta) f_s + g_B`` with the commanded
   attitude ``beta`` of this step -- it does not depend on the translational channel, so
   no one-step lag is needed; a lag would put a sample of delay on the tilt's gravity
   component and cost 1.8 % of surge gain at 6.3 rad/s with the paper set -- then position,
   velocity and acceleration through ``HP/s^2``, ``HP/s`` and ``HP`` (see
   :mod:`washout_sim.washout.filters`). At neutral attitude and level input ``a_B = 0``.

Neutral state: every filter state, integrator and tilt at zero; level input ``(0, 0, -G)``
with zero rates keeps it there exactly. After motion, translation and tilt return to
neutral, and so does the attitude of single-axis rotations; combined rotations can leave
a small attitude residual, because the high-pass gives each body rate a zero integral but
rotations about different axes do not commute (inherent in integrating seed eq. 4).

Faulty input: a sample with a non-finite element, or a body rate beyond
:data:`MAX_BODY_RATE` (physically meaningless, and the only way to make the finite state
overflow), is replaced by the level-flight input (``f = (0, 0, -G)``, ``w = 0``): the
washout keeps running and returns towards neutral; the sample is flagged ``input_fault``.

Batch form: :meth:`ClassicalWashout.run` filters the open-loop bank (tilt low-pass and
rotational high-pass: their inputs do not depend on the washout's state) with ``lfilter``
over the whole array, loops in Python over the sequential nonlinear part (tilt rate
limit, Euler-rate transform and its integration, base-frame demand) with exactly the
per-step code, then runs the translational bank over the whole demand with ``lfilter``.
:class:`~washout_sim.lti.BankStepper` performs ``lfilter``'s operations in
``lfilter``'s order, so run() equals stepping bit for bit (the contract is 1e-12). That
matters more than it seems: the third-order direct-form filters amplify a one-ulp
difference in their input to about 1e-10 in their output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from washout_sim.config_error import ConfigError
from washout_sim.frames import G
from washout_sim.lti import BankStepper, ContinuousTF, FilterBank
from washout_sim.washout.filters import rotational_tf, tilt_tf, translational_tfs
from washout_sim.washout.params import WashoutParams
from washout_sim.washout.softlimit import soft_limit, soft_limit_scalar

__all__ = ["MAX_BODY_RATE", "OUTPUT_FIELDS", "WashoutOutput", "WashoutRun", "ClassicalWashout"]

#: Body rates above this (rad/s, about 5700 deg/s) are treated as a faulty sample.
MAX_BODY_RATE = 100.0

#: Output fields and their widths, in the order of the internal flat buffer.
OUTPUT_FIELDS: tuple[tuple[str, int], ...] = (
    ("position_B", 3),
    ("velocity_B", 3),
    ("acceleration_B", 3),
    ("attitude", 3),
    ("attitude_rate", 3),
    ("attitude_rot", 3),
    ("euler_rates", 3),
    ("body_rates_hp", 3),
    ("tilt", 2),
    ("tilt_rate", 2),
    ("f_scaled", 3),
    ("demand_B", 3),
)
_WIDTH = sum(w for _, w in OUTPUT_FIELDS)
_N_TRANS = 9  # position, velocity, acceleration: the first nine values
_N_NONLIN = _WIDTH - 6  # then the 19 values of _attitude_step, then f_scaled, demand_B
_ROT_AXES = ("roll", "pitch", "yaw")


@dataclass(eq=False)
class WashoutOutput:
    """One step's commanded platform motion (arrays are views of one preallocated buffer).

    Attributes
    ----------
    position_B, velocity_B, acceleration_B : numpy.ndarray, shape ``(3,)``
        Translational channel: platform displacement from its neutral position (m), its
        velocity (m/s) and acceleration (m/s^2), in {B} (z down).
    attitude : numpy.ndarray, shape ``(3,)``
        Commanded platform attitude (roll, pitch, yaw), rad: ``attitude_rot`` plus the tilt.
    attitude_rate : numpy.ndarray, shape ``(3,)``
        Its rate: ``euler_rates`` plus ``tilt_rate`` (roll, pitch), rad/s.
    attitude_rot : numpy.ndarray, shape ``(3,)``
        Rotational-channel part of the attitude (integrated ``euler_rates``), rad.
    euler_rates : numpy.ndarray, shape ``(3,)``
        Rotational channel's Euler-angle rates (seed eq. 4 of ``body_rates_hp``), rad/s.
    body_rates_hp : numpy.ndarray, shape ``(3,)``
        Scaled and high-passed body rates (p, q, r), rad/s.
    tilt : numpy.ndarray, shape ``(2,)``
        Tilt-coordination angles (roll_tilt, pitch_tilt), rad.
    tilt_rate : numpy.ndarray, shape ``(2,)``
        Their rates, rad/s (``|tilt_rate| <=`` the rate limit).
    f_scaled : numpy.ndarray, shape ``(3,)``
        Scaled, smoothly limited specific force ``f_s`` in {A}, m/s^2 (level: ``(0, 0, -G)``).
    demand_B : numpy.ndarray, shape ``(3,)``
        Translational filters' input ``a_B = R(attitude) f_s + g_B``, m/s^2, in {B}.
    input_fault : bool
        The input sample was replaced by level flight (non-finite or absurd).
    """

    position_B: np.ndarray
    velocity_B: np.ndarray
    acceleration_B: np.ndarray
    attitude: np.ndarray
    attitude_rate: np.ndarray
    attitude_rot: np.ndarray
    euler_rates: np.ndarray
    body_rates_hp: np.ndarray
    tilt: np.ndarray
    tilt_rate: np.ndarray
    f_scaled: np.ndarray
    demand_B: np.ndarray
    input_fault: bool = False


@dataclass(frozen=True, eq=False)
class WashoutRun:
    """Outputs of :meth:`ClassicalWashout.run`: the fields of :class:`WashoutOutput` over time.

    Every array field has shape ``(n, width)`` (width as in :class:`WashoutOutput`);
    ``input_fault`` has shape ``(n,)``, dtype bool.
    """

    position_B: np.ndarray
    velocity_B: np.ndarray
    acceleration_B: np.ndarray
    attitude: np.ndarray
    attitude_rate: np.ndarray
    attitude_rot: np.ndarray
    euler_rates: np.ndarray
    body_rates_hp: np.ndarray
    tilt: np.ndarray
    tilt_rate: np.ndarray
    f_scaled: np.ndarray
    demand_B: np.ndarray
    input_fault: np.ndarray


def _base_demand(
    phi: float, theta: float, psi: float, dx: float, dy: float, dz: float
) -> tuple[float, float, float]:
    """``a_B = R f_s + g_B`` with ``f_s = (dx, dy, dz - G)``, written ``R d + G (e_z - R e_z)``.

    Seed eq. 1-2; exactly zero at neutral attitude for level input (``d = 0``).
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


def _split(flat: np.ndarray) -> dict[str, np.ndarray]:
    """Views of the ``(..., _WIDTH)`` buffer per output field."""
    out, i = {}, 0
    for name, w in OUTPUT_FIELDS:
        out[name] = flat[..., i : i + w]
        i += w
    return out


class ClassicalWashout:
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

    Examples
    --------
    >>> from washout_sim.washout import load_washout
    >>> wo = ClassicalWashout(load_washout("paper"), dt=1 / 120)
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
        # Open-loop bank: tilt low-pass of d_y (roll) and d_x (pitch), then p, q, r.
        lp = tilt_tf(ti)
        self._ind = FilterBank([lp, lp, *(rotational_tf(a) for a in rots)], dt)
        self._ind_step = BankStepper(self._ind)  # same state as the bank, cheaper step

        self._gain_f = (tr.x.gain, tr.y.gain, tr.z.gain)
        self._limit_f = (tr.x.limit_mps2, tr.y.limit_mps2, tr.z.limit_mps2)
        self._gain_w = (ro.roll.gain, ro.pitch.gain, ro.yaw.gain)
        self._tilt_max_delta = math.radians(ti.rate_limit_deg_s) * dt  # max tilt change per step

        self._flat = np.zeros(_WIDTH)
        self._trans_step = BankStepper(self._trans, out=self._flat[:_N_TRANS])
        self.output = WashoutOutput(**_split(self._flat))
        self.reset()

    # -- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Neutral state: the steady state for level flight ``f = (0, 0, -G)``, ``w = 0``.

        Every filter state, the angle integrators and the tilt are zero; so is the output.
        """
        self._trans.reset()
        self._ind.reset()
        self._att = (0.0, 0.0, 0.0)  # commanded attitude of the last step
        self._rot = (0.0, 0.0, 0.0)  # rotational-channel angles
        self._edot = (0.0, 0.0, 0.0)  # last Euler rates (trapezoidal rule memory)
        self._tilt = (0.0, 0.0)  # (roll, pitch) tilt after the rate limit
        self._flat[:] = 0.0
        self.output.input_fault = False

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
        washes out (no integrator is left with an offset). The last :attr:`output` is left
        as it was (it is the command before the limiter).

        Parameters
        ----------
        scale : float
            In ``[0, 1]``; values above 1 are taken as 1 (no change), below 0 or NaN as 0.
        """
        s = float(scale)
        s = 0.0 if not s > 0.0 else min(s, 1.0)  # NaN -> 0: the safe side is neutral
        if s == 1.0:
            return
        self._trans.z *= s
        self._ind.z *= s
        self._att = tuple(s * v for v in self._att)
        self._rot = tuple(s * v for v in self._rot)
        self._edot = tuple(s * v for v in self._edot)
        self._tilt = tuple(s * v for v in self._tilt)

    # -- the sequential nonlinear part, shared by step() and run() ------------------------
    def _attitude_step(
        self, lp_y: float, lp_x: float, p: float, q: float, r: float
    ) -> tuple[float, ...]:
        """Tilt rate limit, Euler rates at the last attitude, trapezoidal integration.

        Returns the 19 values of the output buffer after the translational part.
        """
        dt = self.dt
        # Target tilt: pitch up for forward f_x, roll left (phi < 0) for rightward f_y.
        tgt_r = 0.0 - math.asin(min(1.0, max(-1.0, lp_y / G)))  # 0.0 - : no -0.0 at rest
        tgt_p = math.asin(min(1.0, max(-1.0, lp_x / G)))
        prev_r, prev_p = self._tilt
        m = self._tilt_max_delta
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
        self._tilt = (tgt_r, tgt_p)

        # Seed eq. 4 (first row corrected, REFERENCE.md) at the last commanded attitude.
        phi, theta, _ = self._att
        sf, cf = math.sin(phi), math.cos(phi)
        ct = math.cos(theta)
        tt = math.sin(theta) / ct
        e_r = p + sf * tt * q + cf * tt * r
        e_p = cf * q - sf * r
        e_y = (sf * q + cf * r) / ct
        h = 0.5 * dt
        o_r, o_p, o_y = self._edot
        a_r, a_p, a_y = self._rot
        a_r += h * (o_r + e_r)
        a_p += h * (o_p + e_p)
        a_y += h * (o_y + e_y)
        self._rot = (a_r, a_p, a_y)
        self._edot = (e_r, e_p, e_y)
        phi, theta, psi = a_r + tgt_r, a_p + tgt_p, a_y
        self._att = (phi, theta, psi)
        return (
            phi, theta, psi,
            e_r + rate_r, e_p + rate_p, e_y,
            a_r, a_p, a_y,
            e_r, e_p, e_y,
            p, q, r,
            tgt_r, tgt_p,
            rate_r, rate_p,
        )  # fmt: skip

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
        fx, fy, fz = float(f_A[0]), float(f_A[1]), float(f_A[2])
        p, q, r = float(w_A[0]), float(w_A[1]), float(w_A[2])
        isf = math.isfinite
        fault = not (
            isf(fx) and isf(fy) and isf(fz) and isf(p) and isf(q) and isf(r)
            and abs(p) <= MAX_BODY_RATE and abs(q) <= MAX_BODY_RATE and abs(r) <= MAX_BODY_RATE
        )  # fmt: skip
        if fault:
            fx, fy, fz, p, q, r = 0.0, 0.0, -G, 0.0, 0.0, 0.0
        kx, ky, kz = self._gain_f
        lx, ly, lz = self._limit_f
        dx = soft_limit_scalar(kx * fx, lx)
        dy = soft_limit_scalar(ky * fy, ly)
        dz = soft_limit_scalar(kz * (fz + G), lz)
        kp, kq, kr = self._gain_w
        ind = self._ind_step
        ui = ind.u
        ui[0], ui[1], ui[2], ui[3], ui[4] = dy, dx, kp * p, kq * q, kr * r
        lp_y, lp_x, p_hp, q_hp, r_hp = ind.step().tolist()
        vals = self._attitude_step(lp_y, lp_x, p_hp, q_hp, r_hp)
        ax, ay, az = _base_demand(vals[0], vals[1], vals[2], dx, dy, dz)
        flat = self._flat
        flat[_N_TRANS:_N_NONLIN] = vals
        flat[_N_NONLIN:] = (dx, dy, dz - G, ax, ay, az)
        trans = self._trans_step
        ut = trans.u
        ut[0], ut[1], ut[2], ut[3], ut[4], ut[5], ut[6], ut[7], ut[8] = (
            ax, ay, az, ax, ay, az, ax, ay, az
        )  # fmt: skip
        trans.step()
        self.output.input_fault = fault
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

        d = np.empty((n, 3))
        for i, (k, lim) in enumerate(zip(self._gain_f, self._limit_f, strict=True)):
            d[:, i] = soft_limit(k * (f[:, i] + G) if i == 2 else k * f[:, i], lim)
        ui = np.empty((n, 5))
        ui[:, 0], ui[:, 1] = d[:, 1], d[:, 0]
        ui[:, 2:] = w * np.asarray(self._gain_w)
        yi = self._ind.run(ui)

        # The sequential part, with exactly the per-step arithmetic.
        flat = np.empty((n, _WIDTH))
        att_step = self._attitude_step
        rows = []
        for y_ind, (dx, dy, dz) in zip(yi.tolist(), d.tolist(), strict=True):
            vals = att_step(*y_ind)
            a_B = _base_demand(vals[0], vals[1], vals[2], dx, dy, dz)
            rows.append((*vals, dx, dy, dz - G, *a_B))
        flat[:, _N_TRANS:] = rows
        a = flat[:, _WIDTH - 3 :]
        flat[:, :_N_TRANS] = self._trans.run(np.tile(a, 3))

        self._flat[:] = flat[-1]
        self.output.input_fault = bool(fault[-1])
        fields = {k: np.ascontiguousarray(v) for k, v in _split(flat).items()}
        return WashoutRun(**fields, input_fault=fault)
