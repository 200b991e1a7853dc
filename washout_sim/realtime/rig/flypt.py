"""``--send-format flypt``: the output strings of FlyPT Mover and SimTools.

REFERENCE.md, "Rig and simulator wire formats" (FlyPT Mover / SimTools output strings): a
string of literal bytes and axis tokens, the same over serial or UDP. Its grammar:

* ``<N>``, ``N`` in 0..255: the byte ``N`` (``<255><255>`` is a common start marker,
  ``<10><13>`` an end of line);
* ``<AxisNa>``, ``N`` in 1..6: axis ``N`` as an integer ``0 .. 2^bits - 1``;
* any other printable ASCII character: itself (``[A<Axis1a>]``); ``\\n``, ``\\r``, ``\\t``
  written literally, as a shell passes them, are those characters.

Options (``flypt:bits=16,order=big,values=binary,axes=legs``):

* ``bits`` 8..24 (default 16): an axis in binary takes ``ceil(bits / 8)`` bytes;
* ``order`` ``big`` (high byte first, FlyPT's, the default) or ``little``;
* ``values`` ``binary`` (the default) or ``decimal`` (ASCII digits, no padding);
* ``axes`` ``legs`` (default): axis ``N`` is leg ``lN`` over the guarded stroke
  ``[min_length_m + guard_margin_m, max_length_m - guard_margin_m]`` (the platform's
  usable stroke: what the guard ever commands), 0 at its bottom, ``2^bits - 1`` at its
  top; or ``pose``: axes 1..6 are surge, sway, heave (+ down), roll, pitch, yaw, each
  displacement from neutral over ``-range .. +range`` (0 .. ``2^bits - 1``, neutral at
  the middle), ``range`` the larger single-DOF excursion of each DOF on the guarded
  stroke (:func:`pose_ranges`);
* ``invert`` (e.g. ``invert=1/4``): axes whose integer is sent as ``2^bits - 1 - n`` (an
  actuator mounted the other way round); which leg goes where is the string's own order
  (``<Axis2a><Axis1a>...``);
* ``rate``: the rig's packet rate, Hz (default: every loop step; :mod:`..outputs`).

Values are rounded to the nearest integer and clamped to the range; a value that is not
finite (never from the guard, but a pose of a platform whose forward kinematics failed can
be) repeats the last one sent, neutral at first.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import Command, PacketError

__all__ = ["DEFAULT_STRING", "FlyptString", "FlyptEncoder", "flypt_encoder", "OPTIONS"]

DEFAULT_STRING = "<255><255><Axis1a><Axis2a><Axis3a><Axis4a><Axis5a><Axis6a>"
OPTIONS = ("bits", "order", "values", "axes", "invert", "rate", "string")
_TOKEN = re.compile(r"<(?:(\d{1,3})|Axis([1-6])a)>")
_MAX_STRING = 4096  # characters of a string: far more than any rig's packet


@dataclass(frozen=True)
class FlyptString:
    """A parsed output string: literal byte runs and axis tokens, alternating.

    Attributes
    ----------
    literals : tuple of bytes
        ``len(axes) + 1`` runs: before the first axis, between axes, after the last.
    axes : tuple of int
        The axis of each token, 0-based (``<Axis1a>`` is 0).
    """

    literals: tuple
    axes: tuple

    @classmethod
    def parse(cls, text: str, key: str = "--template") -> FlyptString:
        """Parse ``text`` (module docstring); :class:`ConfigError` naming ``key``."""
        if len(text) > _MAX_STRING:
            raise ConfigError(f"longer than {_MAX_STRING} characters", key=key)
        text = text.replace("\\n", "\n").replace("\\r", "\r").replace("\\t", "\t")
        literals: list[bytes] = []
        axes: list[int] = []
        run = bytearray()
        i = 0
        while i < len(text):
            ch = text[i]
            if ch == "<":
                m = _TOKEN.match(text, i)
                if m is None:
                    raise ConfigError(f"position {i}: {text[i : i + 12]!r} is neither <N> (N in "
                                      "0..255) nor <Axis1a>..<Axis6a>", key=key)  # fmt: skip
                if m.group(1) is not None:
                    n = int(m.group(1))
                    if n > 255:
                        raise ConfigError(f"position {i}: <{n}> is not a byte (0..255)", key=key)
                    run.append(n)
                else:
                    literals.append(bytes(run))
                    run = bytearray()
                    axes.append(int(m.group(2)) - 1)
                i = m.end()
                continue
            if not (" " <= ch <= "~" or ch in "\n\r\t"):
                raise ConfigError(f"position {i}: {ch!r} is not printable ASCII (write a byte "
                                  "as <N>)", key=key)  # fmt: skip
            run.append(ord(ch))
            i += 1
        literals.append(bytes(run))
        if not axes:
            raise ConfigError("has no axis token <Axis1a>..<Axis6a>: it would send the same "
                              "bytes at every step", key=key)  # fmt: skip
        return cls(tuple(literals), tuple(axes))


class FlyptEncoder:
    """Commands -> output-string packets (module docstring).

    Parameters
    ----------
    string : FlyptString
    bits : int
    big_endian : bool
    decimal : bool
    lo, hi : sequence of 6 float
        The value of each axis (leg length, m, or pose displacement, m or rad) that maps
        to 0 and to ``2^bits - 1``.
    neutral : sequence of 6 float
        The axis values at neutral (the first "last value").
    pose : bool
        Axes are the pose (``Command.pose`` minus ``neutral_offset``), not the legs.
    neutral_offset : sequence of 6 float
        Subtracted from the pose: the neutral pose.
    """

    def __init__(
        self, string: FlyptString, bits: int, big_endian: bool, decimal: bool, lo, hi, neutral,
        pose: bool = False, neutral_offset=(0.0,) * 6, invert=(),
    ) -> None:  # fmt: skip
        self.string = string
        self.bits, self.big_endian, self.decimal, self.pose = bits, big_endian, decimal, pose
        self.top = (1 << bits) - 1
        self.width = (bits + 7) // 8
        self._lo, self._hi = tuple(map(float, lo)), tuple(map(float, hi))
        self._off = tuple(map(float, neutral_offset))
        self._last = [self._count(i, float(v)) for i, v in enumerate(neutral)]
        self._invert = tuple(i in set(invert) for i in range(6))
        digits = len(str(self.top))
        per_axis = digits if decimal else self.width
        #: The longest packet, bytes.
        self.max_bytes = sum(map(len, string.literals)) + per_axis * len(string.axes)
        self._order = "big" if big_endian else "little"

    def _count(self, i: int, v: float) -> int:
        lo, hi = self._lo[i], self._hi[i]
        u = (v - lo) / (hi - lo)
        if not math.isfinite(u):
            return self._last[i]
        n = round(u * self.top)
        return 0 if n < 0 else self.top if n > self.top else n

    def counts(self, c: Command) -> list[int]:
        """The integer of each axis 1..6 for command ``c``."""
        src = c.pose if self.pose else c.lengths_m
        off = self._off if self.pose else (0.0,) * 6
        last = self._last
        for i in range(6):
            last[i] = self._count(i, src[i] - off[i])
        return [self.top - n if inv else n for n, inv in zip(last, self._invert, strict=True)]

    def encode(self, c: Command) -> bytes:
        """The packet of command ``c``."""
        n = self.counts(c)
        lit = self.string.literals
        parts = [lit[0]]
        for j, a in enumerate(self.string.axes):
            if self.decimal:
                parts.append(str(n[a]).encode("ascii"))
            else:
                parts.append(n[a].to_bytes(self.width, self._order))
            parts.append(lit[j + 1])
        return b"".join(parts)

    def decode(self, data: bytes) -> list[int]:
        """The axis integers of a packet this encoder writes, in token order.

        Raises
        ------
        PacketError
            The literal bytes or the length do not match.
        """
        lit = self.string.literals
        if len(data) > self.max_bytes:
            raise PacketError(f"{len(data)} bytes, this string makes at most {self.max_bytes}")
        if not data.startswith(lit[0]):
            raise PacketError(f"does not start with {lit[0]!r}")
        i, out = len(lit[0]), []
        for j in range(len(self.string.axes)):
            if self.decimal:
                k = i
                while k < len(data) and 48 <= data[k] <= 57 and k - i < len(str(self.top)):
                    k += 1
                if k == i:
                    raise PacketError(f"byte {i}: expected decimal digits")
                out.append(int(data[i:k]))
            else:
                k = i + self.width
                if k > len(data):
                    raise PacketError(f"{len(data)} bytes: axis {j + 1} is cut")
                out.append(int.from_bytes(data[i:k], self._order))
            if not data.startswith(lit[j + 1], k):
                raise PacketError(f"byte {k}: expected {lit[j + 1]!r}")
            i = k + len(lit[j + 1])
        if i != len(data):
            raise PacketError(f"{len(data) - i} bytes after the string")
        if any(v > self.top for v in out):
            raise PacketError(f"a value above {self.top} ({self.bits} bits)")
        return out

    def columns(self) -> list[str]:
        """CSV column names of :meth:`decode`'s values."""
        return [f"token{j + 1}_axis{a + 1}" for j, a in enumerate(self.string.axes)]


