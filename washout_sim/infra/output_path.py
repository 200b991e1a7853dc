"""Output paths: checked before anything runs, named safely, never half-written.

Every command that writes a file (``fly``/``replay`` recordings, ``recover``, ``view --save``,
``figures``) checks its output here first, so a bad output path is one line and exit code 2
before any work is done, and nothing is created or overwritten. The writers themselves
write to a hidden temporary name beside the output and rename it only at the end.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from washout_sim.infra.config_error import ConfigError

__all__ = ["check_output_file", "check_output_dir", "partial_path_for", "safe_name", "MAX_STEM"]

#: Longest default file stem made from a user-given name (a scenario's): room is left for
#: the suffixes and the hidden temporary names (``.<name>.mcap.partial``) within the 255
#: bytes most file systems allow.
MAX_STEM = 120
#: Bytes the temporary names add to an output's name (``.`` + ``.recovering``, the longest).
_TMP_ROOM = 16
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_name(name: str, *, fallback: str = "run") -> str:
    """A file stem from a user-given name: no directories, no hidden file, bounded length.

    Parameters
    ----------
    name : str
        E.g. a scenario's ``name`` (which may be ``"../../x"`` or 250 characters long).
    fallback : str, optional
        Used when nothing of ``name`` is left.

    Returns
    -------
    str
        ``name`` with every run of characters other than letters, digits, ``. _ + -``
        replaced by ``-`` (path separators included), leading dots and dashes removed, cut
        to :data:`MAX_STEM` characters.

    Examples
    --------
    >>> safe_name("../../escaped")
    'escaped'
    >>> safe_name("/abs/path")
    'abs-path'
    >>> safe_name("pull-up")
    'pull-up'
    """
    s = _UNSAFE.sub("-", name).lstrip(".-")[:MAX_STEM].rstrip(".-")
    return s or fallback


def _name_max(directory: Path) -> int:
    try:
        return os.pathconf(directory, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _writable_ancestor(path: Path, file: Path) -> Path:
    """The nearest existing ancestor of ``path`` (its parent, or the directory to create it
    in), checked to be a directory we can create files in."""
    anc = next((p for p in path.absolute().parents if p.exists()), Path("/"))
    if not anc.is_dir():
        raise ConfigError(f"{anc} is not a directory", file=str(file))
    try:  # a real try: os.access is wrong for root and for read-only file systems
        fd, probe = tempfile.mkstemp(prefix=".washout-sim-probe-", dir=anc)
    except OSError as exc:
        raise ConfigError(
            f"cannot write into {anc}: {exc.strerror or exc}", file=str(file)
        ) from None
    os.close(fd)
    os.unlink(probe)
    return anc


def check_output_file(path: str | os.PathLike[str], *, suffix: str) -> Path:
    """Check an output file's path before any work; nothing is created.

    Parameters
    ----------
    path : str or os.PathLike
    suffix : str
        The suffix the file must have (``".mcap"``, ``".rrd"``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        Located at the path: a directory, the wrong suffix, a name too long for the file
        system (with the temporary name's room), under a file, or in a directory that
        cannot be written. A missing directory is fine: the writer creates it.
    """
    out = Path(path)
    if out.is_dir():
        raise ConfigError("output is a directory", file=str(out))
    if out.suffix != suffix:
        raise ConfigError(f"output must end in {suffix}", file=str(out))
    anc = _writable_ancestor(out, out)
    name_max = _name_max(anc)
    for part in out.parts:
        # the file's own name also carries the temporary name's prefix and suffix
        limit = name_max - (_TMP_ROOM if part == out.name else 0)
        if len(os.fsencode(part)) > limit:
            raise ConfigError(
                f"name too long ({len(os.fsencode(part))} bytes; at most {limit} here)",
                file=str(out),
            )
    return out


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """Check an output directory's path before any work; nothing is created.

    Raises
    ------
    ConfigError
        Located at the path: an existing file, a name too long, or a place that cannot be
        written. A missing directory is fine: the writer creates it.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError("exists and is not a directory", file=str(out))
    # an existing directory must take files itself; a new one, its nearest ancestor
    anc = _writable_ancestor(out / "x" if out.is_dir() else out, out)
    limit = _name_max(anc)
    for part in out.parts:
        if len(os.fsencode(part)) > limit:
            raise ConfigError(f"name too long ({len(os.fsencode(part))} bytes)", file=str(out))
    return out


def save_figure(fig, path: str | os.PathLike[str], *, dpi: int) -> Path:
    """Save a matplotlib figure as PNG, never half-written: a full disk is one line.

    The figure goes to a hidden temporary name beside ``path`` and is renamed onto it
    only when complete, so a failed write leaves any earlier file of that name untouched.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
    dpi : int

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    RunFailed
        The write failed (e.g. ``disk full``); nothing is left under either name.
    """
    from washout_sim.infra.run_failed import RunFailed, write_failure

    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        fig.savefig(tmp, dpi=dpi, format="png")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise RunFailed(write_failure(exc), file=path) from exc
    return path


def partial_path_for(final_path: str | os.PathLike) -> Path:
    """Path of the in-progress file of ``final_path``: ``<dir>/.<name>.partial``."""
    p = Path(final_path)
    return p.with_name(f".{p.name}.partial")
