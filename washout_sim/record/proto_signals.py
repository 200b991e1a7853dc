"""Protobuf encoding of signal messages, with a schema generated at run time.

A signal topic carries one message per loop step whose fields are numbers or fixed-length
arrays of numbers. Each channel gets its own proto3 message type, built with
``descriptor_pb2`` and embedded in the MCAP schema as a serialised ``FileDescriptorSet``
(schema encoding ``protobuf``): field ``i`` (1-based, in the given order) is ``double`` for a
number and packed ``repeated double`` for an array, with the same names as the fields, e.g.::

    syntax = "proto3";
    package washout_sim.aircraft;
    message cues { repeated double specific_force = 1; double airspeed = 2; }

Every field is always written, so a message is a fixed byte template: constant tags and
lengths, little-endian doubles at fixed offsets. :class:`SignalLayout` encodes and decodes a
whole batch of messages with numpy through that template; the bytes are what the protobuf
library writes for the same values (which omits fields equal to zero; an explicit zero parses
the same). NaN and infinities are ordinary doubles.
"""

from __future__ import annotations

import keyword
from collections.abc import Sequence

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool

from .protowire import Wire

__all__ = ["SignalLayout", "check_fields", "signal_layout_from_schema"]

_F = descriptor_pb2.FieldDescriptorProto


def _identifier(text: str, what: str) -> str:
    if not (isinstance(text, str) and text.isascii() and text.isidentifier()):
        raise ValueError(f"{what} must be an ASCII identifier (protobuf name), got {text!r}")
    if keyword.iskeyword(text):
        raise ValueError(f"{what} {text!r} is a Python keyword")
    return text


def check_fields(fields: Sequence[tuple[str, int]]) -> tuple[tuple[str, int], ...]:
    """Validated ``(name, size)`` pairs: identifier names, unique, sizes ints >= 1."""
    out = []
    seen = set()
    for item in fields:
        name, size = item
        if not isinstance(name, str) or not name:
            raise ValueError(f"field name must be a non-empty str, got {name!r}")
        _identifier(name, "field name")
        if name in seen:
            raise ValueError(f"duplicate field {name!r}")
        if isinstance(size, bool) or not isinstance(size, int | np.integer) or size < 1:
            raise ValueError(f"field {name!r}: size must be an int >= 1, got {size!r}")
        seen.add(name)
        out.append((name, int(size)))
    if not out:
        raise ValueError("a signal needs at least one field")
    return tuple(out)


def _file_descriptor_set(full_name: str, fields) -> bytes:
    package, _, message = full_name.rpartition(".")
    for part in full_name.split("."):
        _identifier(part, "schema name part")
    fd = descriptor_pb2.FileDescriptorProto(
        name=full_name.replace(".", "/") + ".proto", package=package, syntax="proto3"
    )
    msg = fd.message_type.add(name=message)
    for number, (name, size) in enumerate(fields, start=1):
        f = msg.field.add(name=name, number=number, type=_F.TYPE_DOUBLE)
        f.label = _F.LABEL_OPTIONAL if size == 1 else _F.LABEL_REPEATED  # proto3: packed
    fds = descriptor_pb2.FileDescriptorSet(file=[fd])
    try:  # the descriptor pool's own checks (e.g. clashing JSON names)
        descriptor_pool.DescriptorPool().Add(fd)
    except Exception as e:
        raise ValueError(f"invalid protobuf schema {full_name!r}: {e}") from e
    return fds.SerializeToString()


