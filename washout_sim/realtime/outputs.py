"""``--send udp://HOST:PORT --send-format binary|text``: each step's command to the rig."""

from __future__ import annotations

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.packets import COMMAND, Command, encode_binary
from washout_sim.realtime.template import DEFAULT_TEMPLATE, TextTemplate, ValueRanges
from washout_sim.realtime.udp import Sender, parse_udp_url

__all__ = ["CommandOutput", "make_output"]


class CommandOutput:
    """Encodes commands (binary packet or text template) and sends them.

    Parameters
    ----------
    sender : washout_sim.realtime.udp.Sender
    template : TextTemplate, optional
        None: the binary packet.
    """

    def __init__(self, sender: Sender, template: TextTemplate | None) -> None:
        self.sender = sender
        self.template = template
        #: The longest datagram this output sends, bytes (checked at start-up).
        self.max_bytes = COMMAND.size if template is None else template.max_bytes

    def send(self, c: Command) -> bool:
        """Send one step's command; False if the OS refused it (counted by the sender)."""
        data = encode_binary(c) if self.template is None else self.template.encode(c)
        return self.sender.send(data)

    def failure(self) -> str | None:
        """Why the rig got nothing, or None: every command was refused by the OS."""
        s = self.sender
        if s.sent == 0 and s.failed > 0:
            return (f"--send: the rig got nothing: all {s.failed} commands were refused by "
                    "the OS")  # fmt: skip
        return None

    def close(self) -> None:
        """Close the socket."""
        self.sender.close()


def make_output(
    url: str | None,
    fmt: str,
    template: str | None,
    scale_range,
    geometry,
) -> CommandOutput | None:
    """The ``--send`` output of a command line, or None.

    Everything is checked here, before any motion: the address (port 0 is no
    destination), the format, and a text template (:class:`TextTemplate`: its grammar and
    its longest packet against the datagram limit).

    Parameters
    ----------
    url : str or None
        ``--send``; None: no output (then ``--template`` and ``--scale-range`` are errors).
    fmt : str
        ``--send-format``: ``"binary"`` or ``"text"``.
    template : str or None
        ``--template``; None: :data:`~washout_sim.realtime.template.DEFAULT_TEMPLATE`.
    scale_range : (float, float) or None
        ``--scale-range LO HI``.
    geometry : washout_sim.platform.PlatformGeometry
        The stroke and reach that bound the values sent.

    Raises
    ------
    ConfigError
        Naming the option that is wrong.
    """
    if url is None:
        for key, v in (("--template", template), ("--scale-range", scale_range)):
            if v is not None:
                raise ConfigError("needs --send", key=key)
        return None
    if fmt not in ("binary", "text"):
        raise ConfigError(f"must be binary or text, got {fmt!r}", key="--send-format")
    _, port = parse_udp_url(url, "--send")
    if port == 0:
        # port 0 means "any free port" to a listener; as a destination it reaches nobody
        raise ConfigError(f"{url!r}: port 0 is not a destination (give the rig's port)",
                          key="--send")  # fmt: skip
    tpl = None
    if fmt == "text":
        rng = tuple(scale_range) if scale_range is not None else None
        tpl = TextTemplate(DEFAULT_TEMPLATE if template is None else template,
                           ValueRanges.of(geometry, rng))  # fmt: skip
    elif template is not None or scale_range is not None:
        key = "--template" if template is not None else "--scale-range"
        raise ConfigError("only with --send-format text", key=key)
    return CommandOutput(Sender(url), tpl)
