"""Named fields of a flat float64 buffer, declared once per stage.

A stage's compiled kernels work on flat float64 arrays (what numba handles fastest), but
every value in them has a name. :class:`Layout` is the one declaration of such a buffer:
an ordered list of ``(name, shape)``; it *is* a numpy structured dtype, so everything
else derives from it -- kernel offsets (``LAYOUT.at("pose")``, read by numba as a
compile-time constant), named views of one buffer or of a block of rows
(``LAYOUT.view(flat)["pose"]``, ``LAYOUT.rows(block)["pose"]``), recorded fields and
their widths, tests. No offset is written twice.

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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["Layout"]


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
    fields : sequence of (str, int or tuple of int)
        Field names and shapes, in buffer order; an int ``n`` is shape ``(n,)``, ``()`` (or
        ``0``) a scalar.

    Attributes
    ----------
    dtype : numpy.dtype
        The structured dtype of one buffer (float64 fields, no padding).
    size : int
        Number of float64 values in a buffer.
    names : tuple of str
    """

    def __init__(self, name: str, fields: Sequence[tuple[str, int | tuple[int, ...]]]) -> None:
        self.name = name
        self._shapes = {n: _shape(s) for n, s in fields}
        if len(self._shapes) != len(fields):
            raise ValueError(f"layout {name!r}: a field name is repeated")
        self.dtype = np.dtype([(n, np.float64, s) for n, s in self._shapes.items()])
        self.size = self.dtype.itemsize // 8
        self.names = tuple(self._shapes)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {list(self._shapes.items())!r})"

    def shape(self, name: str) -> tuple[int, ...]:
        """The shape of field ``name``."""
        return self._shapes[name]

    def at(self, name: str) -> int:
        """Offset of field ``name`` in the buffer, in float64 values."""
        return self.dtype.fields[name][1] // 8

    def width(self, name: str) -> int:
        """Number of float64 values of field ``name``."""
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

    def view(self, flat: np.ndarray) -> np.void:
        """Named views of one buffer: ``view(flat)["field"]`` is an array that shares
        ``flat``'s memory (a scalar field reads as a number; assigning to it writes
        through)."""
        if flat.shape != (self.size,) or flat.dtype != np.float64:
            raise ValueError(f"{self.name}: need a float64 buffer of {self.size}, got {flat.shape}")
        return flat.view(self.dtype)[0]

    def rows(self, block: np.ndarray) -> np.ndarray:
        """Named views of a block of buffers, shape ``(n, size)``: ``rows(b)["field"]`` has
        shape ``(n, *field shape)`` and shares ``b``'s memory."""
        if block.ndim != 2 or block.shape[1] != self.size or block.dtype != np.float64:
            raise ValueError(f"{self.name}: need float64 rows of {self.size}, got {block.shape}")
        if not block.flags.c_contiguous:
            raise ValueError(f"{self.name}: the rows must be C-contiguous (a view, not a copy)")
        return block.view(self.dtype)[:, 0]


class KernelArrays:
    """Read-only ``par``, ``st`` and ``kernel_args`` for a stage whose kernels take them.

    A stage keeps its kernels' arrays in ``_par``, ``_st`` and ``_kernel_args``; a fused
    loop holds on to them (by address: :class:`washout_sim.infra.jit.ArrayPack`), so they are
    updated in place and never rebound -- assigning to these attributes raises.
    """

    __slots__ = ()

    par = property(lambda self: self._par, doc="The kernels' constants.")
    st = property(lambda self: self._st, doc="The kernels' state.")
    kernel_args = property(
        lambda self: self._kernel_args, doc="The kernels' leading arrays, in order."
    )
