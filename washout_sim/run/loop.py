"""The loop: the only module that knows every stage.

One loop step: aircraft cues -> cueing algorithm (the washout) -> safety limiter
(anti-windup back into the algorithm) -> inverse kinematics -> actuator guard -> servo ->
forward kinematics -> cab cues. :class:`MotionLoop` is the motion side, shared by ``fly``
(cues from JSBSim), ``replay`` (cues from a recording or CSV), ``live``, ``omct`` and
``tune``. The algorithm comes from the registry (:mod:`washout_sim.cueing`): one with a
compiled kernel runs fused with the compiled platform stage, a block of steps per call
(:mod:`washout_sim.cueing.compiled`); any other is stepped in Python, each step followed by
the same compiled platform step. :meth:`MotionLoop.step` steps online,
:meth:`MotionLoop.run_block` over blocks of samples (what ``fly`` and ``replay`` run; the
same results, bit for bit). The loop starts at the steady state of its first sample
(:meth:`MotionLoop.start`), so a run that begins at trim begins without a start transient.

What the loop's outputs mean as a recording (topics, fields, units) is the recording
contract, in :mod:`washout_sim.record.contract`; :class:`~washout_sim.record.run_recorder
.RunRecorder` writes it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

from washout_sim import __version__
from washout_sim.cueing.base import REQUIRED_FIELDS
from washout_sim.cueing.compiled import EVENTS_ROOM, LOOP, platform_step
from washout_sim.cueing.loader import cueing_to_dict
from washout_sim.cueing.registry import make_cueing
from washout_sim.infra.layout import Layout
from washout_sim.platform import PlatformGeometry, PlatformStage, platform_to_dict
from washout_sim.platform.events import Event
from washout_sim.platform.stage import OUTPUT as PLATFORM_OUTPUT

__all__ = ["MotionBlock", "MotionLoop", "run_metadata", "params_hash"]


def params_hash(params, geometry: PlatformGeometry) -> str:
    """A short stable hash of the complete cueing and platform parameter sets."""
    doc = json.dumps(
        {"washout": cueing_to_dict(params), "platform": platform_to_dict(geometry)},
        sort_keys=True,
    )
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def _flat_json(prefix: str, d: dict, out: dict[str, str]) -> None:
    for k, v in d.items():
        if isinstance(v, dict):
            _flat_json(f"{prefix}{k}.", v, out)
        else:
            out[f"{prefix}{k}"] = json.dumps(v)


def run_metadata(
    *,
    scenario: str,
    scenario_file: str,
    aircraft: str,
    rate_hz: float,
    cueing,
    geometry: PlatformGeometry,
    source: str,
    preview: bool = False,
    label: str = "",
) -> dict[str, str]:
    """The ``run`` metadata record: every value a JSON-encoded string.

    Keys: ``scenario``, ``scenario_file``, ``aircraft``, ``rate_hz``, ``source``
    (``fly`` or ``replay:<input>``), ``preview`` (whether the algorithm knew the cues
    ahead: ``replay --preview``), ``software_version``, ``params_hash``,
    ``tilt_rate_limit_rad_s`` (the algorithm's, what the metrics compare tilt rates with),
    ``washout_label`` (``label``: the preset's or the file's name,
    :func:`~washout_sim.cueing.loader.cueing_label`; what ``table`` and ``metrics`` call
    the run's cueing),
    ``washout.algorithm``, ``washout.<table>.<key>`` for every resolved parameter of the
    cueing algorithm, and ``platform.<key>`` for the geometry and limits.
    """
    out = {
        "scenario": json.dumps(scenario),
        "scenario_file": json.dumps(scenario_file),
        "aircraft": json.dumps(aircraft),
        "rate_hz": json.dumps(rate_hz),
        "source": json.dumps(source),
        "preview": json.dumps(bool(preview)),
        "software_version": json.dumps(__version__),
        "params_hash": json.dumps(params_hash(cueing, geometry)),
        "tilt_rate_limit_rad_s": json.dumps(cueing.tilt_rate_limit_rad_s),
        "washout_label": json.dumps(label),
    }
    _flat_json("washout.", cueing_to_dict(cueing), out)
    _flat_json("platform.", platform_to_dict(geometry), out)
    return out


@dataclass(frozen=True, eq=False)
class MotionBlock:
    """The outputs of :meth:`MotionLoop.run_block`, one row per step.

    Attributes
    ----------
    cueing : numpy.ndarray, shape ``(n, layout.size)``
        The cueing algorithm's output buffer per step (its :attr:`layout`).
    layout : washout_sim.infra.layout.Layout
        The algorithm's output layout.
    input_fault : numpy.ndarray of bool, shape ``(n,)``
    platform : numpy.ndarray, shape ``(n, PLATFORM_OUTPUT.size)``
        The platform stage's output buffer per step
        (:data:`washout_sim.platform.stage.OUTPUT`).
    events : list of (int, Event)
        Step index (row) and event, the platform's and the algorithm's, in step order.
    """

    cueing: np.ndarray
    layout: Layout
    input_fault: np.ndarray
    platform: np.ndarray
    events: list

    @property
    def command(self) -> np.ndarray:
        """Named views of :attr:`cueing` (``blk.command["position_B"]``: ``(n, 3)``)."""
        return self.layout.rows(self.cueing)

    @property
    def stage(self) -> np.ndarray:
        """Named views of :attr:`platform` (``blk.stage["length"]``: ``(n, 6)``)."""
        return PLATFORM_OUTPUT.rows(self.platform)


class MotionLoop:
    """The motion side of one loop step, online: cueing, limiter, platform, cab cues.

    Parameters
    ----------
    cueing_params
        The cueing algorithm's parameter set (its ``algorithm`` picks it from the
        registry): a :class:`~washout_sim.cueing.classical.WashoutParams` or another's.
    geometry : PlatformGeometry
    dt : float
        Loop step, s.

    Attributes
    ----------
    cueing : CueingAlgorithm
        The algorithm (:mod:`washout_sim.cueing`).
    platform : PlatformStage
    cueing_params
        As given.
    """

    def __init__(self, cueing_params, geometry: PlatformGeometry, dt: float) -> None:
        self.cueing_params = cueing_params
        self.geometry = geometry
        self.dt = dt
        self.cueing = make_cueing(cueing_params, dt, geometry)
        lay = self.cueing.layout
        for name, width in REQUIRED_FIELDS:  # what the platform is commanded with
            if name not in lay.names or lay.shape(name) != (width,):
                raise TypeError(
                    f"cueing algorithm {cueing_params.algorithm!r}: {lay} has no {name}[{width}]"
                )
        self.platform = PlatformStage(geometry, dt)
        self._buffer = LOOP.zeros()
        LOOP.view(self._buffer)["p_neutral_B"] = (0.0, 0.0, -geometry.neutral_height_m)
        cu = self.cueing
        compiled = cu.compiled
        self._block = None if compiled is None else compiled.block
        # the block kernel's leading arguments: each stage's one buffer
        self._args = (
            self.platform.buffer,
            self._buffer,
            *(() if compiled is None else (compiled.buffer,)),
        )
        # what platform_step reads of a Python-stepped algorithm's output, by name
        self._pos, self._att = lay.slice("position_B"), lay.slice("attitude")
        # step()'s one-row block
        self._F1, self._W1 = np.zeros((1, 3)), np.zeros((1, 3))
        self._fresh1, self._fault1 = np.ones(1, dtype=bool), np.zeros(1, dtype=bool)
        self._cmd1 = np.zeros((1, cu.layout.size))
        self._out1 = np.zeros((1, PLATFORM_OUTPUT.size))
        self._started = False
        self._k = 0  # steps since the start

    @property
    def p_neutral_B(self) -> np.ndarray:
        """The platform's neutral ``p_BP_B``, m (a view of the loop's buffer)."""
        return LOOP.view(self._buffer)["p_neutral_B"]

    def start(self, f_A: np.ndarray, w_A: np.ndarray) -> bool:
        """Start at the steady state of the sample ``f_A``, ``w_A`` held constant.

        The algorithm at that sample's steady state (``CueingAlgorithm.reset(f_A, w_A)``),
        the platform at rest at the pose it then commands (``PlatformStage.reset(pose)``),
        so that this sample held from the first step gives no motion at all: a flight starts
        at trim, not in level flight. :meth:`step` and :meth:`run_block` call it with their
        first sample (the same call either way, so they stay bit for bit equal). A faulty
        sample starts at neutral (the first step then parks the platform, as always).

        Returns
        -------
        bool
            Whether the loop started at the sample (False: at neutral).
        """
        self._started = True
        self._k = 0
        cu, st = self.cueing, self.platform
        if not cu.reset(f_A, w_A):
            st.reset()
            return False
        v = cu.view()
        pose = np.concatenate([self.p_neutral_B + v["position_B"], v["attitude"]])
        if st.reset(pose):
            return True
        cu.reset()  # the platform cannot be there (legs beyond the stroke): both at neutral
        return False

    def reset(self) -> None:
        """Back to neutral, at rest: the algorithm and the platform (a park cleared); the
        next step is step 0 again (``live`` resuming after a park)."""
        self.cueing.reset()
        self.platform.reset()
        self._started = True
        self._k = 0

    def step(self, f_A: np.ndarray, w_A: np.ndarray, fresh: bool = True):
        """One step; returns ``(cueing output, platform output)`` (both reused buffers).

        Parameters
        ----------
        f_A : array_like, shape ``(3,)``
            Aircraft specific force at the pilot's head, body FRD, m/s^2.
        w_A : array_like, shape ``(3,)``
            Aircraft body rates, rad/s.
        fresh : bool
            False when the host sent no new sample this step (stale input).

        Returns
        -------
        (object, PlatformOutput)
            The algorithm's :attr:`~CueingAlgorithm.output` and the platform's output with
            this step's events (``input_fault`` of the step: :attr:`last_input_fault`).
        """
        F, W = self._F1, self._W1
        F[0] = f_A  # copies: one compiled signature whatever the caller passes
        W[0] = w_A
        self._fresh1[0] = fresh
        if not self._started:
            self.start(F[0], W[0])
        self._steps(F, W, self._fresh1, 0, self._cmd1, self._fault1, self._out1)
        self._k += 1
        po = self.platform.finish_step()
        for _, kind, detail in self.cueing.take_events():
            po.events.append(Event(kind, detail))
        return self.cueing.output, po

    @property
    def last_input_fault(self) -> bool:
        """Whether the last :meth:`step`'s input sample was faulty (the platform parks)."""
        return bool(self._fault1[0])

    def _steps(self, F, W, fresh, k0, cmd_rows, fault_rows, out_rows) -> int:
        """Steps from row ``k0``: the compiled block, or the algorithm in Python."""
        if self._block is not None:
            return self._block(*self._args, F, W, fresh, k0, cmd_rows, fault_rows, out_rows)
        cu = self.cueing
        out, step, apply_limit = cu.out, cu.step, cu.apply_limit
        stage, loop = self._args
        pos, att = out[self._pos], out[self._att]
        n = F.shape[0]
        for k in range(k0, n):
            fault = bool(step(F[k], W[k]))
            scale, pending = platform_step(
                stage, loop, pos, att, fault, bool(fresh[k]), out_rows, k
            )
            if scale < 1.0:
                apply_limit(scale)
            cmd_rows[k] = out
            fault_rows[k] = fault
            if pending > EVENTS_ROOM:
                return k
        return n - 1

    def run_block(self, f_A: np.ndarray, w_A: np.ndarray, fresh: np.ndarray | None = None):
        """Step through a block of samples: the same as :meth:`step` per row.

        A compiled algorithm runs the whole block in compiled code; the platform's events
        are kept as records by its kernel and formatted after the block.

        Parameters
        ----------
        f_A, w_A : numpy.ndarray, shape ``(n, 3)``
            Aircraft specific force and body rates per step (as :meth:`step`).
        fresh : numpy.ndarray of bool, shape ``(n,)``, optional
            Default all True.

        Returns
        -------
        MotionBlock
            The outputs of every step and the events, by step index.
        """
        F = np.ascontiguousarray(f_A, dtype=float)
        W = np.ascontiguousarray(w_A, dtype=float)
        n = F.shape[0]
        if F.shape != (n, 3) or W.shape != (n, 3):
            raise ValueError(f"f_A and w_A must both be (n, 3), got {F.shape} and {W.shape}")
        fr = np.ones(n, dtype=bool) if fresh is None else np.asarray(fresh, dtype=bool)
        if n > 0 and not self._started:
            self.start(F[0].copy(), W[0].copy())
        cu = self.cueing
        blk = MotionBlock(
            cueing=np.empty((n, cu.layout.size)),
            layout=cu.layout,
            input_fault=np.empty(n, dtype=bool),
            platform=np.empty((n, PLATFORM_OUTPUT.size)),
            events=[],
        )
        base = self._k
        k = 0
        while k < n:
            k = self._steps(F, W, fr, k, blk.cueing, blk.input_fault, blk.platform) + 1
            blk.events.extend((i - base, ev) for i, ev in self.platform.take_events())
        algo = [(i - base, Event(kind, detail)) for i, kind, detail in cu.take_events()]
        if algo:
            blk.events.extend(algo)
            blk.events.sort(key=lambda e: e[0])  # stable: the platform's first in a step
        self._k = base + n
        return blk
