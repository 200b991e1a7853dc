"""The cueing algorithms by name: the washout TOML's ``algorithm`` and the presets.

Adding an algorithm is one module and one registry line naming its light *spec module*,
which defines ``SPEC`` (an :class:`AlgorithmSpec`: its presets, how to read and write its
parameters, how to build it). The line is either

* in :data:`_ALGORITHMS`, for an algorithm of this package, or
* an entry point of group :data:`ENTRY_POINT_GROUP` in another package's metadata
  (``toy = my_package.toy:SPEC`` under ``[project.entry-points."washout_sim.cueing"]``
  of its ``pyproject.toml``): a plug-in, from outside, picked up by every command.

Spec modules are imported when a name is looked up, and the implementation only when
:func:`make_cueing` builds one, so a command that only reads parameters never imports a
solver or compiles a kernel; the installed packages' metadata is read only for a name
this package does not have (it costs tens of ms).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ENTRY_POINT_GROUP",
    "AlgorithmSpec",
    "algorithm_names",
    "algorithm_spec",
    "builtin_names",
    "deferred",
    "make_cueing",
    "presets",
    "register",
]

#: The entry-point group of plug-in algorithms (``name = module:SPEC``).
ENTRY_POINT_GROUP = "washout_sim.cueing"

#: name -> spec module (one line per algorithm).
_ALGORITHMS: dict[str, str] = {
    "classical": "washout_sim.cueing.classical.spec",
    "mpc": "washout_sim.cueing.mpc.spec",
    "mpc6": "washout_sim.cueing.mpc.coupled_spec",
}


@dataclass(frozen=True)
class AlgorithmSpec:
    """What the registry knows of one algorithm.

    Attributes
    ----------
    name : str
        The washout TOML's ``algorithm`` value.
    presets : Mapping of str to parameter set
        Built-in parameter sets by name (names are unique over all algorithms).
    params_from_dict : callable ``(data, *, file=None, text=None) -> params``
        Read and validate the parsed washout TOML (unknown keys, types, ranges ->
        :class:`~washout_sim.infra.config_error.ConfigError` naming file, line and key).
    params_to_dict : callable ``(params) -> dict``
        The complete resolved set as nested dicts; ``params_from_dict`` of it is equal.
    make : callable ``(params, dt, geometry) -> CueingAlgorithm``
        Build the algorithm for a loop step ``dt`` (s) on a platform geometry.
    """

    name: str
    presets: Mapping[str, Any]
    params_from_dict: Callable[..., Any]
    params_to_dict: Callable[[Any], dict]
    make: Callable[..., Any]


def deferred(target: str) -> Callable[..., Any]:
    """An :attr:`AlgorithmSpec.make` that imports the algorithm only when it builds one.

    Parameters
    ----------
    target : str
        ``"module:Class"``, as an entry point names an object; ``Class(params, dt,
        geometry)`` builds the algorithm.

    Returns
    -------
    callable ``(params, dt, geometry) -> CueingAlgorithm``
        What a spec module gives as ``make``, so that looking a name up imports neither a
        solver nor a kernel.
    """
    module, _, name = target.partition(":")

    def make(params, dt: float, geometry):
        return getattr(importlib.import_module(module), name)(params, dt, geometry)

    return make


#: Algorithms registered at run time (:func:`register`), by name.
_REGISTERED: dict[str, AlgorithmSpec] = {}


def register(spec: AlgorithmSpec) -> None:
    """Add an algorithm at run time (a plug-in, or one written in a test).

    The spec's name and preset names must be new. A ``fly`` that forks its motion
    process takes the registration with it.
    """
    if spec.name in algorithm_names():
        raise ValueError(f"algorithm {spec.name!r} is already registered")
    clash = set(spec.presets) & set(presets())
    if clash:
        raise ValueError(f"preset names already taken: {', '.join(sorted(clash))}")
    _REGISTERED[spec.name] = spec


@functools.cache
def _plugins() -> dict[str, Any]:
    """Entry points of :data:`ENTRY_POINT_GROUP`, by name (those this package has left out)."""
    from importlib.metadata import entry_points

    return {
        ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in _ALGORITHMS
    }


def algorithm_names() -> tuple[str, ...]:
    """Names of the registered algorithms: this package's, then plug-ins and run-time ones."""
    return tuple(dict.fromkeys((*_ALGORITHMS, *_plugins(), *_REGISTERED)))


def builtin_names() -> tuple[str, ...]:
    """Names of this package's algorithms (no metadata read)."""
    return tuple(_ALGORITHMS)


def algorithm_spec(name: str) -> AlgorithmSpec:
    """The :class:`AlgorithmSpec` of algorithm ``name`` (KeyError if unknown)."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name in _ALGORITHMS:
        return importlib.import_module(_ALGORITHMS[name]).SPEC
    spec = _plugins()[name].load()
    if not isinstance(spec, AlgorithmSpec) or spec.name != name:
        raise TypeError(f"entry point {name!r} of {ENTRY_POINT_GROUP} is not its AlgorithmSpec")
    clash = set(spec.presets) & set(presets(builtin_names()))
    if clash:
        raise ValueError(f"plug-in {name!r}: preset names already taken: {', '.join(clash)}")
    return spec


def presets(names: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Every algorithm's presets by name, in registry order (or those of ``names``)."""
    out: dict[str, Any] = {}
    for name in algorithm_names() if names is None else names:
        out.update(algorithm_spec(name).presets)
    return out


def make_cueing(params, dt: float, geometry):
    """Build the cueing algorithm for ``params`` (its ``algorithm`` names the entry).

    Parameters
    ----------
    params
        A parameter set of a registered algorithm.
    dt : float
        Loop step, s.
    geometry : PlatformGeometry

    Returns
    -------
    CueingAlgorithm
    """
    return algorithm_spec(params.algorithm).make(params, dt, geometry)