def pose_ranges(geometry) -> list[float]:
    """The ``range`` of ``axes=pose``: per DOF, the larger single-DOF excursion on
    the guarded stroke (m, m, m, rad, rad, rad)."""
    from washout_sim.platform.envelope import DOFS, envelope

    env = envelope(geometry, margin_m=geometry.guard_margin_m)
    return [max(-env[d][0], env[d][1]) for d in DOFS]


def flypt_encoder(spec, template: str | None, geometry) -> FlyptEncoder:
    """The encoder of ``--send-format flypt[:options]`` (module docstring).

    Parameters
    ----------
    spec : washout_sim.realtime.rig.spec.FormatSpec
    template : str or None
        ``--template``: the output string (or ``string=`` of the spec; not both).
    geometry : washout_sim.platform.PlatformGeometry
    """
    spec.check_unknown(OPTIONS)
    if template is not None and "string" in spec.options:
        raise ConfigError("give the output string as --template or as string=, not both",
                          key=spec.key)  # fmt: skip
    text = template if template is not None else spec.options.get("string", DEFAULT_STRING)
    key = "--template" if template is not None else spec.key
    string = FlyptString.parse(text, key=key)
    bits = spec.integer("bits", 16, 8, 24)
    big = spec.text("order", "big", ("big", "little")) == "big"
    dec = spec.text("values", "binary", ("binary", "decimal")) == "decimal"
    axes = spec.text("axes", "legs", ("legs", "pose"))
    invert = _axes_list(spec)
    if axes == "legs":
        lo, hi = geometry.usable_stroke_m
        return FlyptEncoder(string, bits, big, dec, [lo] * 6, [hi] * 6,
                            geometry.neutral_lengths_m.tolist(), invert=invert)  # fmt: skip
    r = pose_ranges(geometry)
    return FlyptEncoder(string, bits, big, dec, [-x for x in r], r, [0.0] * 6, pose=True,
                        neutral_offset=geometry.neutral_pose.tolist(), invert=invert)  # fmt: skip


def _axes_list(spec) -> tuple[int, ...]:
    """``invert=1/4``: 0-based axes."""
    text = spec.text("invert", "")
    if not text:
        return ()
    parts = text.split("/")
    if not all(p in ("1", "2", "3", "4", "5", "6") for p in parts) or len(set(parts)) != len(parts):
        raise ConfigError(f"flypt: invert: must be axis numbers 1..6 joined by '/', each once "
                          f"(e.g. invert=1/4), got {text!r}", key=spec.key)  # fmt: skip
    return tuple(int(p) - 1 for p in parts)
