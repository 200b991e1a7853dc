"""What a refused packet looks like: a hint naming the ``--input`` it would fit."""

from __future__ import annotations

__all__ = ["looks_like"]


def looks_like(data: bytes) -> str | None:
    """The ``--input`` a packet seems to be for (``xplane``, ``jsbsim``, ``flightgear``,
    ``csv``), or None. A guess for the message, never for parsing."""
    if data.startswith((b"DATA", b"RREF")):
        return "xplane"
    if data.startswith(b"<LABELS>"):
        return "jsbsim"
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        return None
    n = text.count(",") + 1
    if n == 10 and not text.endswith(","):
        return "flightgear or csv (with attitude)"
    if n == 7:
        return "csv"
    return None
