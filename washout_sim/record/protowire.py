"""Fixed-layout protobuf wire templates: constant bytes with variable values at fixed offsets.

A protobuf message whose variable parts all have a fixed width -- ``double`` fields (8 bytes
little-endian), packed ``repeated double`` of a known count, and varints written at a fixed
width -- serialises to the same bytes everywhere except at those parts. :class:`Wire` builds
such a template once and names the variable parts ("slots"); :meth:`Wire.dtype` turns it into
a numpy structured dtype with each slot at its byte offset, so a whole batch of messages is
encoded with a few vectorised field assignments instead of the protobuf library.

Fixed-width varints carry continuation bits in every byte but the last (``0`` as 5 bytes is
``80 80 80 80 00``). Protobuf parsers accept such padded varints (up to 10 bytes) and decode
the same value; only the canonical size differs. Every field is written, zeros too (proto3
parsers accept explicit defaults), so the layout never changes with the values.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "WT_VARINT",
    "WT_I64",
    "WT_LEN",
    "varint",
    "tag",
    "Wire",
    "padded_varints",
]

WT_VARINT = 0
WT_I64 = 1
WT_LEN = 2
_SHIFTS = np.arange(0, 70, 7, dtype=np.uint64)


def varint(value: int) -> bytes:
    """Canonical (shortest) varint of a non-negative int."""
    if value < 0:
        raise ValueError(f"varint of a negative value {value}")
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def tag(number: int, wire_type: int) -> bytes:
    """Field key: varint of ``number << 3 | wire_type``."""
    if not 1 <= number < 2**29:
        raise ValueError(f"field number {number} out of range")
    return varint((number << 3) | wire_type)


def padded_varints(values: np.ndarray, width: int) -> np.ndarray:
    """Varints of ``width`` bytes each.

    Parameters
    ----------
    values : numpy.ndarray of int, shape (n,)
        Each in ``[0, 2**(7 * width))``.
    width : int

    Returns
    -------
    numpy.ndarray of uint8, shape (n, width)

    Raises
    ------
    ValueError
        If a value is negative or does not fit.
    """
    v = np.asarray(values)
    if v.size and (v.min() < 0 or v.max() >= 2 ** (7 * width)):
        raise ValueError(f"value out of the range of a {width}-byte varint")
    v = v.astype(np.uint64, copy=False)
    out = ((v[:, None] >> _SHIFTS[:width]) & np.uint64(0x7F)).astype(np.uint8)
    out[:, :-1] |= 0x80
    return out


class Wire:
    """Builder of one message template.

    Fields are appended in call order (write them in field-number order to match what the
    protobuf library emits). ``slot`` names the variable part of a field; slots of nested
    messages keep their names, shifted to the outer offsets.

    Attributes
    ----------
    data : bytearray
        Template bytes (slots hold the values given at build time).
    slots : dict of str to (int, str or tuple)
        Slot name -> (byte offset, numpy format).
    """

    def __init__(self) -> None:
        self.data = bytearray()
        self.slots: dict[str, tuple[int, object]] = {}

    def __len__(self) -> int:
        return len(self.data)

    def _slot(self, name: str | None, fmt) -> None:
        if name is None:
            return
        if name in self.slots:
            raise ValueError(f"duplicate slot {name!r}")
        self.slots[name] = (len(self.data), fmt)

    def double(self, number: int, value: float = 0.0, slot: str | None = None) -> Wire:
        """A ``double`` field, always written (also when zero)."""
        self.data += tag(number, WT_I64)
        self._slot(slot, "<f8")
        self.data += np.float64(value).astype("<f8").tobytes()
        return self

    def packed_doubles(self, number: int, count: int, slot: str | None = None) -> Wire:
        """A packed ``repeated double`` field of exactly ``count`` values (zeros)."""
        self.data += tag(number, WT_LEN) + varint(8 * count)
        self._slot(slot, ("<f8", (count,)))
        self.data += bytes(8 * count)
        return self

    def fixed_varint(self, number: int, width: int, value: int = 0, slot: str | None = None):
        """A varint field written at ``width`` bytes."""
        self.data += tag(number, WT_VARINT)
        self._slot(slot, ("u1", (width,)))
        self.data += padded_varints(np.array([value]), width)[0].tobytes()
        return self

    def varint_field(self, number: int, value: int) -> Wire:
        """A constant varint field (enum, bool, int)."""
        self.data += tag(number, WT_VARINT) + varint(value)
        return self

    def string(self, number: int, text: str) -> Wire:
        """A constant ``string`` field."""
        return self.raw_len(number, text.encode())

    def raw_len(self, number: int, payload: bytes) -> Wire:
        """A constant length-delimited field (string, bytes or a serialised message)."""
        self.data += tag(number, WT_LEN) + varint(len(payload)) + payload
        return self

    def message(self, number: int, sub: Wire, slot: str | None = None) -> Wire:
        """An embedded message field; ``sub``'s slots move into this template.

        With ``slot``, the whole embedded message body is one slot of ``len(sub)`` bytes
        (``sub`` must then have no slots of its own).
        """
        self.data += tag(number, WT_LEN) + varint(len(sub.data))
        if slot is not None:
            if sub.slots:
                raise ValueError("a message slot cannot contain slots")
            self._slot(slot, ("u1", (len(sub.data),)))
        base = len(self.data)
        for name, (off, fmt) in sub.slots.items():
            if name in self.slots:
                raise ValueError(f"duplicate slot {name!r}")
            self.slots[name] = (base + off, fmt)
        self.data += sub.data
        return self

    def repeated(self, number: int, sub: Wire, count: int, slot: str) -> Wire:
        """``count`` copies of the embedded message ``sub`` (a repeated message field).

        The slot is an array of ``count`` structured elements whose fields are ``sub``'s slots,
        e.g. ``rec[slot]["x"]`` is ``(n, count)``.
        """
        element = tag(number, WT_LEN) + varint(len(sub.data))
        self._slot(slot, (sub.dtype(prefix=len(element)), (count,)))
        self.data += (element + sub.data) * count
        return self

    def dtype(self, prefix: int = 0) -> np.dtype:
        """Structured dtype of ``prefix`` bytes followed by the message, slots as fields.

        The fields are unaligned views at the slot offsets; ``itemsize`` is
        ``prefix + len(self)``.
        """
        names = list(self.slots)
        return np.dtype(
            {
                "names": names,
                "formats": [self.slots[n][1] for n in names],
                "offsets": [prefix + self.slots[n][0] for n in names],
                "itemsize": prefix + len(self.data),
            }
        )
