"""The kernel toolkit: what the compiled-kernel cache is keyed on, and that the loop's
kernels get their stages' buffers, never stale copies."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from washout_sim.infra import jit as _jit
from washout_sim.infra import kernel_cache


def test_the_cache_key_covers_every_kernel_module_and_what_it_imports():
    names = {p.relative_to(_jit._PACKAGE).as_posix() for p in kernel_cache._kernel_sources()}
    kernels = {
        p.relative_to(_jit._PACKAGE).as_posix()
        for p in _jit._PACKAGE.rglob("*.py")
        if "@njit" in p.read_text("utf-8")
    }
    assert kernels <= names
    # constants the kernels read come from these (G from frames, field layouts, ...)
    assert {
        "maths/frames.py",
        "cueing/classical/washout.py",
        "platform/stage.py",
        "infra/layout.py",
        "flight/runner.py",  # the flight's layouts and codes, beside its kernel module
        "flight/pilot.py",
    } <= names
    # the CLI and the whole-run plumbing do not invalidate compiled kernels
    assert not {"cli.py", "runs.py", "record/writer.py"} & names


def _package_copy(dest: Path) -> Path:
    """A copy of the package's sources under ``dest`` with fresh file times (a new checkout)."""
    shutil.copytree(
        _jit._PACKAGE,
        dest / _jit._PACKAGE.name,
        ignore=shutil.ignore_patterns("__pycache__"),
        copy_function=shutil.copyfile,
    )
    return dest


