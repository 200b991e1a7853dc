"""MPC parameters: the preset, dict and TOML round trips, strict rejection naming the key."""

from __future__ import annotations

import math
import textwrap
import tomllib
from dataclasses import fields, replace

import pytest

from washout_sim.cueing.mpc.params import (
    MPC_PRESETS,
    TILT_RATE_MAX_DEG_S,
    MpcParams,
    MpcRotation,
    MpcTilt,
    MpcTranslation,
    mpc_from_dict,
    mpc_to_dict,
)
from washout_sim.infra.config_error import ConfigError
from washout_sim.perception import scoring_thresholds

MPC = MPC_PRESETS["mpc"]


def _from_text(text: str, file: str = "w.toml") -> MpcParams:
    return mpc_from_dict(tomllib.loads(text), file=file, text=text)


def test_preset_is_named_and_read_only() -> None:
    assert list(MPC_PRESETS) == ["mpc"]
    assert MPC.algorithm == "mpc" and MPC.base == "mpc"
    with pytest.raises(TypeError):
        MPC_PRESETS["mine"] = MPC  # type: ignore[index]
    with pytest.raises(AttributeError):
        MPC.tilt.max_deg = 10.0  # type: ignore[misc]


def test_tilt_rate_limit_is_below_the_scored_rotation_thresholds() -> None:
    """The metrics score perceived rotation against these; tilt alone must stay below."""
    thr = scoring_thresholds()
    assert math.radians(TILT_RATE_MAX_DEG_S) <= min(thr.w_roll, thr.w_pitch) + 1e-15
    assert MPC.tilt_rate_limit_rad_s == pytest.approx(math.radians(MPC.tilt.rate_limit_deg_s))
    assert MPC.tilt_rate_limit_rad_s <= math.radians(TILT_RATE_MAX_DEG_S)


def test_dict_round_trip_and_completeness() -> None:
    d = mpc_to_dict(MPC)
    assert mpc_from_dict(d) == MPC
    assert list(d)[:2] == ["algorithm", "base"]
    assert set(d["tilt"]) == {f.name for f in fields(MpcTilt)}
    for name in ("surge", "sway", "heave"):
        assert set(d[name]) == {f.name for f in fields(MpcTranslation)}
    for name in ("roll", "pitch", "yaw"):
        assert set(d[name]) == {f.name for f in fields(MpcRotation)}
    assert isinstance(d["blocks"], int) and isinstance(d["max_iterations"], int)


def test_toml_round_trip() -> None:
    tomli_w = pytest.importorskip("tomli_w")
    p = replace(MPC, horizon_s=3.0, tilt=replace(MPC.tilt, max_deg=12.5))
    assert _from_text(tomli_w.dumps(mpc_to_dict(p))) == p


def test_partial_file_takes_the_rest_from_the_preset() -> None:
    p = _from_text('algorithm = "mpc"\nhorizon_s = 3\n[heave]\nshare = 0.25\n')
    assert p.horizon_s == 3.0 and isinstance(p.horizon_s, float)
    assert p.heave == replace(MPC.heave, share=0.25)
    assert p.surge == MPC.surge and p.tilt == MPC.tilt
    assert _from_text("") == MPC


def test_the_documented_example_loads() -> None:
    from washout_sim.cueing.mpc import params

    doc = params.__doc__
    start = doc.index('    algorithm = "mpc"')
    example = textwrap.dedent(doc[start : doc.index("Every weight", start)])
    p = _from_text(example)
    assert p.blocks == 10 and p.pitch.share == 0.5 and p.tilt.rate_limit_deg_s == 2.5


GOOD = textwrap.dedent(
    """\
    algorithm = "mpc"
    base = "mpc"
    horizon_s = 2.5

    [tilt]
    max_deg = 20.0

    [surge]
    share = 0.5

    [yaw]
    weight_error = 1.0
    """
)


