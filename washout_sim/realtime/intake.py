"""What ``live`` lets in from the network: which sender, which time stamps.

``live`` listens on a UDP port that anyone who can reach it may send to. Before a datagram
moves the platform it passes, in this order:

1. **The sender** (:class:`SenderGate`). With ``--allow-from HOST[:PORT]`` only those
   addresses may send. Without it, a listener on a non-loopback address pins the host of
   the first sender whose sample is accepted (any port of that host: a restarted simulator
   sends from a new one). Of the admitted senders, one at a time drives the platform (the
   *active* sender); another one is admitted only once the active one has had no sample
   accepted for :data:`SENDER_SILENCE_S`. A datagram from anyone else is refused: counted,
   never parsed.
2. **The packet**: parsed strictly (:mod:`.packets`); malformed ones are counted, dropped.
3. **Its time stamp** against the active sender's clock (:class:`SampleClock`): it must be
   later than the last one taken, by at most :data:`MAX_AHEAD_S`. A time up to
   ``max_back_s`` behind is out of order (ignored). A time beyond either bound is a
   discontinuity: a single one is dropped (ahead: malformed; behind: ignored), but if the
   sender's next datagram continues the new clock, the sender has restarted (a reset, a new
   flight; or its clock jumped): a :data:`RESTART`, and the stream is taken up from there.

So one datagram out of place, whatever its time stamp, holds the real stream back by at most
``max_back_s`` plus three of its samples (``live`` uses a quarter of the platform's stale
timeout: 25 ms + 30 ms at 100 Hz, short of the 0.1 s that would park the platform). UDP
carries no proof of origin: a sender that forges the simulator's own address and port can
still inject a stream; the gate stops everyone else.
"""

from __future__ import annotations

import ipaddress
import re
import socket
import sys
from dataclasses import dataclass

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import MAX_TIME_S, HeaderPacket, PacketError

__all__ = [
    "MAX_AHEAD_S",
    "SENDER_SILENCE_S",
    "AllowedSender",
    "parse_allow_from",
    "is_loopback",
    "SenderGate",
    "SampleClock",
    "TAKE",
    "RESTART",
    "BEHIND",
    "BACK_JUMP",
    "AHEAD",
    "Intake",
]

#: The most a time stamp may be ahead of the last one taken, s. More is a discontinuity: one
#: second without samples has parked the platform anyway (its stale timeout is 0.1 s by
#: default), so a sender that legitimately jumps further loses one sample, no more.
MAX_AHEAD_S = 1.0
#: An active sender with no sample accepted for this long (s, on the loop's clock) gives
#: up its place to the next admitted sender (a restarted simulator, a backup host).
SENDER_SILENCE_S = 1.0

#: :meth:`SampleClock.judge` verdicts: taken; taken as a restart (a new clock); out of order
#: or a duplicate (ignored); behind by more than ``max_back_s`` (ignored unless the next
#: one continues it); ahead by more than :data:`MAX_AHEAD_S` (malformed unless likewise).
TAKE, RESTART, BEHIND, BACK_JUMP, AHEAD = range(5)

_HOST = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?")


@dataclass(frozen=True)
class AllowedSender:
    """An address cues may come from: an IPv4 ``host`` and a source ``port`` (None: any)."""

    host: str
    port: int | None = None

    def matches(self, addr: tuple) -> bool:
        """Whether ``addr`` (``(host, port)`` as ``recvfrom`` gives it) is this sender."""
        return addr[0] == self.host and (self.port is None or addr[1] == self.port)

    def __str__(self) -> str:
        return self.host if self.port is None else f"{self.host}:{self.port}"


def parse_allow_from(text: str, key: str = "--allow-from") -> tuple[AllowedSender, ...]:
    """``HOST[:PORT]`` -> the senders it names (a host name may have several addresses).

    Raises
    ------
    ConfigError
        Naming ``key``: not ``HOST[:PORT]``, a port outside 1..65535, a host that does not
        resolve to an IPv4 address.
    """
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = text, ""
    if not _HOST.fullmatch(host) or (sep and not re.fullmatch(r"\d{1,5}", port_text)):
        raise ConfigError(f"{text!r}: expected HOST or HOST:PORT", key=key)
    port = int(port_text) if sep else None
    if port is not None and not 1 <= port <= 65535:
        raise ConfigError(f"{text!r}: port must be within 1..65535", key=key)
    try:
        infos = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as exc:
        raise ConfigError(f"{text!r}: cannot resolve {host!r}: {exc}", key=key) from None
    hosts = sorted({info[4][0] for info in infos})
    return tuple(AllowedSender(h, port) for h in hosts)


