"""The seed paper's Figures 4-8 are written as PNGs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from washout_sim.frames import G
from washout_sim.washout import PRESETS, ClassicalWashout
from washout_sim.washout.figures import plot_seed_figures

DT = 1.0 / 120.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _seed_inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Level to climb (pull-up, then a sustained forward component) and the yaw ramp of
    seed Fig. 7 (15 deg/s after about 10 s)."""
    t = np.arange(0.0, 30.0, DT)
    f = np.zeros((len(t), 3))
    f[:, 2] = -G
    f[(t > 5.0) & (t < 8.0), 2] = -1.2 * G
    f[t > 5.0, 0] = 0.3
    w = np.zeros((len(t), 3))
    w[:, 2] = math.radians(15.0) * np.clip(t / 10.0, 0.0, 1.0)
    return t, f, w


def test_writes_five_non_empty_pngs(tmp_path: Path) -> None:
    t, f, w = _seed_inputs()
    res = ClassicalWashout(PRESETS["paper"], DT).run(f, w)
    out = tmp_path / "figs"
    paths = plot_seed_figures(t, f, w, res, out, altitude_m=np.cumsum(-f[:, 2] - G) * DT)
    assert [p.name for p in paths] == [
        "fig4_vertical_displacement.png",
        "fig5_platform_position.png",
        "fig6_longitudinal_acceleration.png",
        "fig7_yaw_rate.png",
        "fig8_yaw_angle.png",
    ]
    for p in paths:
        data = p.read_bytes()
        assert p.parent == out and data.startswith(PNG_MAGIC) and len(data) > 5000


def test_without_altitude_and_mismatched_inputs(tmp_path: Path) -> None:
    t, f, w = _seed_inputs()
    res = ClassicalWashout(PRESETS["simona"], DT).run(f, w)
    assert len(plot_seed_figures(t, f, w, res, tmp_path)) == 5
    with pytest.raises(ValueError):
        plot_seed_figures(t[:-1], f, w, res, tmp_path)
