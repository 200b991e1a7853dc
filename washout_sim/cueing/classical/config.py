"""The classical washout's parameter file (TOML): read and validate, write back.

File format. Every key is optional except that the file must be valid; a key left out
takes its value from the preset named by ``base`` (default ``"paper"``)::

    algorithm = "classical"  # the cueing algorithm (washout_sim.cueing.registry)
    base = "paper"           # preset to start from: "paper" or "simona"

    [translational.x]        # likewise [translational.y] and [translational.z]
    gain = 0.9               # k1 of seed eq. 5: gain of the high-pass channel, 0..2
    limit_mps2 = 6.0         # asymptote of the smooth input limit, m/s^2, > 0
    omega_hp = 2.6           # second-order high-pass natural frequency, rad/s, > 0
    zeta_hp = 1.0            # its damping ratio, > 0
    omega_b = 0.5            # extra first-order high-pass break, rad/s; 0 = second order only

    [tilt]                   # tilt coordination, pitch from f_x and roll from f_y
    gain = 0.9               # k2 of seed eq. 6: gain of the tilt (alone), 0..2
    omega_lp = 5.0           # second-order low-pass natural frequency, rad/s, > 0
    zeta_lp = 1.0            # its damping ratio, > 0
    rate_limit_deg_s = 3.0   # tilt-rate limit, deg/s; 0 = no limit

    [rotational.roll]        # likewise [rotational.pitch] and [rotational.yaw]
    gain = 1.0               # input scaling of the body rate, 0..2
    omega_hp = 1.0           # second-order high-pass natural frequency, rad/s, > 0
    zeta_hp = 1.0            # its damping ratio, > 0
    omega_b = 0.0            # extra first-order high-pass break, rad/s; 0 = none

Errors (unknown keys at any level, wrong types -- a boolean is not a number --, values out
of range or not finite, TOML syntax, unknown presets) raise
:class:`~washout_sim.infra.config_error.ConfigError` with ``file:line: key: reason``.

Any algorithm's file is read by :func:`washout_sim.cueing.loader.load_cueing`, which
hands it here when ``algorithm`` is ``"classical"`` (another ``algorithm``, e.g.
``"mpc"``: :mod:`washout_sim.cueing.mpc`, has tables of its own).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from washout_sim.cueing.classical.params import (
    ALGORITHMS,
    Rotational,
    RotationalAxis,
    Tilt,
    Translational,
    TranslationalAxis,
    WashoutParams,
)
from washout_sim.cueing.classical.presets import PRESETS
from washout_sim.infra.toml_reader import (
    TableReader,
    read_section,
)

__all__ = ["classical_from_dict", "classical_to_dict"]


def classical_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
) -> WashoutParams:
    """:func:`cueing_from_dict` for ``algorithm = "classical"`` (the module docstring)."""
    r = TableReader(data, file=file, text=text)
    algorithm = r.string("algorithm", "classical", choices=ALGORITHMS)
    base_name = r.string("base", "paper")
    if base_name not in PRESETS:
        raise r.error("base", f"unknown preset {base_name!r}; presets: {', '.join(PRESETS)}")
    base = PRESETS[base_name]

    rt = r.table("translational")
    axes = {
        a: read_section(rt.table(a), TranslationalAxis, getattr(base.translational, a))
        for a in "xyz"
    }
    rt.check_unknown()
    tilt = read_section(r.table("tilt"), Tilt, base.tilt)
    rr = r.table("rotational")
    rot = {
        a: read_section(rr.table(a), RotationalAxis, getattr(base.rotational, a))
        for a in ("roll", "pitch", "yaw")
    }
    rr.check_unknown()
    r.check_unknown()
    return WashoutParams(
        translational=Translational(**axes),
        tilt=tilt,
        rotational=Rotational(**rot),
        algorithm=algorithm,
        base=base_name,
    )


def classical_to_dict(params: WashoutParams) -> dict[str, Any]:
    """:func:`cueing_to_dict` of a classical parameter set.

    Parameters
    ----------
    params : WashoutParams

    Returns
    -------
    dict
        ``{"algorithm", "base", "translational": {"x": {...}, ...}, "tilt": {...},
        "rotational": {"roll": {...}, ...}}`` with every key; ``cueing_from_dict`` of it
        gives ``params`` back.
    """
    d = asdict(params)
    return {
        "algorithm": d["algorithm"],
        "base": d["base"],
        "translational": d["translational"],
        "tilt": d["tilt"],
        "rotational": d["rotational"],
    }
