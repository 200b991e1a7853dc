"""Text command packets: a template is data, parsed once into literal text and fields.

A template in the style of SimTools / FlyPT Mover output strings, e.g.
``"L{l1:.4f},{l2:.4f},{l3:.4f},{l4:.4f},{l5:.4f},{l6:.4f}\\n"``, is split at start-up
(:meth:`string.Formatter.parse`) and every field checked against a closed grammar:

* a field is a bare name from :data:`FIELDS`: no attribute (``{l1.real}``), no index
  (``{l1[0]}``), no conversion (``{l1!r}``), no positional field (``{}``, ``{0}``);
* its format spec is numeric only, ``[[fill]align][sign][z][#][0][width][.precision][type]``
  with a printable ASCII fill, ``type`` one of ``e E f F g G`` (any field) or ``d x X o b``
  (``seq`` and ``flags``, the integers), ``width <=`` :data:`MAX_WIDTH` and
  ``precision <=`` :data:`MAX_PRECISION`; no nested field (``{l1:{l2}}``);
* the literal text is ASCII (``{{`` and ``}}`` are braces; ``\\n``, ``\\r`` and ``\\t``
  written literally, as a shell passes them, become the characters).

Each step is then encoded by ``format(value, spec)`` per field: the user's text is never
run through :meth:`str.format`. Every value is first brought into a documented range
(:class:`ValueRanges`), so the longest packet a template can produce is known at
start-up (:attr:`TextTemplate.max_bytes`) and checked against the UDP datagram limit.
"""

from __future__ import annotations

import math
import re
import string
from dataclasses import dataclass

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import Command

__all__ = [
    "DEFAULT_TEMPLATE",
    "FIELDS",
    "MAX_WIDTH",
    "MAX_PRECISION",
    "MAX_DATAGRAM",
    "T_MAX_S",
    "ValueRanges",
    "TextTemplate",
]

DEFAULT_TEMPLATE = "L{l1:.4f},{l2:.4f},{l3:.4f},{l4:.4f},{l5:.4f},{l6:.4f}\n"

#: The fields of a template, in the order of :meth:`TextTemplate.values`.
FIELDS = ("l1", "l2", "l3", "l4", "l5", "l6", "seq", "t", "x", "y", "z", "roll", "pitch", "yaw",
          "flags")  # fmt: skip
_INT_FIELDS = frozenset(("seq", "flags"))
_INDEX = {name: i for i, name in enumerate(FIELDS)}
_NAMES = "l1..l6, seq, t, x, y, z, roll, pitch, yaw, flags"

#: Widest field, characters: a 32-bit binary ``{seq:032b}``; beyond it padding is no number.
MAX_WIDTH = 32
#: Most digits after the point: 17 significant digits give back any float64 exactly
#: (IEEE 754 binary64: ceil(1 + 53 log10 2) = 17).
MAX_PRECISION = 17
#: Largest UDP payload over IPv4, bytes: 65535 - 8 (UDP header) - 20 (IPv4 header).
MAX_DATAGRAM = 65507
#: Largest time sent, s (31.7 years: longer than any run; beyond it ``t`` is sent as this).
T_MAX_S = 1e9
_SEQ_MASK = 0xFFFFFFFF  # the sequence number wraps at 2^32, as in the binary packet
_FLAGS_MASK = 0xFFFF  # uint16, as in the binary packet
_TAU = 2.0 * math.pi

_SPEC = re.compile(
    r"""(?:(?P<fill>[ -~])?(?P<align>[<>=^]))?
        (?P<sign>[-+\ ])?
        (?P<z>z)?
        (?P<alt>\#)?
        (?P<zero>0)?
        (?P<width>[0-9]+)?
        (?:\.(?P<precision>[0-9]+))?
        (?P<type>[eEfFgGdxXob])?""",
    re.VERBOSE,
)
_GRAMMAR = "[[fill]align][sign][z][#][0][width][.precision][type], type one of e E f F g G " \
           "(d x X o b for seq and flags)"  # fmt: skip


@dataclass(frozen=True)
class ValueRanges:
    """What each field of a template can hold (values outside are brought inside).

    * ``l1`` .. ``l6``: the stroke, mapped linearly onto ``scale_range`` if given
      (``lo + (l - min) / (max - min) * (hi - lo)``), clamped to it;
    * ``x``, ``y``, ``z``: clamped to ``+-reach_m``;
    * ``roll``, ``pitch``, ``yaw``: the principal value in ``[-pi, pi]`` (the same
      attitude: each Euler angle is 2 pi periodic);
    * ``t``: clamped to ``0 .. T_MAX_S``; ``seq``: modulo 2^32; ``flags``: modulo 2^16.

    NaN stays NaN (sent as ``nan``); +-inf is clamped. The lengths (actuator guard) and
    positions (limiter: a reachable pose) never leave these ranges: they bound the packet,
    they do not shape it.

    Parameters
    ----------
    stroke_m : (float, float)
        Leg length at the bottom and top of the stroke, m.
    reach_m : float
        Largest ``|x|``, ``|y|``, ``|z|`` of a pose the legs can reach, m.
    scale_range : (float, float), optional
        ``--scale-range LO HI`` (e.g. ``0 65535`` for a 16-bit firmware target).
    """

    stroke_m: tuple[float, float]
    reach_m: float
    scale_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.scale_range is not None:
            lo, hi = self.scale_range
            if not (math.isfinite(lo) and math.isfinite(hi) and lo != hi):
                raise ConfigError(f"needs two finite different values, got {lo:g} {hi:g}",
                                  key="--scale-range")  # fmt: skip
        lo_m, hi_m = self.stroke_m
        if not (math.isfinite(lo_m) and math.isfinite(hi_m) and lo_m < hi_m):
            raise ValueError(f"stroke {self.stroke_m} is not an interval")
        if not (math.isfinite(self.reach_m) and self.reach_m > 0):
            raise ValueError(f"reach {self.reach_m} is not a positive length")

    @classmethod
    def of(cls, geometry, scale_range=None) -> ValueRanges:
        """The ranges of a :class:`~washout_sim.platform.PlatformGeometry`.

        The reach: leg ``i`` runs from base joint ``b_i`` to the platform joint, so every
        pose with legs no longer than ``max_length_m`` has ``|p_BP_B| <= |b_i| + |p_i| +
        max_length_m`` (triangle inequality).
        """
        import numpy as np

        b = np.linalg.norm(np.asarray(geometry.base_joints_m, dtype=float), axis=1)
        p = np.linalg.norm(np.asarray(geometry.platform_joints_m, dtype=float), axis=1)
        reach = float(np.max(b + p)) + float(geometry.max_length_m)
        rng = None if scale_range is None else (float(scale_range[0]), float(scale_range[1]))
        return cls((float(geometry.min_length_m), float(geometry.max_length_m)), reach, rng)

    def length_range(self) -> tuple[float, float]:
        """``(lo, hi)`` of ``l1`` .. ``l6`` as sent, ``lo < hi``."""
        lo, hi = self.scale_range if self.scale_range is not None else self.stroke_m
        return (min(lo, hi), max(lo, hi))

    def magnitude(self, name: str) -> float:
        """The largest ``|value|`` field ``name`` can be sent with (finite)."""
        if name[0] == "l":
            return max(abs(v) for v in self.length_range())
        return {"seq": float(_SEQ_MASK), "flags": float(_FLAGS_MASK), "t": T_MAX_S,
                "x": self.reach_m, "y": self.reach_m, "z": self.reach_m,
                "roll": math.pi, "pitch": math.pi, "yaw": math.pi}[name]  # fmt: skip


def _clamp(v: float, lo: float, hi: float) -> float:
    if v != v:  # NaN: sent as nan
        return v
    return lo if v < lo else hi if v > hi else float(v)


def _angle(v: float) -> float:
    v = float(v)
    if math.isfinite(v):
        return math.remainder(v, _TAU)  # in [-pi, pi]: the same attitude
    return _clamp(v, -math.pi, math.pi)


