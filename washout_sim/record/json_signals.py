"""JSON Schemas: the ``/events`` topic, and the signal topics of earlier recordings.

``/events`` messages are JSON objects ``{"t_s", "kind", "detail"}`` (:data:`EVENT_SCHEMA`).

Recordings written before the signal topics became protobuf
(:mod:`washout_sim.record.proto_signals`) carry each signal message as one JSON object whose
fields are numbers or fixed-length arrays of numbers, e.g.
``{"specific_force":[0.1,0.0,-9.80665],"airspeed":51.4}``, with non-finite values written as
``null``, described by :func:`signal_schema`. :func:`washout_sim.record.read_recording` still
reads them (replay inputs, recovered old files), mapping ``null`` to NaN.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .proto_signals import check_fields

__all__ = ["signal_schema", "EVENT_SCHEMA", "NULL_MEANS"]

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


def signal_schema(
    title: str,
    fields: Sequence[tuple[str, int]],
    *,
    description: str = "",
    units: Mapping[str, str] | None = None,
) -> dict:
    """JSON Schema (draft 2020-12) of a signal message in the old JSON layout.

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
    fields = check_fields(fields)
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
