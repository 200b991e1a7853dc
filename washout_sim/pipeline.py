"""The loop: the only module that knows every stage.

One loop step: aircraft cues -> washout -> safety limiter (anti-windup back into the
washout) -> inverse kinematics -> actuator guard -> servo -> forward kinematics -> cab
cues. :class:`MotionLoop` is the motion side, shared by ``fly`` (cues from JSBSim) and
``replay`` (cues from a recording or CSV): one compiled kernel per step (:func:`motion_step`),
stepped online by :meth:`MotionLoop.step` or over blocks of samples by
:meth:`MotionLoop.run_block` (what ``fly`` and ``replay`` run; the same results, bit for
bit). The loop starts at the steady state of its first sample (:meth:`MotionLoop.start`),
so a run that begins at trim begins without a start transient. :class:`RunRecorder`
writes every topic of the recording contract (ARCHITECTURE
section 5), a block of steps at a time, and feeds Rerun.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from washout_sim import __version__
from washout_sim._jit import ArrayPack, njit, unpack
from washout_sim.flight.runner import CUE_FIELDS
from washout_sim.platform import PlatformGeometry, PlatformStage, platform_to_dict
from washout_sim.platform.stage import (
    EVENT_CAPACITY,
    MAX_EVENTS_PER_STEP,
    N_STAGE_ARGS,
    OUTPUT,
    stage_output_packed,
    stage_step_packed,
)
from washout_sim.record.geometry import leg_use
from washout_sim.washout import WashoutParams, make_washout, washout_to_dict
from washout_sim.washout.classical import OUTPUT_FIELDS, washout_apply_limit, washout_step

__all__ = [
    "WASHOUT_FIELDS",
    "ACTUATOR_FIELDS",
    "POSE_FIELDS",
    "CAB_FIELDS",
    "MotionLoop",
    "RunRecorder",
    "run_metadata",
    "params_hash",
    "block_cue_signals",
]

#: ``/washout/command``: commanded platform motion before the limiter.
WASHOUT_FIELDS: tuple[tuple[str, int], ...] = (
    ("position", 3),
    ("velocity", 3),
    ("acceleration", 3),
    ("attitude", 3),
    ("attitude_rate", 3),
    ("rotational_attitude", 3),
    ("tilt", 2),
    ("tilt_rate", 2),
    ("input_fault", 1),
)
#: ``/platform/actuators``.
ACTUATOR_FIELDS: tuple[tuple[str, int], ...] = (
    ("commanded_length", 6),
    ("length", 6),
    ("velocity", 6),
    ("acceleration", 6),
    ("limiter_scale", 1),
)
#: ``/platform/pose``: achieved pose (FK of the achieved lengths) and health.
POSE_FIELDS: tuple[tuple[str, int], ...] = (
    ("position", 3),
    ("attitude", 3),
    ("limited_position", 3),
    ("limited_attitude", 3),
    ("fk_residual_m", 1),
    ("fk_iterations", 1),
    ("jacobian_condition", 1),
    ("parked", 1),
)
#: ``/platform/cues``: what the pilot in the cab feels.
CAB_FIELDS: tuple[tuple[str, int], ...] = (("specific_force", 3), ("angular_velocity", 3))

UNITS = {
    "/aircraft/cues": {
        "specific_force": "m/s^2, body FRD at the pilot's head, f = a - g",
        "angular_velocity": "rad/s, body (p, q, r)",
        "angular_acceleration": "rad/s^2, body",
        "attitude": "rad, Z-Y-X Euler (roll, pitch, yaw)",
    },
    "/washout/command": {
        "position": "m, displacement from neutral in {B} (x fwd, y right, z down)",
        "velocity": "m/s, {B}",
        "acceleration": "m/s^2, {B}",
        "attitude": "rad, (roll, pitch, yaw) = rotational + tilt",
        "attitude_rate": "rad/s, Euler-angle rates",
        "rotational_attitude": "rad, rotational-channel part",
        "tilt": "rad, tilt coordination (roll, pitch)",
        "tilt_rate": "rad/s, (roll, pitch)",
        "input_fault": "1 when the input sample was not finite",
    },
    "/platform/actuators": {
        "commanded_length": "m, after the safety guard",
        "length": "m, achieved (servo model)",
        "velocity": "m/s, achieved",
        "acceleration": "m/s^2, achieved",
        "limiter_scale": "1 = no limiting, 0 = fully scaled to neutral",
    },
    "/platform/pose": {
        "position": "m, p_BP_B achieved (FK), {B}",
        "attitude": "rad, achieved (roll, pitch, yaw) of {P} in {B}",
        "limited_position": "m, commanded after the smooth limiter, {B}",
        "limited_attitude": "rad, commanded after the smooth limiter",
    },
    "/platform/cues": {
        "specific_force": "m/s^2, cab frame {P} at the pilot's head",
        "angular_velocity": "rad/s, cab frame {P}",
    },
}


def params_hash(washout: WashoutParams, geometry: PlatformGeometry) -> str:
    """A short stable hash of the complete washout and platform parameter sets."""
    doc = json.dumps(
        {"washout": washout_to_dict(washout), "platform": platform_to_dict(geometry)},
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
    washout: WashoutParams,
    geometry: PlatformGeometry,
    source: str,
) -> dict[str, str]:
    """The ``run`` metadata record: every value a JSON-encoded string.

    Keys: ``scenario``, ``scenario_file``, ``aircraft``, ``rate_hz``, ``source``
    (``fly`` or ``replay:<input>``), ``software_version``, ``params_hash``,
    ``washout.algorithm``, ``washout.<table>.<key>`` for every resolved washout parameter,
    and ``platform.<key>`` for the geometry and limits.
    """
    out = {
        "scenario": json.dumps(scenario),
        "scenario_file": json.dumps(scenario_file),
        "aircraft": json.dumps(aircraft),
        "rate_hz": json.dumps(rate_hz),
        "source": json.dumps(source),
        "software_version": json.dumps(__version__),
        "params_hash": json.dumps(params_hash(washout, geometry)),
    }
    _flat_json("washout.", washout_to_dict(washout), out)
    _flat_json("platform.", platform_to_dict(geometry), out)
    return out


# Offsets of the commanded position and attitude in the washout's output buffer.
def _offset(field: str) -> int:
    names = [name for name, _ in OUTPUT_FIELDS]
    return sum(width for _, width in OUTPUT_FIELDS[: names.index(field)])


_WO_POS, _WO_ATT = _offset("position_B"), _offset("attitude")
# /washout/command from the washout buffer: position ... rotational attitude, tilt, tilt rate
_WO_TOPIC = np.r_[0:18, _offset("tilt") : _offset("tilt") + 4]
# From the platform's output buffer (its OUTPUT layout), by topic:
_P_ACT = ("commanded_length", "length", "velocity", "acceleration", "scale")
_P_POSE = (
    "position", "attitude", "limited_position", "limited_attitude", "fk_residual",
    "fk_iterations", "jacobian_condition", "parked",
)  # fmt: skip
_P_CAB = ("cab_specific_force", "cab_angular_velocity")


def _columns(rows: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """The fields ``names`` of platform output rows ``(n, OUTPUT.size)``, side by side."""
    f = OUTPUT.rows(rows)
    return np.concatenate([f[name].reshape(rows.shape[0], -1) for name in names], axis=1)


# The arrays of one motion step, in the order of MotionLoop's ArrayPack.
_WASHOUT = 6  # the washout's kernel_args: par, st and those of its two filter banks
_WOUT, _P_NEUTRAL, _CMD = 6, 7, 8
_STAGE = 9  # the platform stage's kernel_args, N_STAGE_ARGS arrays from here
_N_ARRAYS = _STAGE + N_STAGE_ARGS
_SCALE = OUTPUT.at("scale")
# a block returns to Python when the stage's event queue might not hold another step's
_DRAIN_ABOVE = EVENT_CAPACITY - MAX_EVENTS_PER_STEP


@njit
def motion_step(A, S, f_A, w_A, fresh):
    """One motion step, compiled: washout, platform stage, anti-windup (see MotionLoop).

    ``A``, ``S`` are the :class:`~washout_sim._jit.ArrayPack` of the washout's
    ``kernel_args``, its output buffer, the neutral ``p_BP_B``, the command buffer (6) and
    the platform stage's ``kernel_args``. Returns the washout's ``input_fault`` and the
    number of event records pending in the stage's queue.
    """
    u = unpack
    w0, w1, w2, w3, w4, w5 = u(A, S, 0), u(A, S, 1), u(A, S, 2), u(A, S, 3), u(A, S, 4), u(A, S, 5)
    wout, p_neutral_B, cmd = u(A, S, _WOUT), u(A, S, _P_NEUTRAL), u(A, S, _CMD)
    fault = washout_step(w0, w1, w2, w3, w4, w5, f_A, w_A, wout)
    if fault:
        # A non-finite sample is a fault of the host, not a missed sample to ride out:
        # hand the platform a non-finite command, which parks it (latched).
        for c in range(6):
            cmd[c] = math.nan
        fresh = True
    else:
        for c in range(3):
            cmd[c] = p_neutral_B[c] + wout[_WO_POS + c]
            cmd[3 + c] = wout[_WO_ATT + c]
    pending = stage_step_packed(A, S, _STAGE, cmd, fresh)
    scale = stage_output_packed(A, S, _STAGE)[_SCALE]
    if scale < 1.0:
        washout_apply_limit(w0, w1, w2, w3, w4, w5, scale)
    return fault, pending


@njit
def motion_block(A, S, F, W, fresh, k0, wo_rows, fault_rows, out_rows):
    """:func:`motion_step` over rows ``k0, k0 + 1, ...`` of ``F``, ``W``, ``fresh``.

    Each step's outputs are copied to row ``k`` of ``wo_rows`` (the washout buffer),
    ``fault_rows`` and ``out_rows`` (the platform's output buffer). Stops at the end, or
    early after a step that leaves the stage's event queue too full for another one (the
    caller takes the events, ``PlatformStage.take_events``, and calls again). Returns the
    last step done.
    """
    wout, out = unpack(A, S, _WOUT), stage_output_packed(A, S, _STAGE)
    n = F.shape[0]
    for k in range(k0, n):
        fault, pending = motion_step(A, S, F[k], W[k], fresh[k])
        fault_rows[k] = fault
        wo_rows[k] = wout
        out_rows[k] = out
        if pending > _DRAIN_ABOVE:
            return k
    return n - 1


class MotionLoop:
    """The motion side of one loop step, online: washout, limiter, platform, cab cues.

    The step runs as one compiled kernel (:func:`motion_step`) over the stages' arrays;
    the Python side copies the inputs in and turns the stage's event records into events.

    Parameters
    ----------
    washout : WashoutParams
    geometry : PlatformGeometry
    dt : float
        Loop step, s.
    """

    def __init__(self, washout: WashoutParams, geometry: PlatformGeometry, dt: float) -> None:
        self.washout_params = washout
        self.geometry = geometry
        self.dt = dt
        self.washout = make_washout(washout, dt)
        self.platform = PlatformStage(geometry, dt)
        self.p_neutral_B = np.array([0.0, 0.0, -geometry.neutral_height_m])
        self._f_A = np.zeros(3)
        self._w_A = np.zeros(3)
        self._cmd = np.zeros(6)  # the command handed to the platform stage
        wo, st = self.washout, self.platform
        self._pack = ArrayPack(
            (*wo.kernel_args, wo.flat, self.p_neutral_B, self._cmd, *st.kernel_args)
        )
        # the kernels find these by index: the layout above must hold
        arrays = self._pack.arrays
        assert len(arrays) == _N_ARRAYS and arrays[_WOUT] is wo.flat
        assert all(a is b for a, b in zip(arrays[_STAGE:], st.kernel_args, strict=True))
        self._args = (self._pack.address, self._pack.size)
        self._started = False

    def start(self, f_A: np.ndarray, w_A: np.ndarray) -> bool:
        """Start at the steady state of the sample ``f_A``, ``w_A`` held constant.

        The washout at that sample's steady state (``Washout.reset(f_A, w_A)``), the
        platform at rest at the pose it then commands (``PlatformStage.reset(pose)``), so
        that this sample held from the first step gives no motion at all: a flight starts
        at trim, not in level flight. :meth:`step` and :meth:`run_block` call it with their
        first sample (the same call either way, so they stay bit for bit equal). A faulty
        sample starts at neutral (the first step then parks the platform, as always).

        Returns
        -------
        bool
            Whether the loop started at the sample (False: at neutral).
        """
        self._started = True
        wo, st = self.washout, self.platform
        if not wo.reset(f_A, w_A):
            st.reset()
            return False
        pose = np.concatenate([self.p_neutral_B + wo.output.position_B, wo.output.attitude])
        if st.reset(pose):
            return True
        wo.reset()  # the platform cannot be there (legs beyond the stroke): both at neutral
        return False

    def step(self, f_A: np.ndarray, w_A: np.ndarray, fresh: bool = True):
        """One step; returns ``(washout_output, platform_output)`` (both reused buffers).

        Parameters
        ----------
        f_A : array_like, shape ``(3,)``
            Aircraft specific force at the pilot's head, body FRD, m/s^2.
        w_A : array_like, shape ``(3,)``
            Aircraft body rates, rad/s.
        fresh : bool
            False when the host sent no new sample this step (stale input).
        """
        f, w = self._f_A, self._w_A
        f[:] = f_A  # a copy: one compiled signature whatever the caller passes
        w[:] = w_A
        if not self._started:
            self.start(f, w)
        wo = self.washout.output
        wo.input_fault, _ = motion_step(*self._args, f, w, bool(fresh))
        return wo, self.platform.finish_step()

    def run_block(self, f_A: np.ndarray, w_A: np.ndarray, fresh: np.ndarray | None = None):
        """Step through a block of samples in compiled code: the same as :meth:`step` per row.

        The compiled loop runs the whole block; the stage's event records are turned into
        events after it (and, should a block have very many, whenever its queue fills).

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
            self._f_A[:] = F[0]
            self._w_A[:] = W[0]
            self.start(self._f_A, self._w_A)
        st = self.platform
        blk = MotionBlock(
            washout=np.empty((n, self.washout.flat.size)),
            input_fault=np.empty(n, dtype=bool),
            platform=np.empty((n, OUTPUT.size)),
            events=[],
        )
        k, k_stage = 0, st.step_count  # the stage counts its steps from its reset
        while k < n:
            k = 1 + motion_block(
                *self._args, F, W, fr, k, blk.washout, blk.input_fault, blk.platform
            )
            blk.events.extend((i - k_stage, ev) for i, ev in st.take_events())
        return blk


