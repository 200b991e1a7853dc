"""Lazy package exports (PEP 562): a name is imported from its module at first use.

``from washout_sim.record import read_recording`` then imports the reader and what it needs,
not Rerun (half a second) with it; ``washout-sim --help`` and ``scenarios`` import no
numerics at all (README, Performance).
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Exported name -> the submodule that defines it (relative, e.g. ``".writer"``).

    Returns
    -------
    getattr, dir : callable
        To assign to the package's ``__getattr__`` and ``__dir__``. The first import of a
        name caches it in the package's namespace, so later lookups cost nothing.

    Notes
    -----
    A name may also be a submodule's (``metrics.compare``, ``record.recover``,
    ``platform.envelope``): importing that submodule, from anywhere, makes the import system
    set the package attribute to the module. The package then keeps the exported object
    instead, as an eager ``from .compare import compare`` in ``__init__`` would have left it.
    """
    sys.modules[package].__class__ = _LazyPackage

    def __getattr__(name: str) -> object:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), name)
        setattr(importlib.import_module(package), name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(importlib.import_module(package).__dict__) | set(exports))

    return __getattr__, __dir__


class _LazyPackage(types.ModuleType):
    """A package whose exported names win over same-named submodules (see lazy_exports)."""

    def __setattr__(self, name: str, value: object) -> None:
        exports = self.__dict__.get("_EXPORTS", {})
        if (
            name in exports
            and isinstance(value, types.ModuleType)
            and value.__name__ == f"{self.__name__}.{name}"
        ):
            value = getattr(importlib.import_module(exports[name], self.__name__), name)
        super().__setattr__(name, value)
