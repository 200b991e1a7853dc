"""Strict TOML input: read a file, check types and ranges, name file, line and key on error.

Errors are :class:`washout_sim.config_error.ConfigError`, which the CLI prints as one line
``file:line: key: reason`` with exit code 2.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

from washout_sim.config_error import ConfigError

__all__ = ["load_toml", "find_key_line", "TableReader"]


def load_toml(path: str | Path) -> tuple[dict[str, Any], str]:
    """Read a TOML file, turning every failure into a :class:`ConfigError`.

    Returns
    -------
    data : dict
        The parsed document.
    text : str
        The file's text, for :func:`find_key_line`.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = getattr(exc, "lineno", None)
        msg = getattr(exc, "msg", str(exc))
        raise ConfigError(f"TOML syntax error: {msg}", file=str(path), line=line) from None
    return data, text


def find_key_line(text: str, dotted_key: str) -> int | None:
    """Best-effort 1-based line of ``dotted_key`` in a TOML text, or ``None``.

    Looks for the last component as ``key =`` below the header of its table; an index in
    the key (``segment[2].at_s``) picks that occurrence of an array of tables.
    """
    parts = dotted_key.split(".")
    leaf = re.sub(r"\[\d+\]$", "", parts[-1])
    table = parts[:-1]
    lines = text.splitlines()
    header_pat = re.compile(r"^\s*\[")
    start = 0
    if table:
        header = ".".join(re.sub(r"\[\d+\]$", "", p) for p in table)
        m = re.search(r"\[(\d+)\]$", table[-1])
        wanted = int(m.group(1)) if m else 0
        pat = re.compile(r"^\s*\[\[?\s*" + re.escape(header) + r"\s*\]\]?\s*(#.*)?$")
        hits = [i for i, ln in enumerate(lines) if pat.match(ln)]
        if len(hits) <= wanted:
            return None
        start = hits[wanted]
    key_pat = re.compile(r"^\s*" + re.escape(leaf) + r"\s*=")
    for i in range(start, len(lines)):
        if i > start and header_pat.match(lines[i]) or (not table and header_pat.match(lines[i])):
            break
        if key_pat.match(lines[i]):
            return i + 1
    return start + 1 if table else None


class TableReader:
    """Strict, typed access to one TOML table, with errors naming file, line and key.

    Parameters
    ----------
    data : dict
        The table.
    file : str or Path, optional
    text : str, optional
        The whole file's text, used to find line numbers.
    prefix : str
        Dotted path of this table in the file (``""`` at top level).

    Examples
    --------
    >>> r = TableReader({"gain": 0.5})
    >>> r.number("gain", lo=0.0, hi=2.0)
    0.5
    """

    def __init__(
        self,
        data: dict[str, Any],
        *,
        file: str | Path | None = None,
        text: str | None = None,
        prefix: str = "",
    ) -> None:
        self.data = data
        self.file = None if file is None else str(file)
        self.text = text
        self.prefix = prefix
        self.used: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, reason: str) -> ConfigError:
        """A :class:`ConfigError` located at ``key`` of this table."""
        full = self._key(key)
        line = find_key_line(self.text, full) if self.text else None
        return ConfigError(reason, file=self.file, line=line, key=full)

    def has(self, key: str) -> bool:
        """Whether ``key`` is present."""
        return key in self.data

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
    ) -> float:
        """A finite number (int or float, not bool) within ``[lo, hi]`` (``(lo`` if open)."""
        self.used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return float(default)
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(key, f"expected a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"must be finite, got {v}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self.error(key, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and v > hi:
            raise self.error(key, f"must be <= {hi:g}, got {v:g}")
        return v

    def string(self, key: str, default: str | None = None, *, choices: Any = None) -> str:
        """A string, optionally one of ``choices``."""
        self.used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return default
        v = self.data[key]
        if not isinstance(v, str):
            raise self.error(key, f"expected a string, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            raise self.error(key, f"must be one of {', '.join(sorted(choices))}; got {v!r}")
        return v

    def boolean(self, key: str, default: bool | None = None) -> bool:
        """A boolean."""
        self.used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing required key")
            return default
        v = self.data[key]
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {v!r}")
        return v

    def table(self, key: str) -> TableReader:
        """A sub-table (empty if absent)."""
        self.used.add(key)
        v = self.data.get(key, {})
        if not isinstance(v, dict):
            raise self.error(key, f"expected a table, got {type(v).__name__}")
        return TableReader(v, file=self.file, text=self.text, prefix=self._key(key))

    def tables(self, key: str) -> list[TableReader]:
        """An array of tables (``[[key]]``); empty if absent."""
        self.used.add(key)
        v = self.data.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.error(key, f"expected an array of tables ([[{self._key(key)}]])")
        return [
            TableReader(x, file=self.file, text=self.text, prefix=f"{self._key(key)}[{i}]")
            for i, x in enumerate(v)
        ]

    def check_unknown(self) -> None:
        """Raise for the first key no accessor asked for (catches misspellings)."""
        for key in self.data:
            if key not in self.used:
                known = ", ".join(sorted(self.used)) or "none"
                raise self.error(key, f"unknown key (known here: {known})")
