"""Stewart platform kinematics: inverse (vectorised), Jacobian, forward (Newton-Raphson).

Pose vector convention, everywhere in this package: ``pose = (x, y, z, roll, pitch, yaw)``
with ``(x, y, z) = p_BP_B`` (platform origin from base origin, in {B}, m, z down) and the
Z-Y-X Euler angles of ``R_BP = Rz(yaw) Ry(pitch) Rx(roll)`` (seed eq. 1), rad.

Leg ``i`` is the vector from base joint ``b_i`` to platform joint ``p_BP_B + R_BP P_i``;
its length is what the actuator must make (inverse kinematics). The Jacobian is the
analytic derivative of the six lengths with respect to the pose vector:

    dl_i/dp = u_i^T,   dl_i/d(roll, pitch, yaw) = (R_BP P_i x u_i)^T E(euler)

with ``u_i`` the unit leg vector and ``E`` the map from Euler-angle rates to the angular
velocity in {B} (``omega_B = E euler_dot``; columns ``Rz Ry e_x``, ``Rz e_y``, ``e_z``).

Forward kinematics solves ``ik(pose) = lengths`` by Newton-Raphson with that Jacobian,
from a guess (in the loop: the last achieved pose), and says whether it converged; it
never returns an unconverged pose as if it were right.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import euler_to_matrix

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "FKResult",
    "FKError",
    "KIN",
    "Kinematics",
    "leg_vectors",
    "ik",
    "pose_jacobian",
    "jacobian_condition",
    "fk",
    "kin_lengths",
    "kin_jacobian",
    "kin_condition",
    "kin_solve",
    "kin_top_B",
    "KIN_PAR",
    "KIN_WS",
    "WS_SIZE",
]


class FKResult(NamedTuple):
    """Outcome of :func:`fk`.

    Attributes
    ----------
    pose : numpy.ndarray, shape ``(6,)``
        ``(x, y, z, roll, pitch, yaw)``; the last Newton iterate when not converged.
    iterations : int
        Newton updates made.
    residual : float
        ``max |ik(pose) - lengths|``, m.
    converged : bool
        ``residual <= tol_m`` within the iteration cap.
    """

    pose: np.ndarray
    iterations: int
    residual: float
    converged: bool


class FKError(RuntimeError):
    """Forward kinematics did not converge (see :attr:`result`)."""

    def __init__(self, message: str, result: FKResult) -> None:
        super().__init__(message)
        self.result = result


def _char_length(geom: PlatformGeometry) -> float:
    """Mean platform joint radius: scales the rotational Jacobian columns to metres."""
    return float(np.mean(np.hypot(geom.platform_joints_m[:, 0], geom.platform_joints_m[:, 1])))


# -- compiled per-step kernels ---------------------------------------------------------
#: The kinematics' constants: per leg ``(P_i, b_i)`` (platform joint in {P}, base joint in
#: {B}, m) and ``1 / rho`` (rotational Jacobian columns in metres, see Kinematics).
KIN_PAR = Layout("kinematics constants", [("joints", (6, 6)), ("inv_rho", ())])
#: The kinematics' workspace: ``R_BP`` row by row, ``p``, ``euler``, per leg ``(r, l)``
#: (``r = R_BP P_i``, ``l`` the leg vector), the lengths ``L``, the scaled Jacobian ``Js``
#: (row-major), the Newton residual (then step), and scratch for the LU factors of ``Js``.
KIN_WS = Layout(
    "kinematics workspace",
    [
        ("R", 9), ("p", 3), ("euler", 3), ("legs", (6, 6)), ("L", 6), ("Js", (6, 6)),
        ("residual", 6), ("lu", (6, 6)),
    ],
)  # fmt: skip
WS_SIZE = KIN_WS.size
#: One :class:`Kinematics`' buffer: its constants and its workspace.
KIN = Layout("kinematics", [("par", KIN_PAR), ("ws", KIN_WS)])


@njit
def _lu_solve6(w, b):
    """Solve ``Js x = b`` in place (``b`` becomes ``x``) by LU with partial pivoting.

    Factors a copy of the Jacobian in the scratch part ``lu`` of the workspace record
    ``w``. Returns False, leaving ``b`` unusable, when a pivot is exactly zero (singular),
    as LAPACK's ``getrf`` reports.
    """
    A, Js = w.lu, w.Js
    for i in range(6):
        for c in range(6):
            A[i, c] = Js[i, c]
    for j in range(6):
        p, big = j, abs(A[j, j])
        for i in range(j + 1, 6):
            if abs(A[i, j]) > big:
                p, big = i, abs(A[i, j])
        if not big > 0.0:
            return False
        if p != j:
            for c in range(6):
                A[j, c], A[p, c] = A[p, c], A[j, c]
            b[j], b[p] = b[p], b[j]
        inv = 1.0 / A[j, j]
        for i in range(j + 1, 6):
            m = A[i, j] * inv
            A[i, j] = m
            for c in range(j + 1, 6):
                A[i, c] -= m * A[j, c]
            b[i] -= m * b[j]
    for j in range(5, -1, -1):
        acc = b[j]
        for c in range(j + 1, 6):
            acc -= A[j, c] * b[c]
        b[j] = acc / A[j, j]
    return True


@njit
def kin_lengths(kin, x, y, z, phi, theta, psi):
    """Leg lengths of one pose into the workspace ``kin.ws`` (R, p, euler, legs, L) of the
    kinematics' record ``kin`` (:data:`KIN`)."""
    joints, w = kin.par.joints, kin.ws
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # seed eq. 1, the same entries as frames.euler_to_matrix (tested against it)
    r00, r01, r02 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r10, r11, r12 = sp * ct, cp * cf + sp * st * sf, sp * st * cf - cp * sf
    r20, r21, r22 = -st, ct * sf, ct * cf
    R = w.R
    R[0], R[1], R[2], R[3], R[4] = r00, r01, r02, r10, r11
    R[5], R[6], R[7], R[8] = r12, r20, r21, r22
    w.euler[0], w.euler[1], w.euler[2] = phi, theta, psi
    w.p[0], w.p[1], w.p[2] = x, y, z
    legs, L = w.legs, w.L
    for i in range(6):
        j = joints[i]
        px, py, pz, bx, by, bz = j[0], j[1], j[2], j[3], j[4], j[5]
        ax = r00 * px + r01 * py + r02 * pz
        ay = r10 * px + r11 * py + r12 * pz
        az = r20 * px + r21 * py + r22 * pz
        lx, ly, lz = ax + x - bx, ay + y - by, az + z - bz
        leg = legs[i]
        leg[0], leg[1], leg[2], leg[3], leg[4], leg[5] = ax, ay, az, lx, ly, lz
        L[i] = math.sqrt(lx * lx + ly * ly + lz * lz)


