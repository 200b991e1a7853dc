"""Bundled files (issue 32): found in a checkout and in a wheel's layout, shown, copied out.

The checkout is tested as it is, through the CLI; the other layouts (a wheel's package
with ``_data/``, a package from a zip, a package without its data) by standing them in
for the installed package's folder. ``tests/test_wheel.py`` builds and installs the real
wheel.
"""

from __future__ import annotations

import contextlib
import io
import zipfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.conftest import ROOT, SCENARIOS, run_cli
from washout_sim.cli import main
from washout_sim.flight.scenario import find_scenario
from washout_sim.infra import bundled
from washout_sim.infra.config_error import ConfigError

FOLDER = ROOT / "aircraft_scenarios"
#: What the repository ships, by the rule the package states (top-level files of KINDS).
SHIPPED = sorted(p.name for p in FOLDER.iterdir() if p.is_file() and p.suffix in bundled.KINDS)


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_checkout_finds_the_repositorys_folder_and_every_file_in_it():
    assert bundled.data_dir() == FOLDER
    assert {"paper-yaw-rate-ramp.csv", "paper-level-to-climb.csv"} <= set(SHIPPED)
    assert {"jsbsim-output-live.xml", "example-cues.csv"} <= set(SHIPPED)
    assert {f"{s}.toml" for s in SCENARIOS} <= set(SHIPPED)
    res = run_cli("scenarios", "--files")
    assert res.returncode == 0, res.stderr
    listed = dict(line.split(maxsplit=1) for line in res.stdout.strip().splitlines())
    assert sorted(listed) == SHIPPED
    for name, where in listed.items():
        assert Path(where) == FOLDER / name  # the checkout's own file, not a copy


@pytest.mark.parametrize(
    ("name", "file"),
    [("level-to-climb", "level-to-climb.toml"), ("pull-up.toml", "pull-up.toml"),
     ("paper-yaw-rate-ramp.csv", "paper-yaw-rate-ramp.csv"),
     ("jsbsim-output-live", "jsbsim-output-live.xml")],
)  # fmt: skip
def test_show_prints_the_bundled_file_as_it_is(name: str, file: str):
    res = run_cli("scenarios", "--show", name)
    assert res.returncode == 0, res.stderr
    assert res.stdout == (FOLDER / file).read_text("utf-8")


def test_show_of_an_unknown_name_is_one_line_naming_the_bundled_files():
    res = run_cli("scenarios", "--show", "../pyproject.toml")
    assert res.returncode == 2 and res.stdout == ""
    line = _one_line_error(res.stderr)
    assert "not a bundled file: '../pyproject.toml'" in line
    assert all(name in line for name in SHIPPED)


