"""Write tests/data/recording_digests.json: every bundled scenario flown with both presets.

The digests pin the product's output: ``tests/test_recording_digests.py`` flies the same
runs and compares, so a refactoring that changes a value, a message or an event fails.
Regenerate only for an intended change of behaviour, and say in the commit what moved:

    .venv/bin/python scripts/make_recording_digests.py
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from washout_sim.record.digest import recording_digest  # noqa: E402
from washout_sim.run.runs import fly_scenario  # noqa: E402

SCENARIOS = sorted(p.stem for p in (ROOT / "aircraft_scenarios").glob("*.toml"))
PRESETS = ("paper", "simona")
OUT = ROOT / "tests" / "data" / "recording_digests.json"


def digests() -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for name in SCENARIOS:
            for preset in PRESETS:
                path = Path(d) / f"{name}-{preset}.mcap"
                fly_scenario(name, washout=preset, output=path, rerun="off", progress=False)
                out[f"{name}/{preset}"] = recording_digest(path)
                print(f"{name}/{preset}", file=sys.stderr)
    return out


if __name__ == "__main__":
    OUT.write_text(json.dumps(digests(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT}")