@njit
def kin_top_B(kin, out):
    """Platform joints in {B} of the last pose into ``out`` (18: joint by joint x, y, z)."""
    w = kin.ws
    for i in range(6):
        for c in range(3):
            out[3 * i + c] = w.legs[i, c] + w.p[c]


@njit
def kin_jacobian(kin):
    """Scaled pose Jacobian into ``kin.ws`` at the last :func:`kin_lengths` pose.

    Row ``i``: ``(u_i, (r_i x u_i)^T E / rho)``, ``u_i`` the unit leg vector, ``E`` the
    Euler-rate to angular-velocity map (module docstring).
    """
    w = kin.ws
    theta, psi = w.euler[1], w.euler[2]
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    k = kin.par.inv_rho
    # omega_B = E @ (phi_dot, theta_dot, psi_dot): columns Rz Ry e_x, Rz e_y, e_z; / rho
    e00, e10, e20 = cp * ct * k, sp * ct * k, -st * k
    e01, e11 = -sp * k, cp * k
    for i in range(6):
        leg = w.legs[i]
        rx, ry, rz, lx, ly, lz = leg[0], leg[1], leg[2], leg[3], leg[4], leg[5]
        inv = 1.0 / w.L[i]
        ux, uy, uz = lx * inv, ly * inv, lz * inv
        cx, cy, cz = ry * uz - rz * uy, rz * ux - rx * uz, rx * uy - ry * ux  # r x u
        o = w.Js[i]
        o[0], o[1], o[2] = ux, uy, uz
        o[3] = cx * e00 + cy * e10 + cz * e20
        o[4] = cx * e01 + cy * e11
        o[5] = cz * k


