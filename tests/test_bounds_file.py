"""The ideal-drive bounds file: it says which bound it holds (joint or axes-apart), the
``washout-sim table --bounds`` CLI reads either form, and a bad file is refused with a
one-line error naming the file and key."""

from __future__ import annotations

import json
import math

import pytest
from conftest import run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_metrics_table import _doc

from washout_sim.infra.config_error import ConfigError
from washout_sim.metrics.table import BOUND_KINDS, bounds_document, read_bounds

BOUNDS = {"climb": {"design": 0.1, "measured": 0.2}}


@pytest.fixture(scope="module")
def doc_paths(tmp_path_factory):
    d = tmp_path_factory.mktemp("docs")
    paths = []
    for i, (gain, alg) in enumerate(((0.7, "paper"), (0.9, "simona"))):
        p = d / f"m{i}.json"
        p.write_text(json.dumps(_doc(gain, "climb", alg)))
        paths.append(str(p))
    return paths


def test_the_file_says_its_kind_and_the_flat_form_is_axes_apart(tmp_path) -> None:
    for kind in BOUND_KINDS:
        p = tmp_path / f"{kind}.json"
        p.write_text(json.dumps(bounds_document(kind, BOUNDS)))
        assert read_bounds(p) == (kind, BOUNDS)
    flat = tmp_path / "flat.json"
    flat.write_text(json.dumps(BOUNDS))
    assert read_bounds(flat) == ("axes-apart", BOUNDS)
    with pytest.raises(ValueError, match="kind"):
        bounds_document("ideal", BOUNDS)


def test_table_reads_the_joint_file_and_refuses_a_bad_kind(doc_paths, tmp_path) -> None:
    p = tmp_path / "bounds.json"
    p.write_text(json.dumps(bounds_document("joint", BOUNDS)))
    res = run_cli("table", *doc_paths, "--bounds", str(p))
    assert res.returncode == 0, res.stderr
    assert "bound closed: climb" in res.stdout
    for bad, why in (
        ({"bound": "ideal", "scenarios": BOUNDS}, "bound"),
        ({"bound": "joint"}, "scenarios"),
        ({"bound": "joint", "scenarios": [1]}, "scenarios"),
        ({"bound": "joint", "scenarios": {"climb": {"design": math.inf, "measured": 0}}}, "climb"),
    ):
        p.write_text(json.dumps(bad).replace("Infinity", "1e999"))
        before = p.read_text()
        res = run_cli("table", *doc_paths, "--bounds", str(p))
        assert res.returncode == 2, bad
        assert why in res.stderr and str(p) in res.stderr, res.stderr
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert p.read_text() == before  # nothing overwritten


_VALUE = st.none() | st.booleans() | st.floats() | st.text(max_size=4) | st.integers()
_BOUND = st.dictionaries(st.sampled_from(["design", "measured", "x"]), _VALUE, max_size=3)
_FILE = st.one_of(
    st.fixed_dictionaries(
        {"bound": st.sampled_from([*BOUND_KINDS, "other"]) | _VALUE,
         "scenarios": st.dictionaries(st.sampled_from(["climb", "turn"]), _BOUND) | _VALUE},
        optional={"extra": _VALUE},
    ),
    st.dictionaries(st.sampled_from(["bound", "scenarios", "climb"]), _BOUND | _VALUE),
)  # fmt: skip


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=_FILE)
def test_a_hostile_bounds_file_is_read_or_refused(tmp_path, data) -> None:
    p = tmp_path / "bounds.json"
    p.write_text(json.dumps(data))
    try:
        kind, out = read_bounds(p)
    except ConfigError as exc:
        assert exc.file == str(p)
        return
    assert kind in BOUND_KINDS
    for b in out.values():
        assert set(b) == {"design", "measured"}
        assert all(math.isfinite(v) and v >= 0.0 for v in b.values())
