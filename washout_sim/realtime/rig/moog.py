"""``--send-format moog``: the MOOG 6DOF2000E command packet and its command sequence.

REFERENCE.md, "Rig and simulator wire formats" (Moog 6DOF2000E command packet): UDP,
big-endian, 32 bytes (``struct`` format ``>I6fI``):

====== ========= ====================================================================
offset type      meaning
====== ========= ====================================================================
0      uint32    motion command word (:data:`WORDS`)
4      6 x f32   DOF mode: roll, pitch (rad), heave, surge (m), yaw (rad), lateral (m);
                 length mode: the six actuators, m
28     uint32    spare, 0
====== ========= ====================================================================

Our side of the values: in DOF mode the pose's displacement from neutral, in {B}'s axes
(surge x forward, lateral y right, heave z down, as the drivers name them) and our Euler
angles; in length mode each leg's extension above the bottom of its stroke,
``l_i - min_length_m``, legs in our order l1..l6 (which physical actuator each is, and
where the rig counts its lengths from, must be checked against the rig's manual: the
reference lists the packet, not these conventions).

The sequence (:class:`MoogSequence`), one command word per packet at the rig's rate
(``rate=``, default 60 Hz, the usual host rate; the loop's steps are decimated to it):
``DOF_MODE`` or ``LENGTH_MODE`` once, then ``ENGAGE`` at neutral until the rig reports
itself engaged, then ``NEW_POSITION`` with each command; at the end (the loop has parked
the platform at neutral) ``PARK`` until the rig reports idle, then ``DISABLE`` once. A
fault reported by the rig stops ``NEW_POSITION``: ``PARK`` from then on. With
``feedback=off`` (a bench without a rig answering) ``ENGAGE`` is sent once and ``PARK``
for one second.

The rig's feedback arrives on the socket the commands leave from (connected: the kernel
takes datagrams from the rig's address only). Its first 32-bit word (big-endian) carries
the encoded machine state in its low four bits; the codes read here are those open
drivers use (1 idle, 3 engaged, 8-10 the three fault levels, as in UniJoy's MBC
interface); verify them against the vendor's manual before relying on them.
"""

from __future__ import annotations

import math
import struct

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import Command, PacketError

__all__ = [
    "PACKET",
    "WORDS",
    "DISABLE",
    "PARK",
    "ENGAGE",
    "LENGTH_MODE",
    "DOF_MODE",
    "RESET",
    "NEW_POSITION",
    "MoogSequence",
    "MoogEncoder",
    "moog_encoder",
    "decode_moog",
    "parse_feedback",
    "OPTIONS",
]

PACKET = struct.Struct(">I6fI")
# Command words (REFERENCE.md, Moog 6DOF2000E)
DISABLE, PARK, ENGAGE, LENGTH_MODE = 220, 210, 180, 172
DOF_MODE, RESET, NEW_POSITION = 170, 160, 130
WORDS = {DISABLE: "DISABLE", PARK: "PARK", ENGAGE: "ENGAGE", LENGTH_MODE: "LENGTH_MODE",
         DOF_MODE: "DOF_MODE", RESET: "RESET", NEW_POSITION: "NEW_POSITION"}  # fmt: skip
#: Encoded machine states (module docstring: as open drivers read them).
STATE_IDLE, STATE_ENGAGED = 1, 3
STATE_FAULTS = frozenset((8, 9, 10))
_STATE_NAMES = {1: "idle", 3: "engaged", 8: "fault 1", 9: "fault 2", 10: "fault 3"}
OPTIONS = ("mode", "rate", "feedback")
#: Longest feedback datagram read, bytes (the rig's answer is a few dozen).
MAX_FEEDBACK = 1024
#: Longest wait for the rig to report idle after PARK, s (a park takes a few seconds).
MAX_PARK_S = 30.0
_FLOAT32_MAX = 3.4028234663852886e38


def state_name(state: int) -> str:
    """A machine state code as words."""
    return _STATE_NAMES.get(state, f"state {state}")


def parse_feedback(data: bytes) -> int:
    """The encoded machine state of a feedback datagram (module docstring).

    Raises
    ------
    PacketError
        Shorter than one word, or longer than :data:`MAX_FEEDBACK`.
    """
    if not 4 <= len(data) <= MAX_FEEDBACK:
        raise PacketError(f"{len(data)} bytes: a feedback packet has 4..{MAX_FEEDBACK}")
    return int.from_bytes(data[:4], "big") & 0x0F


def decode_moog(data: bytes) -> tuple[int, tuple[float, ...], int]:
    """``(command word, six values, spare)`` of a command packet.

    Raises
    ------
    PacketError
        Not 32 bytes, or a command word not in :data:`WORDS`.
    """
    if len(data) != PACKET.size:
        raise PacketError(f"{len(data)} bytes, a MOOG command packet has {PACKET.size}")
    word, *vals, spare = PACKET.unpack(data)
    if word not in WORDS:
        raise PacketError(f"command word {word} is none of {sorted(WORDS)}")
    return word, tuple(vals), spare


