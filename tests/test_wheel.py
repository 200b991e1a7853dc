"""Installed as a tool (issue 32): the sdist and the wheel built from it carry the bundled
files, and the installed command works from an empty directory.

The sdist is built from the checkout and the wheel from the unpacked sdist, as ``pip
install washout-sim-X.tar.gz`` would (hatchling: the runner's if it has one, else fetched
once by pip from its configured index). The wheel goes into a fresh venv with ``--no-deps``;
the dependencies come from the test runner's own site-packages through a ``.pth`` file
(no download; the checkout is never on that venv's path, which the test asserts), so
what runs is the wheel's own contents.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, SCENARIOS
from washout_sim.infra.bundled import KINDS
from washout_sim.record import read_recording

pytestmark = pytest.mark.slow  # builds, installs, flies JSBSim once and replays once

FOLDER = ROOT / "aircraft_scenarios"
SHIPPED = sorted(
    [p.name for p in FOLDER.iterdir() if p.is_file() and p.suffix in KINDS]
    + [f"rigs/{p.name}" for p in (FOLDER / "rigs").glob("*.toml")]
)  # rig profiles
DATA = "washout_sim/_data/aircraft_scenarios/"
#: The paper's yaw case: r = 15 deg/s after the ramp (its CSV's header, the seed's Figs. 7-8).
PAPER_YAW_RATE = math.radians(15.0)


def _run(argv, *, cwd: Path, env: dict | None = None, timeout: float = 300.0):
    return subprocess.run(
        [str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def _ok(res) -> str:
    assert res.returncode == 0, (res.args, res.stdout[-2000:], res.stderr[-2000:])
    return res.stdout


@pytest.fixture(scope="module")
def build_env(tmp_path_factory) -> dict:
    """An environment whose python imports hatchling (and editables, for ``pip -e``): the
    runner's, or what pip fetched once from its configured index."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    specs = [importlib.util.find_spec(m) for m in ("hatchling", "editables")]
    if any(s is None for s in specs):
        target = tmp_path_factory.mktemp("hatchling")
        _ok(_run([sys.executable, "-m", "pip", "install", "--quiet", "--target", target,
                  "hatchling", "editables"], cwd=target))  # fmt: skip
        env["PYTHONPATH"] = str(target)
    else:  # the runner's (the test extra): the folders it imports them from, for the build
        # backend pip runs in the fresh venv's interpreter (--no-build-isolation)
        dirs = dict.fromkeys(str(Path(s.origin).parents[1]) for s in specs)
        env["PYTHONPATH"] = os.pathsep.join(dirs)
    return env


def _build(tmp: Path, env: dict) -> tuple[Path, Path]:
    """The sdist from the checkout, then the wheel from the unpacked sdist."""
    dist = tmp / "dist"
    call = "import sys, hatchling.build as b; print(b.build_{}(sys.argv[1]))"
    sdist = dist / _ok(_run([sys.executable, "-c", call.format("sdist"), dist], cwd=ROOT, env=env)
                       ).strip()  # fmt: skip
    with tarfile.open(sdist) as t:
        t.extractall(tmp / "src", filter="data")
    (src,) = (tmp / "src").iterdir()
    wheel = dist / _ok(_run([sys.executable, "-c", call.format("wheel"), dist], cwd=src, env=env)
                       ).strip()  # fmt: skip
    return sdist, wheel


def _venv(tmp: Path, *install: str | Path, env: dict | None = None) -> tuple[Path, Path]:
    """A fresh venv with what ``pip install --no-deps INSTALL`` puts there, and its
    site-packages; the dependencies by a .pth to the runner's."""
    venv = tmp / "venv"
    _ok(_run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=tmp))
    py = venv / "bin" / "python"
    _ok(_run([sys.executable, "-m", "pip", "--python", py, "install", "--quiet", "--no-deps",
              "--no-index", *install], cwd=tmp, env=env))  # fmt: skip
    (site,) = (venv / "lib").glob("python3*/site-packages")
    deps = [p for p in sys.path if Path(p).name in ("site-packages", "dist-packages")]
    assert deps and not any(Path(p).resolve() == ROOT for p in deps)
    # JSBSim finds its aircraft only in site.getsitepackages(), as if installed there; the
    # runner's prefix joins the venv's (after it: the venv's own packages come first)
    prefix = f"import site; site.PREFIXES.append({sys.prefix!r})"
    (site / "zz_runner_dependencies.pth").write_text("\n".join([*deps, prefix]) + "\n")
    return venv, site.resolve()


def _clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}


