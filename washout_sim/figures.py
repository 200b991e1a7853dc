"""PNG figures of a recording: aircraft vs cab cues, raw and perceived, per axis.

The seed paper's Figures 4-8 are drawn by :mod:`washout_sim.washout.figures`; this module
draws the cue comparison that the metrics summarise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_cue_figures"]


def plot_cue_figures(
    t: np.ndarray,
    f_aircraft: np.ndarray,
    w_aircraft: np.ndarray,
    f_cab: np.ndarray,
    w_cab: np.ndarray,
    out_dir: Path,
    *,
    title: str = "",
) -> list[Path]:
    """Write ``cues-specific-force.png`` and ``cues-angular-velocity.png``.

    Each has one row per axis and two columns: raw signals, and the same signals through
    the vestibular models (otolith for specific force, canals for angular velocity).

    Parameters
    ----------
    t : numpy.ndarray, shape ``(n,)``
        Time, s (uniform).
    f_aircraft, f_cab : numpy.ndarray, shape ``(n, 3)``
        Specific force, m/s^2 (body FRD / cab frame).
    w_aircraft, w_cab : numpy.ndarray, shape ``(n, 3)``
        Angular velocity, rad/s.
    out_dir : pathlib.Path
    title : str

    Returns
    -------
    list of pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from washout_sim.perception import perceive

    dt = float(t[1] - t[0]) if t.size > 1 else 1.0 / 120.0
    fa_p, wa_p = perceive(t, f_aircraft, w_aircraft, dt)
    fc_p, wc_p = perceive(t, f_cab, w_cab, dt)
    out_dir.mkdir(parents=True, exist_ok=True)
    groups = [
        ("cues-specific-force.png", "specific force", "m/s$^2$", ("x", "y", "z"),
         (f_aircraft, f_cab), (fa_p, fc_p), 1.0),
        ("cues-angular-velocity.png", "angular velocity", "deg/s", ("roll p", "pitch q", "yaw r"),
         (w_aircraft, w_cab), (wa_p, wc_p), 180.0 / np.pi),
    ]  # fmt: skip
    paths = []
    for name, what, unit, axes, raw, perc, scale in groups:
        fig, ax = plt.subplots(3, 2, figsize=(12, 8), sharex=True, squeeze=False)
        for i, axis in enumerate(axes):
            for j, (pair, kind) in enumerate(((raw, "raw"), (perc, "perceived"))):
                a = ax[i][j]
                a.plot(t, pair[0][:, i] * scale, label="aircraft", lw=1.2)
                a.plot(t, pair[1][:, i] * scale, label="cab", lw=1.2)
                a.set_ylabel(f"{axis} [{unit}]")
                a.grid(True, alpha=0.3)
                if i == 0:
                    a.set_title(f"{what}, {kind}")
                    a.legend(loc="best", fontsize=8)
        for j in range(2):
            ax[2][j].set_xlabel("t [s]")
        fig.suptitle(title or what)
        fig.tight_layout()
        p = out_dir / name
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths
