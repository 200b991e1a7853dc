"""``--send udp://HOST:PORT --output binary|text``: each step's command to the rig."""

from __future__ import annotations

from washout_sim.config_error import ConfigError
from washout_sim.realtime.packets import DEFAULT_TEMPLATE, Command, TextTemplate, encode_binary
from washout_sim.realtime.udp import Sender

__all__ = ["CommandOutput", "make_output"]


class CommandOutput:
    """Encodes commands (binary packet or text template) and sends them."""

    def __init__(self, sender: Sender, template: TextTemplate | None) -> None:
        self.sender = sender
        self.template = template

    def send(self, c: Command) -> bool:
        """Send one step's command."""
        data = encode_binary(c) if self.template is None else self.template.encode(c)
        return self.sender.send(data)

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
    """The ``--send`` output of a command line, or None; a :class:`ConfigError` if bad."""
    if url is None:
        for key, v in (("--template", template), ("--scale-range", scale_range)):
            if v is not None:
                raise ConfigError("needs --send", key=key)
        return None
    if fmt not in ("binary", "text"):
        raise ConfigError(f"must be binary or text, got {fmt!r}", key="--output")
    tpl = None
    if fmt == "text":
        stroke = (geometry.min_length_m, geometry.max_length_m)
        rng = tuple(scale_range) if scale_range is not None else None
        tpl = TextTemplate(template or DEFAULT_TEMPLATE, stroke, rng)
    elif template is not None or scale_range is not None:
        raise ConfigError(
            "only with --output text", key="--template" if template else "--scale-range"
        )
    return CommandOutput(Sender(url), tpl)
