"""Configuration errors: what every input a user gives raises when it is wrong.

Every stage that loads configuration raises :class:`ConfigError`, so the CLI can print one
line a user can act on -- ``file:line: key: reason`` -- and exit with a usage error code.
:func:`open_input` opens an input file with its failures as that error, :func:`read_input_text`
reads a text file so. The strict TOML
reader that reports them is :mod:`washout_sim.infra.toml_reader`.
"""

from __future__ import annotations

import os
from typing import Any

__all__ = ["ConfigError", "open_input", "read_input_text"]

_REQUIRED: Any = object()


class ConfigError(ValueError):
    """A configuration value, key or file is wrong.

    Parameters
    ----------
    reason : str
        What is wrong, in words a user can act on.
    file : str or os.PathLike, optional
        The file the configuration came from (stored as ``str``).
    line : int, optional
        1-based line in ``file`` (or in the source text) where the problem is.
    key : str, optional
        Dotted key path, e.g. ``"translational.x.gain"``.

    Examples
    --------
    >>> str(ConfigError("must be > 0", file="w.toml", line=4, key="tilt.omega_lp"))
    'w.toml:4: tilt.omega_lp: must be > 0'
    >>> str(ConfigError("unknown preset", key="base"))
    'base: unknown preset'
    """

    def __init__(
        self,
        reason: str,
        *,
        file: str | os.PathLike[str] | None = None,
        line: int | None = None,
        key: str | None = None,
    ) -> None:
        super().__init__(reason)
        self.reason = reason
        self.file = None if file is None else os.fspath(file)
        self.line = line
        self.key = key

    def __str__(self) -> str:
        parts = []
        if self.file is not None:
            parts.append(self.file if self.line is None else f"{self.file}:{self.line}")
        elif self.line is not None:
            parts.append(f"line {self.line}")
        if self.key:
            parts.append(self.key)
        parts.append(self.reason)
        return ": ".join(parts)

    def __reduce__(self):  # keyword-only __init__: keep it picklable for worker processes
        return (_rebuild, (self.reason, self.file, self.line, self.key))


def _rebuild(reason: str, file: str | None, line: int | None, key: str | None) -> ConfigError:
    return ConfigError(reason, file=file, line=line, key=key)


def open_input(path: str | os.PathLike[str]):
    """Open an input file for reading (binary): the one way every command opens its input.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    io.BufferedReader
        The open file (use it as a context manager).

    Raises
    ------
    ConfigError
        Located at the file: not found, a directory, or unreadable (with the system's reason).
    """
    file = os.fspath(path)
    try:
        if os.path.isdir(file):  # open() of a directory fails only on some systems
            raise IsADirectoryError
        return open(file, "rb")  # noqa: SIM115 (the caller closes it)
    except FileNotFoundError:
        raise ConfigError("file not found", file=file) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a file", file=file) from None
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror or exc}", file=file) from None


def read_input_text(path: str | os.PathLike[str], encoding: str = "utf-8") -> str:
    """The text of an input file, read through :func:`open_input`.

    Parameters
    ----------
    path : str or os.PathLike
    encoding : str
        A UTF-8 codec: ``utf-8``, or ``utf-8-sig`` to drop a leading byte-order mark.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        Located at the file: as :func:`open_input`, or not a text file (not UTF-8).
    """
    with open_input(path) as f:
        data = f.read()
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a text file (UTF-8): {exc.reason}", file=path) from None
