"""The metrics read recordings field by field, chunk by chunk (issue 13 item 11).

The chunked reader must give exactly what the whole-file reader gives for those fields, and
the metrics of a recording must not depend on which one read it.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT, run_cli

from washout_sim.metrics.recording import METRIC_SIGNALS, recording_metrics
from washout_sim.record.reader import RecordingError, read_recording, read_signal_fields
from washout_sim.record.run_signals import fields_of

_METRIC_FIELDS = fields_of(METRIC_SIGNALS)  # what recording_metrics decodes


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    d = tmp_path_factory.mktemp("mem")
    out = d / "example.mcap"
    csv = ROOT / "aircraft_scenarios" / "example-cues.csv"
    res = run_cli("replay", str(csv), "-o", str(out), "--rerun", "off", "-q", cwd=d)
    assert res.returncode == 0, res.stderr
    return out


def test_field_reader_equals_the_whole_file_reader(replayed):
    full = read_recording(replayed)
    part = read_signal_fields(replayed, _METRIC_FIELDS)
    assert set(part.signals) == set(_METRIC_FIELDS)
    for topic, asked in _METRIC_FIELDS.items():
        names = [n.removesuffix("?") for n in asked]  # "tilt?": read if the topic has it
        assert set(part.signals[topic]) == set(names)  # only what was asked for
        np.testing.assert_array_equal(part.log_time_ns[topic], full.log_time_ns[topic])
        for name in names:
            np.testing.assert_array_equal(part.signals[topic][name], full.signals[topic][name])
    assert part.events == full.events
    assert part.metadata == full.metadata
    assert part.attachments == {}


def test_a_missing_field_or_a_broken_file_is_a_recording_error(replayed, tmp_path):
    with pytest.raises(RecordingError, match="aircraft/cues"):
        read_signal_fields(replayed, {"/aircraft/cues": ("no_such_field",)})
    optional = read_signal_fields(replayed, {"/aircraft/cues": ("no_such_field?", "attitude")})
    assert set(optional.signals["/aircraft/cues"]) == {"attitude"}
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(replayed.read_bytes()[:-100])
    with pytest.raises(RecordingError, match="truncated"):
        read_signal_fields(cut, _METRIC_FIELDS)


def test_metrics_are_those_of_the_full_arrays(replayed):
    ms, doc = recording_metrics(replayed)
    assert doc["metrics"]["score"]["value"] == ms.value("score")
    assert np.isfinite(ms.value("score"))
