"""The cueing algorithms by name: the washout TOML's ``algorithm`` and the presets.

Adding an algorithm is one module and one line in :data:`_ALGORITHMS`: the line names a
light *spec module* that defines ``SPEC`` (an :class:`AlgorithmSpec`: its presets, how to
read and write its parameters, how to build it). Spec modules are imported when a name is
looked up, and the implementation only when :func:`make_cueing` builds one, so a command
that only reads parameters never imports a solver or compiles a kernel.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "AlgorithmSpec",
    "algorithm_names",
    "algorithm_spec",
    "make_cueing",
    "presets",
    "register",
]

#: name -> spec module (one line per algorithm).
_ALGORITHMS: dict[str, str] = {
    "classical": "washout_sim.cueing.classical.spec",
    "mpc": "washout_sim.cueing.mpc.spec",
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


def algorithm_names() -> tuple[str, ...]:
    """Names of the registered algorithms."""
    return (*_ALGORITHMS, *_REGISTERED)


def algorithm_spec(name: str) -> AlgorithmSpec:
    """The :class:`AlgorithmSpec` of algorithm ``name`` (KeyError if unknown)."""
    if name in _REGISTERED:
        return _REGISTERED[name]
    return importlib.import_module(_ALGORITHMS[name]).SPEC


def presets() -> dict[str, Any]:
    """Every algorithm's presets by name, in registry order."""
    out: dict[str, Any] = {}
    for name in algorithm_names():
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