def _where(venv: Path, cwd: Path) -> tuple[Path, Path]:
    """Where the venv's python imports the package from, and its bundled folder."""
    code = (
        "import washout_sim, washout_sim.infra.bundled as b; "
        "print(washout_sim.__file__, b.data_dir())"
    )
    out = _ok(_run([venv / "bin" / "python", "-c", code], cwd=cwd, env=_clean_env())).split()
    return Path(out[0]).resolve(), Path(out[1]).resolve()


def test_the_built_wheel_installs_as_a_tool_and_works_from_an_empty_directory(
    tmp_path: Path, build_env: dict
):
    sdist, wheel = _build(tmp_path, build_env)

    with tarfile.open(sdist) as t:  # the sdist is the source: the folder whole
        in_sdist = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    for p in FOLDER.rglob("*"):
        if p.is_file():
            assert p.relative_to(ROOT).as_posix() in in_sdist, p
    with zipfile.ZipFile(wheel) as z:  # the wheel: the bundled files, byte for byte
        data = sorted(n.removeprefix(DATA) for n in z.namelist() if n.startswith(DATA))
        assert data == SHIPPED  # and not baselines/, which only the checkout's CI uses
        for n in data:
            assert z.read(DATA + n) == (FOLDER / n).read_bytes(), n

    venv, site = _venv(tmp_path, str(wheel))
    exe = venv / "bin" / "washout-sim"
    work = tmp_path / "empty"
    work.mkdir()
    env = _clean_env()

    package, data = _where(venv, work)
    assert package == site / "washout_sim" / "__init__.py"  # the wheel's, not the checkout
    assert data == site / "washout_sim" / "_data" / "aircraft_scenarios"

    lines = _ok(_run([exe, "scenarios"], cwd=work, env=env)).strip().splitlines()
    assert sorted(ln.split()[0] for ln in lines) == sorted(SCENARIOS)

    out = _ok(_run([exe, "fly", "-q", "--rerun", "off"], cwd=work, env=env))
    flown = work / "runs" / "level-to-climb.mcap"
    assert f"recording: {Path('runs') / 'level-to-climb.mcap'}" in out
    rec = read_recording(flown)
    assert rec.attachments["level-to-climb.toml"] == (FOLDER / "level-to-climb.toml").read_bytes()
    assert rec.log_time_ns["/aircraft/cues"][-1] / 1e9 == pytest.approx(40.0, abs=0.05)

    _ok(_run([exe, "scenarios", "--copy", "paper-yaw-rate-ramp.csv", "."], cwd=work, env=env))
    _ok(_run([exe, "replay", "paper-yaw-rate-ramp.csv", "-q", "--rerun", "off"], cwd=work,
             env=env))  # fmt: skip
    replayed = read_recording(work / "runs" / "paper-yaw-rate-ramp-replay.mcap")
    r = replayed.signals["/aircraft/cues"]["angular_velocity"][:, 2]
    assert np.max(r) == pytest.approx(PAPER_YAW_RATE, rel=1e-6)
    assert replayed.log_time_ns["/aircraft/cues"][-1] / 1e9 == pytest.approx(40.0, abs=0.05)
    metrics = _ok(_run([exe, "metrics", work / "runs" / "paper-yaw-rate-ramp-replay.mcap"],
                       cwd=work, env=env))  # fmt: skip
    assert metrics.startswith("score")

    again = _run([exe, "scenarios", "--copy", "paper-yaw-rate-ramp.csv", "."], cwd=work, env=env)
    assert again.returncode == 2 and "exists; not overwritten" in again.stderr
    assert sorted(p.name for p in work.iterdir()) == ["paper-yaw-rate-ramp.csv", "runs"]

    # an install that lost its data says so in one line, for the listing and for a flight
    shutil.rmtree(site / "washout_sim" / "_data")
    for argv in (["scenarios"], ["fly", "-q", "--rerun", "off"]):
        res = _run([exe, *argv], cwd=work, env=env)
        assert res.returncode == 2, res.stderr
        (line,) = res.stderr.strip().splitlines()
        assert "no bundled files in this install" in line, line


def test_an_editable_install_finds_the_checkouts_folder_and_copies_nothing(
    tmp_path: Path, build_env: dict
):
    # no build isolation, no index: the build backend is build_env's
    venv, site = _venv(tmp_path, "--no-build-isolation", "--editable", ROOT, env=build_env)
    work = tmp_path / "empty"
    work.mkdir()
    assert _where(venv, work) == (ROOT / "washout_sim" / "__init__.py", FOLDER)
    assert not (site / "washout_sim").exists()  # no stale copy of the data beside the .pth
    res = _run([venv / "bin" / "washout-sim", "scenarios", "--show", "level-to-climb"], cwd=work,
               env=_clean_env())  # fmt: skip
    assert _ok(res) == (FOLDER / "level-to-climb.toml").read_text("utf-8")
