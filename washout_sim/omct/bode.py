"""Bode figures of OMCT results: one PNG per test group, gain (dB) and phase (deg).

Imports matplotlib (Agg backend) when called; not imported by ``washout_sim.omct``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from washout_sim.infra.output_path import save_figure
from washout_sim.omct.catalogue import GROUPS
from washout_sim.omct.files import Boundary
from washout_sim.omct.run import OmctResult

__all__ = ["bode_figures"]


def _slug(group: str) -> str:
    return group.replace(" ", "-")


def bode_figures(
    results: list[OmctResult],
    out_dir: Path,
    *,
    boundaries: dict[int, Boundary] | None = None,
    title: str = "",
) -> list[Path]:
    """Write ``omct-<group>.png`` for every group with a result; returns the paths.

    Gain in dB and phase in deg (unwrapped along frequency) against rad/s on a log axis;
    points where a limiter or guard intervened are ringed; criterion regions from
    ``boundaries`` are shaded (a bound given at a frequency only on one side is drawn as
    a line).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_number = {r.test.number: r for r in results}
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for group, numbers in GROUPS:
        present = [by_number[n] for n in numbers if n in by_number]
        if not present:
            continue
        fig, (ax_g, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.5))
        for res in present:
            w = np.array([p.omega_rad_s for p in res.points])
            g = np.array([p.gain_db for p in res.points])
            ph = np.degrees(np.unwrap(np.radians([p.phase_deg for p in res.points])))
            label = f"{res.test.number}: {res.test.name}"
            (line,) = ax_g.semilogx(w, g, "o-", ms=4, label=label)
            ax_p.semilogx(w, ph, "o-", ms=4, color=line.get_color())
            hit = np.array([bool(p.interventions) for p in res.points])
            if hit.any():
                for ax, y in ((ax_g, g), (ax_p, ph)):
                    ax.plot(w[hit], y[hit], "o", ms=10, mfc="none", color="red")
            b = (boundaries or {}).get(res.test.number)
            if b is not None:
                c = line.get_color()
                for ax, lo, hi in (
                    (ax_g, b.gain_db_lower, b.gain_db_upper),
                    (ax_p, b.phase_deg_lower, b.phase_deg_upper),
                ):
                    both = ~np.isnan(lo) & ~np.isnan(hi)
                    ax.fill_between(w, lo, hi, where=both, color=c, alpha=0.15, lw=0)
                    ax.semilogx(w, lo, "--", color=c, lw=0.8)
                    ax.semilogx(w, hi, "--", color=c, lw=0.8)
        ax_g.set_ylabel("gain (dB)")
        ax_p.set_ylabel("phase (deg)")
        ax_p.set_xlabel("frequency (rad/s)")
        for ax in (ax_g, ax_p):
            ax.grid(True, which="both", alpha=0.3)
        ax_g.legend(fontsize=8)
        head = f"OMCT, {group}" + (f" ({title})" if title else "")
        ax_g.set_title(head + "\nred rings: a limiter or guard acted", fontsize=10)
        fig.tight_layout()
        path = out_dir / f"omct-{_slug(group)}.png"
        save_figure(fig, path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
