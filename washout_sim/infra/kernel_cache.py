"""Where compiled kernels are kept: one directory per content of the kernels' sources.

Numba keys a cached kernel on its own file only, so a kernel that calls a kernel of
another module would be loaded stale after that module changed; the cache directory is
therefore named after a hash of the *contents* of the modules that define kernels and the
package modules they import from (a change to any of them compiles afresh, once; caches
unused for a week are removed). Both the JIT's cache (:mod:`washout_sim.infra.jit`) and
the kernels built ahead of time (:mod:`washout_sim.infra.aot`) live there; this module
imports no numba, so a process that finds its kernels built ahead of time never does.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["CACHE_DIR", "cache_is_cold"]

_PACKAGE = Path(__file__).resolve().parent.parent  # washout_sim/


_IMPORT = re.compile(r"^\s*from\s+(washout_sim(?:\.\w+)*|\.+\w*(?:\.\w+)*)\s+import", re.M)


def _package_files(top: Path) -> list[Path]:
    """The package's ``.py`` files (``os.scandir``: a tenth of ``rglob``'s time)."""
    out, todo = [], [top]
    while todo:
        with os.scandir(todo.pop()) as it:
            for e in it:
                if e.is_dir(follow_symlinks=False):
                    if e.name != "__pycache__":
                        todo.append(Path(e.path))
                elif e.name.endswith(".py"):
                    out.append(Path(e.path))
    return out


def _kernel_sources(contents: dict[Path, bytes] | None = None) -> list[Path]:
    """The modules that define kernels, and the package modules they import from.

    A cached kernel holds the code of every kernel it calls and the values of the
    module-level constants it reads, so the cache must change with any of those files.
    ``contents``, if given, is filled with every file's bytes (read once, for the hash).
    """
    data = {path: path.read_bytes() for path in _package_files(_PACKAGE)}
    if contents is not None:
        contents.update(data)
    out = set()
    for path, raw in data.items():
        if b"@njit" not in raw:
            continue
        out.add(path)
        for name in _IMPORT.findall(raw.decode("utf-8")):
            if name.startswith("."):
                depth = len(name) - len(name.lstrip("."))
                base = path.parent
                for _ in range(depth - 1):
                    base = base.parent
                parts = [p for p in name.lstrip(".").split(".") if p]
            else:
                base, parts = _PACKAGE, name.split(".")[1:]
            target = base.joinpath(*parts)
            for cand in (target.with_suffix(".py"), target / "__init__.py"):
                if cand in data:
                    out.add(cand)
    return sorted(out)


def _source_hash() -> str:
    contents: dict[Path, bytes] = {}
    h = hashlib.sha256(sys.version.encode())
    for path in _kernel_sources(contents):
        h.update(path.relative_to(_PACKAGE).as_posix().encode())
        h.update(contents[path])
    return h.hexdigest()[:16]


def _cache_root() -> Path:
    if "WASHOUT_SIM_CACHE" in os.environ:
        return Path(os.environ["WASHOUT_SIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "washout-sim"


#: Where compiled kernels are kept (``$WASHOUT_SIM_CACHE``, else ``~/.cache/washout-sim``,
#: one sub-directory per source hash).
def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=d):
            return True
    except OSError:
        return False


CACHE_DIR = _cache_root() / f"numba-{_source_hash()}"
if not _writable(CACHE_DIR):  # a read-only home: numba would refuse to cache at all
    CACHE_DIR = Path(tempfile.gettempdir()) / f"washout-sim-{os.getuid()}" / CACHE_DIR.name


def _prune(keep: Path, max_age_s: float = 7 * 86400.0) -> None:
    """Drop the caches of other sources unused for a week (older versions, old edits)."""
    try:
        keep.mkdir(parents=True, exist_ok=True)
        os.utime(keep)  # marks this one as in use
        for d in keep.parent.glob("numba-*"):
            if d != keep and time.time() - d.stat().st_mtime > max_age_s:
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass  # a read-only or missing cache only costs compile time


_prune(CACHE_DIR)


def cache_is_cold() -> bool:
    """True when no kernel has been compiled into :data:`CACHE_DIR` yet."""
    return next(CACHE_DIR.rglob("*.nbi"), None) is None
