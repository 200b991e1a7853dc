"""``live --input flightgear``: FlightGear's generic protocol, with the shipped protocol file.

REFERENCE.md, "Rig and simulator wire formats" (FlightGear generic protocol): an XML file
in FlightGear's ``Protocol/`` folder lists ``<chunk>``s (property, type, printf format)
inside ``<generic><output>``; FlightGear is started with
``--generic=socket,out,RATE,HOST,PORT,udp,NAME``. The shipped file is
``aircraft_scenarios/washout-sim-flightgear.xml`` (:data:`PROTOCOL_FILE`); copy it into
``Protocol/`` and run::

    fgfs --generic=socket,out,120,127.0.0.1,5139,udp,washout-sim-flightgear

Each datagram is one line (``<line_separator>newline``), the chunks joined by ``,`` (a
literal separator: FlightGear takes ``newline``, ``tab``, ``space``, ... by name and any
other text as itself), in :data:`CHUNKS` order:

* ``/sim/time/elapsed-sec``: the sender's time, s (finite, strictly increasing);
* ``/accelerations/pilot/{x,y,z}-accel-fps_sec``: the specific force at the pilot's
  eyepoint, body axes (x forward, y right, z down; about -32.17 ft/s^2 in level flight), in
  ft/s^2, converted with 0.3048 m/ft;
* ``/orientation/{roll,pitch,yaw}-rate-degps``: FlightGear's Euler angle rates
  (``FGInterface`` ties them to ``get_Phi_dot_degps`` ..., not the body rates), converted to
  body rates with the attitude: ``p = phi' - psi' sin(theta)``, ``q = theta' cos(phi) +
  psi' cos(theta) sin(phi)``, ``r = -theta' sin(phi) + psi' cos(theta) cos(phi)``;
* ``/orientation/{roll,pitch,heading}-deg``: the attitude.

The boundary: at most :data:`MAX_BYTES` bytes, ASCII, exactly ten numbers in printf's
forms (``-12.5``, ``1e-3``; ``nan`` and ``inf`` as printf writes them: a non-finite cue is
kept, a fault that parks) of at most ``MAX_NUMBER_CHARS`` (32) characters, nothing else:
``1_0``, ``0x1p3``, spaces around or inside a number are refused; the time finite and
within ``MAX_TIME_S`` (+-1e9 s), as for ``--input csv`` (:mod:`washout_sim.realtime.packets`).
The sender and the time stamp's order then pass the intake like every input's
(:mod:`washout_sim.realtime.intake`).
"""

from __future__ import annotations

import math
import re

import numpy as np

from washout_sim.realtime.packets import FT_M, MAX_NUMBER_CHARS, MAX_TIME_S, CueSample, PacketError

__all__ = ["parse_flightgear_packet", "CHUNKS", "PROTOCOL_FILE", "MAX_BYTES"]

PROTOCOL_FILE = "washout-sim-flightgear.xml"
CHUNKS = (
    "/sim/time/elapsed-sec",
    "/accelerations/pilot/x-accel-fps_sec",
    "/accelerations/pilot/y-accel-fps_sec",
    "/accelerations/pilot/z-accel-fps_sec",
    "/orientation/roll-rate-degps",
    "/orientation/pitch-rate-degps",
    "/orientation/yaw-rate-degps",
    "/orientation/roll-deg",
    "/orientation/pitch-deg",
    "/orientation/heading-deg",
)
#: Longest datagram, bytes: ten printf numbers are a few hundred at most.
MAX_BYTES = 1024
_NUMBER = re.compile(rb"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|[-+]?(?:nan|inf)",
                     re.IGNORECASE)  # fmt: skip
_D = math.pi / 180.0


def parse_flightgear_packet(data: bytes) -> CueSample:
    """One line of the shipped generic protocol -> a cue sample (module docstring).

    Raises
    ------
    PacketError
        Too long, not ten strict numbers, a time that is not finite or beyond
        :data:`~washout_sim.realtime.packets.MAX_TIME_S`.
    """
    if len(data) > MAX_BYTES:
        raise PacketError(f"{len(data)} bytes, more than {MAX_BYTES}")
    line = data[:-1] if data.endswith(b"\n") else data
    if line.endswith(b"\r"):
        line = line[:-1]
    cells = line.split(b",")
    if len(cells) != len(CHUNKS):
        raise PacketError(f"{len(cells)} values, the protocol {PROTOCOL_FILE} sends "
                          f"{len(CHUNKS)}")  # fmt: skip
    v = []
    for i, c in enumerate(cells):
        if len(c) > MAX_NUMBER_CHARS:
            raise PacketError(f"value {i + 1} ({CHUNKS[i]}): {len(c)} characters, more than "
                              f"{MAX_NUMBER_CHARS}")  # fmt: skip
        if _NUMBER.fullmatch(c) is None:
            raise PacketError(f"value {i + 1} ({CHUNKS[i]}): {c[:24]!r} is not a number")
        v.append(float(c))
    t = v[0]
    if not abs(t) <= MAX_TIME_S:  # NaN included
        raise PacketError(f"time {t!r} is not finite or beyond +-{MAX_TIME_S:g} s")
    phi, theta, psi = v[7] * _D, v[8] * _D, v[9] * _D
    dphi, dtheta, dpsi = v[4] * _D, v[5] * _D, v[6] * _D
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    w = (dphi - dpsi * st, dtheta * cp + dpsi * ct * sp, -dtheta * sp + dpsi * ct * cp)
    f = np.array(v[1:4], dtype=float) * FT_M
    return CueSample(t, f, np.array(w, dtype=float), np.array((phi, theta, psi), dtype=float))
