"""Strict TOML reading: every key checked, every error a :class:`ConfigError` with its line.

:func:`load_toml` reads a file and turns TOML syntax errors into a
:class:`~washout_sim.infra.config_error.ConfigError` carrying the line; :class:`TableReader` reads
typed values out of the parsed tables, rejects wrong types (a boolean is not a number),
non-finite and out-of-range numbers, and keys nobody asked for (misspellings), each with the
dotted key and, when the source text is known, its line (:func:`key_lines`).
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from washout_sim.infra.config_error import ConfigError, read_input_text

__all__ = ["load_toml", "parse_toml", "TableReader", "key_lines", "range_violation"]

_REQUIRED: Any = object()

_LOCATION = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def load_toml(path: str | os.PathLike[str]) -> tuple[dict[str, Any], str]:
    """Read and parse a TOML file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    data : dict
        The parsed tables.
    text : str
        The source text (for :class:`TableReader` to find the line of a bad key).

    Raises
    ------
    ConfigError
        If the file cannot be read or is not valid TOML (with the line of the error).
    """
    p = Path(path)
    text = read_input_text(p)
    return parse_toml(text, file=p), text


def parse_toml(text: str, *, file: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Parse TOML text; syntax errors become a :class:`ConfigError` with the line."""
    try:
        return tomllib.loads(text)
    except RecursionError:  # tomllib recurses per level of nested arrays and inline tables
        raise ConfigError("invalid TOML: nested too deeply", file=file) from None
    except tomllib.TOMLDecodeError as exc:
        msg = exc.msg if hasattr(exc, "msg") else str(exc)  # .msg/.lineno since Python 3.14
        line = getattr(exc, "lineno", None)
        m = _LOCATION.search(msg)
        if m:
            msg = msg[: m.start()] + f" (column {m.group(2)})"
            line = int(m.group(1)) if line is None else line
        raise ConfigError(f"invalid TOML: {msg}", file=file, line=line) from exc


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY_PART = r"""(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')"""
_ASSIGN = re.compile(rf"^\s*({_KEY_PART}(?:\s*\.\s*{_KEY_PART})*)\s*=")


def _split_key(dotted: str) -> tuple[str, ...]:
    parts = re.findall(_KEY_PART, dotted)
    return tuple(p[1:-1] if p[:1] in "\"'" else p for p in parts)


def key_lines(text: str) -> dict[tuple[str | int, ...], int]:
    """Map key paths of a TOML text to the 1-based line that defines them.

    A light scan, not a parser: table headers ``[a.b]``, array-of-table headers ``[[a]]``
    (paths get the element index, ``("a", 0)``, ``("a", 1)``...) and ``key = value`` lines
    (dotted keys included). Tables defined implicitly (``a`` by ``[a.b]``) get the first
    line that mentions them. Lines inside multi-line strings or arrays that look like an
    assignment may be misattributed; the line is only used to point a user at an error.
    """
    lines: dict[tuple[str | int, ...], int] = {}
    counts: dict[tuple[str, ...], int] = {}
    table: tuple[str | int, ...] = ()
    for n, raw in enumerate(text.splitlines(), start=1):
        m = _HEADER.match(raw)
        if m:
            name = _split_key(m.group(2))
            if m.group(1) == "[[":
                i = counts.get(name, 0)
                counts[name] = i + 1
                lines.setdefault(name, n)
                table = (*name, i)
            else:
                table = name
            _record(lines, (), table, n)
            continue
        m = _ASSIGN.match(raw)
        if m:
            _record(lines, table, _split_key(m.group(1)), n)
    return lines


def _record(lines: dict, table: tuple, key: tuple, n: int) -> None:
    """First line of ``table + key`` and of each implicitly defined table on the way."""
    for i in range(1, len(key) + 1):
        lines.setdefault((*table, *key[:i]), n)