@njit
def kin_condition(kin):
    """2-norm condition number ``sigma_max / sigma_min`` of the scaled Jacobian in
    ``kin.ws``.

    Singular values by one-sided Jacobi (Hestenes): plane rotations of column pairs of a
    copy of ``Js`` (in the scratch part ``lu`` of the workspace) until the columns are orthogonal
    to rounding; the column norms are then the singular values, to full relative accuracy.
    Allocation-free, and several times cheaper than a LAPACK SVD call for a 6 x 6.
    ``inf`` when singular or not finite.
    """
    w = kin.ws
    A, Js = w.lu, w.Js
    for i in range(6):  # A = Js
        for j in range(6):
            v = Js[i, j]
            if not math.isfinite(v):
                return math.inf
            A[i, j] = v
    n2 = w.residual  # squared column norms, kept up to date through the rotations
    for j in range(6):
        acc = 0.0
        for i in range(6):
            x = A[i, j]
            acc += x * x
        n2[j] = acc
    for _ in range(40):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                gamma = 0.0
                for i in range(6):
                    gamma += A[i, p] * A[i, q]
                alpha, beta = n2[p], n2[q]
                if not abs(gamma) > 1e-15 * math.sqrt(alpha * beta):
                    continue  # orthogonal to rounding
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(6):
                    ap, aq = A[i, p], A[i, q]
                    A[i, p] = c * ap - s * aq
                    A[i, q] = s * ap + c * aq
                n2[p] = alpha - t * gamma
                n2[q] = beta + t * gamma
        if not rotated:
            break
    s_max, s_min = 0.0, math.inf
    for j in range(6):
        acc = 0.0  # recomputed: the running norms drift by rounding
        for i in range(6):
            x = A[i, j]
            acc += x * x
        sj = math.sqrt(acc)
        s_max, s_min = max(s_max, sj), min(s_min, sj)
    return s_max / s_min if s_min > 0.0 else math.inf


@njit
def kin_solve(kin, lengths, pose, tol_m, max_iterations):
    """Newton-Raphson forward kinematics, ``pose`` (6) in place; see :meth:`Kinematics.solve`.

    Returns ``(iterations, residual, converged)``.
    """
    inv_rho = kin.par.inv_rho
    w = kin.ws
    it = 0
    jac_done = False
    d, L = w.residual, w.L
    while True:
        kin_lengths(kin, pose[0], pose[1], pose[2], pose[3], pose[4], pose[5])
        res = 0.0
        total = 0.0
        for i in range(6):
            d[i] = L[i] - lengths[i]
            total += d[i]
            a = abs(d[i])
            if a > res:
                res = a
        if not math.isfinite(total):  # NaN or inf anywhere
            return it, math.inf, False
        if res <= tol_m or it >= max_iterations:
            if not jac_done:
                kin_jacobian(kin)
            return it, res, res <= tol_m
        kin_jacobian(kin)
        jac_done = True
        if not _lu_solve6(w, d):  # d becomes the scaled Newton step
            return it, res, False
        for c in range(6):
            pose[c] = pose[c] - d[c] * (1.0 if c < 3 else inv_rho)
        it += 1


