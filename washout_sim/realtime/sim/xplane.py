"""``live --input xplane``: X-Plane 11/12's UDP data output.

REFERENCE.md, "Rig and simulator wire formats" (X-Plane UDP data output): little-endian;
a 5-byte header ``DATA`` + one byte, then 36-byte records of an int32 data-set index and
8 float32 (-999 = unused). In X-Plane's "Data Output" screen tick "Network via UDP" for:

===== ============================ ==============================================
index data set                     values read (position in the record, 0-based)
===== ============================ ==============================================
4     Mach, VVI, g-loads           g normal (4), g axial (5), g side (6)
16    angular velocities           Q (0), P (1), R (2), rad/s
17    pitch, roll, headings        pitch (0), roll (1), true heading (2), deg
===== ============================ ==============================================

and send them to ``live --listen``'s address (or let ``live`` subscribe to the datarefs,
:mod:`.xplane_rref`: nothing to tick). The conversion, body FRD, SI:

* specific force ``f = g0 (-g_axial, g_side, -g_normal)`` with ``g0 = 9.80665 m/s^2``:
  a g-load is the specific force in units of g, so level flight (``g_normal = 1``) is
  ``f = (0, 0, -g0)``. The reference leaves the signs of the axial and side loads open
  ("check them against a known manoeuvre"); these are the ones an open flight-stack
  bridge reads X-Plane's accelerometer with (PX4's X-Plane simulator module: x = -g_axil
  g, y = +g_side g, z = -g_nrml g, body FRD): X-Plane's axial load is positive aft.
  Check them on a take-off roll (f_x > 0) and a skid before a rig relies on them. X-Plane
  reports the loads at the aircraft's centre of gravity: the head's lever arm is not
  added.
* body rates ``w = (P, Q, R)`` (note X-Plane's record order Q, P, R), rad/s;
* attitude ``(roll, pitch, heading)`` in rad.

The data output carries no time stamp: a packet's time is when it was parsed (the
monotonic clock, strictly increasing; arrival order is the order). The boundary:
the length must be 5 + 36 n (n <= :data:`MAX_RECORDS`), each index at most once, the
three indices present, the values read not -999; anything else is a
:class:`~washout_sim.realtime.packets.PacketError` naming it. Non-finite cues are kept (a
fault of the host: the platform parks, as with ``--input csv``).
"""

from __future__ import annotations

import math
import struct
import time

from washout_sim.maths.frames import G as G0  # standard gravity, m/s^2 (CGPM 1901)
from washout_sim.realtime.packets import CueSample, PacketError

__all__ = ["parse_xplane", "parse_xplane_packet", "MAX_RECORDS", "RECORD", "G0"]

RECORD = struct.Struct("<i8f")
#: Most records in one datagram: X-Plane 11/12 have fewer than 200 data sets.
MAX_RECORDS = 200
_UNUSED = -999.0
_NEED = {4: "Mach, VVI, g-loads", 16: "angular velocities", 17: "pitch, roll, headings"}
_D = math.pi / 180.0
_last_t = [0.0]


def _clock() -> float:
    """Strictly increasing seconds (two packets parsed in one clock tick still order)."""
    t = time.monotonic()
    if t <= _last_t[0]:
        t = math.nextafter(_last_t[0], math.inf)
    _last_t[0] = t
    return t


def parse_xplane_packet(data: bytes) -> CueSample:
    """One X-Plane ``DATA`` datagram -> a cue sample (module docstring).

    Raises
    ------
    PacketError
        Not a ``DATA`` packet of whole records, a repeated index, a data set missing, an
        unused (-999) value where one is read.
    """
    if not data.startswith(b"DATA"):
        raise PacketError(f"not an X-Plane DATA packet (starts {data[:5]!r})")
    n, rest = divmod(len(data) - 5, RECORD.size)
    if len(data) < 5 or rest or not 1 <= n <= MAX_RECORDS:
        raise PacketError(f"{len(data)} bytes: an X-Plane DATA packet has 5 + 36 n, "
                          f"1 <= n <= {MAX_RECORDS}")  # fmt: skip
    rec: dict[int, tuple] = {}
    for k in range(n):
        idx, *v = RECORD.unpack_from(data, 5 + k * RECORD.size)
        if idx in rec:
            raise PacketError(f"data set {idx} twice")
        rec[idx] = v
    missing = [i for i in _NEED if i not in rec]
    if missing:
        what = ", ".join(f"{i} ({_NEED[i]})" for i in missing)
        raise PacketError(f"no data set {what}: tick it in X-Plane's Data Output")
    g_n, g_a, g_s = rec[4][4], rec[4][5], rec[4][6]
    q, p, r = rec[16][0:3]
    pitch, roll, hdg = rec[17][0:3]
    vals = (g_n, g_a, g_s, q, p, r, pitch, roll, hdg)
    if _UNUSED in vals:
        raise PacketError("a value read is -999 (unused)")
    return CueSample(
        _clock(),
        _vec(-G0 * g_a, G0 * g_s, -G0 * g_n),
        _vec(p, q, r),
        _vec(roll * _D, pitch * _D, hdg * _D),
    )


def parse_xplane(data: bytes) -> CueSample:
    """``--input xplane``: a ``DATA`` packet, or an ``RREF`` answer to the dataref
    subscription (:mod:`.xplane_rref`; use one or the other: the data output's packets
    carry no time stamp, the answers carry X-Plane's)."""
    if data.startswith(b"RREF"):
        from washout_sim.realtime.sim.xplane_rref import parse_rref_packet

        return parse_rref_packet(data)
    return parse_xplane_packet(data)


def _vec(a: float, b: float, c: float):
    import numpy as np

    return np.array((a, b, c), dtype=float)
