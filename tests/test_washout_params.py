"""Washout parameters: presets against their sources, file round trips, strict rejection."""

from __future__ import annotations

import math
import pickle
import textwrap
import tomllib
from dataclasses import fields, replace
from pathlib import Path

import pytest

from washout_sim.cueing.classical import PRESETS
from washout_sim.cueing.classical.params import RotationalAxis, Tilt, TranslationalAxis
from washout_sim.cueing.loader import (
    cueing_from_dict,
    cueing_from_toml,
    cueing_to_dict,
    cueing_to_toml,
    load_cueing,
    preset_names,
)
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, key_lines
from washout_sim.maths.frames import G

# -- presets against their sources ---------------------------------------------------------


def test_paper_preset_is_seed_table_1() -> None:
    """Seed paper Table 1 (x axis): k1 0.9, k2 0.9, d_hx 1, w_hx 2.6, d_lx 1, w_lx 5."""
    p = load_cueing("paper")
    x = p.translational.x
    assert (x.gain, x.zeta_hp, x.omega_hp) == (0.9, 1.0, 2.6)
    assert (p.tilt.gain, p.tilt.zeta_lp, p.tilt.omega_lp) == (0.9, 1.0, 5.0)
    assert x.omega_b > 0.0  # eq. 5 is third order; w_1 chosen (2.5 rad/s, REFERENCE.md)
    assert p.tilt.rate_limit_deg_s == 3.0  # REFERENCE.md, tilt rate limit ~3 deg/s
    assert p.algorithm == "classical" and p.base == "paper"


def test_simona_preset_is_the_tu_delft_set() -> None:
    """REFERENCE.md, TU Delft SIMONA (Gouverneur 2003 / Stroosma 2006)."""
    p = load_cueing("simona")
    t, r = p.translational, p.rotational
    table = {  # channel: (k, HP w_n, w_b, damping)
        t.x: (0.6, 0.8, 0.0, 1.0),
        t.y: (0.6, 1.0, 0.0, 1.0),
        t.z: (0.5, 1.0, 0.2, 1.0),
        r.roll: (0.6, 1.0, 0.0, 1.0),
        r.pitch: (0.6, 0.8, 0.0, 1.0),
        r.yaw: (0.6, 1.0, 0.0, 1.0),
    }
    for ch, want in table.items():
        assert (ch.gain, ch.omega_hp, ch.omega_b, ch.zeta_hp) == want
    assert (p.tilt.omega_lp, p.tilt.zeta_lp, p.tilt.rate_limit_deg_s) == (2.0, 1.0, 3.0)
    assert p.tilt.gain == t.x.gain == t.y.gain  # one input scaling k for both channels


def test_input_limits_are_the_moog_envelope() -> None:
    """REFERENCE.md Moog 6DOF2000E: surge/sway +-0.6 g, heave -0.5 g."""
    for p in PRESETS.values():
        assert p.translational.x.limit_mps2 == pytest.approx(0.6 * G)
        assert p.translational.y.limit_mps2 == pytest.approx(0.6 * G)
        assert p.translational.z.limit_mps2 == pytest.approx(0.5 * G)


def test_presets_are_read_only_and_named() -> None:
    assert preset_names() == ("paper", "simona", "mpc", "mpc6")  # every registered algorithm's
    with pytest.raises(TypeError):
        PRESETS["mine"] = PRESETS["paper"]  # type: ignore[index]
    with pytest.raises(AttributeError):
        PRESETS["paper"].tilt.gain = 1.0  # type: ignore[misc]


# -- round trips ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_dict_and_toml_round_trip(name: str, tmp_path: Path) -> None:
    p = PRESETS[name]
    d = cueing_to_dict(p)
    assert cueing_from_dict(d) == p
    text = cueing_to_toml(p)
    assert tomllib.loads(text) == d
    assert cueing_from_toml(text) == p
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    assert load_cueing(path) == p
    assert load_cueing(str(path)) == p


def test_round_trip_through_tomli_w(tmp_path: Path) -> None:
    tomli_w = pytest.importorskip("tomli_w")
    p = replace(PRESETS["simona"], tilt=Tilt(gain=0.7, omega_lp=1.3, zeta_lp=0.8,
                                             rate_limit_deg_s=0.0))  # fmt: skip
    path = tmp_path / "w.toml"
    path.write_text(tomli_w.dumps(cueing_to_dict(p)))
    assert load_cueing(path) == p


def test_to_dict_is_complete() -> None:
    d = cueing_to_dict(PRESETS["paper"])
    assert list(d) == ["algorithm", "base", "translational", "tilt", "rotational"]
    assert set(d["translational"]) == {"x", "y", "z"}
    assert set(d["rotational"]) == {"roll", "pitch", "yaw"}
    assert set(d["translational"]["x"]) == {f.name for f in fields(TranslationalAxis)}
    assert set(d["rotational"]["yaw"]) == {f.name for f in fields(RotationalAxis)}
    assert set(d["tilt"]) == {f.name for f in fields(Tilt)}


