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
from scipy.linalg import lapack

from washout_sim.frames import euler_to_matrix

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = [
    "FKResult",
    "FKError",
    "Kinematics",
    "leg_vectors",
    "ik",
    "pose_jacobian",
    "jacobian_condition",
    "fk",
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


class Kinematics:
    """IK / Jacobian / FK workspace for one geometry, for the loop (one pose at a time).

    The per-step kernels run on Python floats: for six legs that is several times faster
    than numpy calls on ``(6, 3)`` arrays, whose fixed cost per call dominates at this
    size. The batch functions of this module (:func:`ik`, :func:`leg_vectors`) are
    numpy-vectorised instead.

    The Jacobian is kept *scaled*: its rotational columns (m/rad) divided by the mean
    platform joint radius ``rho``, so that a rotation is measured by the arc (m) it moves a
    joint at ``rho`` and every column is in metres of leg per metre of motion. Newton works
    on the scaled form (the same steps, better balanced), and the condition number is
    that of the scaled form, independent of the angle unit.

    Attributes (valid after :meth:`lengths`; ``Js`` after :meth:`jacobian`)
    ----------
    R : list of float, 9
        ``R_BP`` row by row.
    legs : list of tuple, 6
        Per leg ``(rx, ry, rz, lx, ly, lz)``: ``r = R_BP P_i`` (platform joint from the
        platform origin) and ``l`` the leg vector (base joint to platform joint), in {B}.
    L : list of float, 6
        Leg lengths, m.
    Js : numpy.ndarray, shape ``(6, 6)``
        Scaled pose Jacobian (see above); :meth:`pose_jacobian` gives ``dl/dpose``.
    """

    def __init__(self, geom: PlatformGeometry) -> None:
        self._PB = tuple(
            tuple(float(v) for v in p) + tuple(float(v) for v in b)
            for p, b in zip(geom.platform_joints_m, geom.base_joints_m, strict=True)
        )
        self.rho = _char_length(geom)
        self._s = (1.0, 1.0, 1.0, 1.0 / self.rho, 1.0 / self.rho, 1.0 / self.rho)
        self.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        self.p = (0.0, 0.0, 0.0)
        self.legs: list[tuple[float, ...]] = []
        self.L: list[float] = []
        self._euler = (0.0, 0.0, 0.0)
        self.Js = np.zeros((6, 6))
        self._J36 = self.Js.reshape(36)
        self._lu: tuple | None = None
        self.r = np.zeros(6)

    def lengths(
        self, x: float, y: float, z: float, phi: float, theta: float, psi: float
    ) -> list[float]:
        """Leg lengths of one pose; sets ``R``, ``legs`` and ``L``.

        Returns
        -------
        list of float, 6
            ``self.L``.
        """
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        # seed eq. 1, the same entries as frames.euler_to_matrix (tested against it)
        r00, r01, r02 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
        r10, r11, r12 = sp * ct, cp * cf + sp * st * sf, sp * st * cf - cp * sf
        r20, r21, r22 = -st, ct * sf, ct * cf
        self.R = [r00, r01, r02, r10, r11, r12, r20, r21, r22]
        self._euler = (phi, theta, psi)
        self.p = (x, y, z)
        sqrt = math.sqrt
        legs = []
        L = []
        for px, py, pz, bx, by, bz in self._PB:
            ax = r00 * px + r01 * py + r02 * pz
            ay = r10 * px + r11 * py + r12 * pz
            az = r20 * px + r21 * py + r22 * pz
            lx, ly, lz = ax + x - bx, ay + y - by, az + z - bz
            legs.append((ax, ay, az, lx, ly, lz))
            L.append(sqrt(lx * lx + ly * ly + lz * lz))
        self.legs = legs
        self.L = L
        return L

    def top_B(self) -> list[float]:
        """Platform joints in {B} of the last pose, joint by joint ``(x, y, z)``: 18 floats."""
        x, y, z = self.p
        out: list[float] = []
        for ax, ay, az, _, _, _ in self.legs:
            out += (ax + x, ay + y, az + z)
        return out

    def jacobian(self) -> np.ndarray:
        """Scaled pose Jacobian :attr:`Js`, shape ``(6, 6)``, at the last :meth:`lengths` pose.

        Row ``i``: ``(u_i, (r_i x u_i)^T E / rho)``, ``u_i`` the unit leg vector, ``E`` the
        Euler-rate to angular-velocity map (module docstring).
        """
        phi, theta, psi = self._euler
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        k = self._s[3]
        # omega_B = E @ (phi_dot, theta_dot, psi_dot): columns Rz Ry e_x, Rz e_y, e_z; / rho
        e00, e10, e20 = cp * ct * k, sp * ct * k, -st * k
        e01, e11 = -sp * k, cp * k
        Jl: list[float] = []
        for (rx, ry, rz, lx, ly, lz), Li in zip(self.legs, self.L, strict=True):
            inv = 1.0 / Li
            ux, uy, uz = lx * inv, ly * inv, lz * inv
            cx, cy, cz = ry * uz - rz * uy, rz * ux - rx * uz, rx * uy - ry * ux  # r x u
            Jl += (ux, uy, uz, cx * e00 + cy * e10 + cz * e20, cx * e01 + cy * e11, cz * k)
        self._J36[:] = Jl
        self._lu = None
        return self.Js

    def pose_jacobian(self) -> np.ndarray:
        """Unscaled ``dl/dpose`` (m/m, m/rad) of the last :meth:`jacobian`, a new ``(6, 6)``."""
        return self.Js / np.array(self._s)

    def _factor(self) -> tuple:
        if self._lu is None:
            lu, piv, info = lapack.dgetrf(self.Js)
            self._lu = (lu, piv, info)
        return self._lu

    def condition(self) -> float:
        """2-norm condition number of the scaled Jacobian of the last :meth:`jacobian` call.

        ``sigma_max / sigma_min`` (LAPACK ``dgesvd``); ``inf`` when singular.
        """
        s = lapack.dgesvd(self.Js, compute_uv=0)[1]
        return float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf

    def solve(
        self, lengths, pose: np.ndarray, tol_m: float, max_iterations: int
    ) -> tuple[int, float, bool]:
        """Newton-Raphson forward kinematics, in place.

        Parameters
        ----------
        lengths : sequence of float, 6
            Target leg lengths, m.
        pose : numpy.ndarray, shape ``(6,)``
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
        r = self.r
        q = pose.tolist()
        sc = self._s
        it = 0
        jac_done = False
        while True:
            L = self.lengths(q[0], q[1], q[2], q[3], q[4], q[5])
            d = [a - b for a, b in zip(L, lengths, strict=True)]
            res = max(map(abs, d))
            if not math.isfinite(sum(d)):  # NaN or inf anywhere (max() may skip a NaN)
                pose[:] = q
                return it, math.inf, False
            if res <= tol_m or it >= max_iterations:
                if not jac_done:
                    self.jacobian()
                pose[:] = q
                return it, res, res <= tol_m
            self.jacobian()
            jac_done = True
            lu, piv, info = self._factor()
            if info != 0:
                pose[:] = q
                return it, res, False
            r[:] = d
            dq = lapack.dgetrs(lu, piv, r)[0].tolist()
            q = [a - b * c for a, b, c in zip(q, dq, sc, strict=True)]
            it += 1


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