class Kinematics:
    """IK / Jacobian / FK workspace for one geometry, for the loop (one pose at a time).

    The per-step work is done by compiled kernels (:func:`kin_lengths`,
    :func:`kin_jacobian`, :func:`kin_solve`, :func:`kin_condition`) on the kinematics'
    record (:attr:`record`: :data:`KIN`, constants ``par`` and workspace ``ws``, read by
    name); the attributes below are views into the workspace :attr:`ws`. The batch
    functions of this module (:func:`ik`, :func:`leg_vectors`) are numpy-vectorised
    instead.

    The Jacobian is kept *scaled*: its rotational columns (m/rad) divided by the mean
    platform joint radius ``rho``, so that a rotation is measured by the arc (m) it moves a
    joint at ``rho`` and every column is in metres of leg per metre of motion. Newton works
    on the scaled form (the same steps, better balanced), and the condition number is
    that of the scaled form, independent of the angle unit.

    Attributes (valid after :meth:`lengths`; ``Js`` after :meth:`jacobian`)
    ----------
    par : numpy.ndarray, shape ``(KIN_PAR.size,)``
        The joints and ``1 / rho``, for the kernels (read-only attribute, as :attr:`ws`).
    ws : numpy.ndarray, shape ``(KIN_WS.size,)``
        The workspace the kernels fill.
    R : numpy.ndarray, shape ``(9,)``
        ``R_BP`` row by row.
    p : numpy.ndarray, shape ``(3,)``
        ``p_BP_B`` of the last pose.
    legs : numpy.ndarray, shape ``(6, 6)``
        Per leg ``(rx, ry, rz, lx, ly, lz)``: ``r = R_BP P_i`` (platform joint from the
        platform origin) and ``l`` the leg vector (base joint to platform joint), in {B}.
    L : numpy.ndarray, shape ``(6,)``
        Leg lengths, m.
    Js : numpy.ndarray, shape ``(6, 6)``
        Scaled pose Jacobian (see above); :meth:`pose_jacobian` gives ``dl/dpose``.
    record : numpy.record
        The :data:`KIN` record of :attr:`memory`, what the kernels take.
    memory : numpy.ndarray, shape ``(KIN.size,)``
        The one buffer both are views of (:data:`KIN`).

    Parameters
    ----------
    geom : PlatformGeometry
    memory : numpy.ndarray, optional
        A :data:`KIN` buffer to keep the arrays in (a stage's part); a new one by default.
    """

    def __init__(self, geom: PlatformGeometry, memory: np.ndarray | None = None) -> None:
        self.rho = _char_length(geom)
        self.memory = KIN.own(memory)
        self._par = KIN.part(self.memory, "par")
        p = KIN_PAR.view(self._par)
        p["joints"] = np.hstack([geom.platform_joints_m, geom.base_joints_m])
        p["inv_rho"] = 1.0 / self.rho
        self._s = np.array([1.0, 1.0, 1.0, 1.0 / self.rho, 1.0 / self.rho, 1.0 / self.rho])
        self._ws = KIN.part(self.memory, "ws")
        ws = KIN_WS.view(self._ws)
        self.R = ws["R"]
        self.p = ws["p"]
        self.legs = ws["legs"]
        self.L = ws["L"]
        self.Js = ws["Js"]
        self.R[[0, 4, 8]] = 1.0
        self._top = np.zeros(18)
        self._record = KIN.record(self.memory)[0]

    @property
    def par(self) -> np.ndarray:
        return self._par

    @property
    def ws(self) -> np.ndarray:
        return self._ws

    @property
    def record(self) -> np.record:
        return self._record

    def lengths(
        self, x: float, y: float, z: float, phi: float, theta: float, psi: float
    ) -> np.ndarray:
        """Leg lengths of one pose; sets ``R``, ``legs`` and ``L``.

        Returns
        -------
        numpy.ndarray, shape ``(6,)``
            ``self.L`` (a view: copy what you keep).
        """
        kin_lengths(self._record, x, y, z, phi, theta, psi)
        return self.L

    def top_B(self) -> np.ndarray:
        """Platform joints in {B} of the last pose, joint by joint ``(x, y, z)``: 18 floats."""
        kin_top_B(self._record, self._top)
        return self._top

    def jacobian(self) -> np.ndarray:
        """Scaled pose Jacobian :attr:`Js`, shape ``(6, 6)``, at the last :meth:`lengths` pose.

        Row ``i``: ``(u_i, (r_i x u_i)^T E / rho)``, ``u_i`` the unit leg vector, ``E`` the
        Euler-rate to angular-velocity map (module docstring).
        """
        kin_jacobian(self._record)
        return self.Js

    def pose_jacobian(self) -> np.ndarray:
        """Unscaled ``dl/dpose`` (m/m, m/rad) of the last :meth:`jacobian`, a new ``(6, 6)``."""
        return self.Js / self._s

    def condition(self) -> float:
        """2-norm condition number of the scaled Jacobian of the last :meth:`jacobian` call.

        ``sigma_max / sigma_min`` (one-sided Jacobi, :func:`kin_condition`); ``inf`` when
        singular.
        """
        return float(kin_condition(self._record))

    def solve(
        self, lengths, pose: np.ndarray, tol_m: float, max_iterations: int
    ) -> tuple[int, float, bool]:
        """Newton-Raphson forward kinematics, in place.

        Parameters
        ----------
        lengths : array_like, shape ``(6,)``
            Target leg lengths, m.
        pose : numpy.ndarray, shape ``(6,)``, float64
            Initial guess on entry, result on exit (the last iterate if not converged).
        tol_m : float
            Converged when ``max |ik(pose) - lengths| <= tol_m``.
        max_iterations : int
            Newton update cap.

        Returns
        -------
        iterations : int
        residual : float
            m (``inf`` if an iterate is not finite).
        converged : bool

        Notes
        -----
        On exit :attr:`Js` is the Jacobian of the last Newton update (evaluated one update
        before the returned pose), or, if no update was needed, at the returned pose: the
        basis of :meth:`condition`.
        """
        L = np.asarray(lengths, dtype=float)
        it, res, ok = kin_solve(self._record, L, pose, float(tol_m), int(max_iterations))
        return int(it), float(res), bool(ok)


