"""The OMCT test list and frequencies: the one table to correct against the manual.

ICAO 9625 Objective Motion Cueing Test (REFERENCE.md, "ICAO 9625 Objective Motion Cueing
Test"): the frequency response of the whole motion system at the pilot's station. The
numbering below is REFERENCE.md's (*unverified* against the manual); every other module
takes the test's definition from :data:`TESTS`, so a correction is one edit here.

Each test drives one input quantity with a sine and measures one output quantity of the
cab; both are expressed so that a perfect cue has gain 1 (0 dB) and phase 0:

* rotational direct tests (1-3): aircraft body rate in, cab body rate out (rad/s);
* translational direct tests (4-6): aircraft specific-force deviation from level trim in,
  cab specific-force deviation out (m/s^2), gravity from the cab's tilt included;
* rotation -> specific force (7, 8): aircraft attitude in (rad), cab specific force out as
  the gravity-tilt angle it stands for: ``f_x / G`` for pitch, ``-f_y / G`` for roll
  (pitching nose up by theta gives ``f_x = +G sin(theta)``, rolling right by phi gives
  ``f_y = -G sin(phi)``, ARCHITECTURE sec. 2);
* specific force -> rotation (9, 10): aircraft specific force in as that same tilt angle
  (``f_x / G``, ``-f_y / G``), cab attitude out (rad).

The drive amplitude is given in the unit of the *driven signal* (``drive_unit``): rate
for 1-3, attitude for 7-8, specific force for 4-6 and 9-10.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

__all__ = ["FREQUENCIES_RAD_S", "OmctTest", "TESTS", "GROUPS", "parse_test_list"]

#: Test frequencies w = 10^(k/5) rad/s, k = -5..6 (REFERENCE.md: 0.100 ... 15.85 rad/s).
FREQUENCIES_RAD_S: np.ndarray = 10.0 ** (np.arange(-5, 7) / 5.0)
FREQUENCIES_RAD_S.setflags(write=False)


@dataclass(frozen=True)
class OmctTest:
    """One OMCT test.

    Attributes
    ----------
    number : int
        REFERENCE.md's number.
    name : str
        ``"pitch -> pitch"``, ...
    group : str
        Bode figure it is drawn in.
    drive : str
        ``"rate"`` (body rate ``axis`` driven) or ``"force"`` (specific force ``axis``).
    axis : int
        0, 1, 2: x / roll, y / pitch, z / yaw.
    input : str
        Quantity the gain is relative to: ``"rate"``, ``"attitude"`` (integral of the
        driven rate), ``"force"`` (specific-force deviation) or ``"tilt"`` (the force
        as a gravity-tilt angle, see the module docstring).
    output : str
        ``"cab_rate"``, ``"cab_force"``, ``"cab_tilt"`` (cab specific force as a tilt
        angle) or ``"cab_attitude"``.
    out_axis : int
        Axis of the output.
    drive_unit : str
        Unit of the amplitude (of the driven signal).
    """

    number: int
    name: str
    group: str
    drive: str
    axis: int
    input: str
    output: str
    out_axis: int
    drive_unit: str


def _t(n, name, group, drive, axis, inp, out, out_axis, unit) -> OmctTest:
    return OmctTest(n, name, group, drive, axis, inp, out, out_axis, unit)


#: The ten tests by number (REFERENCE.md's numbering, *unverified*).
TESTS = MappingProxyType(
    {
        1: _t(1, "pitch -> pitch", "rotational", "rate", 1, "rate", "cab_rate", 1, "rad/s"),
        2: _t(2, "roll -> roll", "rotational", "rate", 0, "rate", "cab_rate", 0, "rad/s"),
        3: _t(3, "yaw -> yaw", "rotational", "rate", 2, "rate", "cab_rate", 2, "rad/s"),
        4: _t(4, "surge f_x -> f_x", "translational", "force", 0, "force", "cab_force", 0,
              "m/s^2"),
        5: _t(5, "sway f_y -> f_y", "translational", "force", 1, "force", "cab_force", 1,
              "m/s^2"),
        6: _t(6, "heave f_z -> f_z", "translational", "force", 2, "force", "cab_force", 2,
              "m/s^2"),
        7: _t(7, "pitch -> f_x", "rotation to specific force", "rate", 1, "attitude",
              "cab_tilt", 1, "rad"),
        8: _t(8, "roll -> f_y", "rotation to specific force", "rate", 0, "attitude",
              "cab_tilt", 0, "rad"),
        9: _t(9, "surge f_x -> pitch", "specific force to rotation", "force", 0, "tilt",
              "cab_attitude", 1, "m/s^2"),
        10: _t(10, "sway f_y -> roll", "specific force to rotation", "force", 1, "tilt",
               "cab_attitude", 0, "m/s^2"),
    }
)  # fmt: skip

#: Bode figure groups, in order, with their tests.
GROUPS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("rotational", (1, 2, 3)),
    ("translational", (4, 5, 6)),
    ("rotation to specific force", (7, 8)),
    ("specific force to rotation", (9, 10)),
)


def parse_test_list(text: str) -> tuple[int, ...]:
    """``"1,4,9"`` -> ``(1, 4, 9)`` (sorted); ``ValueError`` naming a bad entry.

    An empty entry (``1,,2``) or a test named twice (``1,1``) is an error, not skipped: a
    list a user typed wrongly is not silently a different list.
    """
    out: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"empty entry in {text!r} (a comma-separated list, e.g. 1,4,9)")
        if not (part.isascii() and part.isdigit()) or int(part) not in TESTS:
            raise ValueError(f"unknown test {part!r} (tests are 1..{len(TESTS)})")
        if int(part) in out:
            raise ValueError(f"test {part} named twice")
        out.add(int(part))
    return tuple(sorted(out))
