"""``--amplitudes`` and ``--boundaries`` files: TOML, checked key by key.

Amplitudes, per test, in the test's drive unit (:mod:`~washout_sim.omct.catalogue`);
one number for every frequency or an array of 12, one per frequency::

    [test.1]
    amplitude = 0.05                  # rad/s at every frequency
    [test.4]
    amplitude = [0.1, 0.1, ...]       # 12 values, m/s^2

Tests the file does not name keep their defaults (``default_amplitudes.toml``).

Boundaries (criterion regions, e.g. Hosman & Advani 2016's), per test, each key optional,
12 values each, ``nan`` where a frequency has no bound::

    [test.1]
    gain_db_lower = [...]
    gain_db_upper = [...]
    phase_deg_lower = [...]
    phase_deg_upper = [...]

Errors are ``file:line: key: reason`` (:class:`~washout_sim.infra.config_error.ConfigError`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout_sim.infra.toml_reader import TableReader, load_toml
from washout_sim.omct.catalogue import FREQUENCIES_RAD_S, TESTS

__all__ = [
    "Boundary",
    "BOUNDARY_KEYS",
    "DEFAULT_AMPLITUDES",
    "default_amplitudes",
    "load_amplitudes",
    "load_boundaries",
]

DEFAULT_AMPLITUDES = Path(__file__).with_name("default_amplitudes.toml")
BOUNDARY_KEYS = ("gain_db_lower", "gain_db_upper", "phase_deg_lower", "phase_deg_upper")
# Largest drive amplitude accepted, per drive unit: beyond any manoeuvre (10 rad/s, 1.5 rad,
# 10 g); the washout treats body rates above 100 rad/s as faults anyway.
_MAX_AMPLITUDE = {"rad/s": 10.0, "rad": 1.5, "m/s^2": 100.0}
_N = len(FREQUENCIES_RAD_S)


@dataclass(frozen=True, eq=False)
class Boundary:
    """Criterion region of one test: arrays of 12 (NaN = no bound at that frequency)."""

    gain_db_lower: np.ndarray
    gain_db_upper: np.ndarray
    phase_deg_lower: np.ndarray
    phase_deg_upper: np.ndarray


def _tests(r: TableReader) -> list[tuple[int, TableReader]]:
    top = r.table("test")
    r.check_unknown()
    out = []
    for key in top.keys():
        if not (key.isdigit() and int(key) in TESTS):
            raise top.error(key, f"unknown test (tests are 1..{len(TESTS)})")
        out.append((int(key), top.table(key)))
    return out


def _values(r: TableReader, key: str, *, allow_nan: bool, scalar_ok: bool) -> np.ndarray:
    v = r.data[key]
    if scalar_ok and not isinstance(v, list):
        v = [v] * _N
    if not isinstance(v, list) or len(v) != _N:
        what = "a number or " if scalar_ok else ""
        raise r.error(key, f"must be {what}an array of {_N} numbers, one per frequency")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise r.error(key, f"value {i + 1} must be a number")
        if not (math.isfinite(x) or (allow_nan and math.isnan(x))):
            raise r.error(key, f"value {i + 1} must be finite (got {x})")
    return np.array(v, dtype=float)


def _read(path: str | os.PathLike[str]) -> TableReader:
    data, text = load_toml(path)
    return TableReader(data, file=path, text=text)


def _amplitudes_from(r: TableReader) -> dict[int, np.ndarray]:
    out = {}
    for n, t in _tests(r):
        t.has("amplitude")
        t.check_unknown()  # a misspelt key is named as such, not as a missing one
        if "amplitude" not in t.data:
            raise t.error("amplitude", "required key is missing")
        a = _values(t, "amplitude", allow_nan=False, scalar_ok=True)
        hi = _MAX_AMPLITUDE[TESTS[n].drive_unit]
        bad = np.flatnonzero(~((a > 0.0) & (a <= hi)))
        if bad.size:
            i = int(bad[0])
            raise t.error(
                "amplitude",
                f"value {i + 1} must be in (0, {hi:g}] {TESTS[n].drive_unit} (got {a[i]:g})",
            )
        out[n] = a
    return out


def default_amplitudes() -> dict[int, np.ndarray]:
    """The default drive amplitude of every test, arrays of 12 (``default_amplitudes.toml``)."""
    out = _amplitudes_from(_read(DEFAULT_AMPLITUDES))
    assert set(out) == set(TESTS)
    return out


def load_amplitudes(path: str | os.PathLike[str]) -> dict[int, np.ndarray]:
    """The defaults, overridden by the tests that ``path`` names.

    Raises
    ------
    ConfigError
        Unreadable file, bad TOML, unknown test or key, a value that is not a positive
        finite number within the drive unit's range, or not 1 or 12 of them.
    """
    out = default_amplitudes()
    out.update(_amplitudes_from(_read(path)))
    return out


def load_boundaries(path: str | os.PathLike[str]) -> dict[int, Boundary]:
    """Criterion regions by test number (only the tests ``path`` names).

    Raises
    ------
    ConfigError
        As :func:`load_amplitudes`; also a lower bound above its upper bound.
    """
    out = {}
    for n, t in _tests(_read(path)):
        arrs = {}
        for key in BOUNDARY_KEYS:
            arrs[key] = (
                _values(t, key, allow_nan=True, scalar_ok=False)
                if t.has(key)
                else np.full(_N, np.nan)
            )
        t.check_unknown()
        for q in ("gain_db", "phase_deg"):
            lo, hi = arrs[f"{q}_lower"], arrs[f"{q}_upper"]
            with np.errstate(invalid="ignore"):
                bad = np.flatnonzero(lo > hi)
            if bad.size:
                i = int(bad[0])
                raise t.error(
                    f"{q}_upper", f"value {i + 1} is below {q}_lower ({hi[i]:g} < {lo[i]:g})"
                )
        out[n] = Boundary(**arrs)
    return out
