"""The search space of ``washout-sim tune`` (``SPACE.toml``): read and validate it.

Format (every key is checked; unknown keys are errors)::

    washout = "paper"            # the start: a preset or a washout file (relative to here)

    [parameters."translational.x.omega_hp"]   # a numeric key of the washout file
    low = 0.5                    # the range, both ends valid washout values
    high = 5.0
    scale = "log"                # "log" (low > 0) or "linear" (default)

    [objective]                  # optional: the library fidelity score by default
    weights = { "pull-up" = 2.0 }  # per scenario, default 1: the weighted mean of scores

    [constraints]                # optional: a trial that breaks one is infeasible
    max_stroke_use_pct = 90.0    # peak actuator stroke use, % of the stroke
    max_velocity_use_pct = 100.0
    max_acceleration_use_pct = 100.0
    max_limiter_interventions = 0  # limiter and guard interventions, per scenario

The objective is the library score of :mod:`washout_sim.metrics.score`: the geometric
mean over the scenarios of each one's cue-fidelity score over ``paper``'s (1.0 = the seed's
washout, lower is better), weighted when weights are given.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from washout_sim.config_error import ConfigError
from washout_sim.toml_reader import TableReader, load_toml
from washout_sim.washout import WashoutParams, load_washout, washout_to_dict
from washout_sim.washout.config import washout_from_dict

__all__ = ["Parameter", "Constraints", "Space", "load_space", "apply_params"]

#: Constraint key -> metric name it bounds.
CONSTRAINT_METRICS: dict[str, str] = {
    "max_stroke_use_pct": "stroke.peak_use_pct",
    "max_velocity_use_pct": "velocity.peak_use_pct",
    "max_acceleration_use_pct": "acceleration.peak_use_pct",
    "max_limiter_interventions": "limiter.interventions",
}


@dataclass(frozen=True)
class Parameter:
    """One tuned parameter: a dotted washout key and its range."""

    name: str
    low: float
    high: float
    log: bool
    line: int | None = None


@dataclass(frozen=True)
class Constraints:
    """Upper bounds on metrics, per scenario (``None``: not constrained)."""

    bounds: tuple[tuple[str, float], ...] = ()

    def violations(self, values: dict[str, float]) -> list[float]:
        """How far each bound is exceeded (<= 0 when met); NaN counts as a breach of 1."""
        out = []
        for key, bound in self.bounds:
            v = values[CONSTRAINT_METRICS[key]]
            out.append(1.0 if not math.isfinite(v) else v - bound)
        return out


@dataclass(frozen=True)
class Space:
    """A validated search space."""

    path: Path
    washout_spec: str
    start: WashoutParams
    parameters: tuple[Parameter, ...]
    weights: tuple[tuple[str, float], ...] = ()
    constraints: Constraints = field(default_factory=Constraints)

    def weight(self, scenario: str) -> float:
        """The objective's weight of a scenario (1 unless given)."""
        return dict(self.weights).get(scenario, 1.0)


def apply_params(start: WashoutParams, values: dict[str, float]) -> WashoutParams:
    """``start`` with the dotted keys of ``values`` replaced, validated by the washout's own
    rules (:func:`~washout_sim.washout.config.washout_from_dict`)."""
    d = copy.deepcopy(washout_to_dict(start))
    for name, v in values.items():
        *tables, leaf = name.split(".")
        t = d
        for part in tables:
            t = t[part]
        t[leaf] = float(v)
    return washout_from_dict(d)


def _numeric_keys(d: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _numeric_keys(v, f"{prefix}{k}.")
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append(f"{prefix}{k}")
    return out


def _parameter(r: TableReader, name: str, known: list[str], start: WashoutParams) -> Parameter:
    if name not in known:
        import difflib

        close = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise r.error(None, f"unknown washout parameter{hint}")
    low, high = r.number("low"), r.number("high")
    scale = r.string("scale", "linear", choices=("linear", "log"))
    r.check_unknown()
    if not low < high:
        raise r.error("high", f"empty range: high must be > low (low = {low:g}, high = {high:g})")
    if scale == "log" and low <= 0.0:
        raise r.error("low", f"a log range must be > 0 at both ends (got low = {low:g})")
    for key, v in (("low", low), ("high", high)):
        try:
            apply_params(start, {name: v})
        except ConfigError as exc:  # the washout's own rule for this key
            raise r.error(key, exc.reason) from None
    return Parameter(name, low, high, scale == "log", r.line_of(None))


def load_space(path: str | os.PathLike[str]) -> Space:
    """Read and validate a ``SPACE.toml`` (see the module docstring).

    Raises
    ------
    ConfigError
        ``file:line: key: reason`` for any bad key or value: an unknown parameter, an empty
        range, a log range through 0, a range end the washout rejects, a bad start.
    """
    p = Path(path)
    data, text = load_toml(p)
    r = TableReader(data, file=p, text=text)
    spec = r.string("washout", "paper")
    wfile = p.parent / spec
    try:
        start = load_washout(wfile if spec.endswith(".toml") else spec)
    except ConfigError as exc:
        if exc.file is not None:
            raise
        raise r.error("washout", exc.reason) from None
    known = _numeric_keys(washout_to_dict(start))
    rp = r.table("parameters")
    params = tuple(_parameter(rp.table(name), name, known, start) for name in rp.keys())
    rp.check_unknown()
    if not params:
        raise r.error("parameters", 'no parameter to tune: add [parameters."KEY"] tables')
    ro = r.table("objective")
    rw = ro.table("weights")
    weights = tuple((k, rw.number(k, lo=0.0, lo_open=True)) for k in rw.keys())
    rw.check_unknown()
    ro.check_unknown()
    rc = r.table("constraints")
    bounds = tuple((k, rc.number(k, lo=0.0)) for k in CONSTRAINT_METRICS if rc.has(k))
    rc.check_unknown()
    r.check_unknown()
    return Space(p, spec, start, params, weights, Constraints(bounds))
