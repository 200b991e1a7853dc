"""``NAME[:key=value,...]``: a wire format and its options, as one command-line word.

The same keys are those of a rig profile's ``[output]`` table. ``string=`` (a FlyPT output
string, which may hold commas) must come last and takes the rest of the word verbatim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from washout_sim.infra.config_error import ConfigError

__all__ = ["FormatSpec", "parse_format_spec"]

_MAX_SPEC = 4096  # characters: a command-line word, not a file


@dataclass(frozen=True)
class FormatSpec:
    """A format name and its options (strings, as written).

    Attributes
    ----------
    name : str
    options : dict
        ``key -> value`` as written; :meth:`take` reads and checks them.
    key : str
        The option or profile key to name in errors (``--send-format``).
    """

    name: str
    options: dict
    key: str = "--send-format"

    def _error(self, opt: str, why: str) -> ConfigError:
        return ConfigError(f"{self.name}: {opt}: {why}", key=self.key)

    def text(self, opt: str, default: str, choices: tuple[str, ...] | None = None) -> str:
        """Option ``opt`` as text (one of ``choices`` if given)."""
        v = str(self.options.get(opt, default))
        if choices is not None and v not in choices:
            raise self._error(opt, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def integer(self, opt: str, default: int, lo: int, hi: int) -> int:
        """Option ``opt`` as an integer in ``[lo, hi]``."""
        v = self.options.get(opt, default)
        try:
            n = v if isinstance(v, int) and not isinstance(v, bool) else int(str(v), 10)
        except ValueError:
            raise self._error(opt, f"must be a whole number, got {v!r}") from None
        if not lo <= n <= hi:
            raise self._error(opt, f"must be within {lo}..{hi}, got {n}")
        return n

    def real(self, opt: str, default: float | None, lo: float, hi: float) -> float | None:
        """Option ``opt`` as a finite number in ``(lo, hi]``; ``default`` if absent."""
        if opt not in self.options:
            return default
        v = self.options[opt]
        try:
            x = float(v) if not isinstance(v, bool) else math.nan
        except (TypeError, ValueError):
            x = math.nan
        if not (math.isfinite(x) and lo < x <= hi):
            raise self._error(opt, f"must be a number in ({lo:g}, {hi:g}], got {v!r}")
        return x

    def check_unknown(self, known: tuple[str, ...]) -> None:
        """Refuse options this format does not take."""
        extra = [k for k in self.options if k not in known]
        if extra:
            raise self._error(extra[0], f"unknown option (options: {', '.join(known)})")


def parse_format_spec(spec: str, names, key: str = "--send-format") -> FormatSpec:
    """Split ``NAME[:key=value,...]`` and check ``NAME`` against ``names``.

    Raises
    ------
    ConfigError
        Naming ``key``: an unknown name, an option without ``=``, a repeated option.
    """
    if len(spec) > _MAX_SPEC:
        raise ConfigError(f"longer than {_MAX_SPEC} characters", key=key)
    name, _, rest = spec.partition(":")
    if name not in names:
        raise ConfigError(f"unknown format {name!r}; formats: {', '.join(names)}", key=key)
    options: dict[str, str] = {}
    while rest:
        if rest.startswith("string="):
            options["string"] = rest[len("string=") :]
            break
        item, _, rest = rest.partition(",")
        k, eq, v = item.partition("=")
        if not eq or not k:
            raise ConfigError(f"{name}: {item!r} is not key=value", key=key)
        if k in options:
            raise ConfigError(f"{name}: {k} given twice", key=key)
        options[k] = v
    return FormatSpec(name, options, key)
