"""Run OMCT tests through the motion loop that ``fly`` and ``replay`` drive.

Every (test, frequency) point is one independent run of :class:`~washout_sim.run.loop.
MotionLoop` from neutral over the test's input (:mod:`~washout_sim.omct.signals`), in
one call of its compiled block path (:meth:`MotionLoop.run_block`): washout (whichever
algorithm the parameters name), smooth limiter, inverse kinematics, guard, servo, forward
kinematics, cab cues. The points are shared out over a process pool (the runs are
independent; forked workers inherit the compiled kernels).

Outputs are read from the achieved motion: the cab's specific force and angular velocity
at the pilot's head (central differences, estimates at the *previous* step, so they are
compared with the input one step earlier, see :mod:`washout_sim.platform.cues`) and the
achieved attitude (forward kinematics of the servo's lengths).

``ideal_platform=True`` takes the servo out: the achieved pose is the limiter's output
(what inverse kinematics, a transparent servo and forward kinematics would give back) and
the cab cues are computed from it by the same :class:`~washout_sim.platform.cues.CabCues`.
Everything else, limiter and guard included, runs as usual. It is what the analytic
response of the washout is checked against.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from washout_sim.cueing.classical import WashoutParams
from washout_sim.maths.frames import G, euler_to_matrix
from washout_sim.omct.catalogue import FREQUENCIES_RAD_S, TESTS, OmctTest
from washout_sim.omct.files import default_amplitudes
from washout_sim.omct.fit import first_harmonic
from washout_sim.omct.signals import n_steps, omct_input
from washout_sim.platform import PlatformGeometry
from washout_sim.platform.cues import CabCues, cues_run

__all__ = ["OmctPoint", "OmctResult", "run_point", "run_omct"]


@dataclass(frozen=True)
class OmctPoint:
    """One frequency of one test.

    Attributes
    ----------
    omega_rad_s, amplitude : float
        Frequency, and drive amplitude in the test's ``drive_unit``.
    gain : float
        ``|output / input|`` of the first harmonics.
    phase_deg : float
        Phase of output relative to input, deg, in ``(-180, 180]``.
    residual : float
        Fit residual of the output (RMS of what the first harmonic leaves / RMS of it).
    interventions : tuple of str
        Limiter and guard interventions and faults during the run, ``"kind: detail"``.
    min_limiter_scale : float
        Smallest common scale the smooth limiter applied (1 = never acted).
    """

    omega_rad_s: float
    amplitude: float
    gain: float
    phase_deg: float
    residual: float
    interventions: tuple[str, ...]
    min_limiter_scale: float

    @property
    def gain_db(self) -> float:
        """``20 log10(gain)``."""
        return 20.0 * math.log10(self.gain) if self.gain > 0.0 else -math.inf


@dataclass(frozen=True)
class OmctResult:
    """The points of one test, in frequency order."""

    test: OmctTest
    points: tuple[OmctPoint, ...]


def _ideal_cab(blk, geometry: PlatformGeometry, dt: float) -> np.ndarray:
    """Cab cues (n, 6) of the limiter's pose, through the project's CabCues (servo out)."""
    st = blk.stage
    pose = np.concatenate([st["limited_position"], st["limited_attitude"]], axis=1)
    R = np.ascontiguousarray(euler_to_matrix(pose[:, 3:6]).reshape(-1, 9))
    cues = CabCues(geometry, dt)
    out = np.empty((pose.shape[0], 6))
    cues_run(cues.memory, pose, R, out)
    return out


def _output(test: OmctTest, blk, cab: np.ndarray, attitude: np.ndarray) -> np.ndarray:
    """The test's output quantity per step, aligned with the input's time."""
    a = test.out_axis
    y = np.full(attitude.shape[0], np.nan)
    if test.output == "cab_attitude":
        return attitude[:, a].copy()
    # cab cues at row k are the estimate at step k - 1: shift them back by one
    if test.output == "cab_rate":
        y[:-1] = cab[1:, 3 + a]
    elif test.output == "cab_force":
        y[:-1] = cab[1:, a] + (G if a == 2 else 0.0)  # deviation from level trim
    elif test.output == "cab_tilt":  # the gravity-tilt angle: f_x / G pitch, -f_y / G roll
        y[:-1] = cab[1:, 0] / G if a == 1 else -cab[1:, 1] / G
    return y


def run_point(
    washout: WashoutParams,
    geometry: PlatformGeometry,
    number: int,
    omega: float,
    amplitude: float,
    dt: float,
    ideal_platform: bool = False,
) -> OmctPoint:
    """One test at one frequency, from neutral, through the motion loop.

    Parameters
    ----------
    washout : WashoutParams
    geometry : PlatformGeometry
    number : int
        Test number (:data:`~washout_sim.omct.catalogue.TESTS`).
    omega : float
        rad/s.
    amplitude : float
        Drive amplitude, in the test's ``drive_unit``.
    dt : float
        Loop step, s.
    ideal_platform : bool
        Take the servo out (module docstring).

    Returns
    -------
    OmctPoint
    """
    from washout_sim.run.loop import MotionLoop

    test = TESTS[number]
    inp = omct_input(test, omega, amplitude, dt)
    loop = MotionLoop(washout, geometry, dt)
    blk = loop.run_block(inp.f_A, inp.w_A)
    st = blk.stage
    if ideal_platform:
        cab = _ideal_cab(blk, geometry, dt)
        attitude = st["limited_attitude"]
    else:
        cab = np.concatenate([st["cab_specific_force"], st["cab_angular_velocity"]], axis=1)
        attitude = st["attitude"]
    y = _output(test, blk, cab, attitude)
    w = inp.window
    t = inp.t[w]
    Y_in, _ = first_harmonic(t, inp.reference[w], omega)
    Y_out, residual = first_harmonic(t, y[w], omega)
    H = Y_out / Y_in
    events = [f"{ev.kind}: {ev.detail}" for _, ev in blk.events]
    if blk.input_fault.any():
        events.append(f"input_fault: {int(blk.input_fault.sum())} samples")
    return OmctPoint(
        omega_rad_s=float(omega),
        amplitude=float(amplitude),
        gain=float(abs(H)),
        phase_deg=float(np.degrees(np.angle(H))),
        residual=float(residual),
        interventions=tuple(events),
        min_limiter_scale=float(st["scale"].min()),
    )


def _job(args) -> OmctPoint:
    return run_point(*args)


def _warm_up(washout: WashoutParams, geometry: PlatformGeometry, dt: float) -> None:
    """Compile (or load) the loop's kernels here, so forked workers inherit them."""
    from washout_sim.run.loop import MotionLoop

    f = np.zeros((2, 3))
    f[:, 2] = -G
    MotionLoop(washout, geometry, dt).run_block(f, np.zeros((2, 3)))


