"""The fused loop kernel's shared part: the command, the platform stage, its rows.

A compiled cueing algorithm (:attr:`CueingAlgorithm.compiled`) runs in one compiled
block kernel with the platform stage. Its arrays and the platform's reach the kernel as
one :class:`~washout_sim.infra.jit.ArrayPack` (numba unboxes each array argument at every
call, ~0.1 us apiece: what a single-step call spends on ~30 arrays would be a fifth of the
step; ``benchmarks`` measures it as ``motion_step_unpacked_us_p50``), in this order:

* ``[0, N_STAGE_ARGS)``: :attr:`PlatformStage.kernel_args`;
* ``LOOP_AT``: the loop's own buffer (:data:`LOOP`);
* ``ALGO_AT`` on: the algorithm's arrays, in the order its block kernel reads them.

An algorithm's block kernel has the signature of :func:`washout_sim.cueing.classical.algorithm
.classical_block` and calls :func:`platform_step` after each step of its own; the loop in
:mod:`washout_sim.run.loop` calls the same :func:`platform_step` after each Python step of
an algorithm that has no kernel. Only the platform stage knows its arguments
(``stage_step_packed``).
"""

from __future__ import annotations

import math

from washout_sim.infra.jit import njit, unpack
from washout_sim.infra.layout import Layout
from washout_sim.platform.stage import (
    EVENT_CAPACITY,
    MAX_EVENTS_PER_STEP,
    N_STAGE_ARGS,
    OUTPUT,
    stage_output_packed,
    stage_step_packed,
)

__all__ = ["ALGO_AT", "LOOP", "LOOP_AT", "platform_step", "EVENTS_ROOM"]

#: The loop's buffer: the neutral ``p_BP_B`` and the command handed to the stage.
LOOP = Layout("motion loop", [("p_neutral_B", 3), ("command", 6)])
LOOP_AT = N_STAGE_ARGS
ALGO_AT = N_STAGE_ARGS + 1
#: A block stops for the Python side to drain the events beyond this many pending.
EVENTS_ROOM = EVENT_CAPACITY - MAX_EVENTS_PER_STEP
_NEUTRAL, _CMD = LOOP.at("p_neutral_B"), LOOP.at("command")
_SCALE = OUTPUT.at("scale")


@njit
def platform_step(A, S, out, pos_at, att_at, fault, fresh, out_rows, k):
    """The platform stage's step on the algorithm's output ``out``; row ``k`` of ``out_rows``.

    The command is ``p_neutral_B + out[pos_at:pos_at+3]`` and ``out[att_at:att_at+3]``; a
    faulty input sample (``fault``) hands the stage a non-finite command instead, which
    parks it (latched: a fault of the host is not a missed sample to ride out).

    Returns
    -------
    (float, int)
        The limiter's scale (``< 1``: the algorithm must apply it, anti-windup) and the
        number of event records pending.
    """
    loop = unpack(A, S, LOOP_AT)
    if fault:
        for c in range(6):
            loop[_CMD + c] = math.nan
        fresh = True
    else:
        for c in range(3):
            loop[_CMD + c] = loop[_NEUTRAL + c] + out[pos_at + c]
            loop[_CMD + 3 + c] = out[att_at + c]
    pending = stage_step_packed(A, S, 0, loop[_CMD : _CMD + 6], fresh)
    po = stage_output_packed(A, S, 0)
    out_rows[k] = po
    return po[_SCALE], pending