@dataclass(frozen=True, eq=False)
class MotionBlock:
    """The outputs of :meth:`MotionLoop.run_block`, one row per step.

    Attributes
    ----------
    washout : numpy.ndarray, shape ``(n, 34)``
        The washout's output buffer (``OUTPUT_FIELDS`` of the classical washout).
    input_fault : numpy.ndarray of bool, shape ``(n,)``
    platform : numpy.ndarray, shape ``(n, OUTPUT.size)``
        The platform stage's output buffer (``washout_sim.platform.stage.OUTPUT``; by name:
        ``OUTPUT.rows(blk.platform)["length"]``).
    events : list of (int, Event)
        Step index and event.
    """

    washout: np.ndarray
    input_fault: np.ndarray
    platform: np.ndarray
    events: list

    @property
    def scalars(self) -> np.ndarray:
        """Transitional, for callers not yet reading by name: the platform's scalar fields
        ``scale`` ... ``parked`` (the tail of :data:`OUTPUT`), a view of :attr:`platform`."""
        return self.platform[:, OUTPUT.at("scale") : OUTPUT.at("parked") + 1]


@dataclass
class _Channels:
    aircraft: object
    washout: object
    actuators: object
    pose: object
    cab: object


class RunRecorder:
    """Writes one run: every topic of the recording contract, plus Rerun.

    Parameters
    ----------
    mcap_path : pathlib.Path
    metadata : dict
        The ``run`` record (see :func:`run_metadata`).
    attachments : list of (name, media_type, bytes)
    geometry : PlatformGeometry
    tilt_rate_limit_rad_s : float
    rerun_mode : {"save", "serve", "spawn", "off"}
    rrd_path : pathlib.Path or None
    aircraft_fields : sequence of (str, int)
        Fields of ``/aircraft/cues`` (all of a flight's, or what a replay input has).
    recording_name : str
    """

    def __init__(
        self,
        mcap_path: Path,
        *,
        metadata: dict[str, str],
        attachments: list[tuple[str, str, bytes]],
        geometry: PlatformGeometry,
        tilt_rate_limit_rad_s: float,
        rerun_mode: str,
        rrd_path: Path | None,
        aircraft_fields=CUE_FIELDS,
        recording_name: str = "",
    ) -> None:
        from washout_sim.record import McapRecorder

        self.geometry = geometry
        head = np.asarray(geometry.pilot_head_m, dtype=float)
        self.mcap = McapRecorder(
            mcap_path,
            metadata={"run": metadata},
            attachments=attachments,
            static_transforms=[("platform", "head", head, (0.0, 0.0, 0.0, 1.0))],
        )
        m = self.mcap
        self.ch = _Channels(
            aircraft=m.add_signal(
                "/aircraft/cues",
                aircraft_fields,
                units={
                    k: v for k, v in UNITS["/aircraft/cues"].items() if k in dict(aircraft_fields)
                },
            ),
            washout=m.add_signal(
                "/washout/command", WASHOUT_FIELDS, units=UNITS["/washout/command"]
            ),
            actuators=m.add_signal(
                "/platform/actuators", ACTUATOR_FIELDS, units=UNITS["/platform/actuators"]
            ),
            pose=m.add_signal("/platform/pose", POSE_FIELDS, units=UNITS["/platform/pose"]),
            cab=m.add_signal("/platform/cues", CAB_FIELDS, units=UNITS["/platform/cues"]),
        )
        self.rerun = None
        try:
            if rerun_mode != "off":  # importing rerun costs half a second: only when used
                from washout_sim.record import RerunLogger

                self.rerun = RerunLogger(
                    rerun_mode,
                    rrd_path=rrd_path,
                    recording_name=recording_name,
                    geometry={
                        "base_joints_B": np.asarray(geometry.base_joints_m, dtype=float),
                        "platform_joints_P": np.asarray(geometry.platform_joints_m, dtype=float),
                        "pilot_head_P": head,
                        "min_length": geometry.min_length_m,
                        "max_length": geometry.max_length_m,
                        "tilt_rate_limit_rad_s": tilt_rate_limit_rad_s,
                    },
                )
        except BaseException:
            self.mcap.abort()
            raise
        self._widths = [
            sum(n for _, n in f) for f in (WASHOUT_FIELDS, ACTUATOR_FIELDS, POSE_FIELDS)
        ]
        self._legs_base_B = np.asarray(geometry.base_joints_m, dtype=float)
        self._lmin, self._lmax = geometry.min_length_m, geometry.max_length_m

    @property
    def url(self) -> str | None:
        """Rerun web viewer URL in ``serve`` mode."""
        return None if self.rerun is None else self.rerun.url

    def write_block(
        self,
        t_ns: np.ndarray,
        aircraft_rows: np.ndarray,
        blk: MotionBlock,
        run_events: list[tuple[int, int, str, str]] = (),
    ) -> None:
        """Record ``n`` loop steps of :meth:`MotionLoop.run_block` at once.

        Parameters
        ----------
        t_ns : numpy.ndarray of int64, shape ``(n,)``
            Simulation time of each step, ns.
        aircraft_rows : numpy.ndarray, shape ``(n, width)``
            ``/aircraft/cues`` values per step.
        blk : MotionBlock
        run_events : list of (int, int, str, str)
            Run-level events (flight, replay input) as (step index, t_ns, kind, detail);
            each is written before that step's messages, as :meth:`event` before
            :meth:`step` does.
        """
        n = t_ns.shape[0]
        W, P = blk.washout, blk.platform
        out = OUTPUT.rows(P)
        n_w, n_a, n_p = self._widths
        wrows = np.empty((n, n_w))
        wrows[:, :-1] = W[:, _WO_TOPIC]
        wrows[:, -1] = blk.input_fault
        arows = _columns(P, _P_ACT)
        prows = _columns(P, _P_POSE)
        assert arows.shape[1] == n_a and prows.shape[1] == n_p
        crows = _columns(P, _P_CAB)
        tops = np.ascontiguousarray(out["legs_top_B"])
        use = leg_use(np.ascontiguousarray(out["length"]), self._lmin, self._lmax)
        position, quat = out["position"], out["quat_xyzw"]
        by_step: dict[int, list] = {}
        for k, ev in blk.events:
            by_step.setdefault(k, []).append(ev)
        pre: dict[int, list] = {}
        for k, t_ev, kind, detail in run_events:
            pre.setdefault(k, []).append((t_ev, kind, detail))
        m, ch, base = self.mcap, self.ch, self._legs_base_B
        signals = [
            (ch.aircraft, aircraft_rows),
            (ch.washout, wrows),
            (ch.actuators, arows),
            (ch.pose, prows),
            (ch.cab, crows),
        ]

        def steps(a: int, b: int) -> None:
            if b > a:
                m.write_steps(
                    t_ns[a:b],
                    [(c, rows[a:b]) for c, rows in signals],
                    (position[a:b], quat[a:b], base, tops[a:b], use[a:b]),
                )

        a = 0
        for k in sorted(set(by_step) | set(pre)):  # steps with events: one at a time
            steps(a, k)
            for t_ev, kind, detail in pre.get(k, ()):
                self.event(t_ev, kind, detail)
            steps(k, k + 1)
            for kind, detail in by_step.get(k, ()):
                m.event(int(t_ns[k]), kind, detail)
            a = k + 1
        steps(a, n)
        rr = self.rerun
        if rr is None:
            return
        f_cab, w_cab = out["cab_specific_force"], out["cab_angular_velocity"]
        lengths, attitude = out["length"], out["attitude"]
        for k in range(n):
            t, row = int(t_ns[k]), aircraft_rows[k]
            rr.log_step(
                t,
                f_aircraft=row[0:3],
                w_aircraft=row[3:6],
                f_cab=f_cab[k],
                w_cab=w_cab[k],
                tilt=W[k, 24:26],
                tilt_rate=W[k, 26:28],
                lengths=lengths[k],
                p_BP_B=position[k],
                attitude=attitude[k],
                legs_top_B=tops[k],
            )
            for kind, detail in by_step.get(k, ()):
                rr.log_event(t, kind, detail)

    def event(self, t_ns: int, kind: str, detail: str) -> None:
        """Record a run-level event (watchdog, segment change, ...)."""
        self.mcap.event(t_ns, kind, detail)
        if self.rerun is not None:
            self.rerun.log_event(t_ns, kind, detail)

    def close(self, *, keep_serving: bool = False) -> Path:
        """Finish both recordings; returns the MCAP path.

        With ``keep_serving`` (``--rerun serve``), the MCAP file is finished first, then the
        web viewer stays up until Ctrl-C so the run can still be looked at.
        """
        path = self.mcap.close()
        if self.rerun is not None:
            if keep_serving and self.rerun.url:
                try:
                    self.rerun.wait()
                except KeyboardInterrupt:
                    pass
            self.rerun.close()
        return path

    def abort(self) -> None:
        """Drop the partial recordings (failed run: leave nothing under the final names)."""
        if self.rerun is not None:
            self.rerun.abort()
        self.mcap.abort()


def block_cue_signals(loop: MotionLoop, f_A: np.ndarray, w_A: np.ndarray, blk: MotionBlock):
    """The metrics' input from a run kept in memory: what a recording of it would give.

    The same fields :func:`washout_sim.runs.recording_metrics` reads back from the topics
    of a recording (``/aircraft/cues``, ``/platform/cues``, ``/washout/command`` tilt,
    ``/platform/actuators``, ``/platform/pose`` FK residual, limiter and guard start
    events), taken from the buffers :meth:`MotionLoop.run_block` returned, on the time grid
    of a replay (step ``k`` at ``round(k * dt * 1e9)`` ns).

    Parameters
    ----------
    loop : MotionLoop
        The loop that ran (its washout and geometry give the limits).
    f_A, w_A : numpy.ndarray, shape ``(n, 3)``
        The aircraft cues that were run.
    blk : MotionBlock
        What :meth:`MotionLoop.run_block` returned for them, from the loop's start.

    Returns
    -------
    washout_sim.metrics.CueSignals
    """
    from washout_sim.metrics import CueSignals

    n = blk.platform.shape[0]
    # round(k * dt * 1e9) as a replay stamps step k: the same products, half to even
    t = np.rint(np.arange(n) * loop.dt * 1e9).astype(np.int64) / 1e9
    W, g = blk.washout, loop.geometry
    P = OUTPUT.rows(blk.platform)
    tilt = _offset("tilt")
    kinds = (ev.kind for _, ev in blk.events)
    interventions = sum(1 for k in kinds if k.startswith(("limiter", "guard")) and k[-3:] != "end")
    return CueSignals(
        t=t,
        f_aircraft=np.asarray(f_A, dtype=float),
        w_aircraft=np.asarray(w_A, dtype=float),
        f_cab=np.ascontiguousarray(P["cab_specific_force"]),
        w_cab=np.ascontiguousarray(P["cab_angular_velocity"]),
        tilt=W[:, tilt : tilt + 2],
        tilt_rate=W[:, tilt + 2 : tilt + 4],
        tilt_rate_limit=math.radians(loop.washout_params.tilt.rate_limit_deg_s),
        leg_length=np.ascontiguousarray(P["length"]),
        leg_length_min=g.min_length_m,
        leg_length_max=g.max_length_m,
        leg_velocity=P["velocity"],
        leg_velocity_max=g.max_velocity_mps,
        leg_acceleration=P["acceleration"],
        leg_acceleration_max=g.max_acceleration_mps2,
        limiter_interventions=interventions,
        fk_residual=P["fk_residual"],
    )