def run_omct(
    washout: WashoutParams,
    geometry: PlatformGeometry,
    *,
    tests: tuple[int, ...] = tuple(TESTS),
    amplitudes: dict[int, np.ndarray] | None = None,
    rate_hz: float = 120.0,
    ideal_platform: bool = False,
    workers: int | None = None,
) -> list[OmctResult]:
    """Run OMCT tests at the 12 frequencies.

    Parameters
    ----------
    washout : WashoutParams
    geometry : PlatformGeometry
    tests : tuple of int
        Test numbers.
    amplitudes : dict of int -> array of 12, optional
        Drive amplitudes by test (default: ``default_amplitudes.toml``).
    rate_hz : float
        Loop rate.
    ideal_platform : bool
        Take the servo out (module docstring).
    workers : int, optional
        Processes (default: the usable cores, at most 2 on a 2-core machine); 1 runs
        everything in this process. The results do not depend on it.

    Returns
    -------
    list of OmctResult
        In the order of ``tests``.
    """
    amps = default_amplitudes() if amplitudes is None else amplitudes
    dt = 1.0 / rate_hz
    jobs = [
        (washout, geometry, n, float(w), float(amps[n][i]), dt, ideal_platform)
        for n in tests
        for i, w in enumerate(FREQUENCIES_RAD_S)
    ]
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    workers = max(1, min(workers, len(jobs)))
    if workers == 1:
        points = [_job(j) for j in jobs]
    else:
        _warm_up(washout, geometry, dt)
        # longest runs first, so no worker is left with a long one at the end
        order = sorted(range(len(jobs)), key=lambda k: -n_steps(jobs[k][3], dt))
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            done = list(pool.map(_job, [jobs[k] for k in order]))
        points = [None] * len(jobs)
        for k, p in zip(order, done, strict=True):
            points[k] = p
    nf = len(FREQUENCIES_RAD_S)
    return [OmctResult(TESTS[n], tuple(points[j * nf : (j + 1) * nf])) for j, n in enumerate(tests)]
