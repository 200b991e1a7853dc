"""A JSBSim process for the live tests: flies a c172p in real time with the shipped output
directive (its own socket output to ``live``) and writes its own values to a CSV file.

Usage: ``python tests/jsbsim_feeder.py PORT DURATION_S OUT.csv``. After 1 s it pulls the
elevator back (a pitch-up: the platform has something to cue).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import jsbsim

ROOT = Path(__file__).resolve().parents[1]
PROPS = (
    "simulation/sim-time-sec",
    "accelerations/a-pilot-x-ft_sec2",
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
)


def main(port: int, duration_s: float, out: Path) -> None:
    xml = (ROOT / "aircraft_scenarios" / "jsbsim-output-live.xml").read_text()
    assert 'port="5139"' in xml and 'rate="120"' in xml
    with tempfile.TemporaryDirectory() as d:
        directive = Path(d) / "out.xml"
        directive.write_text(xml.replace('port="5139"', f'port="{port}"'))
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_output_path(d)
        fdm.load_model("c172p")
        fdm.set_output_directive(str(directive))
        fdm["ic/h-sl-ft"] = 3000.0
        fdm["ic/vc-kts"] = 100.0
        fdm["propulsion/set-running"] = -1
        fdm.set_dt(1.0 / 120.0)
        fdm.run_ic()  # sends its first line too
        print("streaming", flush=True)  # for a test that waits for the stream to start
        rows = [",".join(repr(fdm[p]) for p in PROPS)]
        fdm["fcs/throttle-cmd-norm"] = 0.7
        t0 = time.monotonic()
        k = 0
        while fdm["simulation/sim-time-sec"] < duration_s:
            k += 1
            while time.monotonic() < t0 + k / 120.0:  # real time, as a simulator runs
                time.sleep(0.0005)
            fdm["fcs/elevator-cmd-norm"] = -0.3 if fdm["simulation/sim-time-sec"] > 1.0 else 0.0
            fdm.run()  # JSBSim sends its output line from inside run()
            rows.append(",".join(repr(fdm[p]) for p in PROPS))
    out.write_text(",".join(PROPS) + "\n" + "\n".join(rows) + "\n")


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3]))
