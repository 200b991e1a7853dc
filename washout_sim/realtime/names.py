"""The names of the wire formats, without importing them (the CLI builds its help from
these at start-up; :mod:`.outputs` and :mod:`.live` hold the implementations, and a test
checks both lists against them)."""

from __future__ import annotations

__all__ = ["SEND_FORMATS", "INPUT_FORMATS", "send_format_help", "input_help"]

#: ``--send-format NAME[:key=value,...]`` (README, Real time: rig outputs).
SEND_FORMATS = {
    "binary": "our 116-byte packet (little-endian, float64)",
    "text": "a --template of numeric fields",
    "flypt": "FlyPT Mover / SimTools output string: literal bytes <255>, axis tokens "
    "<Axis1a>..<Axis6a>; options bits=8..24, order=big|little, values=binary|decimal, "
    "axes=legs|pose, invert=1/4, rate=HZ, string=... (last)",
    "moog": "MOOG 6DOF2000E: 32-byte big-endian command packet with its engage / "
    "new-position / park / disable sequence; options mode=dof|length, rate=HZ (60), "
    "feedback=on|off",
}

#: ``live --input NAME`` (README, Live: inputs).
INPUT_FORMATS = {
    "jsbsim": "JSBSim's socket output with aircraft_scenarios/jsbsim-output-live.xml",
    "csv": "lines t,f_x,f_y,f_z,p,q,r[,roll,pitch,yaw] (SI, body FRD)",
    "xplane": "X-Plane 11/12 UDP data output, data sets 4, 16, 17 ticked",
    "flightgear": "FlightGear's generic protocol aircraft_scenarios/washout-sim-flightgear.xml",
}


def send_format_help() -> str:
    """One line naming every ``--send-format``."""
    return "; ".join(f"{k}: {v}" for k, v in SEND_FORMATS.items())


def input_help() -> str:
    """One line naming every ``--input``."""
    return "; ".join(f"{k}: {v}" for k, v in INPUT_FORMATS.items())
