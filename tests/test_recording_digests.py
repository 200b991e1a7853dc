"""The product pinned: every bundled scenario with both presets decodes as it did.

``tests/data/recording_digests.json`` holds, per flight, digests of every signal topic's
log times and field values and of the events (:func:`washout_sim.record.digest
.recording_digest`), made by ``scripts/make_recording_digests.py`` from the code before
the data-layer refactoring (issue 15). A change of layout, framing or code structure
leaves them equal; a changed value, message or event anywhere fails here with the topic
and field that moved.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "make_recording_digests", ROOT / "scripts" / "make_recording_digests.py"
)
make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make)

EXPECTED = json.loads((ROOT / "tests" / "data" / "recording_digests.json").read_text())


def test_every_bundled_scenario_and_preset_is_pinned():
    assert sorted(EXPECTED) == sorted(f"{s}/{p}" for s in make.SCENARIOS for p in make.PRESETS)
    assert len(make.SCENARIOS) == 7


@pytest.mark.parametrize("preset", make.PRESETS)
@pytest.mark.parametrize("scenario", make.SCENARIOS)
def test_recording_decodes_as_before(scenario, preset, tmp_path):
    from washout_sim.record.digest import recording_digest
    from washout_sim.run.runs import fly_scenario

    path = tmp_path / "run.mcap"
    fly_scenario(scenario, washout=preset, output=path, rerun="off", progress=False)
    got, want = recording_digest(path), EXPECTED[f"{scenario}/{preset}"]
    moved = [
        f"{topic}.{name}"
        for topic, fields in want["signals"].items()
        for name, sha in fields.items()
        if got["signals"].get(topic, {}).get(name) != sha
    ]
    assert not moved, f"changed: {moved}"
    assert sorted(got["signals"]) == sorted(want["signals"])
    assert (got["n_events"], got["events"]) == (want["n_events"], want["events"])
