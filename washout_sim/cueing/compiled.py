"""The fused loop kernel's shared part: the command, the platform stage, its rows.

A compiled cueing algorithm (:attr:`CueingAlgorithm.compiled`) runs in one compiled
block kernel with the platform stage. The kernel takes each stage's one buffer -- the
platform stage's (:attr:`PlatformStage.buffer`, :data:`~washout_sim.platform.stage.STAGE`),
the loop's (:data:`LOOP`) and the algorithm's own (:attr:`Compiled.buffer`) -- and reads
each by name, as a record of its layout: a block kernel has the signature of
:func:`washout_sim.cueing.classical.algorithm.classical_block`, views the buffers and the
output rows as records once per call (:func:`stage_record`, :func:`loop_record`,
:func:`output_rows`) and calls
:func:`platform_advance` after each step of its own; the loop in
:mod:`washout_sim.run.loop` calls the same step on the buffers, :func:`platform_step`,
after each Python step of an algorithm that has no kernel.
"""

from __future__ import annotations

import math

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout
from washout_sim.platform.stage import (
    EVENT_CAPACITY,
    MAX_EVENTS_PER_STEP,
    OUTPUT,
    STAGE,
    stage_advance,
)

__all__ = [
    "LOOP",
    "EVENTS_ROOM",
    "loop_record",
    "output_rows",
    "platform_advance",
    "platform_step",
    "stage_record",
]

#: The loop's buffer: the neutral ``p_BP_B`` and the command handed to the stage.
LOOP = Layout("motion loop", [("p_neutral_B", 3), ("command", 6)])
#: A block stops for the Python side to drain the events beyond this many pending.
EVENTS_ROOM = EVENT_CAPACITY - MAX_EVENTS_PER_STEP
# what the kernel views the buffers and the output rows as
_LOOP, _STAGE, _OUTPUT = LOOP.record_dtype, STAGE.record_dtype, OUTPUT.record_dtype


@njit
def stage_record(stage):
    """The platform stage's buffer as its :data:`~washout_sim.platform.stage.STAGE` record."""
    return stage.view(_STAGE)[0]


@njit
def loop_record(loop):
    """The loop's buffer as its :data:`LOOP` record."""
    return loop.view(_LOOP)[0]


@njit
def output_rows(out_rows):
    """Platform output rows ``(n, OUTPUT.size)`` as :data:`OUTPUT` records, ``(n, 1)``."""
    return out_rows.view(_OUTPUT)


@njit
def platform_step(stage, loop, position_B, attitude, fault, fresh, out_rows, k):
    """:func:`platform_advance` on the buffers and plain rows (a Python-stepped algorithm's
    loop calls it)."""
    s, lp, rows = stage_record(stage), loop_record(loop), output_rows(out_rows)
    return platform_advance(s, lp, position_B, attitude, fault, fresh, rows, k)


@njit
def platform_advance(s, lp, position_B, attitude, fault, fresh, out_rows, k):
    """The platform stage's step on the algorithm's command; row ``k`` of ``out_rows``.

    Parameters
    ----------
    s, lp : numpy.record
        The platform stage's record and the loop's (:data:`LOOP`).
    position_B, attitude : numpy.ndarray, shape ``(3,)``
        The algorithm's output: the command is ``p_neutral_B + position_B`` and
        ``attitude``; a faulty input sample (``fault``) hands the stage a non-finite
        command instead, which parks it (latched: a fault of the host is not a missed
        sample to ride out).
    fault, fresh : bool
    out_rows : numpy.ndarray, shape ``(n, 1)`` of :data:`OUTPUT` records
        Row ``k`` gets the platform stage's output.
    k : int

    Returns
    -------
    (float, int)
        The limiter's scale (``< 1``: the algorithm must apply it, anti-windup) and the
        number of event records pending.
    """
    cmd = lp.command
    if fault:
        for c in range(6):
            cmd[c] = math.nan
        fresh = True
    else:
        for c in range(3):
            cmd[c] = lp.p_neutral_B[c] + position_B[c]
            cmd[3 + c] = attitude[c]
    pending = stage_advance(s, cmd, fresh)
    po = s.out
    out_rows[k, 0] = po
    return po.scale, pending
