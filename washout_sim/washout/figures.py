"""The seed paper's Figures 4-8, drawn from a washout run.

What each figure of the seed paper (sec. 3.2) shows, and what is drawn here:

- Fig. 4, vertical displacement, level flight to climb: the cockpit's (aircraft's) vertical
  motion on top, the platform's vertical displacement below. Drawn: the aircraft's
  altitude change if given, else its heave cue ``f_z + G``; below, the platform ``z``.
- Fig. 5, position of the platform (about 19 in before it is washed out): platform
  displacement x, y, z, with an inch scale on the right.
- Fig. 6, longitudinal acceleration (peaks at about 0.03 g, then washed out): the platform's
  x acceleration in g, over the aircraft's ``f_x`` in g.
- Fig. 7, yaw rate through the filter (aircraft rate rising to 15 deg/s in about 10 s):
  aircraft ``r`` and the platform's yaw rate, deg/s.
- Fig. 8, yaw angle through the filter: the platform's yaw angle, deg.

Matplotlib is used through its object API with the Agg canvas: no pyplot, no global
backend switch, safe in worker processes and CI.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from washout_sim.frames import G
from washout_sim.washout.classical import WashoutRun

__all__ = ["plot_seed_figures"]

_IN = 0.0254  # m per inch (the paper reports inches)


def _figure(nrows: int, title: str) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(7.0, 1.0 + 2.2 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0])
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    return fig, axes


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    return path


def plot_seed_figures(
    t: np.ndarray,
    f_A: np.ndarray,
    w_A: np.ndarray,
    washout: WashoutRun,
    out_dir: str | Path,
    *,
    altitude_m: np.ndarray | None = None,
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
    washout : WashoutRun
        The washout's output for these inputs (``ClassicalWashout.run``).
    out_dir : str or pathlib.Path
        Directory to write into (created if missing).
    altitude_m : numpy.ndarray, shape ``(n,)``, optional
        Aircraft altitude, m, for the top trace of Fig. 4.

    Returns
    -------
    list of pathlib.Path
        ``fig4_vertical_displacement.png`` ... ``fig8_yaw_angle.png``, in order.
    """
    t = np.asarray(t, dtype=float)
    f_A = np.asarray(f_A, dtype=float)
    w_A = np.asarray(w_A, dtype=float)
    n = t.shape[0]
    if f_A.shape != (n, 3) or w_A.shape != (n, 3) or washout.position_B.shape != (n, 3):
        raise ValueError("t (n,), f_A (n, 3), w_A (n, 3) and the washout run must match")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    deg = 180.0 / math.pi
    paths = []

    fig, (top, bottom) = _figure(2, "Fig. 4: vertical displacement")
    if altitude_m is not None:
        alt = np.asarray(altitude_m, dtype=float)
        top.plot(t, alt - alt[0], color="C0")
        top.set_ylabel("aircraft altitude\nchange (m)")
    else:
        top.plot(t, f_A[:, 2] + G, color="C0")
        top.set_ylabel("aircraft heave cue\nf_z + g (m/s$^2$)")
    bottom.plot(t, washout.position_B[:, 2], color="C1")
    bottom.set_ylabel("platform z (m, down)")
    paths.append(_save(fig, out / "fig4_vertical_displacement.png"))

    fig, (ax,) = _figure(1, "Fig. 5: platform position")
    for i, name in enumerate("xyz"):
        ax.plot(t, washout.position_B[:, i], label=name)
    ax.set_ylabel("displacement (m)")
    ax.secondary_yaxis("right", functions=(lambda m: m / _IN, lambda i: i * _IN)).set_ylabel("(in)")
    ax.legend(loc="best")
    paths.append(_save(fig, out / "fig5_platform_position.png"))

    fig, (top, bottom) = _figure(2, "Fig. 6: longitudinal acceleration")
    top.plot(t, f_A[:, 0] / G, color="C0")
    top.set_ylabel("aircraft f_x (g)")
    bottom.plot(t, washout.acceleration_B[:, 0] / G, color="C1")
    bottom.set_ylabel("platform x accel. (g)")
    paths.append(_save(fig, out / "fig6_longitudinal_acceleration.png"))

    fig, (ax,) = _figure(1, "Fig. 7: yaw rate through the filter")
    ax.plot(t, w_A[:, 2] * deg, label="aircraft r")
    ax.plot(t, washout.attitude_rate[:, 2] * deg, label="platform yaw rate")
    ax.set_ylabel("yaw rate (deg/s)")
    ax.legend(loc="best")
    paths.append(_save(fig, out / "fig7_yaw_rate.png"))

    fig, (ax,) = _figure(1, "Fig. 8: yaw angle through the filter")
    ax.plot(t, washout.attitude[:, 2] * deg, color="C1")
    ax.set_ylabel("platform yaw (deg)")
    paths.append(_save(fig, out / "fig8_yaw_angle.png"))
    return paths
