"""The classical washout (:mod:`washout_sim.cueing.classical.washout`) as a cueing algorithm.

Compiled: :func:`classical_block` runs it fused with the platform stage, a block of
steps per call (what ``fly`` and ``replay`` run), bit for bit the same as stepping.
"""

from __future__ import annotations

from washout_sim.cueing.base import MOTION_RECORD_FIELDS, CueingAlgorithm
from washout_sim.cueing.classical.washout import (
    OUTPUT,
    ClassicalWashout,
    WashoutOutput,
    washout_apply_limit,
    washout_record,
    washout_step,
)
from washout_sim.cueing.compiled import (
    EVENTS_ROOM,
    loop_record,
    output_rows,
    platform_advance,
    stage_record,
)
from washout_sim.infra.jit import njit

__all__ = ["ClassicalCueing", "classical_block"]

_OUTPUT = OUTPUT.record_dtype  # what the kernel views the command rows as


@njit
def classical_block(stage, loop, washout, F, W, fresh, k0, cmd_rows, fault_rows, out_rows):
    """Steps ``k0, k0 + 1, ...`` of ``F``, ``W``, ``fresh``: washout, platform, anti-windup.

    ``stage``, ``loop`` and ``washout`` are the buffers of the platform stage, the loop and
    the washout (:attr:`ClassicalWashout.buffer`). Row ``k`` of ``cmd_rows`` gets the
    washout's output, of ``fault_rows`` its input fault, of ``out_rows`` the platform
    stage's output. Returns the last step done: the last row, or earlier when the
    platform's event buffer must be drained.
    """
    s, lp, rows = stage_record(stage), loop_record(loop), output_rows(out_rows)
    w = washout_record(washout)
    out = w.out
    cmd = cmd_rows.view(_OUTPUT)
    n = F.shape[0]
    for k in range(k0, n):
        fault = washout_step(w, F[k], W[k])
        scale, pending = platform_advance(
            s, lp, out.position_B, out.attitude, fault, fresh[k], rows, k
        )
        if scale < 1.0:
            washout_apply_limit(w, scale)
        cmd[k, 0] = out
        fault_rows[k] = fault
        if pending > EVENTS_ROOM:
            return k
    return n - 1


class _Compiled:
    """The compiled form: the buffer :func:`classical_block` reads and the kernel."""

    def __init__(self, washout: ClassicalWashout) -> None:
        self.buffer = washout.buffer
        self.block = classical_block


class ClassicalCueing(CueingAlgorithm):
    """The classical washout behind the cueing interface.

    Parameters
    ----------
    params : WashoutParams
    dt : float
        Loop step, s.
    geometry : PlatformGeometry, optional
        Not used (the classical washout knows nothing of the platform; the limiter does).

    Attributes
    ----------
    washout : ClassicalWashout
        The algorithm itself (its kernels and state).
    """

    name = "classical"
    layout = OUTPUT
    record_fields = MOTION_RECORD_FIELDS

    def __init__(self, params, dt: float, geometry=None) -> None:
        self.params = params
        self.washout = ClassicalWashout(params, dt)
        self.out = self.washout.flat
        self.compiled = _Compiled(self.washout)

    @property
    def output(self) -> WashoutOutput:
        """The last step's output as named arrays (views of :attr:`out`)."""
        return self.washout.output

    def reset(self, f_A=None, w_A=None) -> bool:
        return self.washout.reset(f_A, w_A)

    def step(self, f_A, w_A) -> bool:
        return self.washout.step(f_A, w_A).input_fault

    def apply_limit(self, scale: float) -> None:
        self.washout.apply_limit(scale)
