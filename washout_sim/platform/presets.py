"""Built-in platform presets, as TOML text in the file format of :mod:`.geometry`.

Kept as TOML (not as Python objects) so that a preset goes through exactly the same parser
and validation as a user's file, and so that it doubles as an example file.

``default``: a 6-6 hexapod sized so that its computed single-DOF envelope matches the Moog
6DOF2000E table (REFERENCE.md, "A real platform envelope"); Moog publishes no joint
geometry. How the numbers were obtained: the parametric layout (radii, pair half-angles,
azimuth 0 or 180 deg, platform joint offset, neutral height, leg limits) was fitted by a
one-off script (not kept): least squares on ``log(computed / table)`` over the twelve
excursions (each DOF, each way) from a grid of starts, then scipy's SLSQP minimising the
largest ``|log(computed / table)|``, with a weak pull of the neutral height toward 1 m;
then rounded to mm and 0.01 deg. The worst excursion is within about 10 % of the table
(heave up and yaw larger, sway and surge forward smaller); a three-pair hexapod cannot
match all twelve at once, its pitch and surge being slightly asymmetric by construction.
``tests/test_platform_envelope`` checks the 15 % requirement on the rounded numbers.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PRESETS"]

DEFAULT_TOML = """\
name = "default"
description = "6-6 hexapod sized to the Moog 6DOF2000E single-DOF envelope"

# Joint layout (fitted, see washout_sim/platform/presets.py): base pairs at 180, 300, 60 deg,
# platform pairs at 0, 120, 240 deg.
base_radius_m = 1.034
platform_radius_m = 0.553
base_half_angle_deg = 15.45
platform_half_angle_deg = 3.65
azimuth_deg = 180.0
platform_joint_z_m = 0.083          # platform joints 83 mm below the motion centre
neutral_height_m = 0.963            # neutral leg length 1.1336 m

min_length_m = 1.005                # stroke 0.286 m
max_length_m = 1.291

# Leg rate limits. At neutral the table's single-DOF velocities need at most 0.30 m/s of
# leg speed and its accelerations 5.3 m/s^2 (tests/test_platform_envelope): these limits
# leave about a factor 2 and 1.7 on top.
max_velocity_mps = 0.6
max_acceleration_mps2 = 9.0

# Pilot's eye point: assumed 1.0 m above the motion centre, on its vertical (no public value).
pilot_head_m = [0.0, 0.0, -1.0]

# Servo, guard and park settings: the PlatformGeometry defaults, written out.
servo_omega_rad_s = 25.132741228718345   # 2 pi 4 Hz: Moog's 3-4x rule (REFERENCE.md)
servo_zeta = 1.0
servo_delay_s = 0.0
guard_margin_m = 0.01
limiter_knee = 0.8
stale_timeout_s = 0.1
park_velocity_mps = 0.15
park_acceleration_mps2 = 1.0
"""

#: Preset name -> TOML text.
PRESETS = MappingProxyType({"default": DEFAULT_TOML})
