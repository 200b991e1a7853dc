"""``--send ADDRESS --send-format NAME[:options]``: each step's command to the rig.

The registry of formats (:data:`FORMATS`; their names and one-line descriptions in
:mod:`.names`, which the CLI reads): ``binary`` and ``text`` (:mod:`.packets`,
:mod:`.template`), ``flypt`` (:mod:`.rig.flypt`), ``moog`` (:mod:`.rig.moog`). Addresses:
``udp://HOST:PORT`` (:mod:`.udp`) or ``serial:///DEVICE?baud=N`` (:mod:`.rig.serial_port`).
Every format takes ``rate=HZ``: the rig's packet rate, a whole divisor of the loop's (each
``loop / rate``-th step is sent; default every step, MOOG 60 Hz).
"""

from __future__ import annotations

import math
import time

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.names import SEND_FORMATS
from washout_sim.realtime.packets import COMMAND, Command, encode_binary
from washout_sim.realtime.template import (
    DEFAULT_TEMPLATE,
    MAX_DATAGRAM,
    TextTemplate,
    ValueRanges,
)
from washout_sim.realtime.udp import Sender, parse_udp_url

__all__ = ["CommandOutput", "make_output", "FORMATS"]


class _Binary:
    """Our binary packet (:mod:`.packets`)."""

    max_bytes = COMMAND.size

    @staticmethod
    def encode(c: Command) -> bytes:
        return encode_binary(c)


def _binary(spec, template, scale_range, geometry, rate_hz):
    spec.check_unknown(("rate",))
    for key, v in (("--template", template), ("--scale-range", scale_range)):
        if v is not None:
            raise ConfigError("only with --send-format text (or flypt for --template)", key=key)
    return _Binary()


def _text(spec, template, scale_range, geometry, rate_hz):
    spec.check_unknown(("rate",))
    rng = tuple(scale_range) if scale_range is not None else None
    return TextTemplate(DEFAULT_TEMPLATE if template is None else template,
                        ValueRanges.of(geometry, rng))  # fmt: skip


def _flypt(spec, template, scale_range, geometry, rate_hz):
    from washout_sim.realtime.rig.flypt import flypt_encoder

    if scale_range is not None:
        raise ConfigError("only with --send-format text (flypt scales over the guarded "
                          "stroke)", key="--scale-range")  # fmt: skip
    return flypt_encoder(spec, template, geometry)


def _moog(spec, template, scale_range, geometry, rate_hz):
    from washout_sim.realtime.rig.moog import moog_encoder

    if scale_range is not None:
        raise ConfigError("only with --send-format text", key="--scale-range")
    return moog_encoder(spec, template, geometry, rate_hz)


#: ``--send-format`` name -> ``(spec, template, scale_range, geometry, rig rate) -> encoder``
#: (an object with ``max_bytes`` and ``encode(Command) -> bytes | None``; optionally
#: ``feedback(bytes)``, ``closing()``, ``failure()``, ``notes()``).
FORMATS = {"binary": _binary, "text": _text, "flypt": _flypt, "moog": _moog}
#: The rig rate of a format without ``rate=``: None, every loop step.
_DEFAULT_RATE = {"moog": 60.0}
assert tuple(FORMATS) == tuple(SEND_FORMATS)


class CommandOutput:
    """Encodes commands and sends them, at the rig's rate.

    Parameters
    ----------
    sender : Sender or SerialSender
        ``send(bytes) -> bool``, ``drain()``, ``close()``, counts ``sent`` and ``failed``.
    encoder : object
        Of :data:`FORMATS`.
    every : int
        Send every ``every``-th step (the loop's rate over the rig's).
    rig_rate_hz : float or None
        The rig's packet rate (paces the packets of :meth:`close`).
    """

    def __init__(self, sender, encoder, every: int = 1, rig_rate_hz: float | None = None) -> None:
        self.sender = sender
        self.encoder = encoder
        self.every = every
        self.rig_rate_hz = rig_rate_hz
        #: The longest packet this output sends, bytes (checked at start-up).
        self.max_bytes = encoder.max_bytes
        self._k = 0
        self._feedback = getattr(encoder, "feedback", None)

    @property
    def template(self):
        """The text template, or None (another format)."""
        return self.encoder if isinstance(self.encoder, TextTemplate) else None

    def _read_feedback(self) -> None:
        if self._feedback is not None:
            for data in self.sender.drain():
                self._feedback(data)

    def send(self, c: Command) -> bool:
        """One step's command: sent if this step is one of the rig's; False if the OS
        refused it (counted by the sender)."""
        k, self._k = self._k, self._k + 1
        if k % self.every:
            return True
        self._read_feedback()
        data = self.encoder.encode(c)
        if data is None:
            return True
        return self.sender.send(data)

    def failure(self) -> str | None:
        """Why the rig got nothing, or what it reported wrong; None if all went well."""
        s = self.sender
        if s.sent == 0 and s.failed > 0:
            return (f"--send: the rig got nothing: all {s.failed} commands were refused by "
                    "the OS")  # fmt: skip
        why = getattr(self.encoder, "failure", None)
        return why() if why is not None else None

    def notes(self) -> tuple[str, ...]:
        """The encoder's summary lines (MOOG: its feedback)."""
        n = getattr(self.encoder, "notes", None)
        return (n(),) if n is not None else ()

    def close(self) -> None:
        """Send the format's closing packets (MOOG: park, disable) at the rig's rate, then
        close the port."""
        closing = getattr(self.encoder, "closing", None)
        try:
            if closing is not None:
                dt = 1.0 / (self.rig_rate_hz or 60.0)
                due = time.monotonic()
                for data in closing():
                    due += dt
                    time.sleep(max(0.0, due - time.monotonic()))
                    self._read_feedback()
                    self.sender.send(data)
        finally:
            self.sender.close()


