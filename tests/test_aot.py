"""The flight's kernel built ahead of time (``washout_sim.infra.aot``): the JIT's bits, no numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import SCENARIOS
from washout_sim.flight import runner
from washout_sim.flight.flight_kernel import flight_step
from washout_sim.flight.scenario import load_scenario
from washout_sim.infra import aot


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The built kernel: this cache's (``scripts/_venv.sh`` builds it), else built here."""
    k = aot.kernel("flight_step")
    if k is None:
        out = _BUILT.setdefault("dir", tmp_path_factory.mktemp("aot"))
        k = aot.load(aot.build(out)).flight_step
    return k


_BUILT: dict[str, Path] = {}


def _fly(sc, wd: Path, kernel, fault=None):
    fl = runner.Flight(sc, wd)
    fl._kernel = kernel
    rows = []
    while (s := fl.step()) is not None:
        rows.append(s.row.copy())
        if fault is not None and fl.k == 50:
            i = runner.STATE_PROPERTIES.index(fault[0])
            fl._getters = (*fl._getters[:i], fault[1], *fl._getters[i + 1 :])
    return np.array(rows), fl.events, fl.end, fl.st.copy()


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_built_kernel_flies_the_jits_samples_bit_for_bit(built, tmp_path, name):
    sc = load_scenario(name)
    jit, ahead = _fly(sc, tmp_path, flight_step), _fly(sc, tmp_path, built)
    assert np.array_equal(jit[0], ahead[0]) and len(jit[0]) == sc.n_steps
    assert jit[1:3] == ahead[1:3]  # events, end
    assert np.array_equal(jit[3], ahead[3])  # the whole state, the pilot's included


@pytest.mark.parametrize(
    ("name", "fault", "kind"),
    [
        ("level-to-climb", ("inertia/mass-slugs", lambda: 0.0), "fault_nonfinite"),  # f/0
        ("level-to-climb", ("velocities/q-rad_sec", lambda: float("nan")), "fault_nonfinite"),
        ("level-to-climb", ("velocities/p-rad_sec", lambda: 1e3), "fault_rates"),
    ],
)
def test_the_built_kernel_ends_a_hostile_state_as_the_jits(built, tmp_path, name, fault, kind):
    """A division by zero gives inf for the watchdog to see (the JIT's ``error_model``),
    not an exception; NaN and absurd rates end the flight the same way."""
    sc = load_scenario(name)
    jit, ahead = (_fly(sc, tmp_path, k, fault) for k in (flight_step, built))
    assert jit[2].kind == kind and ahead[2] == jit[2]
    assert np.array_equal(jit[0], ahead[0]) and len(jit[0]) == 50
    assert np.array_equal(jit[3], ahead[3], equal_nan=True)


def test_arrays_the_kernel_was_not_built_for_are_refused_not_run(built, tmp_path):
    """It checks nothing itself (a wrong array would crash the process): Flight does."""
    fl = runner.Flight(load_scenario("level-to-climb"), tmp_path)
    fl._kernel = built
    assert fl.step() is not None
    good = fl.st
    for bad in (good[:-1].copy(), good.astype(np.float32), np.repeat(good, 2)[::2]):
        fl.st = bad
        with pytest.raises(ValueError, match="Flight.st"):
            fl.step()
    fl.st = good
    assert fl.step() is not None
    rows, t_ns = np.zeros((4, runner.CUE_SIZE)), np.zeros(4, np.int64)
    for r, t, i, n in (
        (rows.astype(np.float32), t_ns, 0, 4),
        (np.zeros((4, runner.CUE_SIZE + 1)), t_ns, 0, 4),
        (np.asfortranarray(rows), t_ns, 0, 4),
        (rows, t_ns.astype(float), 0, 4),
        (rows, t_ns, 0, 5),
        (rows, t_ns, 3, 2),
    ):
        with pytest.raises(ValueError, match="Flight.fill"):
            fl.fill(r, t, i, n)
    assert fl.fill(rows, t_ns, 0, 4) == 4


_PARENT = """
import json, sys
from pathlib import Path
from washout_sim.run.runs import fly_scenario
res = fly_scenario("takeoff", rerun="off", progress=False, output=Path(sys.argv[1]),
                   single_run=sys.argv[2] == "1")
print(json.dumps([res.end_kind, res.steps, "numba" in sys.modules, res.metrics is not None]))
"""