class SignalLayout:
    """Protobuf message type and fixed byte template of one signal channel.

    Parameters
    ----------
    full_name : str
        Full message name, e.g. ``"washout_sim.aircraft.cues"`` (package + message); also the
        MCAP schema name.
    fields : sequence of (str, int)
        Field name and size (1 = ``double``, k > 1 = packed ``repeated double`` of k values),
        in message order.

    Attributes
    ----------
    full_name : str
    fields : tuple of (str, int)
    size : int
        Values per message (sum of the sizes).
    schema : bytes
        Serialised ``FileDescriptorSet``.
    wire : Wire
        Message template; slot ``"f<i>"`` holds field ``i``'s values.
    columns : dict of str to int or numpy.ndarray
        Per slot, its columns in a row of values (what
        :class:`~washout_sim.record._chunk.MessageKind` takes).
    """

    __slots__ = ("full_name", "fields", "size", "schema", "wire", "columns", "_columns")

    def __init__(self, full_name: str, fields: Sequence[tuple[str, int]]):
        self.fields = check_fields(fields)
        self.full_name = full_name
        self.size = sum(size for _, size in self.fields)
        self.schema = _file_descriptor_set(full_name, self.fields)
        w = Wire()
        cols = []
        start = 0
        for i, (_, size) in enumerate(self.fields):
            if size == 1:
                w.double(i + 1, slot=f"f{i}")
            else:
                w.packed_doubles(i + 1, size, slot=f"f{i}")
            cols.append((f"f{i}", start, start + size))
            start += size
        self.wire = w
        self._columns = tuple(cols)
        self.columns = {s: a if b == a + 1 else np.arange(a, b) for s, a, b in cols}

    @property
    def nbytes(self) -> int:
        """Bytes of one message."""
        return len(self.wire)

    def fill(self, rec: np.ndarray, values: np.ndarray) -> None:
        """Write ``values`` (n, size) into the slots of structured records ``rec`` (n,)."""
        for slot, a, b in self._columns:
            rec[slot] = values[:, a] if b == a + 1 else values[:, a:b]

    def encode(self, values) -> bytes:
        """Messages of ``values`` (n, size) or one message of ``values`` (size,), concatenated."""
        v = np.asarray(values, dtype=np.float64)
        v = v.reshape(-1, self.size) if v.ndim != 1 or v.size == self.size else v
        if v.ndim != 2 or v.shape[1] != self.size:
            raise ValueError(f"expected {self.size} values per message, got shape {v.shape}")
        rec = np.empty(v.shape[0], dtype=self.wire.dtype())
        rec.view(np.uint8).reshape(v.shape[0], -1)[:] = np.frombuffer(self.wire.data, np.uint8)
        self.fill(rec, v)
        return rec.tobytes()

    def decode(self, data: bytes) -> dict[str, np.ndarray] | None:
        """Columns of concatenated messages that match the template exactly, else None.

        Returns
        -------
        dict of str to numpy.ndarray or None
            Per field ``(n,)`` or ``(n, k)`` float64 (copies).
        """
        size = len(self.wire)
        if len(data) % size:
            return None
        n = len(data) // size
        raw = np.frombuffer(data, dtype=np.uint8).reshape(n, size)
        const = _constant_mask(self.wire)
        template = np.frombuffer(self.wire.data, np.uint8)
        if n and not (raw[:, const] == template[const]).all():
            return None
        rec = raw.reshape(-1).view(self.wire.dtype()) if n else np.empty(0, self.wire.dtype())
        out = {}
        for (name, size_k), (slot, _, _) in zip(self.fields, self._columns, strict=True):
            col = np.array(rec[slot], dtype=np.float64)
            out[name] = col.reshape(n, size_k) if size_k > 1 else col.reshape(n)
        return out


def _constant_mask(wire: Wire) -> np.ndarray:
    mask = np.ones(len(wire), dtype=bool)
    for off, fmt in wire.slots.values():
        mask[off : off + np.dtype(fmt).itemsize] = False
    return mask


def signal_layout_from_schema(
    full_name: str, fds_bytes: bytes
) -> tuple[tuple[str, ...], tuple[bool, ...]] | None:
    """Field names and "is repeated" flags of a signal schema, or None if not a signal.

    A signal message type has only ``double`` fields (single or repeated), numbered 1..n in
    order. Array sizes are not in a descriptor: the reader takes them from the messages.
    """
    try:
        fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    except Exception:
        return None
    package, _, message = full_name.rpartition(".")
    for fd in fds.file:
        if fd.package != package:
            continue
        for m in fd.message_type:
            if m.name != message:
                continue
            names = []
            repeated = []
            for i, f in enumerate(m.field, start=1):
                if f.type != _F.TYPE_DOUBLE or f.number != i or f.HasField("oneof_index"):
                    return None
                names.append(f.name)
                repeated.append(f.label == _F.LABEL_REPEATED)
            return (tuple(names), tuple(repeated)) if names else None
    return None