def _show(text: str, limit: int = 40) -> str:
    """``text`` for a one-line message: escaped, and cut when long."""
    cut = text if len(text) <= limit else text[:limit] + "..."
    return repr(cut)


def _field_text(name: str, conv: str | None, spec: str) -> str:
    return "{" + name + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "") + "}"


def _bounded(digits: str | None, bound: int, what: str, field: str) -> int | None:
    if digits is None:
        return None
    if len(digits) > 3 or int(digits) > bound:
        raise ConfigError(f"field {field}: {what} {_show(digits, 12)} is above {bound}",
                          key="--template")  # fmt: skip
    return int(digits)


def _natural_max(m: re.Match, magnitude: float, is_int: bool) -> int:
    """Most characters ``format(v, spec)`` gives without padding, over ``|v| <= magnitude``,
    NaN and +-inf. One character for a sign is always counted."""
    kind = m["type"] or ""
    p = int(m["precision"]) if m["precision"] is not None else None
    alt = m["alt"] is not None
    special = 4  # "-inf", "+nan"
    if is_int and kind in ("", "d", "x", "X", "o", "b"):
        prefix = 2 if alt and kind in ("x", "X", "o", "b") else 0
        return 1 + prefix + len(format(int(magnitude), kind or "d"))
    if kind in ("f", "F"):
        # rounding is monotone in |v|: the largest magnitude has the most integer digits
        spec = ("#" if alt else "") + f".{6 if p is None else p}f"
        return max(special, 1 + len(format(magnitude, spec)))
    if kind in ("e", "E"):
        q = 6 if p is None else p
        return 1 + 1 + (1 + q if q > 0 or alt else 0) + 5  # d[.ddd]e+ddd
    # g, G, or no type: p significant digits, fixed (down to 0.0000ddd) or scientific
    # (d.ddde-ddd); no type without a precision is the shortest repr, at most 17 digits
    q = max(1, p) if p is not None else 17
    return 1 + q + 1 + 5 + 1  # sign, digits, point, e-ddd, and "x.0" of no type


