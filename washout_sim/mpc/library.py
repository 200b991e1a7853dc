"""The MPC over kept flights through the motion loop, into the cue metrics.

:func:`run_mpc` is :meth:`~washout_sim.pipeline.MotionLoop.run_block` with the MPC (the
loop steps it in Python, the compiled platform stage behind it), its outputs gathered by
name; :func:`mpc_doc` and :func:`classical_doc` are the metrics documents of a kept flight
through the same path (``washout_sim.tune.library.scenario_metrics``), so the MPC and the
classical presets are compared on exactly the numbers ``fly`` and ``replay`` give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from washout_sim.mpc.params import MpcParams
from washout_sim.platform import PlatformGeometry

__all__ = [
    "CLASSICAL",
    "NO_MOTION",
    "Comparison",
    "MpcRun",
    "classical_doc",
    "compare",
    "mpc_doc",
    "run_mpc",
    "scaled_washout",
]

#: The classical presets the MPC is compared with.
CLASSICAL = ("paper", "simona")

#: The name of the motionless drive (every gain 0) in the library's tables.
NO_MOTION = "no motion"


@dataclass(frozen=True, eq=False)
class MpcRun:
    """What :func:`run_mpc` gathered, one row per loop step.

    Attributes
    ----------
    command : numpy.ndarray, shape ``(n, size)``
        The algorithm's output buffers (:data:`~washout_sim.mpc.algorithm.MPC_LAYOUT`).
    input_fault : numpy.ndarray of bool, shape ``(n,)``
    f_cab, w_cab : numpy.ndarray, shape ``(n, 3)``
        Cab specific force and angular velocity at the pilot's head.
    length, velocity, acceleration : numpy.ndarray, shape ``(n, 6)``
        Achieved leg states.
    scale : numpy.ndarray, shape ``(n,)``
        The limiter's scale.
    fk_residual : numpy.ndarray, shape ``(n,)``
    events : list of (int, str, str)
        Step index, kind, detail: the platform's and the algorithm's.
    """

    command: np.ndarray
    input_fault: np.ndarray
    f_cab: np.ndarray
    w_cab: np.ndarray
    length: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    scale: np.ndarray
    fk_residual: np.ndarray
    events: list

    @property
    def limiter_interventions(self) -> int:
        """Limiter and guard interventions (their start events), as the metrics count them."""
        from washout_sim.block_signals import is_intervention

        return sum(1 for _, kind, _ in self.events if is_intervention(kind))


def run_mpc(
    params: MpcParams,
    geometry: PlatformGeometry,
    dt: float,
    f_A: np.ndarray,
    w_A: np.ndarray,
    *,
    preview: bool = False,
) -> MpcRun:
    """Run the MPC through the motion loop over aircraft cues, from the first sample's trim.

    Parameters
    ----------
    params : MpcParams
    geometry : PlatformGeometry
    dt : float
        Loop step, s.
    f_A, w_A : numpy.ndarray, shape ``(n, 3)``
        Aircraft specific force (m/s^2) and body rates (rad/s) per step.
    preview : bool
        Let the MPC know the cues ahead (:meth:`MpcCueing.set_preview`), as a replay can.

    Returns
    -------
    MpcRun
    """
    from washout_sim.pipeline import MotionLoop

    loop = MotionLoop(params, geometry, dt)
    if preview:
        loop.cueing.set_preview(f_A, w_A)
    blk = loop.run_block(f_A, w_A)
    st = blk.stage
    return MpcRun(
        command=blk.washout,
        input_fault=blk.input_fault,
        f_cab=st["cab_specific_force"],
        w_cab=st["cab_angular_velocity"],
        length=st["length"],
        velocity=st["velocity"],
        acceleration=st["acceleration"],
        scale=st["scale"],
        fk_residual=st["fk_residual"],
        events=[(k, ev.kind, ev.detail) for k, ev in blk.events],
    )


def mpc_doc(
    sc, params: MpcParams, geometry: PlatformGeometry, *, preview: bool = False
) -> dict[str, Any]:
    """The metrics document of one kept flight (``FlownScenario``) with the MPC.

    As :func:`~washout_sim.metrics.metrics_to_json` gives it (``washout = "mpc"``), plus
    ``solve_failures``: the MPC's failed solves. ``preview``: the MPC knows the flight's
    cues ahead (as ``replay --preview``).
    """
    from washout_sim.block_signals import block_cue_signals
    from washout_sim.metrics import compute_metrics, metrics_to_json
    from washout_sim.pipeline import MotionLoop

    loop = MotionLoop(params, geometry, 1.0 / sc.rate_hz)
    if preview:
        loop.cueing.set_preview(sc.f_A, sc.w_A)
    blk = loop.run_block(sc.f_A, sc.w_A)
    ms = compute_metrics(block_cue_signals(loop, sc.f_A, sc.w_A, blk))
    doc = metrics_to_json(ms, scenario=sc.name, algorithm="mpc", params_hash="", washout="mpc")
    doc["solve_failures"] = sum(1 for _, ev in blk.events if ev.kind == "mpc_solve_failed")
    return doc


def classical_doc(sc, preset: str, geometry: PlatformGeometry) -> dict[str, Any]:
    """The metrics document of one kept flight with a classical preset (``run_block``);
    ``preset`` :data:`NO_MOTION` is the motionless drive (:func:`scaled_washout` of paper
    by 0)."""
    from washout_sim.metrics import metrics_to_json
    from washout_sim.tune.library import scenario_metrics
    from washout_sim.washout import load_washout

    params = scaled_washout(load_washout("paper"), 0.0) if preset == NO_MOTION else None
    ms = scenario_metrics(sc, params or load_washout(preset), geometry)
    return metrics_to_json(
        ms, scenario=sc.name, algorithm="classical", params_hash="", washout=preset
    )


def _v(doc: dict[str, Any], name: str) -> float:
    v = doc["metrics"][name]["value"]
    return math.nan if v is None else float(v)


def _total(docs, name: str) -> float:
    return float(sum(_v(d, name) for d in docs))


@dataclass(frozen=True)
class Comparison:
    """The MPC against the classical presets over a library (issue 16, item 6; the score
    and library score of issue 27).

    Attributes
    ----------
    best : str
        The classical preset with the lower library score.
    wins : int
        Scenarios where the MPC scores lower than both presets.
    scores : dict of str to float
        Library scores of ``"mpc"`` and each preset: the geometric mean over the scenarios
        of the score's ratio to ``paper``'s (:func:`~washout_sim.metrics.score.library_ratio`;
        paper 1.0).
    means : dict of str to float
        The plain mean scores, for reference.
    false_cue_s : dict of str to float
        Perceived false-cue time summed over the library, s.
    interventions : dict of str to float
        Limiter and guard interventions summed over the library.
    peak_use_pct : float
        The MPC's largest peak stroke, velocity or acceleration use, %.
    solve_failures : int
        The MPC's failed solves over the library.
    """

    best: str
    wins: int
    n: int
    scores: dict[str, float]
    means: dict[str, float]
    false_cue_s: dict[str, float]
    interventions: dict[str, float]
    peak_use_pct: float
    solve_failures: int

    @property
    def gain(self) -> float:
        """How much lower the MPC's library score is than the best preset's (fraction)."""
        return 1.0 - self.scores["mpc"] / self.scores[self.best]

    def checks(self) -> list[tuple[str, bool]]:
        """The issue's four criteria: ``(text, holds)``."""
        b = self.best
        o = next(k for k in self.scores if k not in ("mpc", b))
        fc, lim, sc = self.false_cue_s, self.interventions, self.scores
        return [
            (
                f"beats the better of paper and simona in {self.wins} of {self.n} scenarios (>= 6)",
                self.wins >= 6,
            ),
            (
                f"library score (ratio to paper) {sc['mpc']:.4g} vs {b} {sc[b]:.4g} "
                f"({o} {sc[o]:.4g}): {100 * self.gain:.1f} % better (>= 25 %)",
                self.gain >= 0.25,
            ),
            (
                f"false-cue time {fc['mpc']:.3g} s vs {b} {fc[b]:.3g} s ({o} {fc[o]:.3g} s)",
                fc["mpc"] <= fc[b],
            ),
            (
                f"peak use {self.peak_use_pct:.1f} % (<= 100 %), limiter interventions "
                f"{lim['mpc']:g} vs {b} {lim[b]:g} ({o} {lim[o]:g})",
                self.peak_use_pct <= 100.0 and lim["mpc"] <= lim[b],
            ),
        ]