@pytest.mark.slow
def test_flys_flight_process_imports_no_numba_when_the_kernel_is_built(built, tmp_path):
    """The flight's process (the parent of the forked motion process) runs the built kernel
    and never imports numba; with ``WASHOUT_SIM_AOT=0`` it uses the JIT's. A process that
    may fly again (``single_run`` False, the Python API) imports the motion side for its
    motion processes to inherit."""
    if aot.kernel("flight_step") is None:
        pytest.skip("the kernel is not built into this cache (python -m washout_sim.infra.aot)")
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("fly forks its motion process only with two cores")
    seen = []
    for flag, single in (("1", "1"), ("0", "1"), ("1", "0")):
        env = dict(os.environ, WASHOUT_SIM_AOT=flag)
        out = tmp_path / f"run-{flag}-{single}.mcap"
        res = subprocess.run(
            [sys.executable, "-c", _PARENT, str(out), single], capture_output=True,
            text=True, timeout=600, env=env, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
        seen.append(json.loads(res.stdout.splitlines()[-1]))
        assert out.stat().st_size > 0
    (kind, steps, numba_built, metrics), (kind_jit, steps_jit, numba_jit, _), lib = seen
    assert kind == kind_jit == lib[0] == "completed" and steps == steps_jit == lib[1]
    assert metrics and lib[3]
    assert numba_built is False and numba_jit is True and lib[2] is True


def test_the_build_command_builds_once_beside_the_jits_cache(tmp_path):
    """``python -m washout_sim.infra.aot`` builds into the cache directory named by the
    kernels' sources (as the JIT's cache is: an edit builds anew), then has nothing to do."""
    env = dict(os.environ, WASHOUT_SIM_CACHE=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    runs = [
        subprocess.run(
            [sys.executable, "-m", "washout_sim.infra.aot"],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
        for _ in range(2)
    ]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr
    assert "building the flight's kernel" in runs[0].stderr and runs[1].stderr == ""
    (out,) = tmp_path.glob("numba-*/aot")
    assert out.parent.name == aot.AOT_DIR.parent.name  # these sources' directory
    built = aot._path(out)
    assert aot._stamp(out).read_text("utf-8").startswith("numba ")
    assert aot.load(built).flight_step is not None


def test_a_build_for_another_cpu_or_numpy_is_not_loaded(built, tmp_path, monkeypatch):
    """The stamp beside the module names the CPU and the numpy it was built for: another
    one's build is left alone (the JIT's kernel runs), this one's is loaded."""
    src = aot._path() or aot._path(_BUILT["dir"])
    (tmp_path / src.name).write_bytes(src.read_bytes())
    monkeypatch.setattr(aot, "AOT_DIR", tmp_path)
    other_numpy = aot._toolchain("x").rsplit(", numpy ", 1)[0] + ", numpy 1.26.4"
    other_cpu = "numba x, cpu other" + ", numpy " + aot._toolchain("x").rsplit(", numpy ", 1)[1]
    for stamp, loads in ((other_numpy, False), (other_cpu, False), (aot._toolchain("x"), True)):
        aot._stamp().write_text(stamp, "utf-8")
        monkeypatch.setattr(aot, "_loaded", {})
        assert (aot.kernel("flight_step") is not None) is loads, stamp
    aot._stamp().unlink()
    monkeypatch.setattr(aot, "_loaded", {})
    assert aot.kernel("flight_step") is None  # no stamp: not a finished build


def test_a_failed_build_is_said_once_and_not_retried_for_the_same_toolchain(
    tmp_path, monkeypatch, capsys
):
    """Without a C compiler the build fails: the set-up says so once and goes on (the JIT's
    kernel runs), and does not try again at every later run of the scripts."""
    calls = []

    def no_compiler(out_dir=None):
        calls.append(out_dir)
        raise OSError("cc: not found")

    monkeypatch.setattr(aot, "AOT_DIR", tmp_path / "aot")
    monkeypatch.setattr(aot, "build", no_compiler)
    monkeypatch.setattr(aot, "_loaded", {})
    assert aot._main() == 0 and aot._main() == 0
    assert len(calls) == 1
    err = capsys.readouterr().err
    assert err.count("could not build it (OSError: cc: not found)") == 1
    assert aot.kernel("flight_step") is None  # the JIT's kernel runs
