"""Actuator servo model: what each leg really does with its commanded length.

Per leg, a second-order position loop with saturations and an optional transport delay:

    a = sat_A(omega^2 (u - l) - 2 zeta omega v),   dv/dt = a,  |v| <= V,   dl/dt = v

with ``u`` the commanded length ``D`` loop steps ago (ring buffer; ``D = round(servo_delay_s
/ dt)``), held over the step (zero-order hold, as a host set-point is), ``omega`` and
``zeta`` from the geometry (defaults and their source there), ``A`` and ``V`` the leg
limits.

Discretisation, per substep ``h = dt / N`` (``N`` the smallest with ``omega h <= 0.25``,
1 at 120 Hz with the default servo): while neither saturation acts, the exact
zero-order-hold solution (the matrix exponential of the linear loop, computed once), so
the linear servo has no discretisation error at all; when the exact step would need more
than ``A`` of mean acceleration or end above ``V``, constant-acceleration kinematics with
the demanded acceleration clipped to ``A`` and the velocity to ``V``. Why not the exact form
alone: with saturations the model is nonlinear and the exact form holds only while neither
acts; why not a plain integrator (Euler, RK): their error in the linear regime, where the
servo spends nearly all its time, would be of order ``omega h`` (1 % at 3 substeps for
semi-implicit Euler), the exact step has none. ``tests/test_platform_servo`` checks both
regimes against a tight ODE solution.

Why the achieved length stays inside the guard's stroke (see :func:`linear_command_limits`):
the guard (:mod:`.guard`) bounds the step and the change of step of the commanded lengths
with limits derived from this model, low enough that the servo's velocity and substep mean
acceleration stay within ``V`` and ``A``; then neither saturation ever acts, the kernel takes
its exact linear branch at every substep, and the linear servo with ``zeta >= 1`` keeps
``l`` inside the commanded range.

Compiled kernel (see :mod:`washout_sim.infra.jit`): :func:`servo_advance` ``(servo, l_cmd)``,
on the servo's record (:attr:`ServoModel.record`, laid out as :data:`SERVO`:
:data:`SERVO_PAR` and :data:`SERVO_ST`, whose delay line's used part is
:attr:`ServoModel.st_layout`), read by name.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import KernelArrays, Layout

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "DELAY_ROWS_MAX",
    "SERVO",
    "SERVO_PAR",
    "SERVO_ST",
    "ServoModel",
    "linear_command_limits",
    "oscillator_transition",
    "servo_advance",
    "substeps_for",
]

#: ``omega h`` per substep at most (module docstring).
_OMEGA_H_MAX = 0.25
#: The limits the guard is given are this much below the proven bound, for rounding.
_ROUNDING = 1e-9

#: The servo's constants: stiffness ``k = omega^2``, damping ``c = 2 zeta omega``, the
#: substep ``h`` (s), the leg limits ``A`` and ``V``, ``Phi`` (the exact substep, row by
#: row), ``A h``, ``1 / dt``, the number of substeps and the rows of the delay line
#: (``D + 1``).
SERVO_PAR = Layout(
    "servo constants",
    [
        ("k", ()), ("c", ()), ("h", ()), ("a_max", ()), ("v_max", ()), ("phi", (2, 2)),
        ("dv_max", ()), ("inv_dt", ()), ("substeps", ()), ("delay_rows", ()),
    ],
)  # fmt: skip
#: The most rows a delay line holds: ``servo_delay_s`` is at most 1 s
#: (:class:`~.geometry.PlatformGeometry`) and the loop runs at 1000 Hz at most
#: (:data:`washout_sim.run.cues_input.MAX_RATE_HZ`), so ``D + 1 <= 1001``. A fixed capacity
#: keeps the platform stage's buffer one layout (its kernels compile once).
DELAY_ROWS_MAX = 1001
#: The servo's state: the achieved ``length`` (m), ``velocity`` (m/s), ``acceleration``
#: (m/s^2, the mean over the last step), the delay line's next row ``head`` and the delay
#: line, of which the first ``D + 1`` rows of 6 commanded lengths are used (that part's
#: layout is :attr:`ServoModel.st_layout`).
SERVO_ST = Layout(
    "servo state",
    [
        ("length", 6), ("velocity", 6), ("acceleration", 6), ("head", ()),
        ("delay_line", (DELAY_ROWS_MAX, 6)),
    ],
)  # fmt: skip
#: One :class:`ServoModel`'s buffer: its constants and its state.
SERVO = Layout("servo", [("par", SERVO_PAR), ("st", SERVO_ST)])


@njit
def servo_advance(servo, l_cmd):
    """One loop step of the six servos (the kernel of :meth:`ServoModel.advance`).

    Parameters
    ----------
    servo : numpy.record
        The servo's record (:data:`SERVO`): its constants ``par``, and its state ``st``,
        updated: ``length``, ``velocity`` and ``acceleration`` become those at the end of
        the step.
    l_cmd : numpy.ndarray, shape ``(6,)``
        Commanded lengths this step, m.
    """
    p, s = servo.par, servo.st
    n_buf = int(p.delay_rows)
    head = int(s.head)
    row = s.delay_line[head]
    for i in range(6):
        row[i] = l_cmd[i]
    head = (head + 1) % n_buf
    s.head = head
    row = s.delay_line[head]  # the oldest entry: D steps ago (this step's if D = 0)
    k, c, h, A, V = p.k, p.c, p.h, p.a_max, p.v_max
    phi = p.phi
    p11, p12, p21, p22 = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
    dv_max = p.dv_max
    inv_dt = p.inv_dt
    n = int(p.substeps)
    length, velocity, acceleration = s.length, s.velocity, s.acceleration
    for i in range(6):
        ui, li, vi = row[i], length[i], velocity[i]
        v0 = vi
        for _ in range(n):
            e = li - ui
            v = p21 * e + p22 * vi
            if -V <= v <= V and -dv_max <= v - vi <= dv_max:  # linear: exact
                li = ui + p11 * e + p12 * vi
            else:  # saturated: constant clipped acceleration over the substep
                a = -k * e - c * vi
                a = A if a > A else (-A if a < -A else a)
                v = vi + a * h
                v = V if v > V else (-V if v < -V else v)
                li += 0.5 * (vi + v) * h
            vi = v
        length[i], velocity[i], acceleration[i] = li, vi, (vi - v0) * inv_dt


def oscillator_transition(k: float, c: float, h: float) -> np.ndarray:
    """``expm(A h)`` for ``A = [[0, 1], [-k, -c]]`` (the servo's error dynamics), exactly.

    With ``a = c / 2`` and ``q^2 = a^2 - k``, ``B = A + a I`` has ``B^2 = q^2 I``, so
    ``expm(A h) = exp(-a h) (C I + S B)`` with ``C = cosh(q h)``, ``S = sinh(q h) / q``
    (``cos`` and ``sin`` for ``q^2 < 0``; ``C = 1``, ``S = h`` for a critically damped servo,
    ``q = 0``). The closed form keeps ``scipy.linalg`` (0.4 s of imports) out of ``fly``;
    ``tests/test_platform_servo`` holds it against ``scipy.linalg.expm``.

    Parameters
    ----------
    k, c : float
        Stiffness ``omega^2`` (1/s^2) and damping ``2 zeta omega`` (1/s).
    h : float
        Time step, s.

    Returns
    -------
    numpy.ndarray, shape ``(2, 2)``
        The state transition over ``h`` of ``(e, v)``.

    Examples
    --------
    A critically damped servo (``omega = 1``, ``zeta = 1``) over one second:
    ``exp(-1) [[2, 1], [-1, 0]]``.

    >>> print(np.round(oscillator_transition(1.0, 2.0, 1.0), 4))
    [[ 0.7358  0.3679]
     [-0.3679  0.    ]]
    """
    a = 0.5 * c
    q2 = a * a - k
    if q2 > 0.0:
        q = math.sqrt(q2)
        C, S = math.cosh(q * h), math.sinh(q * h) / q
    elif q2 < 0.0:
        q = math.sqrt(-q2)
        C, S = math.cos(q * h), math.sin(q * h) / q
    else:
        C, S = 1.0, h
    e = math.exp(-a * h)
    return np.array([[e * (C + S * a), e * S], [-e * S * k, e * (C - S * a)]])


def substeps_for(omega: float, dt: float) -> int:
    """Substeps per loop step: the smallest ``N`` with ``omega dt / N <= 0.25``."""
    return max(1, math.ceil(omega * dt / _OMEGA_H_MAX - 1e-12))


@functools.lru_cache(maxsize=64)
def linear_command_limits(
    omega: float, zeta: float, dt: float, v_max: float, a_max: float
) -> tuple[float, float]:
    """Command limits under which the servo never saturates (the guard's limits).

    Parameters
    ----------
    omega, zeta : float
        Servo natural frequency (rad/s) and damping ratio, ``zeta >= 1``.
    dt : float
        Loop step, s.
    v_max, a_max : float
        Leg velocity and acceleration limits (m/s, m/s^2), the servo's saturations.

    Returns
    -------
    v_cmd, a_cmd : float
        Velocity and acceleration limits for the commanded lengths (``v_cmd <= v_max``,
        ``a_cmd <= a_max``), in the guard's sense: steps ``|w_k| <= v_cmd dt`` and changes
        of step ``|w_k - w_{k-1}| <= a_cmd dt^2``.

    Notes
    -----
    The argument. Let the guard's commanded length ``c_k`` be held over step ``k`` (zero-
    order hold, after the delay, which only shifts time), from rest at ``c_{-1}`` with the
    servo at rest there too. While no saturation acts the servo is linear, with impulse
    response ``g(t)`` (``g(0) = 0``, ``integral g = 1``), and at ``t = t_n + tau``

    * ``v(t) = sum_j w_{n-j} g(tau + j dt)``;
    * the mean acceleration over the substep ``[tau, tau + h]`` is
      ``sum_j w_{n-j} q_j``, ``q_j = (g(tau + h + j dt) - g(tau + j dt)) / h``; by parts,
      ``= w_n Q - sum_{i >= 1} (w_{n-i+1} - w_{n-i}) T_i`` with the tail sums
      ``T_i = sum_{j >= i} q_j`` and ``Q = T_0``.

    So ``|v| <= (v_cmd dt) sum_j g(tau + j dt)`` (``g >= 0``) and
    ``|mean a| <= v_cmd dt |Q| + a_cmd dt^2 sum_{i >= 1} |T_i|``, at every substep start
    ``tau = m h`` (``g`` is sampled there exactly, by the same matrix exponential as the
    kernel, :func:`oscillator_transition`; ``T_i`` summed until ``g`` has decayed by
    ``e^-45``). ``v_cmd`` and ``a_cmd``
    are the largest (up to ``v_max``, ``a_max``) that keep both bounds at most
    ``(1 - 1e-9) v_max``, ``(1 - 1e-9) a_max``: ``v_cmd`` first, but at most what leaves
    half of ``a_max`` for the change of step, then ``a_cmd`` from what is left. Then the
    kernel's test for its exact linear branch (end velocity within ``V``, mean substep
    acceleration within ``A``) holds at every substep, so by induction no saturation
    ever acts: the model *is* the linear servo, sampled exactly. With ``zeta >= 1``,
    ``g >= 0``, so ``l(t) = c_{-1} + sum_k w_k s(t - t_k)`` with the step response
    ``s`` non-decreasing from 0 to 1 is a convex combination of the ``c_k``: the achieved
    length stays inside ``[min c, max c]``, i.e. inside the guard's stroke
    ``[lo, hi]``, and the velocity and mean acceleration inside ``v_max`` and ``a_max``.
    ``tests/test_platform_servo_safety`` checks it with hostile streams and random servos.

    With the default servo at 120 Hz both bounds already hold for ``v_max``, ``a_max``
    (no derating). A servo fast for its loop step (``omega dt`` well above 0.25) would
    follow each held step as a jump, with accelerations near ``omega^2 w``: the limits
    here then shrink fast, which is why :class:`~.geometry.PlatformGeometry` bounds
    ``servo_omega_rad_s``.
    """
    if not (zeta >= 1.0 and omega > 0.0 and dt > 0.0):
        raise ValueError("linear_command_limits needs zeta >= 1, omega > 0 and dt > 0")
    n_sub = substeps_for(omega, dt)
    h = dt / n_sub
    Phi = oscillator_transition(omega * omega, 2.0 * zeta * omega, h)
    # the slowest pole, omega (zeta - sqrt(zeta^2 - 1)), written without cancellation
    p_slow = omega / (zeta + math.sqrt(zeta * zeta - 1.0))
    n_steps = math.ceil((45.0 / p_slow + 45.0 / omega) / dt) + 2
    n = n_steps * n_sub + 1
    # (e, v) after a unit step from rest: v is g at the substep grid, by doubling blocks
    X = np.empty((n, 2))
    X[0] = (-1.0, 0.0)
    k, P = 1, Phi
    while k < n:
        m = min(k, n - k)
        X[k : k + m] = X[:m] @ P.T
        P = P @ P
        k += m
    g = X[:, 1]
    g_steps = g[: n_steps * n_sub].reshape(n_steps, n_sub)  # [j, m] = g(m h + j dt)
    q = (np.diff(g) / h).reshape(n_steps, n_sub)
    T = np.cumsum(q[::-1], axis=0)[::-1]  # T[i, m] = sum_{j >= i} q[j, m]
    vel_gain = float(g_steps.sum(axis=0).max()) * dt  # |v| <= vel_gain v_cmd
    acc_q = np.abs(T[0]) * dt  # per unit v_cmd
    acc_t = np.abs(T[1:]).sum(axis=0) * dt * dt  # per unit a_cmd
    v_lim, a_lim = (1.0 - _ROUNDING) * v_max, (1.0 - _ROUNDING) * a_max
    q_max = float(acc_q.max())  # 0 to rounding with one substep: the sum telescopes
    v_cmd = min(v_max, v_lim / vel_gain, 0.5 * a_lim / q_max if q_max > 0.0 else math.inf)
    a_cmd = min(a_max, float(((a_lim - v_cmd * acc_q) / acc_t).min()))
    return v_cmd, a_cmd


class ServoModel(KernelArrays):
    """Six leg servos (see the module docstring).

    Parameters
    ----------
    geom : PlatformGeometry
    dt : float
        Loop step, s.
    memory : numpy.ndarray, optional
        A :data:`SERVO` buffer to keep :attr:`par` and :attr:`st` in (a stage's part); a
        new one by default.

    Attributes
    ----------
    pos, vel, acc : numpy.ndarray, shape ``(6,)``
        State after the last :meth:`advance` or :meth:`step` (m, m/s, m/s^2); views of
        :attr:`st`.
    length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
        The same arrays as ``pos``, ``vel``, ``acc`` (what :meth:`step` returns).
    delay_steps : int
        Transport delay in loop steps.
    substeps : int
    par, st : numpy.ndarray
        Constants and state of :func:`servo_advance` (read-only attributes: the arrays are
        updated in place, never replaced).
    st_layout : washout_sim.infra.layout.Layout
        The layout of the used part of :attr:`st`: :data:`SERVO_ST`, then ``delay_line``,
        shape ``(D + 1, 6)`` (the rest, up to :data:`DELAY_ROWS_MAX` rows, is unused).
    record : numpy.record
        The :data:`SERVO` record of :attr:`memory`, what :func:`servo_advance` takes.
    """

    def __init__(self, geom: PlatformGeometry, dt: float, memory: np.ndarray | None = None) -> None:
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        self.dt = float(dt)
        self.memory = SERVO.own(memory)
        w, z = geom.servo_omega_rad_s, geom.servo_zeta
        self.substeps = substeps_for(w, self.dt)
        self.h = self.dt / self.substeps
        self._k = w * w
        self._c = 2.0 * z * w
        # exact substep of the error dynamics (e = l - u, v): d/dt (e, v) = A (e, v)
        Phi = oscillator_transition(self._k, self._c, self.h)
        self._phi = tuple(float(x) for x in Phi.ravel())
        self.a_max = geom.max_acceleration_mps2
        self.v_max = geom.max_velocity_mps
        self.delay_steps = int(round(geom.servo_delay_s / self.dt))
        n_buf = self.delay_steps + 1
        if n_buf > DELAY_ROWS_MAX:
            raise ValueError(
                f"servo delay of {self.delay_steps} steps is beyond the delay line's "
                f"{DELAY_ROWS_MAX - 1} (servo_delay_s <= 1 s at <= 1000 Hz)"
            )
        self._par = SERVO.part(self.memory, "par")
        p = SERVO_PAR.view(self._par)
        p["k"], p["c"], p["h"], p["a_max"], p["v_max"] = (
            self._k, self._c, self.h, self.a_max, self.v_max,
        )  # fmt: skip
        p["phi"] = Phi
        p["dv_max"], p["inv_dt"] = self.a_max * self.h, 1.0 / self.dt
        p["substeps"], p["delay_rows"] = self.substeps, n_buf
        self.st_layout = Layout(
            "servo state (used)",
            [*((n, SERVO_ST.shape(n)) for n in SERVO_ST.names[:-1]), ("delay_line", (n_buf, 6))],
        )
        assert self.st_layout.at("delay_line") == SERVO_ST.at("delay_line")  # its first rows
        self._st = SERVO.part(self.memory, "st")
        self._record = SERVO.record(self.memory)[0]
        st = self.st_layout.view(self._st[: self.st_layout.size])
        self.pos = self.length = st["length"]
        self.vel = self.velocity = st["velocity"]
        self.acc = self.acceleration = st["acceleration"]
        self._buf = st["delay_line"]
        self._head = self._st[SERVO_ST.slice("head")]
        self._cmd = np.zeros(6)
        self.reset(geom.neutral_lengths_m.tolist())

    def reset(self, lengths) -> None:
        """At rest at ``lengths`` (6 floats); the delay line is filled with them."""
        self.pos[:] = [float(x) for x in lengths]
        self.vel[:] = 0.0
        self.acc[:] = 0.0
        self._buf[:] = self.pos
        self._head[0] = 0.0

    def advance(self, l_cmd) -> None:
        """One loop step (the state is left in :attr:`pos`, :attr:`vel`, :attr:`acc`).

        Parameters
        ----------
        l_cmd : array_like, shape ``(6,)``
            Commanded lengths this step, m.
        """
        if type(l_cmd) is not np.ndarray or l_cmd.dtype != np.float64:
            self._cmd[:] = l_cmd
            l_cmd = self._cmd
        servo_advance(self._record, l_cmd)

    def step(self, l_cmd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One loop step.

        Parameters
        ----------
        l_cmd : array_like, shape ``(6,)``
            Commanded lengths, m.

        Returns
        -------
        length, velocity, acceleration : numpy.ndarray, shape ``(6,)``
            The state at the end of the step (the reused :attr:`length` ... buffers); the
            acceleration is the mean over the step, ``(v_k - v_{k-1}) / dt``.
        """
        self.advance(l_cmd)
        return self.length, self.velocity, self.acceleration
