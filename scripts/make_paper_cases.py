"""Write the seed paper's two cases as prescribed aircraft cues (CSV for ``washout-sim replay``).

- ``aircraft_scenarios/paper-yaw-rate-ramp.csv``: the case of the seed's Figs. 7-8, "a yaw
  angular velocity increasing to 15 deg/s after about 10 s". Body yaw rate ``r`` ramps
  linearly from 0 at t = 0 to 15 deg/s at t = 10 s and is held to the end (40 s); wings
  level, 1 g (``f = (0, 0, -g)``), ``p = q = 0``. The ramp is exact at every row and
  piecewise linear, so the replay's linear resampling reproduces it exactly.
- ``aircraft_scenarios/paper-level-to-climb.csv``: the case of Figs. 4-6 (level flight to
  climb). Not from a formula: the aircraft cues (specific force and body rates at the
  pilot's head, attitude) of a real flight of the bundled ``level-to-climb`` scenario
  (JSBSim c172p, 3000 ft, 100 kt, then a 5 deg climb at 90 kt), taken every other step
  (60 Hz) and written with 7 significant digits.

Run ``.venv/bin/python scripts/make_paper_cases.py`` from the checkout (``scripts/make-figures``
calls it). The aircraft cues of a flight do not depend on the washout, so the CSV changes only
when the flight side does.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "aircraft_scenarios"
G = 9.80665  # standard gravity, m/s^2 (washout_sim.maths.frames.G)

YAW_RAMP_NAME = "paper-yaw-rate-ramp"
CLIMB_NAME = "paper-level-to-climb"
#: Yaw case: peak body yaw rate (deg/s), ramp time (s), duration (s), row spacing (s).
YAW_PEAK_DEG_S, YAW_RAMP_S, YAW_DURATION_S, YAW_ROW_S = 15.0, 10.0, 40.0, 0.1
#: Level-to-climb case: keep every CLIMB_EVERY-th step of the 120 Hz flight.
CLIMB_EVERY = 2

_HEADER = "t,f_x,f_y,f_z,p,q,r"
_UNITS = (
    "# Units: t s; f_x, f_y, f_z m/s^2 (specific force at the pilot's head, body FRD,\n"
    "# f = a - g); p, q, r body rates rad/s; roll, pitch, yaw rad (Z-Y-X Euler).\n"
    "# Written by scripts/make_paper_cases.py; regenerate with scripts/make-figures.\n"
)


def yaw_ramp_rows() -> np.ndarray:
    """Rows ``t, f_x, f_y, f_z, p, q, r`` of the yaw-rate ramp, shape ``(n, 7)``."""
    n = round(YAW_DURATION_S / YAW_ROW_S) + 1
    t = np.arange(n) * YAW_ROW_S
    rows = np.zeros((n, 7))
    rows[:, 0] = t
    rows[:, 3] = -G
    rows[:, 6] = math.radians(YAW_PEAK_DEG_S) * np.minimum(t / YAW_RAMP_S, 1.0)
    return rows


def write_yaw_ramp(path: Path) -> Path:
    """Write the yaw-rate ramp CSV to ``path``."""
    head = (
        "# The seed paper's Figs. 7-8 case, as prescribed aircraft cues (SYNTHETIC, by formula):\n"
        "# a body yaw rate r = 15 deg/s * min(t / 10 s, 1): a linear ramp from 0 at t = 0 to\n"
        "# 15 deg/s (0.2617994 rad/s) at t = 10 s, held to t = 40 s. Wings level at 1 g:\n"
        "# f = (0, 0, -g), g = 9.80665 m/s^2, p = q = 0.\n"
    )
    body = "\n".join(
        f"{r[0]:.1f},{r[1]:.1f},{r[2]:.1f},{r[3]:.5f},{r[4]:.1f},{r[5]:.1f},{r[6]:.9f}"
        for r in yaw_ramp_rows()
    )
    path.write_text(head + _UNITS + _HEADER + "\n" + body + "\n")
    return path


def write_level_to_climb(path: Path, recording: Path | None = None) -> Path:
    """Write the level-to-climb CSV from the aircraft cues of a ``level-to-climb`` flight.

    Parameters
    ----------
    path : pathlib.Path
        CSV to write.
    recording : pathlib.Path, optional
        A recording of ``washout-sim fly level-to-climb``; default: fly it now (Rerun off).
    """
    sys.path.insert(0, str(ROOT))
    from washout_sim.record import read_recording

    with tempfile.TemporaryDirectory() as tmp:
        if recording is None:
            from washout_sim.run.runs import fly_scenario

            recording = Path(tmp) / "level-to-climb.mcap"
            fly_scenario("level-to-climb", output=recording, rerun="off", progress=False)
        rec = read_recording(recording)
    cues = rec.signals["/aircraft/cues"]
    t = rec.log_time_ns["/aircraft/cues"] / 1e9
    cols = np.column_stack([t, cues["specific_force"], cues["angular_velocity"], cues["attitude"]])
    # Continuous yaw: JSBSim wraps psi into [0, 2 pi), and a jump of 2 pi would be
    # interpolated through every heading by the replay's resampling.
    yaw = np.unwrap(cols[:, 9])
    cols[:, 9] = yaw - 2.0 * math.pi * round(yaw[0] / (2.0 * math.pi))  # starts in [-pi, pi]
    cols = cols[::CLIMB_EVERY]
    head = (
        "# The seed paper's Figs. 4-6 case (level flight to climb), as prescribed aircraft cues:\n"
        "# the aircraft cues of a real JSBSim flight of aircraft_scenarios/level-to-climb.toml\n"
        "# (c172p, level at 3000 ft and 100 kt, from t = 10 s a 5 deg climb at 90 kt, entered\n"
        "# over 2 s), every other 120 Hz step (60 Hz), 7 significant digits, yaw unwrapped.\n"
    )
    body = "\n".join(",".join(f"{v:.7g}" for v in row) for row in cols)
    path.write_text(head + _UNITS + _HEADER + ",roll,pitch,yaw\n" + body + "\n")
    return path


def main(argv: list[str]) -> int:
    """Write both CSVs into ``aircraft_scenarios/`` (or the directory given as argument)."""
    out = Path(argv[0]) if argv else OUT_DIR
    out.mkdir(parents=True, exist_ok=True)
    for p in (
        write_yaw_ramp(out / f"{YAW_RAMP_NAME}.csv"),
        write_level_to_climb(out / f"{CLIMB_NAME}.csv"),
    ):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