def leg_vectors(geom: PlatformGeometry, p_BP_B: np.ndarray, euler: np.ndarray) -> np.ndarray:
    """Leg vectors from base joint to platform joint, in {B}.

    Parameters
    ----------
    geom : PlatformGeometry
    p_BP_B : array_like, shape ``(3,)`` or ``(n, 3)``
        Platform origin in {B}, m.
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(roll, pitch, yaw)`` of {P} in {B}, rad.

    Returns
    -------
    numpy.ndarray, shape ``(6, 3)`` or ``(n, 6, 3)``
    """
    p = np.asarray(p_BP_B, dtype=float)
    R = euler_to_matrix(euler)
    top = np.einsum("...ij,kj->...ki", R, geom.platform_joints_m) + p[..., None, :]
    return top - geom.base_joints_m


def ik(geom: PlatformGeometry, p_BP_B: np.ndarray, euler: np.ndarray) -> np.ndarray:
    """Inverse kinematics: the six leg lengths of a pose (vectorised over time).

    Parameters
    ----------
    geom : PlatformGeometry
    p_BP_B : array_like, shape ``(3,)`` or ``(n, 3)``
        Platform origin in {B}, m (neutral is ``(0, 0, -neutral_height_m)``).
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(roll, pitch, yaw)`` of {P} in {B}, rad.

    Returns
    -------
    numpy.ndarray, shape ``(6,)`` or ``(n, 6)``
        Leg lengths, m.

    Examples
    --------
    >>> from washout_sim.platform import load_platform
    >>> g = load_platform("default")
    >>> L = ik(g, [0.0, 0.0, -g.neutral_height_m], [0.0, 0.0, 0.0])
    >>> bool(abs(L - L[0]).max() < 1e-12)
    True
    """
    legs = leg_vectors(geom, p_BP_B, euler)
    return np.sqrt(np.sum(legs * legs, axis=-1))


def pose_jacobian(geom: PlatformGeometry, pose: np.ndarray) -> np.ndarray:
    """Analytic Jacobian ``dl/dpose`` of the leg lengths, shape ``(6, 6)``.

    Parameters
    ----------
    geom : PlatformGeometry
    pose : array_like, shape ``(6,)``
        ``(x, y, z, roll, pitch, yaw)``.
    """
    k = Kinematics(geom)
    k.lengths(*np.asarray(pose, dtype=float).reshape(6).tolist())
    k.jacobian()
    return k.pose_jacobian()


def jacobian_condition(geom: PlatformGeometry, pose: np.ndarray) -> float:
    """Condition number of the pose Jacobian (rotations scaled to metres), a health signal.

    See :meth:`Kinematics.condition`: the 2-norm condition of the Jacobian with rotations
    scaled to metres. A few inside a sound workspace; it grows without bound toward a
    singular configuration.
    """
    k = Kinematics(geom)
    k.lengths(*np.asarray(pose, dtype=float).reshape(6).tolist())
    k.jacobian()
    return k.condition()


def fk(
    geom: PlatformGeometry,
    lengths: np.ndarray,
    guess_pose: np.ndarray | None = None,
    *,
    tol_m: float = 1e-12,
    max_iterations: int = 50,
    raise_on_failure: bool = False,
) -> FKResult:
    """Forward kinematics: the pose that makes ``lengths``, by Newton-Raphson.

    Parameters
    ----------
    geom : PlatformGeometry
    lengths : array_like, shape ``(6,)``
        Leg lengths, m.
    guess_pose : array_like, shape ``(6,)``, optional
        Starting pose; default neutral. A Stewart platform has several assembly modes:
        Newton finds the one nearest the guess, so warm-start from the last known pose.
    tol_m : float
        Converged when every leg of the pose is within ``tol_m`` of ``lengths``.
    max_iterations : int
        Cap on Newton updates.
    raise_on_failure : bool
        Raise :class:`FKError` instead of returning ``converged=False``.

    Returns
    -------
    FKResult
    """
    k = Kinematics(geom)
    target = np.array(lengths, dtype=float).reshape(6)
    pose = np.array(geom.neutral_pose if guess_pose is None else guess_pose, dtype=float)
    pose = pose.reshape(6)
    it, res, ok = k.solve(target.tolist(), pose, tol_m, max_iterations)
    result = FKResult(pose, it, res, ok)
    if not ok and raise_on_failure:
        raise FKError(
            f"forward kinematics did not converge: residual {res:.3g} m after {it} iterations",
            result,
        )
    return result
