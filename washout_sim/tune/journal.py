"""The study's journal file: one ``tune`` at a time, and whole records only.

Optuna's :class:`~optuna.storages.journal.JournalFileBackend` appends one JSON record per
line. Three things can go wrong around it, each handled here:

* **Two ``tune`` on one study.** Each driver would take the other's running trials for an
  interrupted batch and run them again (the second tells a trial the first already told:
  ``UpdateFinishedTrialError``). :func:`hold_study` takes an exclusive ``flock`` on the
  journal for the whole run; a second ``tune`` is refused at once. The kernel drops the
  lock when the process ends, however it ends: nothing stale is left behind.
* **A record cut short** (a full disk, a kill during the write): Optuna's reader skips an
  unterminated last line, but the next record would be appended to it, and the joined
  line makes the journal unreadable from then on. :func:`drop_torn_tail` truncates the
  file to its last whole record before the study is opened.
* **A trial whose asking was cut short** (its creation written, not all its parameters):
  resumed, it would run with the start's values for the missing ones.
  :func:`drop_unfinished_ask` removes its records, so the resumed study asks it again --
  the same trial, since a trial's sampler seed is a function of its number.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
from collections.abc import Iterator
from pathlib import Path

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.run_failed import RunFailed, write_failure

__all__ = [
    "hold_study",
    "drop_stale_lock",
    "drop_torn_tail",
    "drop_unfinished_ask",
    "journal_writes",
]

# Optuna's JournalOperation codes (optuna/storages/journal/_storage.py, stable since 3.1)
_CREATE_TRIAL = 4
_SET_TRIAL_PARAM = 5

_HELD: set[int] = set()  # descriptors of the locks this process holds


def _forget_in_child() -> None:
    # A forked pool worker must not keep the study locked after the driver is gone: it
    # closes its copy (closing a copy leaves the driver's lock in place; LOCK_UN would not)
    for fd in _HELD:
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


@contextlib.contextmanager
def hold_study(study_dir: Path, journal: str) -> Iterator[Path]:
    """Make ``study_dir`` if needed and hold its journal exclusively for the block.

    Parameters
    ----------
    study_dir : Path
    journal : str
        The journal's file name in ``study_dir`` (created empty if missing).

    Yields
    ------
    Path
        The journal's path.

    Raises
    ------
    ConfigError
        The directory cannot be made, is not one, or another process holds the study.
    """
    try:
        study_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create it: {exc.strerror}", file=str(study_dir)) from None
    if not study_dir.is_dir():
        raise ConfigError("not a directory", file=str(study_dir))
    path = study_dir / journal
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise ConfigError(f"cannot open it: {exc.strerror}", file=str(path)) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise ConfigError(f"cannot lock it: {exc.strerror}", file=str(path)) from None
        raise ConfigError(
            "in use by another washout-sim tune: wait for it to end, or give another "
            "--study directory",
            file=str(study_dir),
            key="--study",
        ) from None
    _HELD.add(fd)
    try:
        yield path
    finally:
        _HELD.discard(fd)
        os.close(fd)


def drop_stale_lock(path: Path) -> bool:
    """Remove the lock Optuna takes around each append, if a killed run left it.

    Only while :func:`hold_study` holds the study: then no other process is appending.
    Optuna's default lock (``JournalFileSymlinkLock``) is the link ``<journal>.lock``; a
    left one would hold up every append of the resumed run for its 30 s grace period.

    Returns
    -------
    bool
        Whether there was one.
    """
    from optuna.storages.journal._file import LOCK_FILE_SUFFIX

    lock = path.with_name(path.name + LOCK_FILE_SUFFIX)
    if not os.path.lexists(lock):
        return False
    lock.unlink()
    return True


def drop_torn_tail(path: Path) -> int:
    """Truncate the journal after its last whole record (a line ending in a newline).

    Returns
    -------
    int
        Bytes dropped (0: the journal ended with a whole record).
    """
    size = path.stat().st_size
    if size == 0:
        return 0
    with path.open("rb+") as f:
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return 0
        # the last newline, read backwards in blocks: a torn record is one line
        end, block = size, 1 << 16
        keep = 0
        while end > 0:
            lo = max(0, end - block)
            f.seek(lo)
            i = f.read(end - lo).rfind(b"\n")
            if i >= 0:
                keep = lo + i + 1
                break
            end = lo
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    return size - keep


def drop_unfinished_ask(path: Path, n_params: int) -> int | None:
    """Remove the journal's last trial if its asking was cut short.

    That trial's records are the journal's tail: its creation, then fewer than
    ``n_params`` parameters (a study is asked one trial at a time, every parameter at once).

    Parameters
    ----------
    path : Path
        A journal ending in a whole record (:func:`drop_torn_tail`).
    n_params : int
        Parameters of every trial of the study.

    Returns
    -------
    int or None
        Records removed, or None when the last trial was asked in full.
    """
    with path.open("rb+") as f:
        lines = f.read().splitlines(keepends=True)
        tail = 0  # trailing parameter records
        while tail < len(lines) and _op(lines[-1 - tail]) == _SET_TRIAL_PARAM:
            tail += 1
        k = len(lines) - 1 - tail
        if k < 0 or _op(lines[k]) != _CREATE_TRIAL or tail >= n_params:
            return None
        f.truncate(sum(len(line) for line in lines[:k]))
        f.flush()
        os.fsync(f.fileno())
    return tail + 1


def _op(line: bytes) -> int | None:
    try:
        rec = json.loads(line)
    except ValueError:
        return None
    return rec.get("op_code") if isinstance(rec, dict) else None


@contextlib.contextmanager
def journal_writes(path: Path) -> Iterator[None]:
    """Turn a failed write of the journal (a full disk) into a one-line :class:`RunFailed`."""
    try:
        yield
    except OSError as exc:
        raise RunFailed(
            f"{write_failure(exc)}: the study is kept up to its last whole record; "
            "run the same command again to resume",
            file=path,
        ) from None