class TextTemplate:
    """A text output string over one command, parsed and checked once (module docstring).

    Parameters
    ----------
    template : str
        Fields from :data:`FIELDS` with numeric format specs, and literal ASCII text.
    ranges : ValueRanges
        What each field can hold: bounds the packet (:attr:`max_bytes`).

    Raises
    ------
    ConfigError
        Key ``--template``: empty, not ASCII, a field or spec outside the grammar, no
        field at all, or a packet that can be longer than :data:`MAX_DATAGRAM`.
    """

    def __init__(self, template: str, ranges: ValueRanges) -> None:
        text = template.replace("\\n", "\n").replace("\\r", "\r").replace("\\t", "\t")
        if not text:
            raise ConfigError("is empty: give an output string, or leave --template out for "
                              f"the default {DEFAULT_TEMPLATE!r}", key="--template")  # fmt: skip
        if not text.isascii():
            i, ch = next((i, ch) for i, ch in enumerate(text) if not ch.isascii())
            raise ConfigError(f"non-ASCII character {ch!r} (U+{ord(ch):04X}) at position {i}: "
                              "text packets are ASCII", key="--template")  # fmt: skip
        self.ranges = ranges
        self.template = text
        parts: list[tuple[str, int, str]] = []
        literal, longest = "", 0
        items = string.Formatter().parse(text)  # lazily: a huge template stops at the bound
        while True:
            try:
                lit, name, spec, conv = next(items)
            except StopIteration:
                break
            except ValueError as exc:  # a lone "{" or "}": literal braces are "{{" and "}}"
                raise ConfigError(f"{exc} (write a literal brace as {{{{ or }}}})",
                                  key="--template") from None  # fmt: skip
            literal += lit
            if name is not None:
                idx, n = self._field(name, spec, conv)
                parts.append((literal, idx, spec))
                longest += len(literal) + n
                literal = ""
            if longest + len(literal) > MAX_DATAGRAM:
                raise ConfigError(f"its packets can be more than {MAX_DATAGRAM} bytes long, the "
                                  "most a UDP datagram holds", key="--template")  # fmt: skip
        if not parts:
            raise ConfigError(f"{_show(text)} has no field ({_NAMES}): it would send the same "
                              "text at every step", key="--template")  # fmt: skip
        self._parts = tuple(parts)
        self._tail = literal
        #: The longest packet this template can produce, bytes (<= MAX_DATAGRAM).
        self.max_bytes = longest + len(literal)
        lo, hi = ranges.length_range()
        self._l = (lo, hi)
        self._r = ranges.reach_m

    def _field(self, name: str, spec: str, conv: str | None) -> tuple[int, int]:
        """Check one field; its index in :data:`FIELDS` and its longest text."""
        shown = _show(_field_text(name, conv, spec))
        why = None
        if name == "" or name.isdigit():
            why = "a field is named, not positional"
        elif "." in name:
            why = "attribute access is not allowed"
        elif "[" in name:
            why = "indexing is not allowed"
        elif name not in _INDEX:
            why = "unknown field"
        elif conv is not None:
            why = f"a conversion (!{conv}) is not allowed"
        elif "{" in spec or "}" in spec:
            why = "a nested field in the format spec is not allowed"
        if why is not None:
            raise ConfigError(f"field {shown}: {why} (fields: {_NAMES}, each with a numeric "
                              f"format spec)", key="--template")  # fmt: skip
        m = _SPEC.fullmatch(spec)
        if m is None:
            raise ConfigError(f"field {shown}: format spec {_show(spec, 20)} is not "
                              f"{_GRAMMAR}", key="--template")  # fmt: skip
        width = _bounded(m["width"], MAX_WIDTH, "width", shown)
        _bounded(m["precision"], MAX_PRECISION, "precision", shown)
        is_int = name in _INT_FIELDS
        if not is_int and m["type"] in ("d", "x", "X", "o", "b"):
            raise ConfigError(f"field {shown}: '{m['type']}' is for the integers seq and flags; "
                              f"{name} is a real number (for no decimals: '.0f')",
                              key="--template")  # fmt: skip
        try:  # the combinations Python refuses (a precision for 'd', 'z' with an integer)
            format(1 if is_int else 1.0, spec)
        except ValueError as exc:
            raise ConfigError(f"field {shown}: {exc}", key="--template") from None
        n = _natural_max(m, self.ranges.magnitude(name), is_int)
        return _INDEX[name], max(n, width or 0)

    def scale(self, length_m: float) -> float:
        """A leg length in the output's range (clamped to it; NaN stays NaN)."""
        rng = self.ranges.scale_range
        lo_m, hi_m = self.ranges.stroke_m
        if rng is not None:
            u = (length_m - lo_m) / (hi_m - lo_m)
            # a convex combination: exact at both ends, no overflow for ranges near 1e308
            length_m = rng[0] * (1.0 - u) + rng[1] * u
        return _clamp(length_m, *self._l)

    def values(self, c: Command) -> tuple:
        """The value of every field of :data:`FIELDS` for command ``c``, in range."""
        r = self._r
        x, y, z, roll, pitch, yaw = c.pose
        return (*(self.scale(v) for v in c.lengths_m), int(c.seq) & _SEQ_MASK,
                _clamp(c.t_s, 0.0, T_MAX_S), _clamp(x, -r, r), _clamp(y, -r, r),
                _clamp(z, -r, r), _angle(roll), _angle(pitch), _angle(yaw),
                int(c.flags) & _FLAGS_MASK)  # fmt: skip

    def encode(self, c: Command) -> bytes:
        """The text packet of a command, ASCII, at most :attr:`max_bytes` long."""
        v = self.values(c)
        out = [lit + format(v[i], spec) for lit, i, spec in self._parts]
        out.append(self._tail)
        return "".join(out).encode("ascii")
