"""Start-up: what the commands import, and the numpy filter design that replaces scipy's.

No wall-clock time is asserted (speed is measured by ``python -m benchmarks``); what is
checked is that the heavy modules stay out of the processes that do not need them, and
that the hand-written design and filtering give scipy's numbers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from tests.conftest import ROOT
from washout_sim.maths.lti import ContinuousTF, FilterBank, bilinear, lfilter_zi, tustin

HEAVY = ("scipy.signal", "rerun", "matplotlib")


def _modules_after(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; return which of HEAVY (and more) it imported."""
    probe = (
        code
        + "\nimport json, sys\n"
        + "print(json.dumps({m: m in sys.modules for m in "
        + repr((*HEAVY, "numpy", "numba", "jsbsim", "importlib.metadata", "scipy", "yaml"))
        + "}))"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run(
        [sys.executable, "-c", probe], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=600, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_the_cli_module_imports_no_numerics():
    loaded = _modules_after("import washout_sim.cli")
    assert not any(loaded.values()), loaded


@pytest.mark.parametrize("argv", [["--help"], ["scenarios"], ["fly", "--help"]])
def test_help_and_scenarios_import_no_numerics(argv):
    code = (
        "import contextlib, io\nfrom washout_sim.cli import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()):\n    rc = main({argv!r})\n"
        "assert rc in (0, None), rc"
    )
    wrapped = f"try:\n    exec({code!r})\nexcept SystemExit as e:\n    assert e.code == 0\n"
    loaded = _modules_after(wrapped)
    assert not any(loaded.values()), loaded


def test_only_the_chosen_commands_module_is_imported():
    """One module per command (washout_sim.cli.COMMANDS): ``fly --help`` builds fly's."""
    code = (
        "import contextlib, io, json, sys\nfrom washout_sim.cli import COMMANDS, main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n        main(['fly', '--help'])\n    except SystemExit:\n        pass\n"
        "print(json.dumps({m: m in sys.modules for m in COMMANDS.values()}))"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=600, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    loaded = json.loads(res.stdout.strip().splitlines()[-1])
    assert loaded.pop("washout_sim.cli.fly") is True
    assert len(loaded) == 13 and not any(loaded.values()), loaded


def test_a_replay_with_rerun_off_never_imports_scipy_signal_rerun_or_matplotlib(tmp_path):
    """The whole motion side, the MCAP recording and the summary's metrics without them."""
    csv = tmp_path / "cues.csv"
    t = np.arange(240) / 120.0
    rows = np.column_stack([t, np.sin(t), 0 * t, -9.81 + 0 * t, 0.1 * t, 0 * t, 0 * t])
    np.savetxt(csv, rows, delimiter=",", header="t,f_x,f_y,f_z,p,q,r", comments="")
    out = tmp_path / "r.mcap"
    code = (
        "import contextlib, io\nfrom washout_sim.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as so:\n"
        f"    rc = main(['replay', {str(csv)!r}, '-o', {str(out)!r}, '--rerun', 'off', '-q'])\n"
        "assert rc == 0 and 'correlation' in so.getvalue(), (rc, so.getvalue())"
    )
    loaded = _modules_after(code)
    assert out.is_file()
    assert loaded["numba"] and loaded["numpy"]  # it did run the loop
    assert not any(loaded[m] for m in HEAVY), loaded
    # numba's own start would import both (a version check, a config file): infra.jit
    assert not loaded["scipy"] and not loaded["yaml"], loaded


def test_scipy_and_yaml_import_as_ever_once_numba_is_imported():
    """infra.jit hides them from numba's start only: later imports are the real modules,
    and a process that had imported them before keeps them."""
    after = _modules_after(
        "import washout_sim.infra.jit\nimport scipy, yaml\n"
        "assert scipy.__version__ and yaml.safe_load('a: 1') == {'a': 1}"
    )
    assert after["scipy"] and after["yaml"] and after["numba"]
    before = _modules_after(
        "import scipy, yaml\nimport washout_sim.infra.jit\nimport sys\n"
        "assert sys.modules['scipy'] is scipy and sys.modules['yaml'] is yaml"
    )
    assert before["scipy"] and before["numba"]


@pytest.mark.skipif(
    not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="fly forks its motion process only with two cores",
)
def test_fly_forks_its_motion_process_before_either_side_imports_numba(tmp_path):
    """The two start-ups overlap: at the fork the flight's process has imported neither
    numba, JSBSim nor the recorder (each side imports what it runs, side by side); the
    flight imports JSBSim and numba (never the recorder), the motion process numba and the
    recorder."""
    out = tmp_path / "f.mcap"
    code = (
        "import contextlib, io, json, os, sys\n"
        "from washout_sim.run import runs\nfrom washout_sim.run import motion_worker\n"
        "from washout_sim.cli import main\n"
        "seen = {}\n"
        "heavy = ('numba', 'jsbsim', 'mcap')\n"
        "orig = motion_worker._child\n"
        "def child(conn, make, parent):\n"
        "    def made():\n"
        "        sink = make()\n"
        "        with open(sys.argv[1], 'w') as f:\n"
        "            json.dump({m: m in sys.modules for m in heavy}, f)\n"
        "        return sink\n"
        "    orig(conn, made, parent)\n"
        "motion_worker._child = child\n"
        "init = motion_worker.ForkedSink.__init__\n"
        "def fork(self, *a, **k):\n"
        "    seen.update({m: m in sys.modules for m in heavy})\n"
        "    init(self, *a, **k)\n"
        "motion_worker.ForkedSink.__init__ = fork\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    rc = main(['fly', 'level-to-climb', '-o', {str(out)!r}, '--rerun', 'off', '-q'])\n"
        "assert rc == 0, rc\n"
        "assert seen, 'fly ran in one process'\n"
        "print(json.dumps([seen, 'mcap' in sys.modules]))"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("WASHOUT_SIM_FORK", None)
    in_child = tmp_path / "child.json"
    res = subprocess.run(
        [sys.executable, "-c", code, str(in_child)], cwd=ROOT, env=env, capture_output=True,
        text=True, timeout=600, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    at_fork, flight_recorded = json.loads(res.stdout.strip().splitlines()[-1])
    assert at_fork == {"numba": False, "jsbsim": False, "mcap": False}
    assert flight_recorded is False  # the recorder stays in the motion process, to the end
    child = json.loads(in_child.read_text())
    assert child["numba"] and child["mcap"] and not child["jsbsim"], child
    assert out.is_file()


def test_validating_a_platform_needs_no_compiled_kernel(tmp_path):
    """A preset or a file is checked (the neutral Jacobian included) with numpy alone: a
    fly need not load the kinematics kernels before the run, and ``platforms`` never."""
    toml = tmp_path / "p.toml"
    from washout_sim.platform.presets import DEFAULT_TOML

    toml.write_text(DEFAULT_TOML)
    code = (
        "from washout_sim.platform import load_platform\n"
        f"assert load_platform('default') == load_platform({str(toml)!r})"
    )
    loaded = _modules_after(code)
    assert loaded["numpy"] and not loaded["numba"], loaded


def test_listing_aircraft_without_jsbsim_finds_what_jsbsim_ships():
    import jsbsim

    from washout_sim.flight.fdm import available_aircraft

    root = Path(jsbsim.get_default_root_dir()) / "aircraft"
    shipped = sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())
    assert available_aircraft() == shipped
    assert {"c172p", "737", "f16"} <= set(shipped)


# -- the filter design, against scipy ----------------------------------------------------

coef = st.floats(-1e3, 1e3, allow_nan=False).filter(lambda v: v == 0.0 or abs(v) > 1e-6)


@st.composite
def designs(draw):
    order = draw(st.integers(1, 4))
    den = [draw(coef.filter(lambda v: abs(v) > 1e-3))] + draw(st.lists(coef, min_size=order,
                                                                       max_size=order))  # fmt: skip
    num = draw(st.lists(coef, min_size=1, max_size=order + 1))
    if not any(num):
        num[-1] = 1.0
    fs = draw(st.floats(1.0, 2000.0))
    return np.array(num), np.array(den), fs


def _close(ours: np.ndarray, ref: np.ndarray, rel: float = 1e-15) -> None:
    scale = float(np.max(np.abs(ref)))
    assert ours.shape == ref.shape
    np.testing.assert_allclose(ours, ref, rtol=0.0, atol=rel * scale)


@pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")
@settings(max_examples=300, deadline=None)
@given(designs())
def test_bilinear_gives_scipys_coefficients(d):
    num, den, fs = d
    b_ref, a_ref = signal.bilinear(num, den, fs=fs)
    b, a = bilinear(num, den, fs)
    if b_ref.size < b.size:  # scipy drops numerator terms below 1e-14 (with a warning)
        assert np.all(np.abs(b[: b.size - b_ref.size]) <= 1e-14)
        b = b[b.size - b_ref.size :]
    _close(a, a_ref)
    _close(b, np.atleast_1d(b_ref))


def test_bilinear_of_a_zero_numerator_is_zero():
    b, a = bilinear([0.0, 0.0, 0.0], [1.0, 2.0, 3.0], 120.0)
    assert np.all(b == 0.0) and b.size == 3 and a[0] == 1.0
    _close(a, signal.bilinear([1.0], [1.0, 2.0, 3.0], fs=120.0)[1])


def test_the_washout_and_perception_designs_match_scipy():
    """Every design the presets use (seed Table 1, SIMONA, otolith, canals), at 120 Hz."""
    from washout_sim.cueing.classical import PRESETS
    from washout_sim.cueing.classical.filters import rotational_tf, tilt_tf, translational_tfs
    from washout_sim.perception.canals import CanalParams
    from washout_sim.perception.otolith import OtolithParams

    tfs = [CanalParams().transfer_function(), OtolithParams().transfer_function()]
    for p in PRESETS.values():
        for ax in (p.translational.x, p.translational.y, p.translational.z):
            tfs += translational_tfs(ax)
        tfs += [rotational_tf(ax) for ax in (p.rotational.roll, p.rotational.yaw)]
        tfs.append(tilt_tf(p.tilt))
    dt = 1.0 / 120.0
    for tf in tfs:
        b, a = tustin(tf, dt)
        w = tf.omega_warp
        fs = w / (2.0 * np.tan(w * dt / 2.0)) if w > 0 else 1.0 / dt
        num = np.zeros(len(tf.den))
        num[len(tf.den) - len(tf.num) :] = tf.num
        b_ref, a_ref = signal.bilinear(num, np.asarray(tf.den, dtype=float), fs=fs)
        _close(b, b_ref)
        _close(a, a_ref)


@settings(max_examples=200, deadline=None)
@given(designs())
def test_lfilter_zi_gives_scipys_state(d):
    num, den, fs = d
    b, a = bilinear(num, den, fs)
    try:
        ref = signal.lfilter_zi(b, a)
    except np.linalg.LinAlgError:  # a pole at z = 1 (an integrator): no steady state
        with pytest.raises(np.linalg.LinAlgError):
            lfilter_zi(b, a)
        return
    np.testing.assert_array_equal(lfilter_zi(b, a), ref)  # the same system, solved alike


def test_lfilter_zi_is_the_step_steady_state():
    tf = ContinuousTF((4.0,), (1.0, 2.0, 4.0), 2.0)  # a low-pass of unit DC gain
    bank = FilterBank([tf, tf], 1.0 / 120.0)
    bank.reset(np.array([1.5, -2.0]))
    y = bank.run(np.tile([1.5, -2.0], (50, 1)))
    np.testing.assert_allclose(y, np.tile([1.5, -2.0], (50, 1)), rtol=1e-12)


samples = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    designs(),
    st.lists(st.lists(samples, min_size=2, max_size=2), min_size=1, max_size=60),
    st.lists(samples, min_size=8, max_size=8),
)
def test_filter_bank_run_is_lfilter_bit_for_bit(d, u, z0):
    """The compiled run replaces lfilter: same outputs and final state, to the bit."""
    num, den, fs = d
    tf = ContinuousTF(tuple(num), tuple(den))
    bank = FilterBank([tf, ContinuousTF((1.0, 0.0), (1.0, 1.5), 1.0)], 1.0 / fs)
    bank.z[:] = np.reshape(z0[: 2 * bank.order], bank.z.shape)
    zi = bank.z.copy()
    u = np.array(u)
    y = bank.run(u)
    for i in range(2):
        y_ref, z_ref = signal.lfilter(bank.b[i], bank.a[i], u[:, i], zi=zi[i])
        np.testing.assert_array_equal(y[:, i], y_ref)
        np.testing.assert_array_equal(bank.z[i], z_ref)


def test_version_is_looked_up_when_asked_for():
    from importlib.metadata import version

    from tests.conftest import run_cli

    res = run_cli("--version")
    assert res.returncode == 0, res.stderr
    assert res.stdout == f"washout-sim {version('washout-sim')}\n"
    assert res.stderr == ""
