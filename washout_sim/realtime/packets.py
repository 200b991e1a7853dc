"""What goes over the wire: actuator commands out (binary or text), aircraft cues in.

Binary command packet, little-endian, 116 bytes (``struct`` format ``<4sHHId6d6d``):

====== ======== =====================================================================
offset type     meaning
====== ======== =====================================================================
0      4 bytes  magic ``b"WSIM"``
4      uint16   version, 1
6      uint16   flags: bit 0 parked, bit 1 limited (limiter scale < 1, not parked), bit 2
                fault (not set by the park that ends a run normally)
8      uint32   sequence number, 0 for the first packet, +1 per step (wraps at 2^32)
12     float64  simulation time of the step, s
20     6 x f64  commanded leg lengths l1..l6 after the safety guard, m
68     6 x f64  commanded pose after the limiter: x, y, z of p_BP_B (m, {B}, z down,
                neutral at z = -neutral_height), roll, pitch, yaw (rad)
====== ======== =====================================================================

Text packets follow a template (:mod:`washout_sim.realtime.template`).
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass

import numpy as np

__all__ = [
    "MAGIC",
    "VERSION",
    "COMMAND",
    "PARKED",
    "LIMITED",
    "FAULT",
    "Command",
    "command_of",
    "encode_binary",
    "decode_binary",
    "CueSample",
    "parse_csv_packet",
    "parse_jsbsim_packet",
    "PacketError",
    "MAX_NUMBER_CHARS",
    "MAX_TIME_S",
    "HeaderPacket",
    "JSBSIM_PROPERTIES",
]

MAGIC = b"WSIM"
VERSION = 1
COMMAND = struct.Struct("<4sHHId6d6d")
PARKED, LIMITED, FAULT = 1, 2, 4


@dataclass(frozen=True)
class Command:
    """One step's command to the rig.

    Attributes
    ----------
    seq : int
    t_s : float
        Simulation time, s.
    lengths_m : tuple of 6 float
        Commanded leg lengths after the guard, m.
    pose : tuple of 6 float
        Commanded pose after the limiter (x, y, z in m, roll, pitch, yaw in rad).
    flags : int
        :data:`PARKED` | :data:`LIMITED` | :data:`FAULT`.
    """

    seq: int
    t_s: float
    lengths_m: tuple
    pose: tuple
    flags: int


def command_of(blk, k: int, seq: int, t_s: float, fault: bool) -> Command:
    """The command of row ``k`` of a :class:`~washout_sim.run.loop.MotionBlock`."""
    s = blk.stage[k]
    # while parked the limiter's scale is 0 by definition: no intervention (stage docs)
    limited = s["scale"] < 1.0 and not s["parked"]
    flags = (PARKED if s["parked"] else 0) | (LIMITED if limited else 0)
    flags |= FAULT if fault else 0
    pose = (*s["limited_position"].tolist(), *s["limited_attitude"].tolist())
    return Command(seq, t_s, tuple(s["commanded_length"].tolist()), pose, flags)


def encode_binary(c: Command) -> bytes:
    """The binary packet of a command (module docstring)."""
    return COMMAND.pack(MAGIC, VERSION, c.flags, c.seq & 0xFFFFFFFF, c.t_s, *c.lengths_m, *c.pose)


def decode_binary(data: bytes) -> Command:
    """Parse a binary packet; :class:`PacketError` if it is not one of ours."""
    if len(data) != COMMAND.size:
        raise PacketError(f"{len(data)} bytes, a command packet has {COMMAND.size}")
    magic, version, flags, seq, t, *rest = COMMAND.unpack(data)
    if magic != MAGIC or version != VERSION:
        raise PacketError(f"magic {magic!r} version {version}, expected {MAGIC!r} {VERSION}")
    return Command(seq, t, tuple(rest[0:6]), tuple(rest[6:12]), flags)


class PacketError(ValueError):
    """A packet that is not what its format says (counted and dropped)."""


class HeaderPacket(PacketError):
    """A header the sender sends before its data (JSBSim's ``<LABELS>``): not malformed."""


@dataclass(frozen=True)
class CueSample:
    """One sample of aircraft cues from a packet.

    Attributes
    ----------
    t_s : float
        The sender's simulation time, s (orders the packets).
    f_A : numpy.ndarray, shape ``(3,)``
        Specific force at the pilot's head, body FRD, m/s^2.
    w_A : numpy.ndarray, shape ``(3,)``
        Body rates, rad/s.
    attitude : numpy.ndarray, shape ``(3,)``
        Roll, pitch, yaw, rad (NaN when the packet has none).
    """

    t_s: float
    f_A: np.ndarray
    w_A: np.ndarray
    attitude: np.ndarray


_MAX_PACKET_CHARS = 4096
#: The longest number a cue packet may hold, characters (a float64 needs 24 at most:
#: ``-2.2250738585072014e-308``; JSBSim sends about 7 significant digits).
MAX_NUMBER_CHARS = 32
#: The largest time stamp, s (about 32 years: beyond any simulation's clock; float64 still
#: resolves 0.2 microseconds there). Anything larger, or non-finite, is malformed.
MAX_TIME_S = 1e9
#: A number: a decimal float (``1``, ``-0.5``, ``.5``, ``1e-3``) or ``nan`` / ``inf`` /
#: ``infinity`` with a sign, any case (a host's fault: parks, as in ``replay``). Not what
#: else Python's ``float`` reads: ``1_0``, full-width digits, surrounding junk.
_NUMBER = re.compile(r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
                     re.IGNORECASE)  # fmt: skip


def _numbers(data: bytes, sep: str) -> list[float]:
    if len(data) > _MAX_PACKET_CHARS:
        raise PacketError(f"{len(data)} bytes, more than {_MAX_PACKET_CHARS}")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise PacketError("not ASCII text") from None
    out = []
    for i, token in enumerate(text.strip(" \t\r\n").split(sep)):
        c = token.strip(" \t")
        if len(c) > MAX_NUMBER_CHARS:
            raise PacketError(f"value {i + 1}: {len(c)} characters, more than {MAX_NUMBER_CHARS}")
        if not _NUMBER.fullmatch(c):
            raise PacketError(f"value {i + 1}: {c[:MAX_NUMBER_CHARS]!r} is not a number")
        out.append(float(c))
    return out


def _sample(t: float, f, w, att) -> CueSample:
    if not abs(t) <= MAX_TIME_S:  # NaN included
        raise PacketError(f"time {t!r} is not finite or beyond +-{MAX_TIME_S:g} s")
    return CueSample(t, np.array(f, dtype=float), np.array(w, dtype=float),
                     np.array(att, dtype=float))  # fmt: skip


def parse_csv_packet(data: bytes) -> CueSample:
    """One CSV line ``t,f_x,f_y,f_z,p,q,r[,roll,pitch,yaw]`` (the columns of ``replay``'s
    CSV in that order; SI units, body FRD, f = a - g). Non-finite cues are kept: they are a
    fault of the host and park the platform, as in ``replay``."""
    v = _numbers(data, ",")
    if len(v) not in (7, 10):
        raise PacketError(f"{len(v)} values, expected 7 (t,f_x,f_y,f_z,p,q,r) or 10 (+attitude)")
    att = v[7:10] if len(v) == 10 else [math.nan] * 3
    return _sample(v[0], v[1:4], v[4:7], att)


#: Properties of the shipped output directive (``aircraft_scenarios/jsbsim-output-live.xml``),
#: in the order JSBSim sends them after its time column.
JSBSIM_PROPERTIES = (
    "accelerations/a-pilot-x-ft_sec2",
    "accelerations/a-pilot-y-ft_sec2",
    "accelerations/a-pilot-z-ft_sec2",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
)
FT_M = 0.3048  # international foot, m (exact by definition)


def parse_jsbsim_packet(data: bytes) -> CueSample:
    """One datagram of JSBSim's socket output with the shipped output directive.

    JSBSim sends comma-separated values, simulation time first, then the properties in
    the directive's order (:data:`JSBSIM_PROPERTIES`). Its ``a-pilot`` values are the
    specific force at the eyepoint, body FRD, in ft/s^2: converted to m/s^2. Header
    datagram (``<LABELS>``, the column names, sent once at the start) is a
    :class:`HeaderPacket`: skipped. Values come with about 7 significant digits (JSBSim's
    socket output formats them so).
    """
    if data.startswith(b"<LABELS>"):
        raise HeaderPacket("JSBSim's <LABELS> header")
    v = _numbers(data, ",")
    if len(v) != 1 + len(JSBSIM_PROPERTIES):
        raise PacketError(f"{len(v)} values, expected {1 + len(JSBSIM_PROPERTIES)}")
    return _sample(v[0], [x * FT_M for x in v[1:4]], v[4:7], v[7:10])
