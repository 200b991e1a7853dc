"""Runs that fail for a reason outside their input: a full disk, a lost motion process.

Bad input is a :class:`~washout_sim.infra.config_error.ConfigError` (exit code 2); a run that
could not be carried out is a :class:`RunFailed` (exit code 1). Both print as one line
``file: reason``; the reason says what was kept and where.
"""

from __future__ import annotations

import errno
import os

__all__ = ["RunFailed", "write_failure"]


class RunFailed(RuntimeError):
    """A run or a write failed; nothing was overwritten, and the reason says what is kept.

    Parameters
    ----------
    reason : str
    file : str or os.PathLike, optional
        The file concerned (stored as ``str``).

    Examples
    --------
    >>> str(RunFailed("disk full", file="runs/x.mcap"))
    'runs/x.mcap: disk full'
    """

    def __init__(self, reason: str, *, file: str | os.PathLike[str] | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.file = None if file is None else os.fspath(file)

    def __str__(self) -> str:
        return self.reason if self.file is None else f"{self.file}: {self.reason}"

    def __reduce__(self):  # keyword-only __init__: keep it picklable for worker processes
        return (_rebuild, (self.reason, self.file))


def _rebuild(reason: str, file: str | None) -> RunFailed:
    return RunFailed(reason, file=file)


def write_failure(exc: OSError) -> str:
    """Words for an ``OSError`` raised while writing: ``disk full`` for ENOSPC and EFBIG.

    Examples
    --------
    >>> write_failure(OSError(errno.ENOSPC, "No space left on device"))
    'disk full (No space left on device)'
    """
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return f"disk full ({exc.strerror or os.strerror(exc.errno)})"
    return f"cannot write ({exc.strerror or exc})"
