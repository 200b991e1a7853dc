"""Draw the README's platform geometry figure (docs/platform-geometry.png).

The default platform seen from above: {B}'s x axis forward (up the page), y right, z down
(into the page), so azimuths run clockwise from +x. Base joints are circles, platform
joints at neutral squares, each leg a line labelled l1..l6 (the order every output sends).

    .venv/bin/python scripts/make_geometry_figure.py [PLATFORM] [-o FILE]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from washout_sim.platform import load_platform  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("platform", nargs="?", default="default", help="a preset or a TOML file")
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "platform-geometry.png")
    args = ap.parse_args()
    g = load_platform(args.platform)
    b = g.base_joints_m  # in {B}
    p = g.platform_joints_m + g.neutral_p_BP_B  # in {B} at neutral (no rotation)

    def page(v):  # {B} (x fwd, y right) -> page (right, up)
        return v[..., 1], v[..., 0]

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    for i in range(6):
        (bx, by), (px, py) = page(b[i]), page(p[i])
        ax.plot([bx, px], [by, py], color="0.45", lw=1.5, zorder=1)
        mx, my = 0.5 * (bx + px), 0.5 * (by + py)
        ax.annotate(
            f"l{i + 1}",
            (mx, my),
            fontsize=11,
            fontweight="bold",
            ha="center",
            va="center",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none"},
        )
        az_b = math.degrees(math.atan2(b[i, 1], b[i, 0])) % 360
        ax.annotate(
            f"{az_b:.2f}\N{DEGREE SIGN}",
            (bx, by),
            xytext=(bx * 1.16, by * 1.16),
            fontsize=8,
            ha="center",
            va="center",
            color="tab:blue",
        )
    ax.scatter(*page(b), s=60, color="tab:blue", label="base joints ({B}, z = 0)", zorder=2)
    ax.scatter(
        *page(p),
        s=60,
        marker="s",
        color="tab:orange",
        label=f"platform joints at neutral (z = {p[0, 2]:.3f} m in {{B}})",
        zorder=2,
    )
    r = float(np.max(np.hypot(b[:, 0], b[:, 1])))
    ax.annotate("", xy=(0, 0.45 * r), xytext=(0, 0), arrowprops={"arrowstyle": "->", "lw": 2})
    ax.annotate("", xy=(0.45 * r, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->", "lw": 2})
    ax.text(0.03 * r, 0.47 * r, "x (forward)", fontsize=10)
    ax.text(0.47 * r, -0.09 * r, "y (right)", fontsize=10)
    ax.text(-0.05 * r, -0.1 * r, "z down\n(into the page)", fontsize=8, ha="right", va="top")
    ax.set_title(
        f"platform '{args.platform}' from above: azimuths clockwise from +x\n"
        "(blue: base joint azimuth; legs l1..l6 in output order)",
        fontsize=10,
    )
    ax.set_xlabel("y, m")
    ax.set_ylabel("x, m")
    ax.set_aspect("equal")
    lim = 1.3 * r
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower center", fontsize=8, bbox_to_anchor=(0.5, -0.02))
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(args.output)


if __name__ == "__main__":
    main()