def _run_in(copy: Path, cache: Path, *args: str, code: str | None = None):
    env = dict(os.environ, WASHOUT_SIM_CACHE=str(cache), PYTHONPATH=str(copy))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    cmd = [sys.executable, "-c", code] if code is not None else [sys.executable, *args]
    return subprocess.run(
        cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=600,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip


# one small kernel of the package (the guard's stopping bound), compiled or loaded
_COMPILE_ONE = """
import json
from washout_sim.platform import guard
assert guard.max_step_to_stop(0.0, 1e-5) == 0.0
st = guard.max_step_to_stop.stats
print(json.dumps({"file": guard.__file__, "hits": sum(st.cache_hits.values()),
                  "misses": sum(st.cache_misses.values())}))
"""


def test_two_checkouts_of_the_same_sources_share_one_compiled_cache(tmp_path):
    """Keyed by content: a copy elsewhere (new path, new file times) loads, never compiles."""
    cache = tmp_path / "cache"
    first, second = (_package_copy(tmp_path / n) for n in ("first", "second"))
    runs = []
    for copy in (first, second, first):
        res = _run_in(copy, cache, code=_COMPILE_ONE)
        assert res.returncode == 0, res.stderr
        runs.append(json.loads(res.stdout))
        assert Path(runs[-1]["file"]).is_relative_to(copy)  # that copy ran, not the repo
    assert runs[0]["misses"] >= 1  # a cold cache compiles
    assert runs[1]["misses"] == 0 and runs[1]["hits"] >= 1  # the other checkout: loaded
    assert runs[2]["misses"] == 0
    (entry,) = {p.parent for p in cache.rglob("guard.max_step_to_stop-*.nbi")}  # one, shared
    assert entry.relative_to(cache).parts[1:] == (_jit._PACKAGE.name, "platform")


def test_an_edited_kernel_file_is_compiled_again_not_loaded_stale(tmp_path):
    cache = tmp_path / "cache"
    copy = _package_copy(tmp_path / "c")
    assert _run_in(copy, cache, code=_COMPILE_ONE).returncode == 0
    src = copy / _jit._PACKAGE.name / "platform" / "guard.py"
    src.write_text(src.read_text("utf-8") + "\n# an edit\n", "utf-8")
    res = _run_in(copy, cache, code=_COMPILE_ONE)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["misses"] >= 1


def test_the_first_compile_says_so_on_stderr_whatever_stdout_is(tmp_path):
    """A cold cache: one line on stderr, stdout a pipe, -q given; a warm one: nothing."""
    cache = tmp_path / "cache"
    csv = tmp_path / "cues.csv"
    t = np.arange(120) / 120.0
    rows = np.column_stack([t, 0.3 * np.sin(t), 0 * t, -9.81 + 0 * t, 0 * t, 0 * t, 0 * t])
    np.savetxt(csv, rows, delimiter=",", header="t,f_x,f_y,f_z,p,q,r", comments="")
    notes = []
    for copy in (_package_copy(tmp_path / "a"), _package_copy(tmp_path / "b")):
        out = tmp_path / f"{copy.name}.mcap"
        res = _run_in(copy, cache, "-m", "washout_sim", "replay", str(csv), "-o", str(out),
                      "--rerun", "off", "-q")  # fmt: skip
        assert res.returncode == 0, res.stderr
        assert out.is_file()
        notes.append([ln for ln in res.stderr.splitlines() if "compiling" in ln])
    assert len(notes[0]) == 1
    assert notes[0][0].startswith("compiling the loop's kernels (once, ~30 s)")
    assert notes[1] == []  # the second checkout found everything compiled


def test_the_loops_buffers_are_the_stages_own_and_cannot_be_rebound_or_resized():
    """The fused loop hands its kernel each stage's one buffer; every array a stage object
    reads (its sub-stages' too) is a view of it. Rebinding one (the kernel would go on
    writing the old buffer) or resizing one in place must fail loudly, never go
    unnoticed."""
    from washout_sim.cueing.loader import load_cueing
    from washout_sim.platform import load_platform
    from washout_sim.run.loop import MotionLoop

    loop = MotionLoop(load_cueing("paper"), load_platform("default"), 1 / 120)
    wo, st = loop.cueing.washout, loop.platform
    stage_buf, _, washout_buf = loop._args
    assert stage_buf is st.buffer and washout_buf is wo.buffer  # the very arrays, no copies
    parts = (st.par, st.st, st.out_flat, st.event_queue, st.guard.st, st.servo.st,
             st.park.st, st.cues.st, st.limiter.st, st.limiter.k.ws)  # fmt: skip
    assert all(np.shares_memory(a, stage_buf) for a in parts)
    assert all(np.shares_memory(a, washout_buf) for a in (wo.par, wo.st, wo.flat))
    for obj, name in ((wo, "st"), (wo, "par"), (wo, "buffer"), (st, "st"), (st, "par"),
                      (st, "buffer"), (st.guard, "st"), (st.servo, "par")):  # fmt: skip
        with pytest.raises(AttributeError):
            setattr(obj, name, np.zeros(3))
    for a in (wo.buffer, st.buffer, wo.st, st.st, st.out_flat):
        with pytest.raises(ValueError):
            a.resize(a.size + 1)  # numpy refuses: views of it are held, or it is one


_LOAD_THEN_COMPILE = """
import json, math, sys
import numpy as np
from washout_sim.cueing.classical import ClassicalWashout
from washout_sim.cueing.loader import load_cueing
wo = ClassicalWashout(load_cueing("paper"), 1 / 120)  # the process's first kernels
f_A, w_A = np.array([1.5, -0.5, -9.80665]), np.array([0.0, 0.02, 0.1])
poses = []
for _ in range(60):
    out = wo.step(f_A, w_A)
    poses += [*out.position_B.tolist(), *out.attitude.tolist()]
loaded = [m for m in ("numba.np.arraymath", "numba.np.npyimpl", "numba.cpython.mathimpl",
                      "numba.np.linalg", "scipy.linalg", "numpy.ma") if m in sys.modules]
import numba
@numba.njit
def fresh(a, b):  # needs what loading skipped: linear algebra (BLAS), math, ufuncs
    return np.dot(a, b) + math.atan2(1.0, 1.0) + np.sum(np.sqrt(a))
from washout_sim.platform.limiter import soft_knee
knee = soft_knee(0.9, 0.8)  # loaded (from the cache, once warm) before a kernel links it in
lib = type(soft_knee.overloads[soft_knee.signatures[0]].library).__name__
@numba.njit
def calls_loaded(u):  # links in the loaded kernel's module: parsed only now
    return soft_knee(u, 0.8) + 1.0
import numpy.ma
@numba.njit
def masked(a):  # a masked array is still refused, once numpy.ma exists
    return a.sum()
try:
    masked(numpy.ma.array([1.0, 2.0]))
    refused = ""
except numba.core.errors.NumbaTypeError as exc:
    refused = str(exc)
print(json.dumps([loaded, poses, fresh(np.ones(3), np.arange(3.0)),
                  [knee, calls_loaded(0.9), soft_knee.py_func(0.9, 0.8), lib, refused]]))
"""


def _fresh_processes(code: str, argvs: list[list[str]]) -> list:
    """Run ``code`` in a fresh interpreter once per argument list, in order (the user's
    kernel cache, the JIT on); each run's last line of output, parsed as JSON."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    out = []
    for argv in argvs:
        res = subprocess.run(
            [sys.executable, "-c", code, *argv], capture_output=True, text=True,
            timeout=600, cwd=_jit._PACKAGE.parent, env=env, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
        out.append(json.loads(res.stdout.splitlines()[-1]))
    return out


def test_cached_kernels_load_without_numbas_compile_registries():
    """A warm cache: a fresh process loads and runs kernels without importing numba's
    lowering registries (``_jit._Cache``), gives the same numbers as the process before
    it, and still compiles a new kernel that needs those registries, and one that calls a
    loaded kernel."""
    runs = _fresh_processes(_LOAD_THEN_COMPILE, [[], []])  # the first fills a cold cache
    (_, poses_0, _, _), (loaded, poses_1, fresh, linked) = runs
    assert loaded == []
    assert poses_1 == poses_0  # loaded machine code, the same bits
    assert max(abs(v) for v in poses_1) > 0.0  # the washout moved
    assert fresh == 3.0 + math.atan2(1.0, 1.0) + 3.0
    # A kernel compiled against a loaded one links in its module, parsed on demand
    # (``_jit._LinkedOnDemand``): the same numbers as the Python function.
    knee, via_new_kernel, in_python, library, refused = linked
    assert "MaskedArray" in refused  # numpy.ma imported only when used (_jit._typeof_ndarray)
    assert library == "_LinkedOnDemand"
    assert knee == in_python and via_new_kernel == in_python + 1.0
    assert 0.8 < knee < 0.9  # inside the knee: softened, not clipped


_NRT_LOADED = """
import json
import numpy as np
from numba.core.runtime import nrtdynmod
from washout_sim.infra import jit
compiled = []
create = nrtdynmod.create_nrt_module
nrtdynmod.create_nrt_module = lambda ctx: (compiled.append(1), create(ctx))[1]
from washout_sim.cueing.classical import ClassicalWashout
from washout_sim.cueing.loader import load_cueing
wo = ClassicalWashout(load_cueing("paper"), 1 / 120)  # kernels loaded: NRT initialised
out = wo.step(np.array([1.5, -0.5, -9.80665]), np.array([0.0, 0.02, 0.1]))
import numba
@numba.njit
def allocates(n):  # new arrays, reference counts: NRT's functions at work
    a = np.arange(n) * 2.0
    return np.sqrt(a).sum() + a[1:].copy().sum()
print(json.dumps([len(compiled), jit._nrt_file().is_file(), allocates(10),
                  out.position_B.tolist()]))
"""


def test_nrts_compiled_functions_are_loaded_from_the_cache():
    """numba's runtime's own functions, compiled once, are kept beside the kernels
    (``_jit._initialize_nrt``): a later process loads them instead of compiling them, and
    kernels that allocate and free arrays run on them."""
    # the first two may compile (the kernels, then NRT's functions) into a cold cache
    runs = _fresh_processes(_NRT_LOADED, [[], [], []])
    compiled, kept, total, pose = runs[-1]
    assert compiled == 0 and kept  # loaded, not compiled
    expected = np.sqrt(np.arange(10) * 2.0).sum() + (np.arange(10) * 2.0)[1:].sum()
    assert total == pytest.approx(expected, rel=1e-15)
    assert pose == runs[0][3] and any(pose)  # the same numbers as the process that compiled


_LAZY_ENVS = """
import json, sys
import numpy as np
if sys.argv[1] == "eager":
    import numba.np.arrayobj  # the module numba's own rebuild of the environments imports
from washout_sim.cueing.loader import load_cueing
from washout_sim.platform import load_platform
from washout_sim.run.loop import MotionLoop
loop = MotionLoop(load_cueing("paper"), load_platform("default"), 1 / 120)
t = np.arange(240) / 120.0
f_A = np.column_stack([np.sin(t), 0.3 * np.cos(2 * t), -9.80665 + 0.5 * np.sin(3 * t)])
w_A = np.column_stack([0.1 * np.sin(t), 0.05 * t, 0.02 + 0 * t])
blk = loop.run_block(f_A, w_A)
state = type(sys.modules.get("numba.np.arrayobj")).__name__
import numba
@numba.njit
def arrays(n):  # array creation, slicing, copies: numba.np.arrayobj's lowering
    a = np.empty(n)
    for i in range(n):
        a[i] = i * 0.5
    return a[1:].copy().sum() + a[::2].sum()
outputs = np.concatenate([blk.platform.ravel(), blk.cueing.ravel()]).tolist()
print(json.dumps([state, outputs, arrays(7)]))
"""


@pytest.mark.parametrize("first", ["lazy", "eager"])
def test_cached_kernels_environments_import_their_modules_lazily(first):
    """A loaded kernel's environments name numba's lowering modules; they are imported
    lazily (``_jit._rebuild_env``): the loop runs the same numbers as when the module was
    imported first, and a kernel compiled afterwards, which needs the module, compiles."""
    runs = _fresh_processes(_LAZY_ENVS, [["eager"], [first]])  # the first fills a cold cache
    (_, pose_0, _), (state, pose, total) = runs
    assert state == ("_LazyModule" if first == "lazy" else "module")
    assert pose == pose_0 and np.abs(np.array(pose)).max() > 0.0
    assert total == sum(i * 0.5 for i in range(1, 7)) + sum(i * 0.5 for i in range(0, 7, 2))


_NOTICE_ACROSS_FORK = """
import os
from washout_sim.infra import compile_notice
compile_notice.announce_compiling()
pid = os.fork()
if pid == 0:
    compile_notice.say("child")  # the motion process compiles first
    os._exit(0)
os.waitpid(pid, 0)
compile_notice.say("parent")  # then the flight's: the run has said it already
compile_notice.say("parent")
"""


def test_a_run_says_compiling_once_whichever_of_its_processes_compiles():
    res = subprocess.run(
        [sys.executable, "-c", _NOTICE_ACROSS_FORK], capture_output=True, text=True,
        timeout=60, cwd=_jit._PACKAGE.parent, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr.splitlines() == ["compiling the loop's kernels (once, ~30 s) into child"]
