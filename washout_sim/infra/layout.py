"""Named fields of a flat float64 buffer, declared once per stage.

A stage keeps its data in one flat float64 buffer (what numba hands to a kernel fastest,
and what a block of output rows is made of), but every value in it has a name.
:class:`Layout` is the one declaration of such a buffer: an ordered list of ``(name,
shape)``, where a field may itself be a layout (a sub-stage's buffer inside its stage's).
It *is* a numpy structured dtype, so everything else derives from it: the record a kernel
reads and writes by name (in a kernel ``s = flat.view(LAYOUT_RECORD)[0]`` with
``LAYOUT_RECORD = LAYOUT.record_dtype``, then ``s.pose[0]``, ``s.guard.st``; in Python
``LAYOUT.record(flat)[0]``), named views of one buffer or of a block of rows
(``LAYOUT.view(flat)["pose"]``, ``LAYOUT.rows(block)["pose"]``), a field's flat values
(``LAYOUT.part(flat, "guard")``: a sub-stage's own buffer), recorded fields and their
widths, tests. No offset is written anywhere.

Examples
--------
>>> POSE = Layout("pose", [("position", 3), ("attitude", 3), ("parked", ())])
>>> POSE.size, POSE.at("attitude"), POSE.width("attitude")
(7, 3, 3)
>>> buf = POSE.zeros()
>>> POSE.view(buf)["attitude"][:] = 1.0
>>> buf.tolist()
[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0]
>>> rows = np.zeros((4, POSE.size))
>>> POSE.rows(rows)["position"].shape
(4, 3)
>>> CAB = Layout("cab", [("time", ()), ("pose", POSE)])  # a layout inside another
>>> cab = CAB.zeros()
>>> rec = CAB.record(cab)[0]
>>> rec.pose.parked = 1.0  # by name, written through
>>> rec.pose.position[2] = -2.0
>>> cab.tolist()
[0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 1.0]
>>> CAB.part(cab, "pose").tolist()  # the sub-layout's own buffer, a view
[0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 1.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["Layout", "KernelArrays"]


def _shape(shape) -> tuple[int, ...]:
    if isinstance(shape, int | np.integer):
        return () if shape == 0 else (int(shape),)
    return tuple(int(s) for s in shape)


class Layout:
    """The named fields of one flat float64 buffer (see the module docstring).

    Parameters
    ----------
    name : str
        What the buffer is (for messages).
    fields : sequence of (str, int or tuple of int or Layout)
        Field names and shapes, in buffer order; an int ``n`` is shape ``(n,)``, ``()`` (or
        ``0``) a scalar, a :class:`Layout` a nested buffer of that layout (its record).

    Attributes
    ----------
    dtype : numpy.dtype
        The structured dtype of one buffer (float64 fields, no padding).
    record_dtype : numpy.dtype
        The same as a ``numpy.record`` dtype: fields read and written as attributes (what
        a kernel views its flat buffer as).
    size : int
        Number of float64 values in a buffer.
    names : tuple of str
    """

    def __init__(
        self, name: str, fields: Sequence[tuple[str, int | tuple[int, ...] | Layout]]
    ) -> None:
        self.name = name
        self._nested = {n: s for n, s in fields if isinstance(s, Layout)}
        self._shapes = {n: () if n in self._nested else _shape(s) for n, s in fields}
        if len(self._shapes) != len(fields):
            raise ValueError(f"layout {name!r}: a field name is repeated")
        self.dtype = np.dtype(
            [
                (n, self._nested[n].dtype) if n in self._nested else (n, np.float64, s)
                for n, s in self._shapes.items()
            ]
        )
        self.record_dtype = np.dtype((np.record, self.dtype))
        self.size = self.dtype.itemsize // 8
        self.names = tuple(self._shapes)

    def __repr__(self) -> str:
        fields = [(n, self._nested.get(n, s)) for n, s in self._shapes.items()]
        return f"Layout({self.name!r}, {fields!r})"

    def shape(self, name: str) -> tuple[int, ...]:
        """The shape of field ``name`` (``()`` for a scalar or a nested layout)."""
        return self._shapes[name]

    def nested(self, name: str) -> Layout | None:
        """The layout of field ``name`` if it is a nested buffer, else None."""
        return self._nested.get(name)

    def at(self, name: str) -> int:
        """Offset of field ``name`` in the buffer, in float64 values (for Python code that
        slices rows; a kernel reads fields by name)."""
        return self.dtype.fields[name][1] // 8

    def width(self, name: str) -> int:
        """Number of float64 values of field ``name``."""
        if name in self._nested:
            return self._nested[name].size
        return int(np.prod(self._shapes[name], dtype=np.int64))

    def slice(self, name: str) -> slice:
        """The buffer's values of field ``name``: ``flat[LAYOUT.slice(name)]``."""
        i = self.at(name)
        return slice(i, i + self.width(name))

    def widths(self, names: Sequence[str] | None = None) -> tuple[tuple[str, int], ...]:
        """``(name, width)`` of the given fields (default: all), e.g. a topic's fields."""
        return tuple((n, self.width(n)) for n in (names or self.names))

    def zeros(self) -> np.ndarray:
        """A new buffer, zero: 1-D C-contiguous float64 of :attr:`size`."""
        return np.zeros(self.size)

    def _check(self, flat: np.ndarray) -> None:
        if flat.shape != (self.size,) or flat.dtype != np.float64:
            raise ValueError(f"{self.name}: need a float64 buffer of {self.size}, got {flat.shape}")
        if not flat.flags.c_contiguous:
            raise ValueError(f"{self.name}: the buffer must be C-contiguous")

    def view(self, flat: np.ndarray) -> np.void:
        """Named views of one buffer: ``view(flat)["field"]`` is an array that shares
        ``flat``'s memory (a scalar field reads as a number; assigning to it writes
        through)."""
        self._check(flat)
        return flat.view(self.dtype)[0]

    def record(self, flat: np.ndarray) -> np.ndarray:
        """The buffer as a record array of shape ``(1,)`` (:attr:`record_dtype`), sharing
        its memory: ``record(flat)[0].field`` reads and writes by name, as a kernel does."""
        self._check(flat)
        return flat.view(self.record_dtype)

    def part(self, flat: np.ndarray, name: str) -> np.ndarray:
        """The flat values of field ``name`` of the buffer ``flat``, a view (a nested
        layout's own buffer: what its stage object keeps)."""
        self._check(flat)
        return flat[self.slice(name)]

    def rows(self, block: np.ndarray) -> np.ndarray:
        """Named views of a block of buffers, shape ``(n, size)``: ``rows(b)["field"]`` has
        shape ``(n, *field shape)`` and shares ``b``'s memory."""
        if block.ndim != 2 or block.shape[1] != self.size or block.dtype != np.float64:
            raise ValueError(f"{self.name}: need float64 rows of {self.size}, got {block.shape}")
        if not block.flags.c_contiguous:
            raise ValueError(f"{self.name}: the rows must be C-contiguous (a view, not a copy)")
        return block.view(self.dtype)[:, 0]

    def own(self, memory: np.ndarray | None) -> np.ndarray:
        """``memory`` checked as a buffer of this layout, or a new one if None: what a
        sub-stage keeps (its stage hands it ``STAGE.part(flat, name)``)."""
        if memory is None:
            return self.zeros()
        self._check(memory)
        return memory


class KernelArrays:
    """Read-only ``par``, ``st`` and ``record`` for a stage whose kernels take its record.

    A stage keeps its buffer's constants and state in ``_par`` and ``_st`` (flat views)
    and the buffer as its layout's record in ``_record`` (what its kernels take). The
    buffer may be part of a larger stage's (the platform stage's), so they are updated in
    place and never rebound -- assigning to these attributes raises.
    """

    __slots__ = ()

    par = property(lambda self: self._par, doc="The kernels' constants (flat).")
    st = property(lambda self: self._st, doc="The kernels' state (flat).")
    record = property(lambda self: self._record, doc="The buffer as the kernels' record.")
