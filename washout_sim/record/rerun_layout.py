"""Rerun entity tree and blueprint of a washout-sim run, declared apart from the data.

Entity tree (frames as in the MCAP file; the viewer's z-up ``world`` holds our z-down base
under a static 180 deg rotation about x)::

    /world                          ViewCoordinates RIGHT_HAND_Z_UP
    /world/base                     static Transform3D (world <- base), axes
    /world/base/outline, /joints    static base hexagon and joints, in {B}
    /world/base/platform            Transform3D per step: p_BP_B, R_BP
    /world/base/platform/outline    static platform hexagon and joints, in {P}
    /world/base/platform/head       static Transform3D: pilot's head in {P}, axes
    /world/base/legs                LineStrips3D per step, coloured by stroke use
    /cues/specific_force/{x,y,z}    aircraft vs cab, m/s^2
    /cues/angular_velocity/{x,y,z}  aircraft vs cab, rad/s
    /washout/tilt/angle             roll / pitch tilt, rad
    /washout/tilt/rate              roll / pitch tilt rate and +-limit, rad/s
    /platform/actuators/length      six lengths and the stroke limits, m
    /events                         TextLog
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

__all__ = [
    "TIMELINE",
    "AXES",
    "WORLD",
    "BASE",
    "PLATFORM",
    "HEAD",
    "LEGS",
    "SPECIFIC_FORCE",
    "ANGULAR_VELOCITY",
    "TILT_ANGLE",
    "TILT_RATE",
    "LENGTHS",
    "EVENTS",
    "series_style",
    "blueprint",
]

#: Timeline of every time-varying entity: simulation time since the run's start (duration).
TIMELINE = "sim_time"
AXES = ("x", "y", "z")

WORLD = "/world"
BASE = f"{WORLD}/base"
PLATFORM = f"{BASE}/platform"
HEAD = f"{PLATFORM}/head"
LEGS = f"{BASE}/legs"
SPECIFIC_FORCE = "/cues/specific_force"
ANGULAR_VELOCITY = "/cues/angular_velocity"
TILT_ANGLE = "/washout/tilt/angle"
TILT_RATE = "/washout/tilt/rate"
LENGTHS = "/platform/actuators/length"
EVENTS = "/events"

_AIRCRAFT = (31, 119, 180)
_CAB = (255, 127, 14)
_LIMIT = (150, 150, 150)
_LEG_COLOURS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
]


def _series(names, colours, widths=None) -> rr.SeriesLines:
    return rr.SeriesLines(names=list(names), colors=list(colours), widths=widths)


def series_style() -> dict[str, rr.SeriesLines]:
    """Static ``SeriesLines`` per time-series entity (names, colours; limits thin grey)."""
    style = {}
    for axis in AXES:
        style[f"{SPECIFIC_FORCE}/{axis}"] = _series(("aircraft", "cab"), (_AIRCRAFT, _CAB))
        style[f"{ANGULAR_VELOCITY}/{axis}"] = _series(("aircraft", "cab"), (_AIRCRAFT, _CAB))
    style[TILT_ANGLE] = _series(("roll tilt", "pitch tilt"), (_AIRCRAFT, _CAB))
    style[TILT_RATE] = _series(
        ("roll tilt rate", "pitch tilt rate", "+limit", "-limit"),
        (_AIRCRAFT, _CAB, _LIMIT, _LIMIT),
        [2.0, 2.0, 1.0, 1.0],
    )
    style[LENGTHS] = _series(
        [f"leg {i + 1}" for i in range(6)] + ["min", "max"],
        _LEG_COLOURS + [_LIMIT, _LIMIT],
        [2.0] * 6 + [1.0, 1.0],
    )
    return style


def blueprint() -> rrb.Blueprint:
    """The default layout: 3D platform view, actuators and events on the left, cue plots right."""

    def plot(origin: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name)

    sf = [plot(f"{SPECIFIC_FORCE}/{a}", f"specific force {a} [m/s^2]") for a in AXES]
    w = [plot(f"{ANGULAR_VELOCITY}/{a}", f"angular velocity {a} [rad/s]") for a in AXES]
    left = rrb.Vertical(
        rrb.Spatial3DView(origin=WORLD, name="platform (frames x fwd, y right, z down)"),
        plot(LENGTHS, "actuator lengths [m]"),
        rrb.TextLogView(origin=EVENTS, name="events"),
        row_shares=[3, 2, 1],
    )
    right = rrb.Vertical(
        rrb.Horizontal(*sf),
        rrb.Horizontal(*w),
        rrb.Horizontal(plot(TILT_ANGLE, "tilt [rad]"), plot(TILT_RATE, "tilt rate [rad/s]")),
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )
