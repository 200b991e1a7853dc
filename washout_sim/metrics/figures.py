"""PNG figures of one recording, or of several runs of the same input overlaid.

Per run set (``washout-sim figures A.mcap [B.mcap ...]``):

- ``<case>-cues-specific-force.png``, ``<case>-cues-angular-velocity.png``: aircraft vs cab
  cues per axis, raw and as perceived (the signals the metrics summarise);
- ``<case>-tilt.png``: tilt-coordination angles and rates against each run's rate limit;
- the seed paper's Figures 4-8 (:mod:`washout_sim.cueing.classical.figures`), only for the case
  each belongs to, recognised by the run's scenario name in the ``run`` metadata (for a
  CSV replay, the CSV's file name): see :data:`PAPER_CASES`.

Units are the metrics' and the Rerun view's: m/s^2 and rad/s, tilt in rad. The otolith's
output is not specific force (its static gain is K = 0.4, its band gain about 1): the
perceived specific-force panels show it divided by K, "m/s^2 sustained-equivalent", so a
sustained specific force reads at its own value. The canal model has unity band gain and
zero static gain, so perceived angular velocity is in rad/s as it stands.

Runs overlaid must have the same input: the same scenario name and the same aircraft cues
sample for sample; anything else is refused as bad input.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from washout_sim.infra.config_error import ConfigError
from washout_sim.infra.output_path import save_figure
from washout_sim.record.run_signals import CUE_SIGNALS, RunSignals

__all__ = [
    "PAPER_CASES",
    "FIGURE_SIGNALS",
    "read_figure_run",
    "check_same_input",
    "plot_cue_figures",
    "plot_tilt_figure",
    "recording_figures",
]

#: The seed paper's figures drawn for each scenario name (anything else: none). The two
#: ``paper-*`` names are the prescribed-cue CSVs in ``aircraft_scenarios/``;
#: ``level-to-climb`` is the JSBSim flight the level-to-climb CSV was taken from.
PAPER_CASES: dict[str, tuple[int, ...]] = {
    "paper-level-to-climb": (4, 5, 6),
    "level-to-climb": (4, 5, 6),
    "paper-yaw-rate-ramp": (7, 8),
}

#: The signals the figures draw (:data:`~washout_sim.record.run_signals.SIGNALS`).
FIGURE_SIGNALS = (
    *CUE_SIGNALS,
    "altitude_m",
    "command_position",
    "command_acceleration",
    "command_attitude",
    "command_attitude_rate",
)
_AIRCRAFT = "C0"


def read_figure_run(path: Path) -> RunSignals:
    """Read a ``fly``, ``replay`` or ``live`` recording's :data:`FIGURE_SIGNALS`.

    Raises
    ------
    ConfigError
        Unreadable file, or not a washout-sim run.
    """
    from washout_sim.infra.config_error import open_input
    from washout_sim.record.run_signals import read_run_signals

    path = Path(path)
    with open_input(path):  # missing, a directory, unreadable: one line
        pass
    # checked for use (topics, two or more steps, increasing times): a RecordingError,
    # which is a ConfigError; the figures need no platform metadata
    return read_run_signals(path, FIGURE_SIGNALS, need_run=False)


def check_same_input(runs: Sequence[RunSignals]) -> None:
    """Refuse to overlay runs of different inputs.

    Raises
    ------
    ConfigError
        At the first run whose scenario name or aircraft cues (time, specific force, body
        rates, sample for sample) differ from the first run's.
    """
    first = runs[0]
    for run in runs[1:]:

        def refuse(why: str, run: RunSignals = run) -> ConfigError:
            return ConfigError(
                f"not the same input as {first.path.name} ({why}): overlay only runs of one input",
                file=str(run.path),
                key="input",
            )

        if run.scenario != first.scenario:
            raise refuse(f"scenario {run.scenario!r}, not {first.scenario!r}")
        if run.t.shape != first.t.shape:
            raise refuse(f"{run.t.size} samples, not {first.t.size}")
        for a, b in (
            (first.t, run.t),
            (first["f_aircraft"], run["f_aircraft"]),
            (first["w_aircraft"], run["w_aircraft"]),
        ):
            same = np.isclose(a, b, rtol=0.0, atol=1e-9, equal_nan=True)
            if not same.all():
                k = int(np.flatnonzero(~same.reshape(same.shape[0], -1).all(axis=1))[0])
                raise refuse(f"aircraft cues differ from t = {first.t[k]:.3f} s")


def _figure(nrows: int, ncols: int, title: str, size: tuple[float, float]):
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    fig.suptitle(title)
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    for a in ax[-1]:
        a.set_xlabel("time (s)")
    return fig, ax


def plot_cue_figures(
    t: np.ndarray,
    f_aircraft: np.ndarray,
    w_aircraft: np.ndarray,
    cabs: Sequence[tuple[str, np.ndarray, np.ndarray]],
    out_dir: Path,
    *,
    prefix: str = "",
    title: str = "",
) -> list[Path]:
    """Write ``<prefix>cues-specific-force.png`` and ``<prefix>cues-angular-velocity.png``.

    Each has one row per axis and two columns: raw signals, and the same signals through
    the vestibular models (:func:`washout_sim.perception.perceive`, default parameters).
    Perceived specific force is drawn divided by the otolith's static gain K (m/s^2
    sustained-equivalent); perceived angular velocity as the canal model gives it (rad/s,
    unity band gain).

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time, s (uniform).
    f_aircraft : numpy.ndarray, shape ``(n, 3)``
        Aircraft specific force, body FRD, m/s^2.
    w_aircraft : numpy.ndarray, shape ``(n, 3)``
        Aircraft body rates, rad/s.
    cabs : sequence of (label, f_cab, w_cab)
        Per run: legend label, cab specific force ``(n, 3)`` m/s^2 and body rates
        ``(n, 3)`` rad/s; several runs are overlaid.
    out_dir : pathlib.Path
    prefix, title : str
        File-name prefix and figure title.

    Returns
    -------
    list of pathlib.Path
    """
    from washout_sim.perception import perceive
    from washout_sim.perception.otolith import OtolithParams

    k_otolith = OtolithParams().dc_gain
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0 / 120.0
    fa_p, wa_p = perceive(t, f_aircraft, w_aircraft, dt)
    cab_p = [perceive(t, f, w, dt) for _, f, w in cabs]
    out_dir.mkdir(parents=True, exist_ok=True)
    perceived_f = f"perceived (otolith output / K, K = {k_otolith:g})"
    groups = [
        ("cues-specific-force.png", "specific force", ("f_x", "f_y", "f_z"),
         ("raw [m/s$^2$]", f"{perceived_f} [m/s$^2$ sust.-equiv.]"),
         (f_aircraft, [c[1] for c in cabs]), (fa_p / k_otolith, [p[0] / k_otolith for p in cab_p])),
        ("cues-angular-velocity.png", "angular velocity", ("roll p", "pitch q", "yaw r"),
         ("raw [rad/s]", "perceived (canal model, unity band gain) [rad/s]"),
         (w_aircraft, [c[2] for c in cabs]), (wa_p, [p[1] for p in cab_p])),
    ]  # fmt: skip
    paths = []
    for name, what, axes, kinds, raw, perc in groups:
        fig, ax = _figure(3, 2, title or what, (12.0, 8.0))
        for j, (kind, (aircraft, cab)) in enumerate(zip(kinds, (raw, perc), strict=True)):
            ax[0][j].set_title(f"{what}, {kind}", fontsize=10)
            for i, axis in enumerate(axes):
                a = ax[i][j]
                a.plot(t, aircraft[:, i], color=_AIRCRAFT, label="aircraft", lw=1.2)
                for r, ((label, _, _), c) in enumerate(zip(cabs, cab, strict=True)):
                    name_r = "cab" if len(cabs) == 1 else f"cab, {label}"
                    a.plot(t, c[:, i], color=f"C{r + 1}", label=name_r, lw=1.2)
                a.set_ylabel(axis)
            ax[0][j].legend(loc="best", fontsize=8)
        p = out_dir / f"{prefix}{name}"
        save_figure(fig, p, dpi=90)
        paths.append(p)
    return paths


def plot_tilt_figure(
    t: np.ndarray,
    runs: Sequence[tuple[str, np.ndarray, np.ndarray, float]],
    path: Path,
    *,
    title: str = "",
) -> Path:
    """Write the tilt-coordination figure: roll and pitch tilt (rad) and their rates (rad/s).

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time, s.
    runs : sequence of (label, tilt, tilt_rate, rate_limit)
        Per run: legend label, tilt angles ``(n, 2)`` (roll, pitch) rad, their rates
        ``(n, 2)`` rad/s, and the tilt rate limit in rad/s (0 = none: no limit line).
    path : pathlib.Path
    title : str

    Returns
    -------
    pathlib.Path
    """
    fig, ax = _figure(2, 2, title or "tilt coordination", (12.0, 6.0))
    for j, axis in enumerate(("roll", "pitch")):
        ax[0][j].set_ylabel(f"{axis} tilt (rad)")
        ax[1][j].set_ylabel(f"{axis} tilt rate (rad/s)")
        for r, (label, tilt, rate, limit) in enumerate(runs):
            colour = f"C{r + 1}"
            name = "washout" if len(runs) == 1 else label
            ax[0][j].plot(t, tilt[:, j], color=colour, label=name)
            ax[1][j].plot(t, rate[:, j], color=colour, label=name)
            if limit > 0.0:
                for sign in (1.0, -1.0):
                    ax[1][j].axhline(
                        sign * limit,
                        color=colour,
                        ls="--",
                        lw=0.8,
                        label=f"rate limit {limit:.4g} rad/s" if sign > 0 else None,
                    )
        ax[1][j].legend(loc="best", fontsize=8)
    if len(runs) > 1:
        ax[0][0].legend(loc="best", fontsize=8)
    save_figure(fig, path, dpi=90)
    return path


def _file_prefix(scenario: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", scenario).strip("._") + "-"


def recording_figures(paths: Sequence[Path], out_dir: Path | None = None) -> list[Path]:
    """PNG figures of one recording, or of several runs of the same input overlaid.

    Parameters
    ----------
    paths : sequence of pathlib.Path
        Recordings of ``fly`` or ``replay``; more than one are overlaid (same input only).
    out_dir : pathlib.Path, optional
        Default: ``<first recording's stem>-figures/`` beside it.

    Returns
    -------
    list of pathlib.Path
        The cue and tilt figures, then the seed paper's figures of the run's case (if any).

    Raises
    ------
    ConfigError
        A file that is not a washout-sim run, or runs of different inputs.
    """
    from washout_sim.cueing.classical.figures import plot_seed_figures

    if not paths:
        raise ConfigError("give at least one recording", key="figures")
    runs = [read_figure_run(p) for p in paths]
    check_same_input(runs)
    first = runs[0]
    out = (
        Path(out_dir) if out_dir is not None else first.path.with_name(f"{first.path.stem}-figures")
    )
    prefix = _file_prefix(first.scenario)
    title = first.scenario if len(runs) == 1 else f"{first.scenario}: {len(runs)} runs"
    t = first.t
    written = plot_cue_figures(
        t,
        first["f_aircraft"],
        first["w_aircraft"],
        [(r.path.stem, r["f_cab"], r["w_cab"]) for r in runs],
        out,
        prefix=prefix,
        title=title,
    )
    tilt = [
        (r.path.stem, r.or_nan("tilt"), r.or_nan("tilt_rate"), r.tilt_rate_limit_rad_s)
        for r in runs
    ]
    written.append(plot_tilt_figure(t, tilt, out / f"{prefix}tilt.png", title=f"{title}: tilt"))
    figures = PAPER_CASES.get(first.scenario, ())
    if figures:
        # The seed figures read the recorded command: what the platform was really asked
        # for, anti-windup included.
        washouts = [
            SimpleNamespace(
                position_B=r["command_position"],
                acceleration_B=r.or_nan("command_acceleration"),
                attitude=r["command_attitude"],
                attitude_rate=r.or_nan("command_attitude_rate"),
            )
            for r in runs
        ]
        labels = ["platform"] if len(runs) == 1 else [r.path.stem for r in runs]
        written += plot_seed_figures(
            t,
            first["f_aircraft"],
            first["w_aircraft"],
            washouts,
            out,
            altitude_m=first.get("altitude_m"),
            labels=labels,
            figures=figures,
        )
    return written