def compare(mpc: list[dict[str, Any]], classical: dict[str, list[dict[str, Any]]]) -> Comparison:
    """Compare the MPC's metrics documents with the presets' (same scenarios, same order;
    ``classical`` holds ``paper``, the reference of the library score)."""
    from washout_sim.metrics.score import library_ratio, library_score

    paper = {d["scenario"]: d for d in classical["paper"]}
    every = {"mpc": mpc, **classical}
    scores = {k: library_ratio(v, paper) for k, v in every.items()}
    best = min(classical, key=lambda k: scores[k])
    per_best = [min(_v(d, "score") for d in row) for row in zip(*classical.values(), strict=True)]
    wins = sum(_v(m, "score") < b for m, b in zip(mpc, per_best, strict=True))
    peak = max(
        _v(m, f"{k}.peak_use_pct") for m in mpc for k in ("stroke", "velocity", "acceleration")
    )
    return Comparison(
        best=best,
        wins=int(wins),
        n=len(mpc),
        scores=scores,
        means={k: library_score(v) for k, v in every.items()},
        false_cue_s={k: _total(v, "overall.perceived.false_cue_time_s") for k, v in every.items()},
        interventions={k: _total(v, "limiter.interventions") for k, v in every.items()},
        peak_use_pct=peak,
        solve_failures=sum(int(d.get("solve_failures", 0)) for d in mpc),
    )


def scaled_washout(params, k: float):
    """A classical washout with every gain times ``k`` (``0 <= k``, each gain kept in its
    range): the high-pass gains ``translational.x/y/z``, the tilt's and ``rotational.*``.

    ``k = 0`` is the motionless drive: every channel off, the platform holds its start pose
    and gives no cue at all (the drive the score must rank last, issue 27).

    Parameters
    ----------
    params : WashoutParams
        A classical washout (``algorithm = "classical"``).
    k : float
        Common gain factor.

    Returns
    -------
    WashoutParams
    """
    from dataclasses import replace

    if not (math.isfinite(k) and k >= 0.0):
        raise ValueError(f"gain factor must be >= 0, got {k!r}")

    def g(section):
        return replace(section, gain=section.gain * k)

    tr, rot = params.translational, params.rotational
    return replace(
        params,
        translational=replace(tr, x=g(tr.x), y=g(tr.y), z=g(tr.z)),
        tilt=g(params.tilt),
        rotational=replace(rot, roll=g(rot.roll), pitch=g(rot.pitch), yaw=g(rot.yaw)),
    )
