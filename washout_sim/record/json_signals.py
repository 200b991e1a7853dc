"""JSON encoding of signal messages and their embedded JSON Schemas.

A signal message is one JSON object per loop step whose fields are numbers or fixed-length
arrays of numbers, e.g. ``{"specific_force":[0.1,0.0,-9.80665],"airspeed":51.4}``. Floats are
written with ``repr`` (shortest string that round-trips exactly). JSON has no NaN or infinity:
non-finite values are written as ``null`` and the schema says so (``"type": ["number",
"null"]``); :func:`washout_sim.record.read_recording` maps ``null`` back to NaN.

The encoder precompiles one ``%``-format template per channel so that the hot path is a
``tolist()``, a finiteness check and one string format.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["SignalEncoder", "signal_schema", "EVENT_SCHEMA", "NULL_MEANS"]

#: What a ``null`` stands for in a signal message (stated in every schema).
NULL_MEANS = "null encodes a non-finite value (NaN or +-inf); readers map it to NaN"

_NUMBER = {"type": ["number", "null"]}

#: JSON Schema of the ``/events`` messages.
EVENT_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "washout_sim.Event",
    "description": "A discrete event of the run: limiter intervention, fault, park, ...",
    "type": "object",
    "properties": {
        "t_s": {"type": "number", "description": "simulation time in s from the run's start"},
        "kind": {"type": "string", "description": "event class, e.g. 'limiter.stroke'"},
        "detail": {"type": "string", "description": "free text"},
    },
    "required": ["t_s", "kind", "detail"],
    "additionalProperties": False,
}


def _check_fields(fields: Sequence[tuple[str, int]]) -> tuple[tuple[str, int], ...]:
    out = []
    seen = set()
    for item in fields:
        name, size = item
        if not isinstance(name, str) or not name:
            raise ValueError(f"field name must be a non-empty str, got {name!r}")
        if name in seen:
            raise ValueError(f"duplicate field {name!r}")
        if isinstance(size, bool) or not isinstance(size, int | np.integer) or size < 1:
            raise ValueError(f"field {name!r}: size must be an int >= 1, got {size!r}")
        seen.add(name)
        out.append((name, int(size)))
    if not out:
        raise ValueError("a signal needs at least one field")
    return tuple(out)


def signal_schema(
    title: str,
    fields: Sequence[tuple[str, int]],
    *,
    description: str = "",
    units: Mapping[str, str] | None = None,
) -> dict:
    """JSON Schema (draft 2020-12) of a signal message.

    Parameters
    ----------
    title : str
        Schema title, also used as the MCAP schema name.
    fields : sequence of (str, int)
        Field name and size; size 1 is a number, size k > 1 an array of exactly k numbers.
    description : str, optional
        Free text for the whole message.
    units : mapping of str to str, optional
        Unit (and frame) per field, written into the field's description.

    Returns
    -------
    dict
        The schema; serialise with ``json.dumps``.
    """
    fields = _check_fields(fields)
    units = dict(units or {})
    unknown = set(units) - {name for name, _ in fields}
    if unknown:
        raise ValueError(f"units given for unknown fields {sorted(unknown)}")
    props = {}
    for name, size in fields:
        if size == 1:
            prop: dict = dict(_NUMBER)
        else:
            prop = {"type": "array", "items": dict(_NUMBER), "minItems": size, "maxItems": size}
        if name in units:
            prop["description"] = units[name]
        props[name] = prop
    text = f"{description}. {NULL_MEANS}" if description else NULL_MEANS
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": text,
        "type": "object",
        "properties": props,
        "required": [name for name, _ in fields],
        "additionalProperties": False,
    }


class SignalEncoder:
    """Encoder of one signal channel's messages.

    Parameters
    ----------
    fields : sequence of (str, int)
        Field name and size, in message order.

    Attributes
    ----------
    fields : tuple of (str, int)
    size : int
        Total number of values per message (sum of the field sizes).
    """

    __slots__ = ("fields", "size", "_fast", "_slow")

    def __init__(self, fields: Sequence[tuple[str, int]]):
        self.fields = _check_fields(fields)
        self.size = sum(size for _, size in self.fields)
        parts_fast = []
        parts_slow = []
        for name, size in self.fields:
            key = json.dumps(name).replace("%", "%%")
            if size == 1:
                parts_fast.append(f"{key}:%r")
                parts_slow.append(f"{key}:%s")
            else:
                parts_fast.append(f"{key}:[{','.join(['%r'] * size)}]")
                parts_slow.append(f"{key}:[{','.join(['%s'] * size)}]")
        self._fast = "{" + ",".join(parts_fast) + "}"
        self._slow = "{" + ",".join(parts_slow) + "}"

    def encode(self, values) -> bytes:
        """Encode one message.

        Parameters
        ----------
        values : numpy.ndarray or sequence of float, shape (size,)
            All field values flattened in field order.

        Returns
        -------
        bytes
            UTF-8 JSON text.
        """
        if type(values) is np.ndarray:
            if values.dtype != np.float64:
                values = values.astype(np.float64)
            vals = values.ravel().tolist()
        else:
            vals = [float(v) for v in values]
        if len(vals) != self.size:
            raise ValueError(f"expected {self.size} values, got {len(vals)}")
        # One sum tells whether every value is finite (an overflow only takes the slow path).
        if math.isfinite(sum(vals)):
            return (self._fast % tuple(vals)).encode()
        return (self._slow % tuple(repr(v) if math.isfinite(v) else "null" for v in vals)).encode()