@pytest.mark.parametrize(
    ("old", "new", "key", "line"),
    [
        ('algorithm = "mpc"', 'algoritm = "mpc"', "algoritm", 1),
        ("horizon_s = 2.5", "horizon = 2.5", "horizon", 3),
        ("[tilt]", "[tlit]", "tlit", 5),
        ("max_deg = 20.0", "max_degs = 20.0", "tilt.max_degs", 6),
        ("[surge]", "[surg]", "surg", 8),
        ("share = 0.5", "shar = 0.5", "surge.shar", 9),
        ("weight_error = 1.0", "weight_eror = 1.0", "yaw.weight_eror", 12),
    ],
)
def test_misspelled_key_at_each_level(old: str, new: str, key: str, line: int) -> None:
    assert old in GOOD
    with pytest.raises(ConfigError) as e:
        _from_text(GOOD.replace(old, new, 1))
    err = e.value
    assert (err.key, err.line, err.file) == (key, line, "w.toml")
    assert str(err).startswith(f"w.toml:{line}: {key}: unknown key")


@pytest.mark.parametrize(
    ("old", "new", "key", "reason"),
    [
        ('algorithm = "mpc"', 'algorithm = "classical"', "algorithm", "must be one of mpc"),
        ('base = "mpc"', 'base = "paper"', "base", "unknown MPC preset 'paper'"),
        ("horizon_s = 2.5", "horizon_s = 0", "horizon_s", "must be in (0, 10]"),
        ("horizon_s = 2.5", "horizon_s = true", "horizon_s", "must be a number"),
        ("horizon_s = 2.5", "horizon_s = 0.01\nstep_s = 0.05", "step_s", "must not exceed"),
        ("horizon_s = 2.5", "blocks = 2.5", "blocks", "must be a whole number"),
        ("horizon_s = 2.5", "horizon_s = 2.5\nblocks = 51", "blocks", "must not exceed the 50"),
        ("horizon_s = 2.5", "margin = 0.95", "margin", "must be in [0, 0.9]"),
        ("horizon_s = 2.5", "solve_rate_hz = -1", "solve_rate_hz", "must be in (0, 1000]"),
        ("horizon_s = 2.5", "max_iterations = 0", "max_iterations", "must be in [1, 100000]"),
        ("max_deg = 20.0", "max_deg = 31", "tilt.max_deg", "must be in (0, 30]"),
        ("max_deg = 20.0", "rate_limit_deg_s = 3.6", "tilt.rate_limit_deg_s", "(0, 3]"),
        ("max_deg = 20.0", "weight_input = 0", "tilt.weight_input", "must be > 0"),
        ("share = 0.5", "share = 0", "surge.share", "must be in (0, 1]"),
        ("share = 0.5", "share = 1.5", "surge.share", "must be in (0, 1]"),
        ("share = 0.5", "weight_position = -1", "surge.weight_position", "must be >= 0"),
        ("share = 0.5", 'share = "half"', "surge.share", "must be a number, not a string"),
        ("share = 0.5", "reference_tau_s = -1", "surge.reference_tau_s", "must be in [0, 60]"),
        ("weight_error = 1.0", "reference_tau_s = 61", "yaw.reference_tau_s", "[0, 60]"),
        ("weight_error = 1.0", "weight_error = nan", "yaw.weight_error", "must be finite"),
        ("weight_error = 1.0", "weight_input = 0.0", "yaw.weight_input", "must be > 0"),
    ],
)
def test_bad_values_name_the_key(old: str, new: str, key: str, reason: str) -> None:
    assert old in GOOD
    with pytest.raises(ConfigError) as e:
        _from_text(GOOD.replace(old, new, 1))
    err = e.value
    assert err.key == key and reason in err.reason, str(err)
    assert err.file == "w.toml" and err.line is not None
    assert str(err).startswith(f"w.toml:{err.line}: {key}: ")


def test_a_table_that_is_not_a_table_is_rejected() -> None:
    with pytest.raises(ConfigError, match="surge: must be a table"):
        mpc_from_dict({"surge": 1.0})
    with pytest.raises(ConfigError, match="must be a table"):
        mpc_from_dict([1, 2])  # type: ignore[arg-type]


def test_the_dataclasses_check_ranges_themselves() -> None:
    with pytest.raises(ConfigError) as e:
        replace(MPC.tilt, max_deg=0.0)
    assert e.value.key == "max_deg"
    with pytest.raises(ConfigError) as e:
        replace(MPC, tilt=MPC.surge)
    assert e.value.key == "tilt"
    with pytest.raises(ConfigError) as e:
        replace(MPC, algorithm="classical")
    assert e.value.key == "algorithm"
