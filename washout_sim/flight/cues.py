"""The aircraft-cue sample: one flat row per loop step, its fields by name.

Apart from :mod:`washout_sim.flight.runner` (JSBSim, the compiled flight step) because the
recording names these fields too, in the forked motion process, which flies nothing.
"""

from __future__ import annotations

from washout_sim.infra.layout import Layout

__all__ = ["CUE_LAYOUT", "CUE_FIELDS", "CUE_SIZE", "CUE_SLICES"]

#: One aircraft-cue sample, SI: specific force f_A at the pilot's head (m/s^2, body FRD),
#: body rates w_A (rad/s) and their rates (rad/s^2), attitude (roll, pitch, yaw rad), the
#: aircraft's speeds, heights and angles, on the ground (1/0), and the pilot's controls
#: (normalised, last: the watchdog checks the values before them).
CUE_LAYOUT = Layout(
    "aircraft cues",
    [
        ("specific_force", 3),
        ("angular_velocity", 3),
        ("angular_acceleration", 3),
        ("attitude", 3),
        ("airspeed_mps", ()),
        ("altitude_m", ()),
        ("height_agl_m", ()),
        ("climb_rate_mps", ()),
        ("heading_rate_rad_s", ()),
        ("flight_path_rad", ()),
        ("alpha_rad", ()),
        ("beta_rad", ()),
        ("on_ground", ()),
        ("elevator", ()),
        ("aileron", ()),
        ("rudder", ()),
        ("throttle", ()),
    ],
)
#: Fields of one aircraft-cue sample (name, size), in the order of its row
#: (:attr:`~washout_sim.flight.runner.AircraftCues.row`; the ``/aircraft/cues`` topic's fields).
CUE_FIELDS: tuple[tuple[str, int], ...] = CUE_LAYOUT.widths()
CUE_SIZE = CUE_LAYOUT.size
#: Each field's values in a row: ``row[CUE_SLICES[name]]`` (1-D, a scalar field too).
CUE_SLICES: dict[str, slice] = {name: CUE_LAYOUT.slice(name) for name in CUE_LAYOUT.names}
