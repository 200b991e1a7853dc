"""The seed paper's Figures 4-8, drawn from one washout run or several overlaid.

What each figure of the seed paper (sec. 3.2) shows, and what is drawn here:

- Fig. 4, vertical displacement, level flight to climb: the cockpit's (aircraft's) vertical
  motion on top, the platform's vertical displacement below. Drawn: the aircraft's
  altitude change if given, else its heave cue ``f_z + G``; below, the platform ``z``.
- Fig. 5, position of the platform (about 19 in before it is washed out): platform
  displacement x, y, z, one row each.
- Fig. 6, longitudinal acceleration (peaks at about 0.03 g, then washed out): the aircraft's
  ``f_x`` on top, the platform's x acceleration below.
- Fig. 7, yaw rate through the filter (aircraft rate rising to 15 deg/s in about 10 s):
  aircraft ``r`` and the platform's commanded yaw rate.
- Fig. 8, yaw angle through the filter: the platform's commanded yaw angle.

Units: SI on the left axis, as in the metrics and the Rerun view (m, m/s^2, rad, rad/s);
the paper's own unit (in, g, deg, deg/s) on a secondary right axis, so that a value can be
read against the paper directly.

Matplotlib is used through its object API with the Agg canvas: no pyplot, no global
backend switch, safe in worker processes and CI.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from washout_sim.cueing.classical.washout import WashoutRun
from washout_sim.infra.output_path import save_figure
from washout_sim.maths.frames import G

__all__ = ["SEED_FIGURES", "plot_seed_figures"]

#: File name of each of the seed paper's figures, by figure number.
SEED_FIGURES = {
    4: "fig4_vertical_displacement.png",
    5: "fig5_platform_position.png",
    6: "fig6_longitudinal_acceleration.png",
    7: "fig7_yaw_rate.png",
    8: "fig8_yaw_angle.png",
}

_IN = 0.0254  # m per inch (the paper reports inches)
_DEG = math.pi / 180.0  # rad per degree
_AIRCRAFT = "C0"


def _figure(nrows: int, title: str) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(7.0, 1.0 + 2.2 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0])
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def _paper_unit(ax: Axes, si_per_unit: float, label: str) -> None:
    """A right-hand axis in the paper's unit (``si_per_unit`` SI units in one of it)."""
    ax.secondary_yaxis(
        "right", functions=(lambda v: v / si_per_unit, lambda u: u * si_per_unit)
    ).set_ylabel(label)


def _save(fig: Figure, path: Path) -> Path:
    return save_figure(fig, path, dpi=100)


def _run_colour(i: int) -> str:
    return f"C{i + 1}"  # C0 is the aircraft's


def plot_seed_figures(
    t: np.ndarray,
    f_A: np.ndarray,
    w_A: np.ndarray,
    washout: WashoutRun | Sequence[WashoutRun],
    out_dir: str | Path,
    *,
    altitude_m: np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    figures: Sequence[int] = (4, 5, 6, 7, 8),
) -> list[Path]:
    """Write PNGs in the manner of the seed paper's Figures 4-8.

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time, s.
    f_A : numpy.ndarray, shape ``(n, 3)``
        Aircraft specific force at the pilot's head, body axes, m/s^2.
    w_A : numpy.ndarray, shape ``(n, 3)``
        Aircraft body rates, rad/s.
    washout : WashoutRun or sequence of WashoutRun
        The washout's output for these inputs (``ClassicalWashout.run``, or any object
        with ``position_B``, ``acceleration_B``, ``attitude``, ``attitude_rate`` of
        shape ``(n, 3)``); several are overlaid, one colour each.
    out_dir : str or pathlib.Path
        Directory to write into (created if missing).
    altitude_m : numpy.ndarray, shape ``(n,)``, optional
        Aircraft altitude, m, for the top trace of Fig. 4.
    labels : sequence of str, optional
        Legend label of each washout run; default ``platform`` (one run) or ``run 1`` ...
    figures : sequence of int
        Which of the figures 4..8 to draw.

    Returns
    -------
    list of pathlib.Path
        The files of :data:`SEED_FIGURES` for ``figures``, in increasing figure number.
    """
    runs = [washout] if hasattr(washout, "position_B") else list(washout)
    if labels is None:
        labels = ["platform"] if len(runs) == 1 else [f"run {i + 1}" for i in range(len(runs))]
    if len(labels) != len(runs) or not runs:
        raise ValueError("give one label per washout run, and at least one run")
    wanted = sorted(set(figures))
    if not set(wanted) <= set(SEED_FIGURES):
        raise ValueError(f"figures must be among {sorted(SEED_FIGURES)}, got {list(figures)}")
    t = np.asarray(t, dtype=float)
    f_A = np.asarray(f_A, dtype=float)
    w_A = np.asarray(w_A, dtype=float)
    n = t.shape[0]
    if f_A.shape != (n, 3) or w_A.shape != (n, 3):
        raise ValueError("t (n,), f_A (n, 3) and w_A (n, 3) must match")
    for run in runs:
        if run.position_B.shape != (n, 3):
            raise ValueError("every washout run must have n samples, like t")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    draw = {4: _fig4, 5: _fig5, 6: _fig6, 7: _fig7, 8: _fig8}
    paths = []
    for number in wanted:
        fig = draw[number](t, f_A, w_A, runs, labels, altitude_m)
        paths.append(_save(fig, out / SEED_FIGURES[number]))
    return paths