def test_partial_file_takes_the_rest_from_its_base() -> None:
    p = cueing_from_toml(
        textwrap.dedent(
            """
            base = "simona"
            [translational.z]
            omega_b = 0.5
            [rotational.yaw]
            gain = 1
            """
        )
    )
    s = PRESETS["simona"]
    assert p.translational.z == replace(s.translational.z, omega_b=0.5)
    assert p.rotational.yaw.gain == 1.0 and isinstance(p.rotational.yaw.gain, float)
    assert p.translational.x == s.translational.x and p.tilt == s.tilt and p.base == "simona"
    assert cueing_from_toml("") == PRESETS["paper"]  # no base: the paper set


def test_the_documented_example_loads() -> None:
    """The TOML example of the config module docstring (copied to the README)."""
    from washout_sim.cueing.classical import config

    doc = config.__doc__
    start = doc.index('    algorithm = "classical"')
    example = textwrap.dedent(doc[start : doc.index("Errors", start)])
    p = cueing_from_toml(example)
    assert p.translational.x.omega_b == 0.5 and p.rotational.roll.omega_hp == 1.0


# -- rejection, with the key named ----------------------------------------------------------

GOOD = textwrap.dedent(
    """\
    algorithm = "classical"
    base = "paper"

    [translational.x]
    gain = 0.9
    omega_hp = 2.6

    [tilt]
    omega_lp = 5.0

    [rotational.roll]
    gain = 1.0
    """
)


def _load_text(tmp_path: Path, text: str):
    path = tmp_path / "washout.toml"
    path.write_text(text)
    return load_cueing(path), path


def test_good_file_loads(tmp_path: Path) -> None:
    p, _ = _load_text(tmp_path, GOOD)
    assert p == PRESETS["paper"]


@pytest.mark.parametrize(
    ("old", "new", "key", "line"),
    [
        ('algorithm = "classical"', 'algoritm = "classical"', "algoritm", 1),
        ("[translational.x]", "[translationl.x]", "translationl", 4),
        ("[translational.x]", "[translational.w]", "translational.w", 4),
        ("gain = 0.9", "gian = 0.9", "translational.x.gian", 5),
        ("omega_lp = 5.0", "omega_lpp = 5.0", "tilt.omega_lpp", 9),
        ("[rotational.roll]", "[rotational.rol]", "rotational.rol", 11),
        ("gain = 1.0", "gane = 1.0", "rotational.roll.gane", 12),
    ],
)
def test_misspelled_key_at_each_level(tmp_path: Path, old, new, key, line) -> None:
    assert old in GOOD
    with pytest.raises(ConfigError) as e:
        _load_text(tmp_path, GOOD.replace(old, new, 1))
    err, path = e.value, tmp_path / "washout.toml"
    assert (err.key, err.line, err.file) == (key, line, str(path))
    assert str(err).startswith(f"{path}:{line}: {key}: unknown key")


def test_misspelling_gets_a_suggestion(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="did you mean 'gain'"):
        _load_text(tmp_path, GOOD.replace("gain = 0.9", "gian = 0.9"))


@pytest.mark.parametrize(
    ("old", "new", "key", "line", "reason"),
    [
        ("gain = 0.9", "gain = true", "translational.x.gain", 5, "must be a number"),
        ("gain = 0.9", 'gain = "0.9"', "translational.x.gain", 5, "must be a number"),
        ("omega_hp = 2.6", "omega_hp = -2.6", "translational.x.omega_hp", 6, "must be >"),
        ("omega_hp = 2.6", "omega_hp = 0", "translational.x.omega_hp", 6, "must be >"),
        ("omega_hp = 2.6", "omega_hp = nan", "translational.x.omega_hp", 6, "finite"),
        ("omega_hp = 2.6", "omega_hp = inf", "translational.x.omega_hp", 6, "finite"),
        ("gain = 0.9", "gain = 2.5", "translational.x.gain", 5, "[0, 2]"),
        ("gain = 0.9", "gain = -0.1", "translational.x.gain", 5, "[0, 2]"),
        ("omega_lp = 5.0", "omega_lp = [5.0]", "tilt.omega_lp", 9, "must be a number"),
        ("omega_lp = 5.0", "zeta_lp = 0.0", "tilt.zeta_lp", 9, "must be >"),
        ("omega_lp = 5.0", "rate_limit_deg_s = -3", "tilt.rate_limit_deg_s", 9, ">= 0"),
        ("gain = 1.0", "omega_b = -0.1", "rotational.roll.omega_b", 12, ">= 0"),
        ("gain = 1.0", "zeta_hp = -1", "rotational.roll.zeta_hp", 12, "must be >"),
        ('base = "paper"', 'base = "papr"', "base", 2, "presets: paper, simona"),
        ('base = "paper"', "base = 1", "base", 2, "must be a string"),
        ('algorithm = "classical"', 'algorithm = "lqr"', "algorithm", 1, "classical, mpc"),
    ],
)
def test_bad_values_are_rejected_with_key_and_line(tmp_path, old, new, key, line, reason):
    assert old in GOOD
    with pytest.raises(ConfigError) as e:
        _load_text(tmp_path, GOOD.replace(old, new, 1))
    assert (e.value.key, e.value.line) == (key, line)
    assert reason in e.value.reason
    assert str(e.value).startswith(f"{tmp_path / 'washout.toml'}:{line}: {key}: ")


