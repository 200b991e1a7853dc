"""Washout parameter files (TOML) and presets: load, validate, dump.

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
:class:`~washout_sim.config_error.ConfigError` with ``file:line: key: reason``.

Another ``algorithm`` has tables of its own (e.g. ``"mpc"``: :mod:`washout_sim.mpc`); the
registry's entry for it reads and writes them, and a preset of it can be named as a
washout like ``paper``.

:func:`washout_to_dict` gives the complete resolved set (for a recording's metadata, or to
dump as TOML with :func:`washout_to_toml`); loading that back gives equal parameters.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from washout_sim.config_error import ConfigError
from washout_sim.cueing import registry
from washout_sim.toml_reader import (
    TableReader,
    key_lines,
    load_toml,
    parse_toml,
    read_section,
)
from washout_sim.washout.params import (
    ALGORITHMS,
    Rotational,
    RotationalAxis,
    Tilt,
    Translational,
    TranslationalAxis,
    WashoutParams,
)
from washout_sim.washout.presets import PRESETS

__all__ = [
    "cueing_label",
    "classical_from_dict",
    "classical_to_dict",
    "load_washout",
    "located_at",
    "washout_from_dict",
    "washout_from_toml",
    "washout_to_dict",
    "washout_to_toml",
    "preset_names",
]


def preset_names() -> tuple[str, ...]:
    """Names of the built-in presets, of every algorithm."""
    return tuple(registry.presets())


def washout_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
):
    """Build and validate parameters from parsed TOML tables (or an equivalent dict).

    Parameters
    ----------
    data : Mapping
        Nested tables as in the module docstring; absent keys come from ``base``.
    file : str or os.PathLike, optional
        Source file, for error messages.
    text : str, optional
        Source text, to report the line of a bad key.

    Returns
    -------
    WashoutParams or another algorithm's parameter set
        As ``algorithm`` (default ``"classical"``) says.

    Raises
    ------
    ConfigError
        Naming the dotted key (and file and line when known).
    """
    if not isinstance(data, Mapping):
        raise ConfigError("washout parameters must be a table", file=file)
    r = TableReader(data, file=file, text=text)
    algorithm = r.string("algorithm", "classical", choices=registry.algorithm_names())
    spec = registry.algorithm_spec(algorithm)
    return spec.params_from_dict(data, file=file, text=text)


def classical_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
) -> WashoutParams:
    """:func:`washout_from_dict` for ``algorithm = "classical"`` (the module docstring)."""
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


def washout_from_toml(text: str, *, file: str | os.PathLike[str] | None = None) -> WashoutParams:
    """Parse and validate parameters from TOML text (see the module docstring)."""
    return washout_from_dict(parse_toml(text, file=file), file=file, text=text)


def load_washout(spec: str | os.PathLike[str]) -> WashoutParams:
    """Load washout parameters from a preset name or a TOML file.

    Parameters
    ----------
    spec : str or os.PathLike
        A preset name (``"paper"``, ``"simona"``) or the path of a ``.toml`` file. A
        ``Path``, a string ending in ``.toml`` or naming an existing file is a file.

    Returns
    -------
    WashoutParams

    Raises
    ------
    ConfigError
        Unknown preset (listing the presets), unreadable file, bad TOML, bad keys or values.

    Examples
    --------
    >>> load_washout("paper").translational.x.omega_hp  # seed Table 1
    2.6
    """
    is_path = isinstance(spec, os.PathLike)
    name = os.fspath(spec)
    every = registry.presets()
    if not is_path and name in every:
        return every[name]
    if is_path or name.endswith(".toml") or Path(name).is_file():
        path = Path(name)
        if not path.is_file():
            raise ConfigError("washout parameter file not found", file=path)
        data, text = load_toml(path)
        return washout_from_dict(data, file=path, text=text)
    raise ConfigError(
        f"unknown washout preset {name!r}; presets: {', '.join(every)} (or a .toml file)"
    )


def cueing_label(spec: str | os.PathLike[str]) -> str:
    """How a run names its cueing parameters: the preset's name, or the file's name.

    A tuned file based on ``paper`` is not ``paper``: ``table`` takes the runs labelled
    ``paper`` as the library score's reference (1.0), so a file is labelled by its own
    name (``best.toml``), never by its base preset.

    Examples
    --------
    >>> cueing_label("paper"), cueing_label("study/best.toml")
    ('paper', 'best.toml')
    """
    name = os.fspath(spec)
    if not isinstance(spec, os.PathLike) and name in registry.presets():
        return name
    return Path(name).name


@contextlib.contextmanager
def located_at(spec: str | os.PathLike[str]) -> Iterator[None]:
    """Give a parameter error found after loading (the Nyquist bound needs the loop's
    sample time) the file and line of its key in the washout file ``spec``.

    A preset's error, or one that names no key or already a file, passes unchanged. A key
    the file does not set (it comes from the ``base`` preset) gets the file only.
    """
    try:
        yield
    except ConfigError as exc:
        is_file = isinstance(spec, os.PathLike) or os.fspath(spec) not in registry.presets()
        if exc.file is not None or exc.key is None or not is_file:
            raise
        path = Path(os.fspath(spec))
        _, text = load_toml(path)
        line = key_lines(text).get(tuple(exc.key.split(".")))
        reason = exc.reason if line else f"{exc.reason} (from the base preset)"
        raise ConfigError(reason, file=path, line=line, key=exc.key) from None


def washout_to_dict(params) -> dict[str, Any]:
    """The complete resolved parameter set as nested plain dicts (TOML-ready).

    Parameters
    ----------
    params : WashoutParams or another algorithm's parameter set

    Returns
    -------
    dict
        Every key of the set; ``washout_from_dict`` of it gives ``params`` back.
    """
    return registry.algorithm_spec(params.algorithm).params_to_dict(params)


def classical_to_dict(params: WashoutParams) -> dict[str, Any]:
    """:func:`washout_to_dict` of a classical parameter set.

    Parameters
    ----------
    params : WashoutParams

    Returns
    -------
    dict
        ``{"algorithm", "base", "translational": {"x": {...}, ...}, "tilt": {...},
        "rotational": {"roll": {...}, ...}}`` with every key; ``washout_from_dict`` of it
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


def washout_to_toml(params) -> str:
    """The complete parameter set as TOML text, in the format of the module docstring.

    Floats are written with ``repr``, which round-trips exactly, so loading the text gives
    parameters equal to ``params``.
    """
    return _dump_toml(washout_to_dict(params))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write non-finite number {v} to TOML")
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _dump_toml(d: Mapping[str, Any], prefix: tuple[str, ...] = ()) -> str:
    """Minimal TOML writer for nested tables of scalars (all this module needs)."""
    scalars = [(k, v) for k, v in d.items() if not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in d.items() if isinstance(v, Mapping)]
    out = []
    if scalars:
        if prefix:
            out.append(f"[{'.'.join(prefix)}]")
        out.extend(f"{k} = {_toml_value(v)}" for k, v in scalars)
        out.append("")
    for k, v in tables:
        out.append(_dump_toml(v, (*prefix, k)))
    return "\n".join(out)