class MoogSequence:
    """The host's side of the command sequence (module docstring), one word per packet.

    Parameters
    ----------
    mode_word : int
        :data:`DOF_MODE` or :data:`LENGTH_MODE`.
    feedback : bool
        Wait for the rig's reported state (True), or run open loop.
    """

    def __init__(self, mode_word: int, feedback: bool) -> None:
        self.mode_word, self.feedback = mode_word, feedback
        self.phase = "mode"
        #: The last machine state the rig reported, or None.
        self.state: int | None = None
        #: Why the sequence left the run: the rig's fault, or None.
        self.fault: str | None = None
        #: A NEW_POSITION was sent.
        self.ran = False

    def report(self, state: int) -> None:
        """The rig reported ``state``."""
        self.state = state
        if state in STATE_FAULTS and self.fault is None:
            self.fault = f"the rig reported {state_name(state)}"
            if self.phase in ("mode", "engage", "run"):
                self.phase = "park"

    def word(self) -> int | None:
        """The command word of the next packet (None: nothing more to send)."""
        p = self.phase
        if p == "mode":
            self.phase = "engage"
            return self.mode_word
        if p == "engage":
            if not self.feedback or self.state == STATE_ENGAGED:
                self.phase = "run"
                self.ran = self.feedback
                return NEW_POSITION if self.feedback else ENGAGE
            return ENGAGE
        if p == "run":
            self.ran = True
            return NEW_POSITION
        if p == "park":
            return PARK
        if p == "disable":
            self.phase = "done"
            return DISABLE
        return None

    def finish(self) -> None:
        """The loop is over: park from now on."""
        if self.phase not in ("disable", "done"):
            self.phase = "park"

    def parked(self) -> None:
        """The park is over (the rig reported idle, or the wait ended): DISABLE next."""
        if self.phase == "park":
            self.phase = "disable"


def _f32(v: float) -> float:
    """A finite value within float32's range (``struct`` refuses larger ones)."""
    return -_FLOAT32_MAX if v < -_FLOAT32_MAX else _FLOAT32_MAX if v > _FLOAT32_MAX else v


class MoogEncoder:
    """Commands -> MOOG packets, through :class:`MoogSequence`.

    Parameters
    ----------
    length_mode : bool
    feedback : bool
    geometry : washout_sim.platform.PlatformGeometry
    rate_hz : float
        The rig's packet rate (for the park at the end).
    """

    max_bytes = PACKET.size

    def __init__(self, length_mode: bool, feedback: bool, geometry, rate_hz: float) -> None:
        self.length_mode = length_mode
        self.seq = MoogSequence(LENGTH_MODE if length_mode else DOF_MODE, feedback)
        self.rate_hz = rate_hz
        self._h = float(geometry.neutral_height_m)
        self._lmin = float(geometry.min_length_m)
        self._neutral = self._values_of(geometry.neutral_lengths_m.tolist(),
                                        geometry.neutral_pose.tolist())  # fmt: skip
        self._last = list(self._neutral)
        self.malformed_feedback = 0
        self.feedback_packets = 0

    def _values_of(self, lengths, pose) -> list[float]:
        if self.length_mode:
            return [v - self._lmin for v in lengths]
        x, y, z, roll, pitch, yaw = pose
        return [roll, pitch, z + self._h, x, yaw, y]

    def values(self, c: Command) -> list[float]:
        """The six float values of command ``c`` in the rig's order (module docstring);
        a non-finite one repeats the last sent."""
        v = self._values_of(c.lengths_m, c.pose)
        out = self._last
        for i in range(6):
            if math.isfinite(v[i]):
                out[i] = _f32(v[i])
        return out

    def encode(self, c: Command) -> bytes | None:
        """The next packet of the sequence, with command ``c``'s values when it is a
        ``NEW_POSITION`` (neutral otherwise); None when the sequence is done."""
        word = self.seq.word()
        if word is None:
            return None
        v = self.values(c) if word == NEW_POSITION else self._neutral
        return PACKET.pack(word, *v, 0)

    def feedback(self, data: bytes) -> None:
        """A datagram from the rig."""
        try:
            state = parse_feedback(data)
        except PacketError:
            self.malformed_feedback += 1
            return
        self.feedback_packets += 1
        self.seq.report(state)

    def closing(self):
        """The packets after the loop: ``PARK`` until idle (at most :data:`MAX_PARK_S`; one
        second open loop, or if the rig never answered), then ``DISABLE``; each yielded at
        the rig's rate."""
        self.seq.finish()
        # a rig that never answered will not report idle either: one second, as open loop
        wait = MAX_PARK_S if self.seq.feedback and self.seq.state is not None else 1.0
        n_max = round(wait * self.rate_hz)
        for _ in range(n_max):
            if self.seq.feedback and self.seq.state == STATE_IDLE:
                break
            yield PACKET.pack(PARK, *self._neutral, 0)
        self.seq.parked()
        word = self.seq.word()
        if word is not None:
            yield PACKET.pack(word, *self._neutral, 0)

    def failure(self) -> str | None:
        """What went wrong on the rig's side, or None."""
        if self.seq.fault is not None:
            return f"--send: {self.seq.fault}"
        if self.seq.feedback and not self.seq.ran:
            st = "none" if self.seq.state is None else state_name(self.seq.state)
            return ("--send: the rig never reported itself engaged: no NEW_POSITION was sent "
                    f"(last state: {st})")  # fmt: skip
        return None

    def notes(self) -> str:
        """One summary line."""
        st = "none" if self.seq.state is None else state_name(self.seq.state)
        return (f"moog: {self.feedback_packets} feedback packets ({self.malformed_feedback} "
                f"malformed), last state {st}")  # fmt: skip


def moog_encoder(spec, template: str | None, geometry, rate_hz: float) -> MoogEncoder:
    """The encoder of ``--send-format moog[:options]`` (module docstring)."""
    spec.check_unknown(OPTIONS)
    if template is not None:
        raise ConfigError("only with --send-format text or flypt", key="--template")
    mode = spec.text("mode", "dof", ("dof", "length"))
    fb = spec.text("feedback", "on", ("on", "off")) == "on"
    return MoogEncoder(mode == "length", fb, geometry, rate_hz)
