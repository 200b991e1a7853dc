"""``live --rig RIG.toml``: one file naming the platform, the output, the input and the
cueing, so that ``washout-sim live --rig my-rig.toml`` is the whole command.

File format (every key checked; relative file names are relative to the profile)::

    name = "my-rig"                      # optional; default: the file's stem
    description = "..."                  # optional
    platform = "my-platform.toml"        # a preset name or a platform file (default "default")

    [input]                              # where the cues come from (live --listen, --input)
    format = "flightgear"                # jsbsim, csv, xplane, flightgear
    listen = "udp://127.0.0.1:5139"
    # xplane only: subscribe = "udp://127.0.0.1:49000" asks X-Plane for the datarefs
    # (nothing to tick in its Data Output)

    [output]                             # optional: the rig (live --send, --send-format)
    format = "flypt"                     # binary, text, flypt, moog
    address = "serial:///dev/ttyUSB0?baud=115200"   # or udp://HOST:PORT
    rate_hz = 60                         # optional: the rig's packet rate
    # the format's options (README, Real time: rig formats), e.g. for flypt
    bits = 16
    order = "big"
    string = "<255><255><Axis1a><Axis2a><Axis3a><Axis4a><Axis5a><Axis6a>"
    # text: template = "...", scale_range = [0, 4095]; moog: mode, feedback

    [cueing]                             # optional
    washout = "paper"                    # a preset or a washout file (live --washout)
    rate_hz = 120                        # the loop's rate (live --rate-hz)

Examples: ``aircraft_scenarios/rig-moog-6dof2000e.toml`` (a MOOG 6DOF2000E on X-Plane),
``aircraft_scenarios/rig-hobby-serial.toml`` (a hobby rig with a 16-bit FlyPT string on
USB serial, on FlightGear).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from washout_sim.infra.config_error import ConfigError
from washout_sim.realtime.names import INPUT_FORMATS, SEND_FORMATS

__all__ = ["RigProfile", "load_rig_profile"]

_OUTPUT_KEYS = ("format", "address", "rate_hz", "template", "scale_range")


def _format_options(name: str) -> tuple[str, ...]:
    """The options (besides ``rate``) format ``name`` takes in a profile."""
    if name == "flypt":
        from washout_sim.realtime.rig.flypt import OPTIONS
    elif name == "moog":
        from washout_sim.realtime.rig.moog import OPTIONS
    else:
        OPTIONS = ("rate",)
    return tuple(o for o in OPTIONS if o != "rate")


@dataclass(frozen=True)
class RigProfile:
    """A rig profile, resolved (module docstring).

    Attributes
    ----------
    file : pathlib.Path
    name, description : str
    platform, washout : str
        Preset names, or file paths resolved against the profile's folder.
    rate_hz : float
        The loop's rate.
    input_format, listen : str
    send : dict or None
        The keyword arguments of :func:`~washout_sim.realtime.outputs.make_output` but the
        geometry and the loop rate; None: no output.
    output_line : int or None
        The line of ``[output]`` (for errors found when the output is built).
    subscribe : str or None
        X-Plane's ``udp://HOST:PORT`` to subscribe to its datarefs (``input.subscribe``).
    """

    file: Path
    name: str
    description: str
    platform: str
    washout: str
    rate_hz: float
    input_format: str
    listen: str
    send: dict | None
    output_line: int | None = None
    subscribe: str | None = None

    def make_output(self, geometry, rate_hz: float):
        """The rig output; an error of its options names this file and ``output``."""
        from washout_sim.realtime.outputs import make_output

        if self.send is None:
            return None
        try:
            return make_output(geometry=geometry, rate_hz=rate_hz, **self.send)
        except ConfigError as exc:
            why = f"{exc.key}: {exc.reason}" if exc.key else exc.reason
            raise ConfigError(why, file=self.file, line=self.output_line, key="output") from None


def _resolve(spec: str, base: Path) -> str:
    """A preset name as is; a file name against the profile's folder."""
    if spec.endswith(".toml") and not os.path.isabs(spec):
        return str(base / spec)
    return spec


def _option_text(r, key: str) -> str:
    v = r.data[key]
    r.has(key)
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, int | float | str):
        return str(v)
    raise r.error(key, f"must be a string or a number, not {type(v).__name__}")


