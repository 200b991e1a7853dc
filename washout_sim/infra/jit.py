"""Numba compilation of the per-step kernels, with a cache that cannot go stale.

The motion side runs a few hundred scalar operations per loop step on six legs and a
dozen filter states: in Python the interpreter's overhead per operation dominates (about
170 us a step), compiled it is a few microseconds (issue 8; README, Performance). The
kernels are plain Python functions over float64 arrays and floats, compiled by
:func:`njit`; with ``NUMBA_DISABLE_JIT=1`` they run as ordinary Python (slow, for
debugging).

Compilation options, and why:

* ``error_model="numpy"``: a division by zero gives inf/NaN as IEEE arithmetic says,
  rather than raising inside the loop; the stages are written so that hostile input ends
  in a finite check, never in an exception.
* no ``fastmath``: no reassociation or fused multiply-add, so a kernel gives the same bits
  as the same arithmetic in CPython (the washout's ``step()`` equals its ``lfilter``
  batch form bit for bit, and a replay reproduces a recording byte for byte).
* a disk cache in :data:`CACHE_DIR` (:mod:`washout_sim.infra.kernel_cache`): compiling
  every kernel takes about half a minute, which each CLI call would otherwise pay. Numba
  keys a cached kernel on its own file only, so a kernel that calls a kernel of another
  module would be loaded stale after that module changed; the cache directory is
  therefore named after a hash of the *contents* of the modules that define kernels and
  the package modules they import from (a change to any of them compiles afresh, once;
  caches unused for a week are removed).
* keyed by content, not by path: numba's own locators file a kernel under a hash of its
  source directory's absolute path, so a second checkout (or a moved one) would compile
  again. :class:`_PackageLocator` files each kernel of this package under its path
  *inside* the package, and stamps it with a hash of its file's bytes, so identical
  sources anywhere share one cache entry.
* loaded without numba's context refresh (:class:`_Cache`): the lowering registries it
  imports are for compiling, and loading them was a sixth of a whole ``fly``.

The first compilation of a run says so on stderr once
(:func:`washout_sim.infra.compile_notice.announce_compiling`), whether or not stdout or stderr is
a terminal: half a minute of silence looks like a hang.
"""

from __future__ import annotations

import hashlib
import marshal
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from washout_sim.infra import compile_notice
from washout_sim.infra.kernel_cache import _PACKAGE, CACHE_DIR, cache_is_cold

__all__ = ["CACHE_DIR", "cache_is_cold", "njit"]


def _import_numba():
    """``import numba``, without the two imports its start makes for nothing this package
    uses: SciPy, only to check its version (``numba/__init__.py``), and PyYAML, only to read
    a ``.numba_config.yaml`` (``numba/core/config.py``; numba's ``NUMBA_*`` environment
    variables still apply). Both are installed beside it (SciPy for the OMCT fits, PyYAML
    for Dask and optuna), so numba would import them in every process that compiles: 0.09 s
    of each ``fly``'s motion process's start on the 2-core VM, where nothing else of the
    run needs either. They are hidden only while numba imports, and only if not imported
    yet: an ``import scipy`` afterwards works as ever."""
    hidden = [name for name in ("scipy", "yaml") if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # `import name` raises ImportError: numba skips it
    try:
        import numba
    finally:
        for name in hidden:
            if sys.modules.get(name, 0) is None:
                del sys.modules[name]
    return numba


numba = _import_numba()  # after CACHE_DIR: numba reads its cache setting at decoration
from llvmlite import binding as ll  # noqa: E402
from numba.core import errors  # noqa: E402
from numba.core import event as _event  # noqa: E402
from numba.core.caching import (  # noqa: E402
    CompileResultCacheImpl,
    FunctionCache,
    _CacheLocator,
)
from numba.core.codegen import JITCodeLibrary  # noqa: E402
from numba.core.environment import Environment, lookup_environment  # noqa: E402
from numba.core.runtime import nrtdynmod, rtsys  # noqa: E402
from numba.core.typing.typeof import _typeof_ndarray as _NUMBA_TYPEOF_NDARRAY  # noqa: E402
from numba.core.typing.typeof import typeof_impl  # noqa: E402
from numba.np import numpy_support  # noqa: E402

if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(CACHE_DIR)


@typeof_impl.register(np.ndarray)
def _typeof_ndarray(val, c):
    """numba's type of an array, without importing ``numpy.ma`` to rule out a masked one.

    numba's own (``numba.core.typing.typeof``) reads ``np.ma.MaskedArray``, which imports
    ``numpy.ma``: 20 ms of the first kernel call with a new array type in every process.
    A masked array cannot exist before ``numpy.ma`` is imported: until then this is
    numba's function without that check (its lines, as numba 0.68 has them), then numba's.
    """
    if "numpy.ma" in sys.modules:
        return _NUMBA_TYPEOF_NDARRAY(val, c)
    try:
        dtype = numpy_support.from_dtype(val.dtype)
    except errors.NumbaNotImplementedError:
        raise errors.NumbaValueError(f"Unsupported array dtype: {val.dtype}") from None
    layout = numpy_support.map_layout(val)
    return numba.types.Array(dtype, val.ndim, layout, readonly=not val.flags.writeable)


class _PackageLocator(_CacheLocator):
    """Where numba keeps a kernel of this package: by package-relative path and content.

    ``CACHE_DIR/<package-relative directory>/``; the source stamp is the SHA-256 of the
    kernel's file, so a checkout elsewhere with the same bytes finds the same entries, and
    an edited file is never loaded stale. Kernels outside the package (tests, scripts) and
    an explicit ``$NUMBA_CACHE_DIR`` fall through to numba's own locators.
    """

    def __init__(self, py_func, py_file: Path, rel_dir: Path) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(CACHE_DIR / _PACKAGE.name / rel_dir)

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self) -> str:
        return hashlib.sha256(self._py_file.read_bytes()).hexdigest()

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.environ.get("NUMBA_CACHE_DIR"):
            return None
        path = Path(py_file).resolve()
        try:
            rel_dir = path.parent.relative_to(_PACKAGE)
        except ValueError:
            return None
        self = cls(py_func, path, rel_dir)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


