"""One loader for any cueing algorithm: a preset name or a washout TOML file in, its
parameter set out (and back: the resolved set as a dict or TOML text).

The file's ``algorithm`` key (default ``"classical"``) names the entry of
:mod:`washout_sim.cueing.registry` that reads and writes the rest of it: the classical
washout's format is in :mod:`washout_sim.cueing.classical.config`, the MPC's in
:mod:`washout_sim.cueing.mpc.params`. A preset of any algorithm can be named like
``paper``. Errors raise :class:`~washout_sim.infra.config_error.ConfigError` with
``file:line: key: reason``.

:func:`cueing_to_dict` gives the complete resolved set (for a recording's metadata, or to
dump as TOML with :func:`cueing_to_toml`); loading that back gives equal parameters.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from washout_sim.cueing import registry
from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.toml_reader import TableReader, key_lines, load_toml, parse_toml

__all__ = [
    "cueing_from_dict",
    "cueing_label",
    "cueing_from_toml",
    "cueing_to_dict",
    "cueing_to_toml",
    "load_cueing",
    "located_at",
    "preset_names",
]


def preset_names() -> tuple[str, ...]:
    """Names of the built-in presets, of every algorithm."""
    return tuple(registry.presets())


def cueing_from_dict(
    data: Mapping[str, Any],
    *,
    file: str | os.PathLike[str] | None = None,
    text: str | None = None,
):
    """Build and validate parameters from parsed TOML tables (or an equivalent dict).

    Parameters
    ----------
    data : Mapping
        The parsed washout file: ``algorithm`` (default ``"classical"``) and the tables that
        algorithm reads (:attr:`AlgorithmSpec.params_from_dict`).
    file, text : optional
        The file and its text, for the file and line in an error.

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
    algorithm = r.string("algorithm", "classical")
    if algorithm not in registry.builtin_names():  # a plug-in's, or unknown: read the metadata
        algorithm = r.string("algorithm", "classical", choices=registry.algorithm_names())
    spec = registry.algorithm_spec(algorithm)
    return spec.params_from_dict(data, file=file, text=text)


def cueing_from_toml(text: str, *, file: str | os.PathLike[str] | None = None):
    """Parse and validate parameters from TOML text (see the module docstring)."""
    return cueing_from_dict(parse_toml(text, file=file), file=file, text=text)


def load_cueing(spec: str | os.PathLike[str]):
    """Load a cueing algorithm's parameters from a preset name or a TOML file.

    Parameters
    ----------
    spec : str or os.PathLike
        A preset of any algorithm (``"paper"``, ``"simona"``, ``"mpc"``, a plug-in's) or the
        path of a ``.toml`` file. A ``Path``, a string ending in ``.toml`` or naming an
        existing file is a file.

    Returns
    -------
    WashoutParams or another algorithm's parameter set
        As the preset's algorithm, or the file's ``algorithm``, says.

    Raises
    ------
    ConfigError
        A name that is no preset of any algorithm (the presets listed), a file that cannot
        be read or is no TOML, an unknown ``algorithm``, bad keys or values.

    Examples
    --------
    >>> load_cueing("paper").translational.x.omega_hp  # seed Table 1
    2.6
    """
    is_path = isinstance(spec, os.PathLike)
    name = os.fspath(spec)
    builtin = registry.presets(registry.builtin_names())
    if not is_path and name in builtin:
        return builtin[name]
    # a plug-in's preset (the installed packages' metadata is read only now)
    every = {} if is_path or name.endswith(".toml") else registry.presets()
    if name in every:
        return every[name]
    if is_path or name.endswith(".toml") or Path(name).is_file():
        path = Path(name)
        if not path.is_file():
            raise ConfigError("washout parameter file not found", file=path)
        data, text = load_toml(path)
        return cueing_from_dict(data, file=path, text=text)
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
    if not isinstance(spec, os.PathLike) and not name.endswith(".toml"):
        if name in registry.presets(registry.builtin_names()) or name in registry.presets():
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
        name = os.fspath(spec)
        is_file = (
            isinstance(spec, os.PathLike)
            or name.endswith(".toml")
            or not (
                name in registry.presets(registry.builtin_names()) or name in registry.presets()
            )
        )
        if exc.file is not None or exc.key is None or not is_file:
            raise
        path = Path(os.fspath(spec))
        _, text = load_toml(path)
        line = key_lines(text).get(tuple(exc.key.split(".")))
        reason = exc.reason if line else f"{exc.reason} (from the base preset)"
        raise ConfigError(reason, file=path, line=line, key=exc.key) from None


def cueing_to_dict(params) -> dict[str, Any]:
    """The complete resolved parameter set as nested plain dicts (TOML-ready).

    Parameters
    ----------
    params : WashoutParams or another algorithm's parameter set

    Returns
    -------
    dict
        Every key of the set; ``cueing_from_dict`` of it gives ``params`` back.
    """
    return registry.algorithm_spec(params.algorithm).params_to_dict(params)


def cueing_to_toml(params) -> str:
    """The complete parameter set as TOML text, in the format of the module docstring.

    Floats are written with ``repr``, which round-trips exactly, so loading the text gives
    parameters equal to ``params``.
    """
    return _dump_toml(cueing_to_dict(params))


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