def test_a_value_where_a_table_belongs(tmp_path: Path) -> None:
    text = GOOD.replace("[tilt]\nomega_lp = 5.0\n", "").replace('base = "paper"', "tilt = 3")
    with pytest.raises(ConfigError) as e:
        _load_text(tmp_path, text)
    assert (e.value.key, e.value.line) == ("tilt", 2) and "must be a table" in e.value.reason


def test_bad_toml_syntax_names_the_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as e:
        _load_text(tmp_path, GOOD.replace("omega_lp = 5.0", "omega_lp = = 5.0"))
    assert e.value.line == 9 and "invalid TOML" in e.value.reason
    assert str(e.value).startswith(f"{tmp_path / 'washout.toml'}:9: invalid TOML")


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ConfigError, match="paper, simona"):
        load_cueing("simonna")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found") as e:
        load_cueing(tmp_path / "nope.toml")
    assert e.value.file == str(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="not found"):
        load_cueing("nope.toml")


def test_dataclasses_validate_direct_construction() -> None:
    with pytest.raises(ConfigError) as e:
        TranslationalAxis(gain=0.9, limit_mps2=6.0, omega_hp=2.6, zeta_hp=1.0, omega_b=-1.0)
    assert e.value.key == "omega_b"
    with pytest.raises(ConfigError):
        Tilt(gain=True, omega_lp=5.0, zeta_lp=1.0, rate_limit_deg_s=3.0)  # bool is no number
    with pytest.raises(ConfigError):
        RotationalAxis(gain=1.0, omega_hp=math.nan, zeta_hp=1.0, omega_b=0.0)
    with pytest.raises(ConfigError) as e:
        cueing_from_dict({"translational": {"x": {"gain": 0.9, "zeta_hp": 0}}})
    assert e.value.key == "translational.x.zeta_hp" and e.value.file is None


# -- the shared error type and reader -------------------------------------------------------


def test_config_error_formats_and_pickles() -> None:
    e = ConfigError("must be > 0", file=Path("a/w.toml"), line=3, key="tilt.omega_lp")
    assert str(e) == "a/w.toml:3: tilt.omega_lp: must be > 0"
    assert isinstance(e, ValueError) and e.file == "a/w.toml"
    assert str(ConfigError("bad", line=2)) == "line 2: bad"
    assert str(ConfigError("bad", file="f.toml")) == "f.toml: bad"
    assert str(ConfigError("bad")) == "bad"
    back = pickle.loads(pickle.dumps(e))
    assert (back.reason, back.file, back.line, back.key) == (e.reason, e.file, e.line, e.key)


def test_key_lines_scan() -> None:
    text = textwrap.dedent(
        """\
        name = "x"          # 1
        [a.b]               # 2
        c = 1               # 3
        d.e = 2             # 4
        [[seg]]             # 5
        at_s = 1            # 6
        [[seg]]             # 7
        "quoted key" = 2    # 8
        """
    )
    lines = key_lines(text)
    assert lines[("name",)] == 1 and lines[("a", "b")] == 2 and lines[("a", "b", "c")] == 3
    assert lines[("a", "b", "d", "e")] == 4
    assert lines[("seg", 0, "at_s")] == 6 and lines[("seg", 1)] == 7
    assert lines[("seg", 1, "quoted key")] == 8


def test_table_reader_arrays_of_tables_and_booleans() -> None:
    text = "flag = true\n[[seg]]\nat_s = 1\n[[seg]]\nat_s = -1\n"
    r = TableReader(tomllib.loads(text), file="s.toml", text=text)
    assert r.boolean("flag") is True
    segs = r.tables("seg")
    assert segs[0].number("at_s", lo=0.0) == 1.0
    with pytest.raises(ConfigError) as e:
        segs[1].number("at_s", lo=0.0)
    assert (e.value.key, e.value.line) == ("seg[1].at_s", 5)
    with pytest.raises(ConfigError, match="required"):
        r.number("missing")
    with pytest.raises(ConfigError, match="true or false"):
        TableReader({"flag": 1}).boolean("flag")