class _LinkedOnDemand(JITCodeLibrary):
    """A cached kernel's code library whose module *for linking* is parsed when first needed.

    Numba's cache entry holds a kernel's machine code and, beside it, the LLVM bitcode of
    every function in it, which a kernel compiled later and calling this one links in (to
    inline it). Loading parsed that bitcode and listed its symbols at once: 3.9 ms of each
    kernel's 5.8 ms, 60 ms of the 15 kernels a ``fly``'s motion process loads, for a module
    that only compiling another kernel against this one uses. Here the bitcode is kept as
    bytes until then; the engine learns the two symbols a dispatcher looks up at once (the
    kernel and its Python wrapper), the rest when the module is parsed.
    """

    _bitcode: bytes | None = None

    def _get_module_for_linking(self):
        if self._shared_module is None and self._bitcode is not None:
            module = ll.parse_bitcode(self._bitcode)
            self._codegen._engine._load_defined_symbols(module)
            self._shared_module, self._bitcode = module, None
        return super()._get_module_for_linking()


def _load_library(codegen, state, fndesc):
    """``codegen.unserialize_library(state)``, with its linking module parsed on demand."""
    name, kind, data = state
    if kind != "object":
        return JITCodeLibrary._unserialize(codegen, state)
    object_code, bitcode = data
    library = codegen.create_library(name)
    library.__class__ = _LinkedOnDemand  # create_library builds the codegen's own class
    library._bitcode = bitcode
    library.enable_object_caching()
    library._set_compiled_object(object_code)
    library._finalize_final_module()  # hands the machine code to the engine
    library._codegen._engine._defined_symbols |= {
        fndesc.llvm_func_name,
        fndesc.llvm_cpython_wrapper_name,
    }
    return library


class _CacheImpl(CompileResultCacheImpl):
    _locator_classes = [_PackageLocator, *CompileResultCacheImpl._locator_classes]

    def rebuild(self, target_context, payload):
        """Numba's rebuild of a cached kernel, its library loaded by :func:`_load_library`."""
        codegen, fndesc = target_context.codegen(), payload[1]
        if type(codegen)._library_class is not JITCodeLibrary:
            return super().rebuild(target_context, payload)
        # Loading runs under numba's compiler lock, one kernel at a time.
        codegen.unserialize_library = lambda state: _load_library(codegen, state, fndesc)
        try:
            return super().rebuild(target_context, payload)
        finally:
            del codegen.unserialize_library


class _Cache(FunctionCache):
    """Numba's function cache with the package locator, loading without a context refresh.

    Numba's ``load_overload`` first refreshes the whole target context: it imports every
    lowering module numba has and installs every typing template (``numba.np.arraymath``,
    ``npyimpl``, the ``numba.cpython`` implementations, ...; about 0.15 s, in each process
    that loads a kernel), which only *compiling* uses. A cached kernel is machine code that
    needs the runtime it calls into (NRT, initialised here) and the environment its cache
    entry rebuilds; the compiler refreshes the contexts itself before it compiles
    (``numba.core.compiler.CompilerBase``), so a kernel missing from the cache still
    compiles against every registry. ``tests/test_jit.py`` checks both paths in a fresh
    process; ``benchmarks``' ``fly_process_vs_jsbsim_process`` is why.
    """

    _impl_class = _CacheImpl

    def load_overload(self, sig, target_context):
        if not rtsys._init:
            _initialize_nrt(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)


