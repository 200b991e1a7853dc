"""Frames, rotations, Euler-rate transforms, gravity and unit conversions.

One convention everywhere (ARCHITECTURE section 2): right-handed frames, x forward,
y right, z down. Attitude is Z-Y-X Euler angles ``(roll phi, pitch theta, yaw psi)`` and

    R = Rz(psi) @ Ry(theta) @ Rx(phi)

maps vectors from the body frame to the reference frame (seed paper eq. 1). Specific
force is ``f = a - g``; with z down, gravity in the reference frame is ``(0, 0, +G)``, so
an aircraft in level unaccelerated flight reads ``f_A = (0, 0, -G)``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "G",
    "FT",
    "KT",
    "g_B",
    "rotx",
    "roty",
    "rotz",
    "euler_to_matrix",
    "matrix_to_euler",
    "body_rates_to_euler_rates",
    "euler_rates_to_body_rates",
    "specific_force_body",
]

#: Standard gravity, m/s^2 (ISO 80000-3 / CGPM 1901).
G = 9.80665
#: One international foot in metres.
FT = 0.3048
#: One knot in m/s (1852 m per hour).
KT = 1852.0 / 3600.0


def g_B() -> np.ndarray:
    """Gravity in a z-down reference frame, ``(0, 0, +G)`` m/s^2, shape ``(3,)``."""
    return np.array([0.0, 0.0, G])


def rotx(phi: float) -> np.ndarray:
    """Rotation about x by ``phi`` rad (body to reference), shape ``(3, 3)``."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def roty(theta: float) -> np.ndarray:
    """Rotation about y by ``theta`` rad (body to reference), shape ``(3, 3)``."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotz(psi: float) -> np.ndarray:
    """Rotation about z by ``psi`` rad (body to reference), shape ``(3, 3)``."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_matrix(euler: np.ndarray) -> np.ndarray:
    """Rotation matrix of Z-Y-X Euler angles, seed eq. 1.

    Parameters
    ----------
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(roll phi, pitch theta, yaw psi)`` in rad.

    Returns
    -------
    numpy.ndarray, shape ``(3, 3)`` or ``(n, 3, 3)``
        ``Rz(psi) @ Ry(theta) @ Rx(phi)``: body to reference.

    Examples
    --------
    >>> import numpy as np
    >>> R = euler_to_matrix([0.1, 0.2, 0.3])
    >>> bool(np.allclose(R, rotz(0.3) @ roty(0.2) @ rotx(0.1)))
    True
    """
    e = np.asarray(euler, dtype=float)
    phi, theta, psi = e[..., 0], e[..., 1], e[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    R = np.empty(e.shape[:-1] + (3, 3))
    R[..., 0, 0] = cp * ct
    R[..., 0, 1] = cp * st * sf - sp * cf
    R[..., 0, 2] = cp * st * cf + sp * sf
    R[..., 1, 0] = sp * ct
    R[..., 1, 1] = cp * cf + sp * st * sf
    R[..., 1, 2] = sp * st * cf - cp * sf
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sf
    R[..., 2, 2] = ct * cf
    return R


def matrix_to_euler(R: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angles ``(phi, theta, psi)`` of a rotation matrix (inverse of seed eq. 1).

    Parameters
    ----------
    R : array_like, shape ``(3, 3)`` or ``(n, 3, 3)``

    Returns
    -------
    numpy.ndarray, shape ``(3,)`` or ``(n, 3)``
        Pitch in ``[-pi/2, pi/2]``, roll and yaw in ``(-pi, pi]``.
    """
    R = np.asarray(R, dtype=float)
    out = np.empty(R.shape[:-2] + (3,))
    out[..., 0] = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    out[..., 1] = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    out[..., 2] = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return out


def body_rates_to_euler_rates(euler: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Euler-angle rates from body rates, seed eq. 4 (first row corrected, REFERENCE.md).

    Parameters
    ----------
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(phi, theta, psi)``, rad.
    w : array_like, shape ``(3,)`` or ``(n, 3)``
        Body rates ``(p, q, r)``, rad/s.

    Returns
    -------
    numpy.ndarray
        ``(phi_dot, theta_dot, psi_dot)``, rad/s, same shape as ``w``.
    """
    e = np.asarray(euler, dtype=float)
    w = np.asarray(w, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    ct, tt = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    out = np.empty(np.broadcast_shapes(e.shape, w.shape))
    out[..., 0] = p + sf * tt * q + cf * tt * r
    out[..., 1] = cf * q - sf * r
    out[..., 2] = (sf * q + cf * r) / ct
    return out


def euler_rates_to_body_rates(euler: np.ndarray, euler_dot: np.ndarray) -> np.ndarray:
    """Body rates from Euler-angle rates, seed eq. 3 (inverse of eq. 4).

    Parameters
    ----------
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(phi, theta, psi)``, rad.
    euler_dot : array_like, shape ``(3,)`` or ``(n, 3)``
        ``(phi_dot, theta_dot, psi_dot)``, rad/s.

    Returns
    -------
    numpy.ndarray
        ``(p, q, r)``, rad/s.
    """
    e = np.asarray(euler, dtype=float)
    d = np.asarray(euler_dot, dtype=float)
    sf, cf = np.sin(e[..., 0]), np.cos(e[..., 0])
    st, ct = np.sin(e[..., 1]), np.cos(e[..., 1])
    out = np.empty(np.broadcast_shapes(e.shape, d.shape))
    out[..., 0] = d[..., 0] - st * d[..., 2]
    out[..., 1] = cf * d[..., 1] + sf * ct * d[..., 2]
    out[..., 2] = -sf * d[..., 1] + cf * ct * d[..., 2]
    return out


def specific_force_body(euler: np.ndarray, a_ref: np.ndarray) -> np.ndarray:
    """Specific force in the body frame, ``f = R^T (a - g)``.

    Parameters
    ----------
    euler : array_like, shape ``(3,)`` or ``(n, 3)``
        Body attitude relative to the (z-down) reference frame, rad.
    a_ref : array_like, shape ``(3,)`` or ``(n, 3)``
        Acceleration of the point in the reference frame, m/s^2.

    Returns
    -------
    numpy.ndarray
        Specific force in body axes, m/s^2. At rest and level: ``(0, 0, -G)``.
    """
    R = euler_to_matrix(euler)
    d = np.asarray(a_ref, dtype=float) - g_B()
    return np.einsum("...ji,...j->...i", R, d)