def load_rig_profile(path: str | os.PathLike[str]) -> RigProfile:
    """Read and check a rig profile (module docstring).

    Raises
    ------
    ConfigError
        With file, line and key: a missing or unknown key, a wrong type, an unknown input
        or output format, an option the format does not take.
    """
    from washout_sim.infra.toml_reader import TableReader, load_toml

    p = Path(path)
    if not p.is_file():
        raise ConfigError("rig profile not found", file=p)
    data, text = load_toml(p)
    r = TableReader(data, file=p, text=text)
    base = p.parent
    name = r.string("name", p.stem)
    description = r.string("description", "")
    platform = _resolve(r.string("platform", "default"), base)
    if not r.has("input"):
        raise r.error("input", "required table is missing ([input] with format and listen)")
    ri = r.table("input")
    input_format = ri.string("format", choices=tuple(INPUT_FORMATS))
    listen = ri.string("listen")
    subscribe = None
    if ri.has("subscribe"):
        if input_format != "xplane":
            raise ri.error("subscribe", "only with format = \"xplane\" (its dataref "
                           "subscription)")  # fmt: skip
        subscribe = ri.string("subscribe")
    ri.check_unknown()
    send = None
    output_line = None
    if r.has("output"):
        ro = r.table("output")
        output_line = ro.line_of()
        fmt = ro.string("format", choices=tuple(SEND_FORMATS))
        address = ro.string("address")
        opts = []
        if ro.has("rate_hz"):
            opts.append(f"rate={ro.number('rate_hz', lo=0.0, lo_open=True, hi=1000.0)!r}")
        string = None
        for key in _format_options(fmt):
            if key in ro.data:
                if key == "string":
                    string = ro.string("string")
                else:
                    opts.append(f"{key}={_option_text(ro, key)}")
        if string is not None:
            opts.append(f"string={string}")
        template = ro.string("template") if ro.has("template") else None
        scale = None
        if ro.has("scale_range"):
            v = ro.data["scale_range"]
            ok = isinstance(v, list) and len(v) == 2 and all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in v)  # fmt: skip
            if not ok:
                raise ro.error("scale_range", "must be two numbers [LO, HI]")
            scale = (float(v[0]), float(v[1]))
        ro.check_unknown()
        spec = fmt + (":" + ",".join(opts) if opts else "")
        send = {"url": address, "fmt": spec, "template": template, "scale_range": scale}
    rc = r.table("cueing")
    washout = _resolve(rc.string("washout", "paper"), base)
    rate_hz = rc.number("rate_hz", 120.0, lo=10.0, hi=1000.0)
    rc.check_unknown()
    r.has("cueing")
    r.check_unknown()
    return RigProfile(p, name, description, platform, washout, rate_hz, input_format, listen,
                      send, output_line, subscribe)  # fmt: skip


def live_options(args, defaults) -> dict:
    """The keyword arguments of :func:`~washout_sim.realtime.live.live_run` for ``live
    --rig``: the profile's, and ``--platform``, ``--washout``, ``--rate-hz`` where the
    command line gives them other than their defaults (``defaults``: the parsed
    ``washout-sim live`` without options).

    Raises
    ------
    ConfigError
        The profile's, or an option the profile gives as well (``--listen``, ``--input``,
        ``--send`` and its format options).
    """
    rig = load_rig_profile(args.rig)
    for key, v in (("--listen", args.listen), ("--input", args.input), ("--send", args.send),
                   ("--send-format", args.send_format), ("--template", args.template),
                   ("--scale-range", args.scale_range)):  # fmt: skip
        if v is not None:
            raise ConfigError(f"is given by the rig profile {args.rig}: leave it out", key=key)

    def chosen(dest: str, profile_value):
        given = getattr(args, dest)
        return profile_value if given == getattr(defaults, dest) else given

    return {
        "listen_url": rig.listen,
        "input_format": rig.input_format,
        "washout": chosen("washout", rig.washout),
        "platform": chosen("platform", rig.platform),
        "rate_hz": chosen("rate_hz", rig.rate_hz),
        "rig": rig,
        "subscribe": rig.subscribe,
    }