def is_loopback(host: str) -> bool:
    """Whether a bound IPv4 address is a loopback one (only this machine can send to it)."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class SenderGate:
    """Who may send (module docstring, 1).

    Parameters
    ----------
    allowed : tuple of AllowedSender
        ``--allow-from``; empty: anyone (or the first sender's host, with ``pin_first``).
    pin_first : bool
        Pin the host of the first sender whose sample is accepted (no ``allowed`` given).
    silence_ns : int
        :data:`SENDER_SILENCE_S`, ns.
    """

    def __init__(self, allowed: tuple, pin_first: bool, silence_ns: int) -> None:
        self.allowed = tuple(allowed)
        self.pin_first = pin_first and not self.allowed
        self.pinned = False  # ``allowed`` is the pinned first sender's host
        self.silence_ns = int(silence_ns)
        self.active: tuple | None = None
        self._last_ns = 0

    def admits(self, addr: tuple, arrival_ns: int, active_sent: bool = False) -> bool:
        """Whether a datagram from ``addr`` arriving at ``arrival_ns`` may be parsed;
        ``active_sent``: the active sender has datagrams in the same batch (then it is not
        silent, whatever the arrival times: a stall of the reader is not its silence)."""
        if self.allowed and not any(a.matches(addr) for a in self.allowed):
            return False
        if self.active is None or addr == self.active:
            return True
        return not active_sent and arrival_ns - self._last_ns > self.silence_ns

    def took(self, addr: tuple, arrival_ns: int) -> str | None:
        """A sample from ``addr`` was accepted: it is (now) the active sender.

        Returns ``"pinned"`` if this pinned its host, ``"switched"`` if it took over from
        another sender, else None.
        """
        what = None
        if self.pin_first:
            self.allowed, self.pin_first, self.pinned = (AllowedSender(addr[0]),), False, True
            what = "pinned"
        elif self.active is not None and addr != self.active:
            what = "switched"
        self.active, self._last_ns = addr, arrival_ns
        return what

    def is_new(self, addr: tuple) -> bool:
        """Whether ``addr`` is not the active sender (its clock starts afresh)."""
        return addr != self.active


class SampleClock:
    """One sender's clock: is a time stamp the next sample (module docstring, 3)?

    Parameters
    ----------
    max_back_s : float
        A time stamp up to this far behind the last one taken is out of order, s.
    max_ahead_s : float
        The most it may be ahead, s (default :data:`MAX_AHEAD_S`).

    Attributes
    ----------
    last : float or None
        The time stamp of the last sample taken, s.
    previous : float or None
        After a :data:`RESTART`: the clock's time before it, s.
    """

    def __init__(self, max_back_s: float, max_ahead_s: float = MAX_AHEAD_S) -> None:
        self.max_back_s, self.max_ahead_s = float(max_back_s), float(max_ahead_s)
        self.last: float | None = None
        self.previous: float | None = None
        self._candidate: float | None = None

    def judge(self, t: float) -> int:
        """The verdict on a sample stamped ``t`` (s); :data:`TAKE` and :data:`RESTART`
        make it the clock's last time stamp. A non-finite or absurd ``t`` is
        :data:`AHEAD` and never taken (the parsers already refuse it)."""
        if not abs(t) <= MAX_TIME_S:
            return AHEAD
        if self.last is None:
            self.last = t
            return TAKE
        d = t - self.last
        if 0.0 < d <= self.max_ahead_s:
            self.last, self._candidate = t, None
            return TAKE
        if -self.max_back_s <= d <= 0.0:
            return BEHIND
        c = self._candidate
        if c is not None and 0.0 < t - c <= self.max_ahead_s:  # the new clock continues
            self.previous, self.last, self._candidate = self.last, t, None
            return RESTART
        self._candidate = t
        return AHEAD if d > 0.0 else BACK_JUMP


def _ahead(t: float, clock: SampleClock) -> str:
    """Why a sample stamped ``t`` too far ahead was dropped, for the first-dropped event."""
    if clock.last is None or not abs(t) <= MAX_TIME_S:
        return f"time {t!r} s is not finite or beyond +-{MAX_TIME_S:g} s"
    return (f"time {t!r} s is more than {clock.max_ahead_s:g} s ahead of the last sample "
            f"({clock.last:.3f} s)")  # fmt: skip


#: Refusals recorded as events: the first of each of this many sender addresses.
MAX_REFUSED_EVENTS = 8
#: Restarts recorded as events (the rest are counted).
MAX_RESTART_EVENTS = 20


class Intake:
    """The datagrams of one step in, the samples the loop may take out (module docstring).

    Parameters
    ----------
    parse : callable
        ``bytes -> CueSample`` (:mod:`.packets`), :class:`PacketError` if malformed.
    gate : SenderGate
    max_back_s : float
        :class:`SampleClock`'s out-of-order bound, s.
    notify : callable, optional
        Called with a line for the user when a sender's host is pinned (default: stderr).

    Attributes
    ----------
    sample : CueSample or None
        The newest sample taken.
    received, accepted, malformed, ignored, refused, headers, restarts : int
        Running counts: datagrams; samples taken; malformed (a time stamp too far ahead
        included); out of order, duplicate or behind (ignored); refused (not an admitted
        sender); headers skipped; restarts of the sender's clock.
    first_malformed : tuple of (str, bytes) or None
        The first malformed packet's reason and its first 64 bytes (what input it looks
        like, for the error when nothing was taken).
    """

    def __init__(self, parse, gate: SenderGate, max_back_s: float, notify=None) -> None:
        self.parse, self.gate = parse, gate
        self.max_back_s = float(max_back_s)
        self.clock = SampleClock(self.max_back_s)
        self.notify = notify if notify is not None else _stderr
        self.sample = None
        self.received = self.accepted = self.malformed = self.ignored = 0
        self.refused = self.headers = self.restarts = 0
        self.first_malformed: tuple[str, bytes] | None = None
        self._refused_from: set = set()

    def take(self, datagrams, t_ns: int, events: list, arrivals: list) -> bool:
        """Take a batch (a list) of ``(data, arrival_ns, addr)`` datagrams, all that were
        waiting; True if a new sample was taken.

        Events (``(0, t_ns, kind, detail)``) are appended to ``events``; each sample taken
        as ``(t_s, arrival_ns)`` to ``arrivals``.
        """
        fresh = False
        active = self.gate.active
        active_sent = active is not None and any(a == active for _, _, a in datagrams)
        for data, arrival, addr in datagrams:
            self.received += 1
            if not self.gate.admits(addr, arrival, active_sent):
                self._refuse(addr, t_ns, events)
                continue
            try:
                s = self.parse(data)
            except HeaderPacket:
                self.headers += 1
                continue
            except PacketError as exc:
                self._malformed(str(exc), data, t_ns, events)
                continue
            new = self.gate.is_new(addr)
            clock = SampleClock(self.max_back_s) if new else self.clock
            verdict = clock.judge(s.t_s)
            if verdict == AHEAD:
                self._malformed(_ahead(s.t_s, clock), data, t_ns, events)
                continue
            if verdict in (BEHIND, BACK_JUMP):
                self.ignored += 1
                continue
            if verdict == RESTART:
                self._restart(clock, t_ns, events)
            self.clock = clock
            what = self.gate.took(addr, arrival)
            if what == "pinned":
                line = (
                    f"pinned the first sender's host {addr[0]} (a listener on a non-loopback "
                    "address without --allow-from); others are refused"
                )
                self.notify(f"live: {line}")
                events.append((0, t_ns, "live.pinned", line))
            elif what == "switched":
                events.append((0, t_ns, "live.sender", f"now from {_addr(addr)} (the previous "
                               f"sender silent for over {SENDER_SILENCE_S:g} s)"))  # fmt: skip
            self.sample = s
            self.accepted += 1
            fresh = True
            arrivals.append((s.t_s, arrival))
        return fresh

    def _malformed(self, reason: str, data: bytes, t_ns: int, events: list) -> None:
        if self.malformed == 0:
            events.append((0, t_ns, "live.malformed", f"first dropped: {reason}"))
            self.first_malformed = (reason, bytes(data[:64]))
        self.malformed += 1

    def _refuse(self, addr: tuple, t_ns: int, events: list) -> None:
        self.refused += 1
        if addr in self._refused_from or len(self._refused_from) >= MAX_REFUSED_EVENTS:
            return
        self._refused_from.add(addr)
        g = self.gate
        if g.allowed and not any(a.matches(addr) for a in g.allowed):
            who = ", ".join(str(a) for a in g.allowed)
            why = f"not the pinned sender ({who})" if g.pinned else f"not --allow-from {who}"
        else:
            why = f"another sender is active ({_addr(g.active)})"
        events.append((0, t_ns, "live.refused", f"first datagram from {_addr(addr)}: {why}"))

    def _restart(self, clock: SampleClock, t_ns: int, events: list) -> None:
        self.restarts += 1
        if self.restarts > MAX_RESTART_EVENTS:
            return
        more = "; further restarts only counted" if self.restarts == MAX_RESTART_EVENTS else ""
        why = (
            f"sender clock from {clock.previous:.3f} s to {clock.last:.3f} s (two samples on "
            f"the new clock): taken up{more}"
        )
        events.append((0, t_ns, "live.restart", why))


def _addr(addr) -> str:
    return "nobody" if addr is None else f"{addr[0]}:{addr[1]}"


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
