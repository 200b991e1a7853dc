"""``listen --format flypt|moog[:options]``: rig packets decoded for the bench.

Each decoder gives the CSV columns and, per packet, the line printed and the CSV row;
:class:`~washout_sim.realtime.packets.PacketError` for a packet that is not of the format.
"""

from __future__ import annotations

from washout_sim.infra.config_error import ConfigError

__all__ = ["listen_decoder", "LISTEN_FORMATS"]

LISTEN_FORMATS = ("flypt", "moog")


class _Flypt:
    def __init__(self, spec) -> None:
        from washout_sim.realtime.rig.flypt import DEFAULT_STRING, FlyptEncoder, FlyptString

        spec.check_unknown(("bits", "order", "values", "string", "axes", "invert", "rate"))
        string = FlyptString.parse(spec.options.get("string", DEFAULT_STRING), key=spec.key)
        self.enc = FlyptEncoder(
            string, spec.integer("bits", 16, 8, 24),
            spec.text("order", "big", ("big", "little")) == "big",
            spec.text("values", "binary", ("binary", "decimal")) == "decimal",
            [0.0] * 6, [1.0] * 6, [0.0] * 6,
        )  # fmt: skip
        self.columns = "arrival_s," + ",".join(self.enc.columns())

    def row(self, arrival_s: float, data: bytes) -> tuple[str, str]:
        v = self.enc.decode(data)
        line = " ".join(f"Axis{a + 1} {n}" for a, n in zip(self.enc.string.axes, v, strict=True))
        return line, ",".join([f"{arrival_s:.6f}", *map(str, v)])


class _Moog:
    columns = "arrival_s,word,command,v1,v2,v3,v4,v5,v6,spare"

    def __init__(self, spec) -> None:
        spec.check_unknown(("mode", "rate", "feedback"))
        self.length = spec.text("mode", "dof", ("dof", "length")) == "length"

    def row(self, arrival_s: float, data: bytes) -> tuple[str, str]:
        from washout_sim.realtime.rig.moog import WORDS, decode_moog

        word, v, spare = decode_moog(data)
        names = ("L1", "L2", "L3", "L4", "L5", "L6") if self.length else (
            "roll", "pitch", "heave", "surge", "yaw", "lateral")  # fmt: skip
        line = f"{WORDS[word]} " + " ".join(f"{n} {x:.5f}" for n, x in zip(names, v, strict=True))
        return line, ",".join([f"{arrival_s:.6f}", str(word), WORDS[word], *map(repr, v),
                               str(spare)])  # fmt: skip


def listen_decoder(fmt: str):
    """The decoder of ``listen --format`` ``fmt`` (a rig format with its options).

    Raises
    ------
    ConfigError
        Naming ``--format``.
    """
    from washout_sim.realtime.rig.spec import parse_format_spec

    spec = parse_format_spec(fmt, ("binary", "text", *LISTEN_FORMATS), key="--format")
    if spec.name in ("binary", "text"):
        raise ConfigError(f"{spec.name} takes no options", key="--format")
    return (_Flypt if spec.name == "flypt" else _Moog)(spec)
