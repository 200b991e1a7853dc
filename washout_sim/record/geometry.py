"""Small geometric helpers shared by the MCAP and Rerun outputs.

Frames are the project's (x forward, y right, z down). The viewers (Foxglove, Rerun) draw a
z-up world, so both outputs publish our frames unchanged under a static ``world -> base``
rotation of 180 deg about x (:data:`Q_WORLD_BASE_XYZW`): the base's z-down then points down on
screen and the platform, which sits at negative z in {B}, appears above the base.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "Q_WORLD_BASE_XYZW",
    "euler_to_quat_xyzw",
    "leg_use",
    "use_to_rgb",
    "loop_order",
]

#: Rotation {B} -> viewer world (z up): 180 deg about x, quaternion (x, y, z, w).
Q_WORLD_BASE_XYZW = (1.0, 0.0, 0.0, 0.0)


def euler_to_quat_xyzw(euler: np.ndarray) -> np.ndarray:
    """Unit quaternion of Z-Y-X Euler angles, same rotation as ``R = Rz(psi) Ry(theta) Rx(phi)``.

    Parameters
    ----------
    euler : array_like, shape (3,) or (n, 3)
        Roll phi, pitch theta, yaw psi in rad.

    Returns
    -------
    numpy.ndarray, shape (4,) or (n, 4)
        Quaternion ``(x, y, z, w)`` (the Foxglove and Rerun order), ``w >= 0`` not enforced.
    """
    e = np.asarray(euler, dtype=float)
    if e.shape == (3,):  # per-step call: scalar math is ~20x cheaper than array ops here
        cr, cp, cy = (math.cos(0.5 * v) for v in e.tolist())
        sr, sp, sy = (math.sin(0.5 * v) for v in e.tolist())
        return np.array(
            [
                sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy,
                cr * cp * sy - sr * sp * cy,
                cr * cp * cy + sr * sp * sy,
            ]
        )
    half = 0.5 * e
    c = np.cos(half)
    s = np.sin(half)
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
    # q = qz(psi) * qy(theta) * qx(phi), Hamilton product written out.
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    return np.stack([x, y, z, w], axis=-1)


def leg_use(lengths: np.ndarray, min_length: float, max_length: float) -> np.ndarray:
    """How close each actuator is to an end of its stroke, for colouring legs.

    ``use = 1 - min(L - L_min, L_max - L) / (stroke / 2)``, clipped to [0, 1]: 0 at mid-stroke,
    1 at (or beyond) either limit. A non-finite length counts as 1 (show it as alarming).

    Parameters
    ----------
    lengths : array_like, shape (..., 6)
        Actuator lengths in m.
    min_length, max_length : float
        Stroke limits in m, ``min_length < max_length``.

    Returns
    -------
    numpy.ndarray, shape like ``lengths``
    """
    if not max_length > min_length:
        raise ValueError(f"max_length {max_length} must exceed min_length {min_length}")
    half = 0.5 * (max_length - min_length)
    if type(lengths) is np.ndarray and lengths.shape == (6,):  # per-step call: scalar math
        out = []
        for v in lengths.tolist():
            u = 1.0 - min(v - min_length, max_length - v) / half
            out.append(min(max(u, 0.0), 1.0) if math.isfinite(u) else 1.0)
        return np.array(out)
    L = np.asarray(lengths, dtype=float)
    use = np.minimum(L - min_length, max_length - L)
    use /= -half
    use += 1.0
    # fmin takes 1 for a NaN (a non-finite length gives NaN or +inf): clip and NaN at once
    return np.fmax(np.fmin(use, 1.0, out=use), 0.0, out=use)


def use_to_rgb(use: np.ndarray) -> np.ndarray:
    """Green (use 0) to red (use 1) colour ramp.

    Parameters
    ----------
    use : array_like, shape (...)
        Values in [0, 1] (clipped).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        RGB in [0, 1].
    """
    u = np.clip(np.asarray(use, dtype=float), 0.0, 1.0)
    return np.stack([u, 1.0 - u, np.zeros_like(u)], axis=-1)


def loop_order(points: np.ndarray) -> np.ndarray:
    """Indices that order points by angle about their centroid (x-y plane).

    Used to draw the base and platform outlines as closed polygons whatever the joint
    numbering.

    Parameters
    ----------
    points : array_like, shape (k, 3)

    Returns
    -------
    numpy.ndarray of int, shape (k,)
    """
    p = np.asarray(points, dtype=float)
    d = p[:, :2] - p[:, :2].mean(axis=0)
    return np.argsort(np.arctan2(d[:, 1], d[:, 0]), kind="stable")