def _legend(ax: Axes, count: int) -> None:
    if count > 1:
        ax.legend(loc="best", fontsize=8)


def _plot_runs(ax: Axes, t, runs, labels, series: str, k: int, ylabel: str, unit) -> None:
    """Column ``k`` of each run's ``series`` (e.g. ``position_B``), in its colour and
    labelled, on an axis labelled ``ylabel`` with the paper's ``unit`` (SI per unit, its
    label) at the right."""
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ax.plot(t, getattr(run, series)[:, k], color=_run_colour(i), label=label)
    ax.set_ylabel(ylabel)
    _paper_unit(ax, *unit)


def _fig4(t, f_A, w_A, runs, labels, altitude_m) -> Figure:
    fig, (top, bottom) = _figure(2, "Fig. 4: vertical displacement")
    if altitude_m is not None:
        alt = np.asarray(altitude_m, dtype=float)
        top.plot(t, alt - alt[0], color=_AIRCRAFT)
        top.set_ylabel("aircraft altitude\nchange (m)")
    else:
        top.plot(t, f_A[:, 2] + G, color=_AIRCRAFT)
        top.set_ylabel("aircraft heave cue\nf_z + g (m/s$^2$)")
    _plot_runs(bottom, t, runs, labels, "position_B", 2, "platform z (m, down)", (_IN, "(in)"))
    _legend(bottom, len(runs))
    return fig


def _fig5(t, f_A, w_A, runs, labels, altitude_m) -> Figure:
    fig, axes = _figure(3, "Fig. 5: platform position")
    for k, (ax, name) in enumerate(zip(axes, ("x (fwd)", "y (right)", "z (down)"), strict=True)):
        _plot_runs(ax, t, runs, labels, "position_B", k, f"platform {name} (m)", (_IN, "(in)"))
    _legend(axes[0], len(runs))
    return fig


def _fig6(t, f_A, w_A, runs, labels, altitude_m) -> Figure:
    fig, (top, bottom) = _figure(2, "Fig. 6: longitudinal acceleration")
    top.plot(t, f_A[:, 0], color=_AIRCRAFT)
    top.set_ylabel("aircraft f_x (m/s$^2$)")
    _paper_unit(top, G, "(g)")
    _plot_runs(
        bottom, t, runs, labels, "acceleration_B", 0, "platform x accel. (m/s$^2$)", (G, "(g)")
    )
    _legend(bottom, len(runs))
    return fig


def _fig7(t, f_A, w_A, runs, labels, altitude_m) -> Figure:
    fig, (ax,) = _figure(1, "Fig. 7: yaw rate through the filter")
    ax.plot(t, w_A[:, 2], color=_AIRCRAFT, label="aircraft r")
    names = ["platform yaw rate"] if len(runs) == 1 else [f"platform yaw rate, {x}" for x in labels]
    _plot_runs(ax, t, runs, names, "attitude_rate", 2, "yaw rate (rad/s)", (_DEG, "(deg/s)"))
    ax.legend(loc="best", fontsize=8)
    return fig


def _fig8(t, f_A, w_A, runs, labels, altitude_m) -> Figure:
    fig, (ax,) = _figure(1, "Fig. 8: yaw angle through the filter")
    _plot_runs(ax, t, runs, labels, "attitude", 2, "platform yaw (rad)", (_DEG, "(deg)"))
    _legend(ax, len(runs))
    return fig