class TableReader:
    """Typed, strict access to one parsed TOML table.

    Parameters
    ----------
    data : Mapping
        The table (``tomllib`` output, or a plain dict).
    file : str or os.PathLike, optional
        Where it came from, for error messages.
    text : str, optional
        The source text, to find the line of a key.
    path : tuple, optional
        Key path of this table inside the document (set by :meth:`table` / :meth:`tables`).

    Notes
    -----
    Each accessor records the key as known; :meth:`check_unknown` then rejects every other
    key of the table (misspellings), suggesting the closest known key.
    """

    def __init__(
        self,
        data: Mapping[str, Any],
        *,
        file: str | os.PathLike[str] | None = None,
        text: str | None = None,
        path: tuple[str | int, ...] = (),
        _lines: dict[tuple[str | int, ...], int] | None = None,
    ) -> None:
        self.data = data
        self.file = None if file is None else os.fspath(file)
        self.path = path
        self._text = text
        self._lines = _lines if _lines is not None else (key_lines(text) if text else {})
        self._known: set[str] = set()

    # -- errors ---------------------------------------------------------------------------
    def dotted(self, key: str | None = None) -> str:
        """The dotted name of ``key`` in this table (``segment[1].at_s``)."""
        out = ""
        for part in self.path + ((key,) if key is not None else ()):
            out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
        return out

    def line_of(self, key: str | None = None) -> int | None:
        """Line of ``key`` (or of this table), or of the closest enclosing table found."""
        path = self.path + ((key,) if key is not None else ())
        while path:
            if path in self._lines:
                return self._lines[path]
            path = path[:-1]
        return None

    def error(self, key: str | None, reason: str) -> ConfigError:
        """A :class:`ConfigError` for ``key`` of this table, with file and line."""
        return ConfigError(reason, file=self.file, line=self.line_of(key), key=self.dotted(key))

    # -- access ---------------------------------------------------------------------------
    def has(self, key: str) -> bool:
        """Whether the table sets ``key`` (also marks it as known)."""
        self._known.add(key)
        return key in self.data

    def keys(self) -> list[str]:
        """The keys the table sets, in source order."""
        return list(self.data)

    def _get(self, key: str, default: Any) -> Any:
        self._known.add(key)
        if key in self.data:
            return self.data[key]
        if default is _REQUIRED:
            raise self.error(key, "required key is missing")
        return default

    def number(
        self,
        key: str,
        default: Any = _REQUIRED,
        *,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
        hi_open: bool = False,
    ) -> float:
        """A finite real number (int or float, not bool), optionally range-checked."""
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(key, f"must be a number, not {_type_name(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"must be finite (got {v})")
        reason = range_violation(v, lo, hi, lo_open=lo_open, hi_open=hi_open)
        if reason:
            raise self.error(key, reason)
        return v

    def string(
        self, key: str, default: Any = _REQUIRED, *, choices: Iterable[str] | None = None
    ) -> str:
        """A string, optionally one of ``choices``."""
        v = self._get(key, default)
        if not isinstance(v, str):
            raise self.error(key, f"must be a string, not {_type_name(v)}")
        if choices is not None:
            choices = tuple(choices)
            if v not in choices:
                raise self.error(key, f"must be one of {', '.join(choices)} (got {v!r})")
        return v

    def boolean(self, key: str, default: Any = _REQUIRED) -> bool:
        """A boolean (``true`` / ``false``)."""
        v = self._get(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"must be true or false, not {_type_name(v)}")
        return v

    def table(self, key: str) -> TableReader:
        """The sub-table ``key`` (an empty one if absent)."""
        v = self._get(key, {})
        if not isinstance(v, Mapping):
            raise self.error(key, f"must be a table, not {_type_name(v)}")
        return TableReader(
            v, file=self.file, text=self._text, path=(*self.path, key), _lines=self._lines
        )

    def tables(self, key: str) -> list[TableReader]:
        """The array of tables ``key`` (``[[key]]``; empty if absent)."""
        v = self._get(key, [])
        if not isinstance(v, list) or not all(isinstance(t, Mapping) for t in v):
            raise self.error(key, "must be an array of tables ([[...]])")
        return [
            TableReader(
                t, file=self.file, text=self._text, path=(*self.path, key, i), _lines=self._lines
            )
            for i, t in enumerate(v)
        ]

    def check_unknown(self) -> None:
        """Reject the first key (in source order) that no accessor asked for."""
        unknown = [k for k in self.data if k not in self._known]
        if not unknown:
            return
        unknown.sort(key=lambda k: self.line_of(k) or 0)
        k = unknown[0]
        close = difflib.get_close_matches(k, sorted(self._known), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        known = ", ".join(sorted(self._known)) or "none"
        raise self.error(k, f"unknown key{hint} (known here: {known})")


def range_violation(
    v: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> str | None:
    """Why ``v`` is outside the range, or ``None`` if it is inside."""
    below = lo is not None and (v <= lo if lo_open else v < lo)
    above = hi is not None and (v >= hi if hi_open else v > hi)
    if not (below or above):
        return None
    if lo is not None and hi is not None:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        return f"must be in {rng} (got {v:g})"
    if lo is not None:
        return f"must be {'>' if lo_open else '>='} {lo:g} (got {v:g})"
    return f"must be {'<' if hi_open else '<='} {hi:g} (got {v:g})"


def _type_name(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, Mapping):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return {int: "an integer", float: "a float", str: "a string"}.get(type(v), type(v).__name__)


def check_field(
    obj: object,
    name: str,
    lo: float | None,
    hi: float | None,
    lo_open: bool = False,
    *,
    integer: bool = False,
) -> None:
    """Validate the number field ``name`` of a frozen parameter dataclass, in place.

    For ``__post_init__``: a boolean is not a number; the value must be finite and in
    ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``; None: unbounded). An int from TOML becomes a
    float, or with ``integer`` must be whole and becomes an int.

    Raises
    ------
    ConfigError
        With ``key=name`` (:func:`read_section` adds the table path, file and line).
    """
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"must be a number, not {type(v).__name__}", key=name)
    if not math.isfinite(v):
        raise ConfigError(f"must be finite (got {v})", key=name)
    reason = range_violation(float(v), lo, hi, lo_open=lo_open)
    if reason:
        raise ConfigError(reason, key=name)
    if integer:
        if v != int(v):
            raise ConfigError(f"must be a whole number (got {v:g})", key=name)
        object.__setattr__(obj, name, int(v))
    else:
        object.__setattr__(obj, name, float(v))  # ints from TOML become floats


def read_section(r: TableReader, cls: type, default: Any) -> Any:
    """Read one table of numbers into dataclass ``cls``, missing keys from ``default``.

    Unknown keys and the dataclass's own range errors are reported with the table path,
    file and line.
    """
    from dataclasses import fields

    values = {f.name: r.number(f.name, getattr(default, f.name)) for f in fields(cls)}
    r.check_unknown()
    try:
        return cls(**values)
    except ConfigError as exc:  # range errors name the field; add table path and line
        raise r.error(exc.key, exc.reason) from None