def test_copy_writes_a_starting_point_that_flies_and_never_overwrites(tmp_path: Path):
    dest_dir = tmp_path / "mine" / "scenarios"  # made if missing
    res = run_cli("scenarios", "--copy", "takeoff", str(dest_dir), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    copy = dest_dir / "takeoff.toml"
    assert res.stdout.strip() == str(copy)
    assert copy.read_bytes() == (FOLDER / "takeoff.toml").read_bytes()
    assert find_scenario(str(copy)) == copy  # what `fly PATH` loads

    copy.write_text("# my edits\n", encoding="utf-8")
    res = run_cli("scenarios", "--copy", "takeoff.toml", str(dest_dir), cwd=tmp_path)
    assert res.returncode == 2
    want = f"washout-sim: error: {copy}: exists; not overwritten (edit it, or copy elsewhere)"
    assert _one_line_error(res.stderr) == want
    assert copy.read_text("utf-8") == "# my edits\n"
    assert sorted(p.name for p in dest_dir.iterdir()) == ["takeoff.toml"]


def test_copy_never_writes_through_a_link_or_into_a_file(tmp_path: Path):
    target = tmp_path / "elsewhere.txt"
    (tmp_path / "paper-yaw-rate-ramp.csv").symlink_to(target)  # dangling: would create it
    rc, _, err = _cli(["scenarios", "--copy", "paper-yaw-rate-ramp.csv", str(tmp_path)])
    assert rc == 2 and "exists; not overwritten" in _one_line_error(err)
    assert not target.exists()
    a_file = tmp_path / "f"
    a_file.write_text("x")
    rc, _, err = _cli(["scenarios", "--copy", "example-cues.csv", str(a_file)])
    assert rc == 2 and "exists and is not a directory" in _one_line_error(err)
    assert a_file.read_text() == "x"


@given(st.text(max_size=40))
def test_any_name_is_a_listed_file_or_a_config_error(name: str):
    """Hostile names (paths, dots, empty, control characters) never reach another file."""
    try:
        item = bundled.find_bundled(name)
    except ConfigError as exc:
        assert "bundled:" in str(exc)
    else:
        assert item.name in SHIPPED
        assert name in (item.name, item.name.rsplit(".", 1)[0])


def _stand_in(monkeypatch, package) -> None:
    monkeypatch.setattr(bundled, "_package", lambda: package)


def _write(folder: Path, names: list[str]) -> None:
    folder.mkdir(parents=True)
    for n in names:
        (folder / n).write_bytes((FOLDER / n).read_bytes())


def test_a_wheel_layout_finds_the_data_inside_the_package(tmp_path: Path, monkeypatch):
    package = tmp_path / "site-packages" / "washout_sim"
    _write(package / "_data" / "aircraft_scenarios", ["pull-up.toml", "paper-yaw-rate-ramp.csv"])
    _stand_in(monkeypatch, package)
    assert bundled.data_dir() == package / "_data" / "aircraft_scenarios"
    rc, out, err = _cli(["scenarios"])
    assert rc == 0, err
    assert out.split()[:3] == ["pull-up", "f16", "22"]
    assert len(out.strip().splitlines()) == 1
    assert find_scenario("pull-up") == package / "_data" / "aircraft_scenarios" / "pull-up.toml"
    with pytest.raises(ConfigError, match=r"unknown scenario 'takeoff'; bundled: pull-up$"):
        find_scenario("takeoff")


def test_a_checkout_is_recognised_by_its_project_file_only(tmp_path: Path, monkeypatch):
    repo = tmp_path / "repo"
    _write(repo / "aircraft_scenarios", ["yaw-ramp.toml"])
    (repo / "washout_sim").mkdir()
    _stand_in(monkeypatch, repo / "washout_sim")
    assert bundled.data_dir() is None  # a stray folder beside a package is not ours
    (repo / "pyproject.toml").write_text('[project]\nname = "washout-sim"\n')
    assert bundled.data_dir() == repo / "aircraft_scenarios"
    assert [f.name for f in bundled.bundled_files()] == ["yaw-ramp.toml"]


def test_an_install_without_its_data_says_so_in_one_line(tmp_path: Path, monkeypatch):
    package = tmp_path / "site-packages" / "washout_sim"
    package.mkdir(parents=True)
    _stand_in(monkeypatch, package)
    want = f"no bundled files in this install (looked for {package / '_data'}/aircraft_scenarios"
    commands = [["scenarios"], ["scenarios", "--files"], ["scenarios", "--show", "pull-up"],
                ["scenarios", "--copy", "pull-up", str(tmp_path)], ["fly", "pull-up"]]  # fmt: skip
    for argv in commands:
        rc, out, err = _cli(argv)
        assert rc == 2 and out == "", argv
        assert want in _one_line_error(err), (argv, err)
    assert list(tmp_path.iterdir()) == [tmp_path / "site-packages"]  # nothing written


def test_a_zipped_package_shows_and_copies_but_loads_only_from_disk(tmp_path: Path, monkeypatch):
    archive = tmp_path / "pkg.zip"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("washout_sim/__init__.py", "")
        for n in ("level-to-climb.toml", "jsbsim-output-live.xml"):
            z.write(FOLDER / n, f"washout_sim/_data/aircraft_scenarios/{n}")
    with zipfile.ZipFile(archive) as z:
        _stand_in(monkeypatch, zipfile.Path(z, "washout_sim/"))
        assert [f.name for f in bundled.bundled_files()] == [
            "level-to-climb.toml", "jsbsim-output-live.xml"
        ]  # fmt: skip
        rc, out, _ = _cli(["scenarios", "--show", "jsbsim-output-live"])
        assert rc == 0 and out == (FOLDER / "jsbsim-output-live.xml").read_text("utf-8")
        copied = bundled.copy_bundled("level-to-climb", tmp_path / "out")
        assert copied.read_bytes() == (FOLDER / "level-to-climb.toml").read_bytes()
        with pytest.raises(ConfigError, match="inside an archive, not on disk: copy it out"):
            find_scenario("level-to-climb")
