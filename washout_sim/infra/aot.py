"""The flight's kernel built ahead of time, so that the flight's process never imports numba.

``fly`` runs in two processes side by side (:mod:`washout_sim.run.motion_worker`); the
flight's needs one compiled kernel a loop step
(:func:`~washout_sim.flight.flight_kernel.flight_step`, the pilot inlined), and importing
numba to load it from the JIT's cache took that process 0.3 s of its start (README,
Performance). ``numba.pycc`` compiles the same kernel -- the same numba compiler, the same
Python source, no ``fastmath``, for this machine's CPU -- into a CPython extension module
that needs only numpy: importing it takes under a millisecond. ``tests/test_aot.py`` holds
it to the JIT's results bit for bit over the bundled scenarios.

The module is built into the kernels' cache directory (:data:`~washout_sim.infra.
kernel_cache.CACHE_DIR`, named after the kernels' sources, so a build never outlives the
code it came from) by ``python -m washout_sim.infra.aot`` (``scripts/_venv.sh`` runs it;
about 10 s, once per change of the kernels, and again for another numba or numpy: a stamp
beside it says which it was built with, and for which CPU; another's is not loaded).
Without it, or with ``WASHOUT_SIM_AOT=0`` or ``NUMBA_DISABLE_JIT=1``, the JIT's kernel
runs, as before.

Its function takes exactly the types it was built for and checks none of them (a wrong
one is a crash, not an error): :class:`~washout_sim.flight.runner.Flight` checks its
arrays before it calls it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from washout_sim.infra.kernel_cache import CACHE_DIR

__all__ = ["AOT_DIR", "KERNELS", "build", "kernel", "load"]

#: Where the built module is kept.
AOT_DIR = CACHE_DIR / "aot"
_MODULE = "washout_sim_kernels"

#: The kernels built ahead of time: name -> (module, function, numba signature).
KERNELS: dict[str, tuple[str, str, str]] = {
    "flight_step": (
        "washout_sim.flight.flight_kernel",
        "flight_step",
        "int64(float64[::1], float64[::1], float64[::1], float64[::1])",
    ),
}

_loaded: dict[str, object] = {}
_FAILED = "failed: "  # the stamp of a build that failed, before its toolchain


def _path(out_dir: Path | None = None) -> Path | None:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = (out_dir or AOT_DIR) / f"{_MODULE}{suffix}"
        if p.is_file():
            return p
    return None


def _stamp(out_dir: Path | None = None) -> Path:
    return (out_dir or AOT_DIR) / f"{_MODULE}.toolchain"


def _toolchain(numba_version: str) -> str:
    """What a build depends on beyond the sources (the cache directory's name): the
    compiler, the CPU it was built for, the numpy whose C interface it was built against."""
    return f"numba {numba_version}{_machine()}"


def _machine() -> str:
    """This CPU and numpy, as the stamp ends: a build for the "host" CPU uses its
    instructions, which another machine sharing the home directory may lack."""
    cpu = platform.machine()
    try:
        with open("/proc/cpuinfo", "rb") as f:
            for line in f:
                if line.startswith((b"flags", b"Features")):
                    cpu += "-" + hashlib.sha256(line).hexdigest()[:12]
                    break
    except OSError:
        pass
    return f", cpu {cpu}, numpy {np.__version__}"


def _built_for() -> str:
    try:
        return _stamp().read_text("utf-8")
    except OSError:
        return ""


def _enabled() -> bool:
    return os.environ.get("WASHOUT_SIM_AOT", "1") != "0" and os.environ.get(
        "NUMBA_DISABLE_JIT", "0"
    ) in ("", "0")


def kernel(name: str) -> Callable | None:
    """The kernel ``name`` of :data:`KERNELS` built ahead of time, or None (not built, or
    disabled: see the module docstring)."""
    if not _enabled():
        return None
    if "module" not in _loaded:
        # Built for this CPU and numpy (cheap to check at every start; numba's version is
        # the build command's to check, as importing it is what this module spares).
        path = _path() if _built_for().endswith(_machine()) else None
        _loaded["module"] = None if path is None else load(path)
    return getattr(_loaded["module"], name, None)


def load(path: Path):
    """The built module at ``path``, or None if it does not load (a half-copied file,
    another numpy's ABI: then the JIT's kernel runs)."""
    spec = importlib.util.spec_from_file_location(_MODULE, path)
    if spec is None or spec.loader is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except ImportError:
        return None
    return module


def build(out_dir: Path | None = None) -> Path:
    """Compile :data:`KERNELS` into ``out_dir`` (replacing a previous build atomically);
    returns the module's path. Needs numba and a C compiler."""
    import importlib

    import numba
    import numba.pycc.compiler as pycc_compiler
    from numba.pycc import CC

    out_dir = out_dir or AOT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".build-") as tmp:
        cc = CC(_MODULE)
        cc.output_dir = tmp
        cc.target_cpu = "host"  # the JIT's target: the same instructions, the same bits
        cc.verbose = False
        for name, (module, func, sig) in KERNELS.items():
            py_func = getattr(importlib.import_module(module), func).py_func
            cc.export(name, sig)(py_func)
        flags = pycc_compiler.Flags
        # The JIT's options (infra.jit): a division by zero gives inf/NaN, as IEEE says,
        # for the watchdog to see, rather than raising; pycc's default is Python's.
        pycc_compiler.Flags = _numpy_errors()
        try:
            with contextlib.redirect_stdout(sys.stderr):
                cc.compile()
        finally:
            pycc_compiler.Flags = flags
        (built,) = Path(tmp).glob(f"{_MODULE}*")
        stamp = Path(tmp) / _stamp(out_dir).name
        stamp.write_text(_toolchain(numba.__version__), "utf-8")
        _stamp(out_dir).unlink(missing_ok=True)  # no stamp: nothing loads meanwhile
        final = out_dir / built.name
        os.replace(built, final)
        os.replace(stamp, _stamp(out_dir))
    return final


def _numpy_errors():
    from numba.core.compiler import Flags

    class NumpyErrors(Flags):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.error_model = "numpy"

    return NumpyErrors


def _main() -> int:
    from importlib.metadata import version

    toolchain, built_for = _toolchain(version("numba")), _built_for()
    if built_for == _FAILED + toolchain:  # tried with this toolchain: not every run
        return 0
    if _path() is not None and built_for == toolchain:
        return 0
    print(f"building the flight's kernel ahead of time into {AOT_DIR} (once, ~10 s)",
          file=sys.stderr)  # fmt: skip
    try:
        build()
    except Exception as exc:  # noqa: BLE001 (the JIT's kernel still runs: say why, go on)
        shutil.rmtree(AOT_DIR, ignore_errors=True)
        with contextlib.suppress(OSError):
            AOT_DIR.mkdir(parents=True, exist_ok=True)
            _stamp().write_text(_FAILED + toolchain, "utf-8")
        print(f"washout-sim: could not build it ({type(exc).__name__}: {exc}); the flight "
              "uses the JIT's kernel; not tried again for these sources, numba, numpy and "
              f"CPU unless {AOT_DIR} is deleted", file=sys.stderr)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(_main())
