"""OMCT results for people (a table per test) and for tools (schema-versioned JSON)."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from washout_sim import __version__
from washout_sim.cueing.classical import WashoutParams
from washout_sim.cueing.loader import cueing_to_dict
from washout_sim.omct.files import Boundary
from washout_sim.omct.run import OmctPoint, OmctResult
from washout_sim.platform import PlatformGeometry, platform_to_dict

__all__ = ["SCHEMA_VERSION", "inside", "format_results", "results_json", "parameter_hashes"]

SCHEMA_VERSION = 1


def _hash(doc: dict) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def parameter_hashes(washout: WashoutParams, geometry: PlatformGeometry) -> dict[str, str]:
    """``params_hash`` (the one the metrics JSON and recordings carry) and one per part."""
    from washout_sim.run.loop import params_hash

    return {
        "params_hash": params_hash(washout, geometry),
        "washout_hash": _hash(cueing_to_dict(washout)),
        "platform_hash": _hash(platform_to_dict(geometry)),
    }


def inside(point: OmctPoint, bound: Boundary | None, i: int) -> bool | None:
    """Whether point ``i`` lies within the criterion region (None: no bound there).

    Phases are compared modulo 360 deg, taking the representation nearest the region.
    """
    if bound is None:
        return None
    checks = []
    g = point.gain_db
    lo, hi = bound.gain_db_lower[i], bound.gain_db_upper[i]
    if not math.isnan(lo):
        checks.append(g >= lo)
    if not math.isnan(hi):
        checks.append(g <= hi)
    plo, phi = bound.phase_deg_lower[i], bound.phase_deg_upper[i]
    if not (math.isnan(plo) and math.isnan(phi)):
        centre = np.nanmean([plo, phi])
        p = point.phase_deg + 360.0 * round((centre - point.phase_deg) / 360.0)
        if not math.isnan(plo):
            checks.append(p >= plo)
        if not math.isnan(phi):
            checks.append(p <= phi)
    return all(checks) if checks else None


def format_results(results: list[OmctResult], boundaries: dict[int, Boundary] | None = None) -> str:
    """One table per test: frequency, amplitude, gain, phase, residual, interventions."""
    lines = []
    for res in results:
        t = res.test
        lines.append(f"test {t.number}: {t.name} (amplitude in {t.drive_unit})")
        head = f"  {'w rad/s':>8} {'ampl':>8} {'gain':>9} {'gain dB':>8} {'phase':>8} {'resid':>8}"
        bound = (boundaries or {}).get(t.number)
        if bound is not None:
            head += "  bounds"
        lines.append(head + "  interventions")
        for i, p in enumerate(res.points):
            row = (
                f"  {p.omega_rad_s:8.3f} {p.amplitude:8.4g} {p.gain:9.4g} {p.gain_db:8.2f} "
                f"{p.phase_deg:8.1f} {p.residual:8.1e}"
            )
            if bound is not None:
                ok = inside(p, bound, i)
                row += "  " + {None: "-     ", True: "inside", False: "OUT   "}[ok]
            row += "  " + ("; ".join(p.interventions) if p.interventions else "none")
            lines.append(row)
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def results_json(
    results: list[OmctResult],
    *,
    washout: WashoutParams,
    geometry: PlatformGeometry,
    rate_hz: float,
    ideal_platform: bool,
    boundaries: dict[int, Boundary] | None = None,
) -> dict:
    """The JSON document of ``washout-sim omct --json``.

    ``{"schema_version": 1, "kind": "omct", "software_version", "algorithm", "washout",
    "platform", "params_hash", "washout_hash", "platform_hash", "rate_hz",
    "ideal_platform", "tests": [{"number", "name", "group", "input", "output",
    "drive_unit", "points": [{"omega_rad_s", "amplitude", "gain", "gain_db",
    "phase_deg", "residual", "min_limiter_scale", "interventions": [...],
    "inside": true | false | null}]}]}``. ``inside`` is null without a boundary there.
    """
    tests = []
    for res in results:
        t = res.test
        bound = (boundaries or {}).get(t.number)
        pts = [
            {
                "omega_rad_s": p.omega_rad_s,
                "amplitude": p.amplitude,
                "gain": p.gain,
                "gain_db": p.gain_db,
                "phase_deg": p.phase_deg,
                "residual": p.residual,
                "min_limiter_scale": p.min_limiter_scale,
                "interventions": list(p.interventions),
                "inside": inside(p, bound, i),
            }
            for i, p in enumerate(res.points)
        ]
        tests.append(
            {
                "number": t.number,
                "name": t.name,
                "group": t.group,
                "input": t.input,
                "output": t.output,
                "drive_unit": t.drive_unit,
                "points": pts,
            }
        )
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": "omct",
        "software_version": __version__,
        "algorithm": washout.algorithm,
        "washout": cueing_to_dict(washout),
        "platform": geometry.name,
        **parameter_hashes(washout, geometry),
        "rate_hz": rate_hz,
        "ideal_platform": ideal_platform,
        "tests": tests,
    }
