"""Leg lengths of one pose, for people (``washout-sim platform ik``).

The pose is given as displacement from neutral along the axes of {B} as they are
(x forward, y right, z down, so heave + is *down*), plus Z-Y-X Euler angles in degrees:
``(surge_m, sway_m, heave_m, roll_deg, pitch_deg, yaw_deg)``. No sign is flipped anywhere:
``p_BP_B = (0, 0, -neutral_height_m) + (surge, sway, heave)``. Legs are numbered 1-6 for
people (array index + 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from washout_sim.infra.config_error import ConfigError
from washout_sim.platform.kinematics import ik, jacobian_condition

if TYPE_CHECKING:
    from washout_sim.platform.geometry import PlatformGeometry

__all__ = ["ik_report", "format_ik"]

_POSE_KEYS = ("surge_m", "sway_m", "heave_m", "roll_deg", "pitch_deg", "yaw_deg")


def ik_report(geom: PlatformGeometry, pose_disp_deg: Sequence[float]) -> dict[str, Any]:
    """Leg lengths and stroke use of a pose, as JSON-ready values.

    Parameters
    ----------
    geom : PlatformGeometry
    pose_disp_deg : sequence of 6 float
        ``(surge_m, sway_m, heave_m, roll_deg, pitch_deg, yaw_deg)``: displacement from
        neutral in {B} (heave + down) and attitude in degrees.

    Returns
    -------
    dict
        ``pose`` (the input, labelled), ``p_BP_B_m``, ``attitude_rad``, ``lengths_m``,
        ``neutral_lengths_m``, ``delta_m`` (length minus neutral), ``stroke_use`` (per leg,
        ``(l - l0) / (max - l0)`` when longer, ``-(l0 - l) / (l0 - min)`` when shorter: -1
        and +1 are the limits), ``stroke_use_pct`` (the same in %, as the text shows it),
        ``min_length_m``, ``max_length_m``, ``within_limits``,
        ``legs_out_of_range`` (numbers 1-6) and ``jacobian_condition``.

    Raises
    ------
    ConfigError
        If the pose does not have six finite numbers.
    """
    q = np.asarray(pose_disp_deg, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise ConfigError(
            "needs six finite numbers: surge sway heave (m) roll pitch yaw (deg)", key="--pose"
        )
    p = geom.neutral_p_BP_B + q[:3]
    e = np.radians(q[3:])
    L = ik(geom, p, e)
    L0 = geom.neutral_lengths_m
    lo, hi = geom.min_length_m, geom.max_length_m
    use = np.where(L >= L0, (L - L0) / (hi - L0), -(L0 - L) / (L0 - lo))
    out = [i + 1 for i in range(6) if not lo <= L[i] <= hi]
    return {
        "platform": geom.name,
        "pose": dict(zip(_POSE_KEYS, q.tolist(), strict=True)),
        "p_BP_B_m": p.tolist(),
        "attitude_rad": e.tolist(),
        "lengths_m": L.tolist(),
        "neutral_lengths_m": L0.tolist(),
        "delta_m": (L - L0).tolist(),
        "stroke_use": use.tolist(),
        "stroke_use_pct": (100.0 * use).tolist(),
        "min_length_m": float(lo),
        "max_length_m": float(hi),
        "within_limits": not out,
        "legs_out_of_range": out,
        "jacobian_condition": jacobian_condition(geom, np.concatenate([p, e])),
    }


def format_ik(geom: PlatformGeometry, pose_disp_deg: Sequence[float]) -> str:
    """:func:`ik_report` as a text table (one row per leg)."""
    r = ik_report(geom, pose_disp_deg)
    q = r["pose"]
    lines = [
        f"platform {geom.name or '(unnamed)'}; pose from neutral in {{B}} (x fwd, y right, "
        f"z down): surge {q['surge_m']:+.4f} m, sway {q['sway_m']:+.4f} m, "
        f"heave {q['heave_m']:+.4f} m (+ down), roll {q['roll_deg']:+.2f} deg, "
        f"pitch {q['pitch_deg']:+.2f} deg, yaw {q['yaw_deg']:+.2f} deg",
        f"{'leg':>3} {'length m':>10} {'delta m':>10} {'stroke use %':>12}",
    ]
    for i in range(6):
        flag = "" if r["min_length_m"] <= r["lengths_m"][i] <= r["max_length_m"] else "  OUT"
        lines.append(
            f"{i + 1:>3} {r['lengths_m'][i]:>10.4f} {r['delta_m'][i]:>+10.4f} "
            f"{r['stroke_use_pct'][i]:>+12.1f}{flag}"
        )
    verdict = (
        "within the stroke limits"
        if r["within_limits"]
        else "OUTSIDE the stroke limits (legs " + ", ".join(map(str, r["legs_out_of_range"])) + ")"
    )
    lines.append(
        f"limits [{r['min_length_m']:.4f}, {r['max_length_m']:.4f}] m: {verdict}; "
        f"Jacobian condition {r['jacobian_condition']:.3g}"
    )
    if not math.isfinite(r["jacobian_condition"]):
        lines.append("warning: singular configuration")
    return "\n".join(lines)
