"""``washout-sim platform show``: a complete platform file to start from.

Every key of the file format (:mod:`.geometry`), in the explicit joint form, with its unit
and meaning as a comment; loading the text back gives an equal geometry.
"""

from __future__ import annotations

import json

from washout_sim.platform.geometry import PlatformGeometry, platform_to_dict

__all__ = ["platform_toml"]

_COMMENTS = {
    "neutral_height_m": "{P} origin at (0, 0, -neutral_height_m) in {B} at neutral, m",
    "pilot_head_m": "pilot's head in {P}, m (z down: above the platform is negative)",
    "min_length_m": "leg length at the bottom of the stroke (joint centre to joint centre), m",
    "max_length_m": "leg length at the top of the stroke, m",
    "max_velocity_mps": "leg velocity limit, m/s",
    "max_acceleration_mps2": "leg acceleration limit, m/s^2",
    "servo_omega_rad_s": "leg servo natural frequency, rad/s (1..60)",
    "servo_zeta": "leg servo damping ratio (1..10: no overshoot)",
    "servo_delay_s": "leg servo transport delay, s",
    "guard_margin_m": "the guard keeps commands this far inside the stroke, m",
    "limiter_knee": "fraction of the usable stroke where the limiter's soft knee starts",
    "stale_timeout_s": "no fresh command for longer than this parks the platform, s",
    "park_velocity_mps": "leg velocity of the return to neutral after a fault, m/s",
    "park_acceleration_mps2": "leg acceleration of that return, m/s^2",
}


def _num(v: float) -> str:
    return repr(float(v))


def _joints(rows) -> str:
    return "[\n" + "".join(f"    [{', '.join(_num(x) for x in r)}],  # leg {i + 1}\n"
                           for i, r in enumerate(rows)) + "]"  # fmt: skip


def platform_toml(geom: PlatformGeometry) -> str:
    """The geometry as a complete, commented platform file (module docstring)."""
    d = platform_to_dict(geom)
    lines = [
        f"# Platform {geom.name or '(unnamed)'}: every key of the platform file format",
        "# (README, Platform). Frames: {B} fixed to the ground, origin at the base centre,",
        "# x forward, y right, z down; {P} moves with the platform. Leg i (l1..l6) runs from",
        "# base joint i (in {B}) to platform joint i (in {P}). Instead of the two joint",
        "# arrays a file may give the parametric form: base_radius_m, platform_radius_m,",
        "# base_half_angle_deg, platform_half_angle_deg, azimuth_deg, platform_joint_z_m.",
        f"name = {json.dumps(d['name'])}",  # a JSON string is a TOML basic string
    ]
    if geom.description:
        lines.append(f"description = {json.dumps(geom.description)}")
    lines.append("")
    lines.append("# base joints in {B}, m")
    lines.append(f"base_joints_m = {_joints(d['base_joints_m'])}")
    lines.append("# platform joints in {P}, m")
    lines.append(f"platform_joints_m = {_joints(d['platform_joints_m'])}")
    lines.append("")
    lines.append(f"# {_COMMENTS['pilot_head_m']}")
    lines.append(f"pilot_head_m = [{', '.join(_num(x) for x in d['pilot_head_m'])}]")
    for key, comment in _COMMENTS.items():
        if key == "pilot_head_m":
            continue
        lines.append(f"{key} = {_num(d[key])}  # {comment}")
    return "\n".join(lines) + "\n"
