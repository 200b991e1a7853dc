"""``washout-sim omct``: the command, from its arguments to the tables (or JSON) on stdout."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from washout_sim.infra.config_error import ConfigError

__all__ = ["run_omct_command"]


def run_omct_command(
    *,
    washout: str,
    platform: str,
    tests: str,
    amplitudes: Path | None,
    boundaries: Path | None,
    out_dir: Path,
    as_json: bool,
    ideal_platform: bool,
    rate_hz: float,
) -> int:
    """Run the tests, write the Bode PNGs into ``out_dir``, print the results.

    Parameters
    ----------
    washout, platform : str
        A preset name or a TOML file, of any cueing algorithm and of the platform.
    tests : str
        The tests to run, e.g. ``"1,4,9"``.
    amplitudes, boundaries : Path or None
        ``--amplitudes`` and ``--boundaries`` TOML files (default amplitudes; no regions).
    out_dir : Path
        Where the Bode PNGs go.
    as_json : bool
        Print JSON instead of the tables.
    ideal_platform : bool
        Take the servo model out.
    rate_hz : float
        Loop rate, 10..1000 Hz.

    Returns
    -------
    int
        0, or 1 when a point lies outside its region of ``boundaries`` (listed on stderr).

    Raises
    ------
    ConfigError
        Bad test list, rate, parameter or TOML file, or an output directory not writable.
    """
    from washout_sim import omct
    from washout_sim.cueing.loader import load_cueing
    from washout_sim.infra.output_path import check_output_dir
    from washout_sim.omct.catalogue import parse_test_list
    from washout_sim.omct.report import format_results, inside, results_json
    from washout_sim.platform import load_platform

    try:
        numbers = parse_test_list(tests)
    except ValueError as exc:
        raise ConfigError(str(exc), key="--tests") from None
    if not (math.isfinite(rate_hz) and 10.0 <= rate_hz <= 1000.0):
        raise ConfigError(f"must be within 10..1000 Hz, got {rate_hz:g}", key="--rate-hz")
    wp, geom = load_cueing(washout), load_platform(platform)
    amps = omct.load_amplitudes(amplitudes) if amplitudes else None
    bounds = omct.load_boundaries(boundaries) if boundaries else {}
    check_output_dir(out_dir)
    res = omct.run_omct(
        wp, geom, tests=numbers, amplitudes=amps, rate_hz=rate_hz, ideal_platform=ideal_platform
    )
    from washout_sim.omct.bode import bode_figures

    title = f"{wp.algorithm} {washout}, platform {platform}"
    paths = bode_figures(res, out_dir, boundaries=bounds, title=title)
    if as_json:
        doc = results_json(
            res, washout=wp, geometry=geom, rate_hz=rate_hz,
            ideal_platform=ideal_platform, boundaries=bounds,
        )  # fmt: skip
        print(json.dumps(doc, indent=2))
    else:
        print(format_results(res, bounds), end="")
        for path in paths:
            print(f"bode: {path}")
    outside = [
        f"{r.test.number}@{p.omega_rad_s:.3g}"
        for r in res
        for i, p in enumerate(r.points)
        if inside(p, bounds.get(r.test.number), i) is False
    ]
    if outside:
        print(f"OUTSIDE BOUNDARIES: {', '.join(outside)}", file=sys.stderr)
        return 1
    return 0
