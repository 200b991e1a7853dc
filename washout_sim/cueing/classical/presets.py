"""Named washout parameter sets: ``paper`` (the seed paper) and ``simona`` (TU Delft).

Sources are in ``/work/shared/reference/REFERENCE.md`` (quoted below where a value comes
from). Values the sources do not give are chosen here, and each says so.

Both presets use the same input limits, taken from the platform rather than from a
washout paper: a commanded acceleration above what the platform can make is pointless.
Moog 6DOF2000E (REFERENCE.md, "A real platform envelope"): surge and sway +-0.6 g, heave
-0.5 g / +0.7 g, so the smooth limit's asymptote is 0.6 g (x, y) and 0.5 g (z, the
smaller side).
"""

from __future__ import annotations

from types import MappingProxyType

from washout_sim.cueing.classical.params import (
    Rotational,
    RotationalAxis,
    Tilt,
    Translational,
    TranslationalAxis,
    WashoutParams,
)
from washout_sim.maths.frames import G

__all__ = ["PAPER", "SIMONA", "PRESETS"]

_LIMIT_XY = 0.6 * G  # Moog 6DOF2000E surge/sway acceleration, REFERENCE.md
_LIMIT_Z = 0.5 * G  # Moog 6DOF2000E heave, the -0.5 g side, REFERENCE.md

# Seed paper Table 1 (x axis): k1 = 0.9, d_hx = 1, w_hx = 2.6 rad/s; k2 = 0.9, d_lx = 1,
# w_lx = 5 rad/s. The break w_1 of eq. 5 is not given; 2.5 rad/s is the value hobby
# implementations of this very filter use (REFERENCE.md), which washes the position of a
# step out within about 3 s, in keeping with the paper's short Fig. 5 trace.
_PAPER_X = TranslationalAxis(gain=0.9, limit_mps2=_LIMIT_XY, omega_hp=2.6, zeta_hp=1.0, omega_b=2.5)

PAPER = WashoutParams(
    translational=Translational(
        x=_PAPER_X,
        # The paper tunes x only. Sway: the same filter (the platform's surge and sway
        # envelopes are nearly equal, REFERENCE.md Moog table).
        y=_PAPER_X,
        # Heave: the same filter with the heave limit; the third-order break matters most
        # here, a sustained load factor must not leave the platform displaced.
        z=TranslationalAxis(gain=0.9, limit_mps2=_LIMIT_Z, omega_hp=2.6, zeta_hp=1.0, omega_b=2.5),
    ),
    # Seed Table 1: k2 = 0.9, d_lx = 1, w_lx = 5 rad/s. Rate limit 3 deg/s: the tilt-rate
    # limit usually attributed to Reid & Nahon (REFERENCE.md, perception thresholds).
    tilt=Tilt(gain=0.9, omega_lp=5.0, zeta_lp=1.0, rate_limit_deg_s=3.0),
    # The paper gives no rotational set (its Fig. 7-8 only show a yaw-rate high-pass).
    # Unit gain (the paper scales nothing but x), and SIMONA's high-pass frequencies and
    # damping (REFERENCE.md, Gouverneur 2003 / Stroosma 2006): p 1.0, q 0.8, r 1.0 rad/s.
    rotational=Rotational(
        roll=RotationalAxis(gain=1.0, omega_hp=1.0, zeta_hp=1.0, omega_b=0.0),
        pitch=RotationalAxis(gain=1.0, omega_hp=0.8, zeta_hp=1.0, omega_b=0.0),
        yaw=RotationalAxis(gain=1.0, omega_hp=1.0, zeta_hp=1.0, omega_b=0.0),
    ),
    algorithm="classical",
    base="paper",
)

# TU Delft SIMONA (Gouverneur 2003 / Stroosma 2006, REFERENCE.md): per channel gain k,
# high-pass w_n, first-order w_b ("-" = none = 0) and damping 1. Tilt low-pass w_n = 2.0
# rad/s, damping 1, rate limit 3 deg/s. The source gives no separate tilt gain: it scales
# the specific force by k = 0.6 once, before both the high-pass and the tilt, so the tilt
# gain k2 (which here acts alone on the tilt, seed eq. 6) is that same 0.6.
SIMONA = WashoutParams(
    translational=Translational(
        x=TranslationalAxis(gain=0.6, limit_mps2=_LIMIT_XY, omega_hp=0.8, zeta_hp=1.0, omega_b=0.0),
        y=TranslationalAxis(gain=0.6, limit_mps2=_LIMIT_XY, omega_hp=1.0, zeta_hp=1.0, omega_b=0.0),
        z=TranslationalAxis(gain=0.5, limit_mps2=_LIMIT_Z, omega_hp=1.0, zeta_hp=1.0, omega_b=0.2),
    ),
    tilt=Tilt(gain=0.6, omega_lp=2.0, zeta_lp=1.0, rate_limit_deg_s=3.0),
    rotational=Rotational(
        roll=RotationalAxis(gain=0.6, omega_hp=1.0, zeta_hp=1.0, omega_b=0.0),
        pitch=RotationalAxis(gain=0.6, omega_hp=0.8, zeta_hp=1.0, omega_b=0.0),
        yaw=RotationalAxis(gain=0.6, omega_hp=1.0, zeta_hp=1.0, omega_b=0.0),
    ),
    algorithm="classical",
    base="simona",
)

#: Presets by name (read-only).
PRESETS = MappingProxyType({"paper": PAPER, "simona": SIMONA})