def _every(rate: float | None, loop_rate_hz: float | None, spec) -> int:
    """Loop steps per rig packet."""
    if rate is None or loop_rate_hz is None:
        return 1
    ratio = loop_rate_hz / rate
    n = round(ratio)
    if n < 1 or not math.isclose(ratio, n, rel_tol=1e-9):
        raise ConfigError(f"{spec.name}: rate {rate:g} Hz is not the loop's {loop_rate_hz:g} Hz "
                          "divided by a whole number", key=spec.key)  # fmt: skip
    return n


def make_output(
    url: str | None,
    fmt: str,
    template: str | None,
    scale_range,
    geometry,
    rate_hz: float | None = None,
) -> CommandOutput | None:
    """The ``--send`` output of a command line, or None.

    Everything is checked here, before any motion: the address (port 0 is no
    destination; a serial port that cannot be opened), the format and its options, its
    longest packet against the datagram limit (UDP) or the line's bytes per second at the
    rig's rate (serial).

    Parameters
    ----------
    url : str or None
        ``--send``; None: no output (then ``--template`` and ``--scale-range`` are errors).
    fmt : str or None
        ``--send-format``: ``NAME[:key=value,...]`` (:data:`FORMATS`); None: binary.
    template : str or None
        ``--template``: a text template, or a FlyPT output string.
    scale_range : (float, float) or None
        ``--scale-range LO HI`` (text only).
    geometry : washout_sim.platform.PlatformGeometry
        The stroke and reach that bound the values sent.
    rate_hz : float, optional
        The loop's rate (for the rig's ``rate=``); None: every step is sent.

    Raises
    ------
    ConfigError
        Naming the option that is wrong.
    """
    from washout_sim.realtime.rig.spec import parse_format_spec

    if url is None:
        for key, v in (("--template", template), ("--scale-range", scale_range),
                       ("--send-format", None if fmt in (None, "binary") else fmt)):  # fmt: skip
            if v is not None:
                raise ConfigError("needs --send", key=key)
        return None
    spec = parse_format_spec(fmt or "binary", FORMATS)
    rate = spec.real("rate", _DEFAULT_RATE.get(spec.name), 0.0, 1000.0)
    every = _every(rate, rate_hz, spec)
    serial = url.startswith("serial:")
    if not serial:
        _, port = parse_udp_url(url, "--send")
        if port == 0:
            # port 0 means "any free port" to a listener; as a destination it reaches nobody
            raise ConfigError(f"{url!r}: port 0 is not a destination (give the rig's port)",
                              key="--send")  # fmt: skip
    else:
        from washout_sim.realtime.rig.serial_port import parse_serial_url

        parse_serial_url(url)  # before the format: the address is the first thing to fix
    loop_rate = rate_hz if rate_hz is not None else rate
    rig_rate = (loop_rate / every) if loop_rate is not None else None
    encoder = FORMATS[spec.name](spec, template, scale_range, geometry, rig_rate)
    if not serial and encoder.max_bytes > MAX_DATAGRAM:
        raise ConfigError(f"its packets can be {encoder.max_bytes} bytes, more than the "
                          f"{MAX_DATAGRAM} a UDP datagram holds", key="--send-format")  # fmt: skip
    if serial:
        from washout_sim.realtime.rig.serial_port import BITS_PER_BYTE, SerialSender

        _, baud = parse_serial_url(url)
        need = encoder.max_bytes * (rig_rate or 0.0) * BITS_PER_BYTE
        if need > baud:
            raise ConfigError(
                f"{encoder.max_bytes}-byte packets at {rig_rate:g} Hz need {need:.0f} baud "
                f"(8N1), more than the line's {baud} (raise baud=, or lower the rate with "
                f"--send-format {spec.name}:rate=HZ)", key="--send")  # fmt: skip
        sender = SerialSender(url)
    else:
        sender = Sender(url)
    return CommandOutput(sender, encoder, every, rig_rate)
