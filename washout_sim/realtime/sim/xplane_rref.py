"""X-Plane's dataref subscription (``RREF``): ``live --input xplane`` with nothing ticked.

REFERENCE.md, "Rig and simulator wire formats" (X-Plane, dataref subscription): send
``RREF`` + a null byte + int32 frequency + int32 index + a 400-byte dataref path
(``struct`` format ``<4sxii400s``) to X-Plane's port 49000; it answers, to the address the
request came from, with ``RREF`` packets: a 5-byte header (``RREF`` + one byte), then
(int32 index, float32 value) pairs. Frequency 0 ends a subscription.

The datarefs subscribed (:data:`DATAREFS`, index = position): the sender's time
``sim/time/total_running_time_sec`` (a time stamp: answers are ordered by it), the g-loads
``sim/flightmodel/forces/g_axil``, ``g_side``, ``g_nrml``, the body rates
``sim/flightmodel/position/Prad``, ``Qrad``, ``Rrad`` (rad/s) and the attitude ``phi``,
``theta``, ``psi`` (deg). The conversion is the data output's (:mod:`.xplane`): ``f = g0
(-g_axil, g_side, -g_nrml)``, the same caveat on the signs of the axial and side loads.

A packet must carry every index once (X-Plane sends all values of one frequency together),
at most :data:`MAX_PAIRS` pairs, a finite time within +-1e9 s
(:data:`~washout_sim.realtime.packets.MAX_TIME_S`); anything else is a
:class:`~washout_sim.realtime.packets.PacketError`.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from washout_sim.maths.frames import G as G0  # standard gravity, m/s^2 (CGPM 1901)
from washout_sim.realtime.packets import MAX_TIME_S, CueSample, PacketError

__all__ = ["DATAREFS", "REQUEST", "PAIR", "subscriptions", "parse_rref_packet", "MAX_PAIRS"]

DATAREFS = (
    "sim/time/total_running_time_sec",
    "sim/flightmodel/forces/g_axil",
    "sim/flightmodel/forces/g_side",
    "sim/flightmodel/forces/g_nrml",
    "sim/flightmodel/position/Prad",
    "sim/flightmodel/position/Qrad",
    "sim/flightmodel/position/Rrad",
    "sim/flightmodel/position/phi",
    "sim/flightmodel/position/theta",
    "sim/flightmodel/position/psi",
)
REQUEST = struct.Struct("<4sxii400s")
PAIR = struct.Struct("<if")
#: Most pairs read from one answer (X-Plane packs at most a few hundred).
MAX_PAIRS = 512
#: The port X-Plane receives requests on.
XPLANE_PORT = 49000
_D = math.pi / 180.0


def subscriptions(freq_hz: int) -> list[bytes]:
    """The request packets subscribing every dataref at ``freq_hz`` (0: unsubscribe)."""
    return [REQUEST.pack(b"RREF", int(freq_hz), i, path.encode("ascii"))
            for i, path in enumerate(DATAREFS)]  # fmt: skip


def parse_rref_packet(data: bytes) -> CueSample:
    """One ``RREF`` answer -> a cue sample (module docstring).

    Raises
    ------
    PacketError
        Not an answer of whole pairs, an index missing, repeated or unknown, a time that
        is not finite or beyond +-1e9 s.
    """
    if not data.startswith(b"RREF") or len(data) < 5:
        raise PacketError(f"not an X-Plane RREF answer (starts {data[:5]!r})")
    n, rest = divmod(len(data) - 5, PAIR.size)
    if rest or not 1 <= n <= MAX_PAIRS:
        raise PacketError(f"{len(data)} bytes: an RREF answer has 5 + 8 n, 1 <= n <= "
                          f"{MAX_PAIRS}")  # fmt: skip
    v = [math.nan] * len(DATAREFS)
    seen = set()
    for k in range(n):
        idx, x = PAIR.unpack_from(data, 5 + k * PAIR.size)
        if not 0 <= idx < len(DATAREFS):
            raise PacketError(f"index {idx} was not subscribed (0..{len(DATAREFS) - 1})")
        if idx in seen:
            raise PacketError(f"index {idx} twice")
        seen.add(idx)
        v[idx] = x
    if len(seen) != len(DATAREFS):
        lack = ", ".join(DATAREFS[i] for i in range(len(DATAREFS)) if i not in seen)
        raise PacketError(f"no value for {lack}")
    t = v[0]
    if not abs(t) <= MAX_TIME_S:  # NaN included (a float32 reaches 3.4e38)
        raise PacketError(f"time {t!r} is not finite or beyond +-{MAX_TIME_S:g} s")
    g_a, g_s, g_n, p, q, r, phi, theta, psi = v[1:]
    return CueSample(t, np.array((-G0 * g_a, G0 * g_s, -G0 * g_n)), np.array((p, q, r)),
                     np.array((phi * _D, theta * _D, psi * _D)))  # fmt: skip


class Subscription:
    """The datarefs subscribed from a socket (X-Plane answers to the address they came
    from): requested at once, ended by :meth:`end` (frequency 0).

    Parameters
    ----------
    sock : socket.socket
        The bound socket ``live`` listens on.
    url : str
        ``udp://HOST:PORT`` of X-Plane (its port is 49000 unless changed).
    rate_hz : float
        Answers per second asked for (whole, 1..999).

    Raises
    ------
    ConfigError
        A bad address, or one the request cannot be sent to.
    """

    def __init__(self, sock, url: str, rate_hz: float, key: str = "input.subscribe") -> None:
        from washout_sim.infra.config_error import ConfigError
        from washout_sim.realtime.udp import parse_udp_url

        host, port = parse_udp_url(url, key)
        self.sock, self.addr = sock, (host, port)
        self.freq = max(1, min(999, round(rate_hz)))
        try:
            for pkt in subscriptions(self.freq):
                sock.sendto(pkt, self.addr)
        except OSError as exc:
            raise ConfigError(f"{url}: cannot send the subscription: {exc.strerror or exc}",
                              key=key) from None  # fmt: skip

    def end(self) -> None:
        """Unsubscribe (what is lost is X-Plane sending on: never an error here)."""
        try:
            for pkt in subscriptions(0):
                self.sock.sendto(pkt, self.addr)
        except OSError:
            pass