def _rebuild_env(modname, consts, env_name):
    """numba's ``_rebuild_env`` (``numba.core.environment``, as numba 0.68 has it), but a
    module it names that is not imported yet is imported lazily (``importlib.util.
    LazyLoader``: its code runs at its first attribute's use).

    A cached kernel brings the environments of the numba functions compiled into it
    (array methods of ``numba.np.arrayobj`` and such); rebuilding one imported its module,
    a lowering module only compiling uses: 34 ms of a motion process's first block. The
    environment keeps the module's namespace (for object mode, which no kernel here uses),
    the same dictionary the module fills once it is loaded.
    """
    env = lookup_environment(env_name)
    if env is not None:
        return env
    mod = sys.modules.get(modname)
    if mod is None:
        mod = _lazy_import(modname)
    env = Environment(object.__getattribute__(mod, "__dict__"))  # without loading it
    env.consts[:] = consts
    env.env_name = env_name
    Environment._memo[env_name] = env
    return env


def _lazy_import(name: str):
    """``importlib.import_module(name)``, the module's code run at its first use."""
    import importlib
    import importlib.util

    parent, _, child = name.rpartition(".")
    if parent:
        importlib.import_module(parent)
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        return importlib.import_module(name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    if parent:
        setattr(sys.modules[parent], child, mod)
    return mod


numba.core.environment._rebuild_env = _rebuild_env  # what a cached kernel's pickle calls


def _nrt_file() -> Path:
    """Where NRT's compiled functions are kept: per numba, llvmlite and CPU, as numba's
    own cache index keys a kernel's machine code."""
    import llvmlite

    key = "|".join(
        (numba.__version__, llvmlite.__version__, ll.get_host_cpu_name(),
         ll.get_host_cpu_features().flatten())
    )  # fmt: skip
    return CACHE_DIR / f"nrt-{hashlib.sha256(key.encode()).hexdigest()[:16]}.marshal"


def _initialize_nrt(target_context) -> None:
    """``rtsys.initialize``, its compiled functions loaded from the cache when there.

    numba's runtime (NRT: allocation, reference counts) has a few functions written in
    LLVM IR, which ``rtsys.initialize`` compiles in every process: 30 ms of each motion
    process's start. They are the same machine code each time, so the first process keeps
    it (numba's own serialisation of a code library, as its cache does for a kernel) and
    the next ones load it: 2 ms.
    """
    original = nrtdynmod.compile_nrt_functions

    def compile_or_load(ctx):
        codegen, path = ctx.codegen(), _nrt_file()
        try:
            name, kind, (obj, bitcode) = marshal.loads(path.read_bytes())
            return codegen.unserialize_library((name, kind, (obj, bitcode)))
        except (OSError, EOFError, ValueError, TypeError):
            pass  # none yet, or unreadable: compile it, as numba does
        ir_mod, library = nrtdynmod.create_nrt_module(ctx)
        library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".nrt-")
            with os.fdopen(fd, "wb") as f:
                f.write(marshal.dumps(library.serialize_using_object_code()))
            os.replace(tmp, path)
        except OSError:  # a read-only or full cache only costs the compile again
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
        return library

    nrtdynmod.compile_nrt_functions = compile_or_load  # rtsys.initialize's one call of it
    try:
        rtsys.initialize(target_context)
    finally:
        nrtdynmod.compile_nrt_functions = original


class _CompileNotice(_event.Listener):
    """Prints :data:`~washout_sim.infra.compile_notice.NOTICE` at the first kernel compiled."""

    def on_start(self, ev) -> None:
        compile_notice.say(CACHE_DIR)

    def on_end(self, ev) -> None:
        pass


_event.register("numba:compile", _CompileNotice())


def njit(fn):
    """Compile ``fn`` with the project's options (see the module docstring).

    Parameters
    ----------
    fn : callable
        A function over float64 arrays, records (views of them), floats, ints and bools.

    Returns
    -------
    numba dispatcher
        Callable from Python and from other kernels (``fn`` itself with
        ``NUMBA_DISABLE_JIT=1``).
    """
    disp = numba.njit(error_model="numpy", nogil=True)(fn)
    if not numba.config.DISABLE_JIT:
        disp._cache = _Cache(fn)  # what cache=True does, with the package locator first
    return disp
