"""MCAP writer of one run (ARCHITECTURE sec. 5).

Contract: one self-describing MCAP file per run (every channel's schema embedded), log_time =
simulation time in integer ns from the run's start, one message per loop step on each signal
topic. Signal topics are protobuf, each with its own message type generated from its fields
(:mod:`washout_sim.record.proto_signals`) and embedded as a ``FileDescriptorSet``;
``/events`` is JSON with a JSON Schema; the pose is also published as Foxglove-standard
protobuf messages so Foxglove and ``rerun file.mcap`` show the platform moving.

Two ways in: :meth:`McapRecorder.write_steps` writes a block of loop steps (every signal
topic and the pose topics of each step, and the block's events between them), framed at
once by one compiled call over the block (:mod:`washout_sim.record._chunk`);
:meth:`McapRecorder.event` writes one ``/events`` message.

Frames are published as they are (x forward, y right, z down). A static ``world -> base``
transform (180 deg about x, written once at t = 0 on ``/tf``) makes the scene upright in z-up
viewers; pick ``world`` as the display frame there.

Safe writing: the file is written as ``.<name>.partial`` in the destination directory and
renamed to its final name by :meth:`McapRecorder.close` only once complete, so a half-written
file never sits under the final name. Chunks are closed at least every ``flush_interval_s`` of
simulation time and compressed and written by a thread of their own
(:class:`~washout_sim.record.chunk_pipe.ChunkPipe`, one chunk at a time), so a killed process
(SIGKILL, power cut of the process) loses at most the open chunk and the one being written
(milliseconds of wall time); :func:`washout_sim.record.recover` turns the ``.partial`` file
into a valid recording. Leaving the ``with`` block by any exception (Ctrl-C, SIGTERM through
:func:`washout_sim.infra.process_signals.install_signal_handlers`, or a crash) still finishes and
renames the file: a stopped run is a complete, valid recording of what happened up to the stop.
Only :meth:`McapRecorder.abort` discards it.

A write that fails (a full disk) raises :class:`~washout_sim.infra.run_failed.RunFailed` naming the
``.partial`` file, which is kept (``abort`` keeps it too): it holds every chunk that reached
the disk, and the file under the final name, if any, is untouched.
"""

from __future__ import annotations

import contextlib
import json
import keyword
import os
import re
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from washout_sim.infra.output_path import partial_path_for
from washout_sim.infra.process_signals import deferred_signals
from washout_sim.infra.run_failed import RunFailed, write_failure

from ._chunk import MessageKind, OpenChunk, StepLayout
from ._gather import MAX_SOURCES, StepGather, gather_rows
from ._mcap_file import McapFile
from .chunk_pipe import ChunkPipe
from .foxglove import POSE_STEP, FoxgloveTemplates, frame_transform_bytes, protobuf_schema
from .geometry import Q_WORLD_BASE_XYZW, loop_order
from .json_signals import EVENT_SCHEMA
from .proto_signals import SignalLayout

__all__ = [
    "McapRecorder",
    "SignalChannel",
    "partial_path_for",
    "TOPIC_EVENTS",
    "TOPIC_POSE_FOXGLOVE",
    "TOPIC_TF",
    "TOPIC_LEGS",
    "FRAME_WORLD",
    "FRAME_BASE",
    "FRAME_PLATFORM",
]

TOPIC_EVENTS = "/events"
TOPIC_POSE_FOXGLOVE = "/platform/pose/foxglove"
TOPIC_TF = "/tf"
TOPIC_LEGS = "/platform/legs"
FRAME_WORLD = "world"
FRAME_BASE = "base"
FRAME_PLATFORM = "platform"

_POSE_SLICES = tuple(POSE_STEP.slice(name) for name in POSE_STEP.names)
_POSE_SHAPES = tuple(POSE_STEP.shape(name) for name in POSE_STEP.names)
_BASE = POSE_STEP.names.index("legs_base_B")  # fixed: one for all steps
_NO_SOURCE = np.zeros((0, 0))  # write_gathered's unused sources
_PROFILE = ""  # no ROS profile: plain JSON / protobuf channels
_LIBRARY = "washout-sim"


def _default_schema_name(topic: str) -> str:
    parts = [re.sub(r"\W", "_", p, flags=re.ASCII) for p in topic.strip("/").split("/") if p]
    parts = [p if not p[0].isdigit() and not keyword.iskeyword(p) else "_" + p for p in parts]
    return ".".join(["washout_sim", *parts])


def _check_metadata(metadata: Mapping[str, Mapping[str, str]]) -> dict[str, dict[str, str]]:
    out = {}
    for name, record in metadata.items():
        if not isinstance(name, str):
            raise TypeError(f"metadata name must be str, got {name!r}")
        rec = dict(record)
        for k, v in rec.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise TypeError(
                    f"metadata {name!r}: keys and values must be str (JSON-encode others), "
                    f"got {k!r}: {v!r}"
                )
        out[name] = rec
    return out


def _sync_beside(fd: int, work: Callable[[], None] | None) -> BaseException | None:
    """``os.fsync(fd)``, with ``work()`` done meanwhile in this thread; returns what
    ``work`` raised (the sync's ``OSError`` is raised)."""
    if work is None:
        os.fsync(fd)
        return None
    failed: list[OSError] = []

    def sync() -> None:
        try:
            os.fsync(fd)
        except OSError as exc:
            failed.append(exc)

    syncer = threading.Thread(target=sync, name="mcap-fsync", daemon=True)
    syncer.start()
    late = None
    try:
        work()
    except BaseException as exc:  # noqa: BLE001 (raised once the file is complete)
        late = exc
    syncer.join()
    if failed:
        raise failed[0]
    return late


class SignalChannel:
    """Handle of one protobuf signal channel, returned by :meth:`McapRecorder.add_signal`.

    Attributes
    ----------
    topic : str
    channel_id : int
        MCAP channel id.
    fields : tuple of (str, int)
    size : int
        Values of one message (one row of :meth:`McapRecorder.write_steps`).
    layout : SignalLayout
        Message type and byte template.
    """

    __slots__ = ("topic", "channel_id", "layout", "fields", "size", "_kind")

    def __init__(self, topic: str, channel_id: int, layout: SignalLayout):
        self.topic = topic
        self.channel_id = channel_id
        self.layout = layout
        self.fields = layout.fields
        self.size = layout.size
        self._kind = MessageKind(channel_id, layout.wire, layout.columns)

    def __repr__(self) -> str:
        return f"SignalChannel({self.topic!r}, fields={self.fields})"


class StepSources:
    """What a block of steps' messages are taken from, column by column of the caller's
    arrays: made once by :meth:`McapRecorder.step_sources`, passed to
    :meth:`McapRecorder.write_gathered` with each block."""

    __slots__ = ("signals", "pose", "n_sources", "plan", "values")

    def __init__(self, signals, pose, n_sources: int) -> None:
        self.signals = signals
        self.pose = pose
        self.n_sources = n_sources
        #: (StepLayout, StepGather, its runs), made at the first block (the outlines'
        #: drawing order comes from its first step)
        self.plan: tuple[StepLayout, StepGather, np.ndarray] | None = None
        self.values = np.empty((0, 0))  # the rows of a block, kept from block to block


class McapRecorder:
    """Writer of one run's MCAP recording; use as a context manager.

    Parameters
    ----------
    final_path : path-like
        Where the finished recording goes. An existing file there is replaced only by the
        final rename.
    metadata : mapping of str to (mapping of str to str)
        MCAP metadata records, e.g. ``{"run": {...}}``; values must be strings (JSON-encode
        numbers and arrays). Written at open, so a recovered file keeps them.
    attachments : iterable of (name, media_type, bytes), optional
        Files to embed (the scenario). Written at open.
    static_transforms : iterable of (parent, child, translation (3,), quat_xyzw (4,)), optional
        Extra fixed frames written once on ``/tf`` at t = 0 (e.g. ``platform -> head``), in
        addition to the ``world -> base`` transform that is always written.
    chunk_size : int, optional
        Uncompressed chunk size in bytes that closes a chunk early.
    flush_interval_s : float, optional
        Simulation time after which the current chunk is closed and handed to the writer
        thread, which hands it to the OS once the chunk before is written.
    compression : {"zstd", "lz4", "none"}, optional

    Raises
    ------
    FileExistsError
        If the ``.partial`` file of ``final_path`` already exists (a killed run: recover or
        delete it first).

    Examples
    --------
    >>> with McapRecorder("run.mcap", metadata={"run": {"scenario": "x"}}) as rec:  # doctest: +SKIP
    ...     cues = rec.add_signal("/aircraft/cues", [("specific_force", 3), ("airspeed", 1)])
    ...     t_ns = np.arange(120) * 8_333_333
    ...     rec.write_steps(t_ns, [(cues, np.tile([0.0, 0.0, -9.80665, 51.4], (120, 1)))])
    ...     rec.event(0, "flight.start", "trimmed")
    """

    def __init__(
        self,
        final_path: str | os.PathLike,
        *,
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Iterable[tuple[str, str, bytes]] = (),
        static_transforms: Iterable[tuple[str, str, Sequence[float], Sequence[float]]] = (),
        chunk_size: int = 256 * 1024,
        flush_interval_s: float = 0.5,
        compression: str = "zstd",
    ):
        self.final_path = Path(final_path)
        self.partial_path = partial_path_for(self.final_path)
        meta = _check_metadata(metadata)
        attach = [(str(n), str(m), bytes(d)) for n, m, d in attachments]
        statics = [
            (str(p), str(c), np.asarray(t, dtype=float).reshape(3), np.asarray(q, float).reshape(4))
            for p, c, t, q in static_transforms
        ]
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be > 0, got {flush_interval_s}")
        comp = {"zstd": "zstd", "lz4": "lz4", "none": ""}
        if compression not in comp:
            raise ValueError(f"compression must be one of {sorted(comp)}, got {compression!r}")
        self._flush_interval_ns = int(round(flush_interval_s * 1e9))
        self._next_flush_ns = self._flush_interval_ns
        self._chunk_size = int(chunk_size)
        # "xb": never clobber the leftovers of a killed run; they may be all there is.
        try:
            self._file = open(self.partial_path, "xb")  # noqa: SIM115 (closed in close/abort)
        except FileExistsError:
            raise FileExistsError(
                f"{self.partial_path} exists (an unfinished run?): recover it with "
                f"washout_sim.record.recover() or delete it"
            ) from None
        self._closed = False
        self._failure: RunFailed | None = None
        try:
            self._w = McapFile(self._file, compression=comp[compression])
            self._w.start(profile=_PROFILE, library=_LIBRARY)
            for name, rec in meta.items():
                self._w.add_metadata(name, rec)
            for name, media_type, data in attach:
                self._w.add_attachment(0, 0, name, media_type, data)
            self._file.flush()
            self._channels: dict[str, int] = {}
            self._signals: dict[str, SignalChannel] = {}
            self._chunk = OpenChunk()
            self._pipe = ChunkPipe(self._w)  # the thread starts at the first chunk
            self._step_plans: dict[tuple, tuple[StepLayout, tuple[int, ...], int]] = {}
            self._events_id = self._json_channel(TOPIC_EVENTS, EVENT_SCHEMA)
            self._pose_id = self._proto_channel(TOPIC_POSE_FOXGLOVE, PoseInFrame)
            self._tf_id = self._proto_channel(TOPIC_TF, FrameTransform)
            self._legs_id = self._proto_channel(TOPIC_LEGS, SceneUpdate)
            self._fox: FoxgloveTemplates | None = None  # at the first pose
            self._pose_kinds: tuple[MessageKind, ...] = ()
            world = (FRAME_WORLD, FRAME_BASE, np.zeros(3), Q_WORLD_BASE_XYZW)
            for parent, child, t, q in (world, *statics):
                self._message(self._tf_id, 0, frame_transform_bytes(0, parent, child, t, q))
        except BaseException as exc:
            with contextlib.suppress(OSError):
                self._file.close()
            self.partial_path.unlink(missing_ok=True)
            if isinstance(exc, OSError) and not isinstance(exc, FileExistsError):
                raise RunFailed(write_failure(exc), file=self.final_path) from exc
            raise

    # -- channels -----------------------------------------------------------------------
    def _register(
        self,
        topic: str,
        encoding: str,
        schema_name: str,
        schema_enc: str,
        data: bytes,
        metadata: dict[str, str] | None = None,
    ) -> int:
        if topic in self._channels:
            raise ValueError(f"topic {topic!r} already registered")
        sid = self._w.register_schema(name=schema_name, encoding=schema_enc, data=data)
        cid = self._w.register_channel(
            topic=topic, message_encoding=encoding, schema_id=sid, metadata=metadata
        )
        self._channels[topic] = cid
        return cid

    def _json_channel(self, topic: str, schema: dict) -> int:
        data = json.dumps(schema, separators=(",", ":")).encode()
        return self._register(topic, "json", schema["title"], "jsonschema", data)

    def _proto_channel(self, topic: str, cls) -> int:
        name, data = protobuf_schema(cls)
        return self._register(topic, "protobuf", name, "protobuf", data)

    def add_signal(
        self,
        topic: str,
        fields: Sequence[tuple[str, int]],
        *,
        description: str = "",
        units: Mapping[str, str] | None = None,
        schema_name: str | None = None,
    ) -> SignalChannel:
        """Register a protobuf signal topic.

        Parameters
        ----------
        topic : str
            E.g. ``"/aircraft/cues"``.
        fields : sequence of (str, int)
            Field name (an identifier) and size: 1 = ``double``, k > 1 = packed
            ``repeated double`` of exactly k values. Field numbers are 1..n in this order.
        description : str, optional
            Written to the channel metadata as ``description``.
        units : mapping of str to str, optional
            Unit and frame per field, written to the channel metadata as ``units.<field>``,
            e.g. ``{"specific_force": "m/s^2, body FRD"}``.
        schema_name : str, optional
            Full protobuf message name (package + message), also the MCAP schema name.
            Defaults to ``washout_sim.<topic with / -> .>`` (e.g.
            ``washout_sim.aircraft.cues``: package ``washout_sim.aircraft``, message
            ``cues``); characters that cannot be in a name become ``_``.

        Returns
        -------
        SignalChannel
            Pass it to :meth:`write_steps`.
        """
        self._check_open()
        if not topic.startswith("/"):
            raise ValueError(f"topic must start with '/', got {topic!r}")
        if topic in self._channels:
            raise ValueError(f"topic {topic!r} already registered")
        name = schema_name or _default_schema_name(topic)
        layout = SignalLayout(name, fields)
        units = dict(units or {})
        unknown = set(units) - {f for f, _ in layout.fields}
        if unknown:
            raise ValueError(f"units given for unknown fields {sorted(unknown)}")
        meta = {f"units.{k}": str(v) for k, v in units.items()}
        if description:
            meta["description"] = str(description)
        cid = self._register(topic, "protobuf", name, "protobuf", layout.schema, meta)
        ch = SignalChannel(topic, cid, layout)
        self._signals[topic] = ch
        return ch

    # -- writing ------------------------------------------------------------------------
    def write_steps(
        self,
        t_ns: np.ndarray,
        signals: Sequence[tuple[SignalChannel, np.ndarray]],
        pose: tuple[np.ndarray, ...] | None = None,
        events: Sequence[tuple[int, int, str, str]] = (),
    ) -> None:
        """Write ``n`` loop steps: per step, one message per signal in the order given, then
        the pose topics; and ``/events`` messages between them.

        The chunk is closed after the block if the flush interval has passed or the chunk is
        full, so a block is never split between chunks.

        Parameters
        ----------
        t_ns : numpy.ndarray of int, shape ``(n,)``
            Simulation time of each step, ns, non-decreasing, >= 0.
        signals : sequence of (SignalChannel, numpy.ndarray of shape ``(n, channel.size)``)
            Field values per step, flattened in field order (NaN and inf are written as
            they are).
        pose : tuple, optional
            ``(p_BP_B (n, 3), quat_xyzw (n, 4), legs_base_B (6, 3), legs_top_B (n, 6, 3),
            leg_use (n, 6))``: the achieved platform pose (origin from the base origin in
            {B}, m; rotation {P} -> {B}), the lower and upper joint centres in {B}, m, and the
            stroke use of each leg in [0, 1] (:func:`washout_sim.record.geometry.leg_use`).
            Written as ``/platform/pose/foxglove`` (``foxglove.PoseInFrame``, frame
            ``base``), ``/tf`` (``foxglove.FrameTransform`` base -> platform) and
            ``/platform/legs`` (``foxglove.SceneUpdate``: the legs coloured green -> red by
            ``leg_use``, the base and platform outlines).
        events : sequence of (int, int, str, str), optional
            ``(k, t_ns, kind, detail)``: an ``/events`` message (as :meth:`event` writes
            it) before step ``k``'s messages (``k = n``: after the last step's), in the
            order given for the same ``k``; ``k`` non-decreasing. A block with events is
            then still one call.
        """
        t = self._step_times(t_ns)
        if t is None:
            return
        n = t.shape[0]
        arrays = []
        for ch, rows in signals:
            v = np.asarray(rows, dtype=np.float64)
            if v.shape != (n, ch.size):
                raise ValueError(f"{ch.topic}: expected ({n}, {ch.size}) values, got {v.shape}")
            arrays.append(v)
        key: tuple = tuple(ch.channel_id for ch, _ in signals)
        if pose is not None:
            parts = [np.asarray(a, np.float64) for a in pose]
            if len(parts) != len(_POSE_SHAPES) or not all(
                a.shape == (s if k == _BASE else (n, *s))
                for k, (a, s) in enumerate(zip(parts, _POSE_SHAPES, strict=False))
            ):
                raise ValueError(self._pose_error(n, parts))
            key += ("pose",)
        plan = self._step_plans.get(key)
        if plan is None:
            plan = self._step_plans[key] = self._plan(signals, parts if pose is not None else None)
        layout, starts, pose_at = plan
        # the steps' values, one row each: the signals' columns, then the pose's (_plan)
        values = np.empty((n, layout.width))
        for v, a in zip(arrays, starts, strict=True):
            values[:, a : a + v.shape[1]] = v
        if pose is not None:
            block = values[:, pose_at:]
            for k, (where, a) in enumerate(zip(_POSE_SLICES, parts, strict=True)):
                # legs_base_B, fixed: broadcast to every step
                block[:, where] = a.reshape(1 if k == _BASE else n, -1)
            self._fox.colours(block)
        self._frame_steps(layout, t, values, events)

    def _step_times(self, t_ns) -> np.ndarray | None:
        """A block's log times as int64 (n,), None for no step; checked."""
        self._check_open()
        t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
        if t.shape[0] == 0:
            return None
        if t.min() < 0:
            raise ValueError(f"t_ns must be >= 0, got {int(t.min())}")
        return t

    def _frame_steps(self, layout: StepLayout, t: np.ndarray, values: np.ndarray, events) -> None:
        """Frame a block's values rows and its events; close the chunk if it is time."""
        inserts = [(k, self._events_id, t_ev, self._event_bytes(t_ev, kind, detail))
                   for k, t_ev, kind, detail in events]  # fmt: skip
        self._chunk.add_steps(layout, t, values, inserts)
        self._maybe_flush(max([int(t[-1]), *(t_ev for _, t_ev, _, _ in events)]))

    def step_sources(
        self,
        signals: Sequence[tuple[SignalChannel, Sequence[tuple[int, int]]]],
        pose: Mapping[str, object] | None = None,
    ) -> StepSources:
        """Say once where :meth:`write_gathered` takes each value of a step from.

        Parameters
        ----------
        signals : sequence of (SignalChannel, sequence of (int, int))
            Per signal, in the order written, each of its ``channel.size`` values as
            (source, column): a column of ``sources[source]`` of :meth:`write_gathered`.
        pose : mapping of str to ((int, sequence of int) or array), optional
            Per part of :data:`~washout_sim.record.foxglove.POSE_STEP` (the ``pose`` of
            :meth:`write_steps`), (source, its columns in the part's flattened order), or
            the part's fixed values (``legs_base_B``).

        Returns
        -------
        StepSources
        """
        for ch, cols in signals:
            if len(cols) != ch.size:
                raise ValueError(f"{ch.topic}: {len(cols)} columns for {ch.size} values")
        if pose is not None and set(pose) != set(POSE_STEP.names):
            raise ValueError(f"pose: parts {sorted(pose)}, expected {list(POSE_STEP.names)}")
        n = 1 + max(
            [s for _, cols in signals for s, _ in cols]
            + [v[0] for v in (pose or {}).values() if isinstance(v, tuple)]
        )
        return StepSources(tuple(signals), None if pose is None else dict(pose), n)

    def write_gathered(
        self,
        t_ns: np.ndarray,
        sources: tuple[np.ndarray, ...],
        spec: StepSources,
        events: Sequence[tuple[int, int, str, str]] = (),
    ) -> None:
        """:meth:`write_steps` of ``n`` steps whose values are columns of ``sources``, as
        ``spec`` (:meth:`step_sources`) says: one compiled call takes them, instead of a
        copy per topic and part (the loop's path).

        Parameters
        ----------
        t_ns : numpy.ndarray of int, shape ``(n,)``
            As :meth:`write_steps`.
        sources : tuple of numpy.ndarray of float64, each C-contiguous, shape ``(n, w)``
        spec : StepSources
        events : sequence of (int, int, str, str), optional
            As :meth:`write_steps`.
        """
        t = self._step_times(t_ns)
        if t is None:
            return
        n = t.shape[0]
        if len(sources) != spec.n_sources:
            raise ValueError(f"expected {spec.n_sources} sources, got {len(sources)}")
        for a in sources:
            if a.dtype != np.float64 or a.ndim != 2 or a.shape[0] != n:
                raise ValueError(f"sources: ({n}, w) float64 arrays, got {a.dtype} {a.shape}")
            if not a.flags.c_contiguous:
                raise ValueError("sources must be C-contiguous")
        if spec.plan is None:
            layout, g = self._gather_plan(spec, sources)
            g.check(sources)
            spec.plan = (layout, g, g.segments())
        layout, g, runs = spec.plan
        if spec.values.shape[0] < n:
            spec.values = np.empty((max(n, 2 * spec.values.shape[0]), g.width))
        values = spec.values[:n]
        s = (*sources, *(_NO_SOURCE,) * (MAX_SOURCES - len(sources)))
        gather_rows(values, *s, runs, g.const, g.use, g.red, g.green)
        self._frame_steps(layout, t, values, events)

    def _gather_plan(self, spec: StepSources, sources) -> tuple[StepLayout, StepGather]:
        """The step layout of ``spec``'s topics and where its values row comes from."""
        pose = None
        if spec.pose is not None:  # the first step's parts (the outlines' drawing order)
            pose = []
            for name in POSE_STEP.names:
                part = spec.pose[name]
                shape = POSE_STEP.shape(name)
                if isinstance(part, tuple):
                    s, cols = part
                    pose.append(sources[s][0, np.asarray(cols, dtype=np.intp)].reshape(shape))
                else:
                    pose.append(np.asarray(part, dtype=np.float64).reshape(shape))
        layout, starts, pose_at = self._plan([(ch, None) for ch, _ in spec.signals], pose)
        g = StepGather(layout.width)
        for (_, cols), a in zip(spec.signals, starts, strict=True):
            for i, (s, c) in enumerate(cols):
                g.take(a + i, s, [c])
        if spec.pose is not None:
            for name, where in zip(POSE_STEP.names, _POSE_SLICES, strict=True):
                part = spec.pose[name]
                if isinstance(part, tuple):
                    g.take(pose_at + where.start, part[0], part[1])
                else:
                    g.fix(pose_at + where.start, part)
            use, red, green = FoxgloveTemplates.colour_columns
            g.colours(pose_at + use, pose_at + red, pose_at + green)
        return layout, g

    def write(self, channel: SignalChannel, t_ns: int, values) -> None:
        """Write one message on a signal topic: :meth:`write_steps` of one step.

        Parameters
        ----------
        channel : SignalChannel
        t_ns : int
            Simulation time in ns from the run's start (>= 0).
        values : numpy.ndarray or sequence of float, shape (channel.size,)
        """
        row = np.asarray(values, dtype=np.float64).reshape(1, -1)
        if row.shape[1] != channel.size:
            raise ValueError(f"expected {channel.size} values, got {row.shape[1]}")
        self.write_steps(np.array([t_ns]), [(channel, row)])

    def event(self, t_ns: int, kind: str, detail: str = "") -> None:
        """Write one ``/events`` message ``{t_s, kind, detail}`` (JSON)."""
        self._check_open()
        self._message(self._events_id, int(t_ns), self._event_bytes(t_ns, kind, detail))

    @staticmethod
    def _event_bytes(t_ns: int, kind: str, detail: str) -> bytes:
        if t_ns < 0:
            raise ValueError(f"t_ns must be >= 0, got {t_ns}")
        msg = {"t_s": int(t_ns) / 1e9, "kind": str(kind), "detail": str(detail)}
        return json.dumps(msg).encode()

    def _message(self, channel_id: int, t_ns: int, payload: bytes) -> None:
        self._chunk.add_message(channel_id, t_ns, payload)
        self._maybe_flush(t_ns)

    @staticmethod
    def _pose_error(n: int, parts: list[np.ndarray]) -> str:
        names = POSE_STEP.names
        if len(parts) != len(names):
            return f"pose: expected {len(names)} arrays, got {len(parts)}"
        want = {k: (1 if k == "legs_base_B" else n, *POSE_STEP.shape(k)) for k in names}
        got = {
            k: (1, *a.shape) if k == "legs_base_B" else a.shape
            for k, a in zip(names, parts, strict=True)
        }
        return f"pose: expected shapes {want}, got {got}"

    def _plan(self, signals, pose) -> tuple[StepLayout, tuple[int, ...], int]:
        """The step layout of a combination of topics; each signal's first column and the
        pose's in a row of the steps' values."""
        starts = np.cumsum([0] + [ch.size for ch, _ in signals]).tolist()
        kinds = [(ch._kind, a) for (ch, _), a in zip(signals, starts, strict=False)]
        if pose is not None:
            if self._fox is None:
                # The outlines' drawing order comes from the first step's joints (the base
                # is fixed).
                base = np.asarray(pose[2], np.float64).reshape(6, 3)
                top = np.asarray(pose[3], np.float64).reshape(-1, 6, 3)[0]
                fox = FoxgloveTemplates(
                    FRAME_BASE, FRAME_PLATFORM, loop_order(base), loop_order(top)
                )
                self._fox = fox
                self._pose_kinds = (
                    MessageKind(self._pose_id, fox.pose, fox.pose_columns, ["ts"]),
                    MessageKind(self._tf_id, fox.tf, fox.tf_columns, ["ts"]),
                    MessageKind(self._legs_id, fox.scene, fox.scene_columns, ["ts"]),
                )
            kinds += [(k, starts[-1]) for k in self._pose_kinds]
        layout = StepLayout(kinds)
        return layout, tuple(starts[:-1]), starts[-1]

    def _maybe_flush(self, t_ns: int) -> None:
        if t_ns >= self._next_flush_ns or self._chunk.nbytes > self._chunk_size:
            self._flush(t_ns)

    def _flush(self, t_ns: int) -> None:
        """Close the chunk and hand it to the OS: bounds what a SIGKILL can lose."""
        # Whole or not at all: a Ctrl-C must not leave half a chunk record in the file.
        with deferred_signals():
            try:
                self._put_chunk()
                self._pipe.check()
            except OSError as exc:
                raise self._write_error(exc) from exc
        if t_ns >= self._next_flush_ns:
            self._next_flush_ns = t_ns + self._flush_interval_ns

    def _put_chunk(self) -> None:
        """Hand the open chunk, if any, to the writer thread (:class:`ChunkPipe`)."""
        if not self._chunk:
            return
        ch, pipe = self._chunk, self._pipe
        buf, free = ch.buffer, pipe.buffer()
        body, rows = ch.take_records(ch.new_buffer() if free is None else free)
        pipe.put(self._w.take_prefix(), body, rows, buf)

    # -- life cycle ---------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("recorder is closed")

    @property
    def closed(self) -> bool:
        """Whether the recorder was closed or aborted (or a write failed)."""
        return self._closed

    @property
    def signals(self) -> dict[str, SignalChannel]:
        """Registered signal channels by topic."""
        return dict(self._signals)

    def close(self, while_syncing: Callable[[], None] | None = None) -> Path:
        """Finish the file (summary, footer) and rename it to ``final_path``.

        SIGINT/SIGTERM arriving meanwhile are held and delivered afterwards. Idempotent.

        Parameters
        ----------
        while_syncing : callable, optional
            Work to do while the file goes to the disk (``fsync``, ~10-20 ms on the VM,
            which releases the GIL): the run's summary. The file is renamed once both are
            done; an exception from it is raised after the rename.

        Raises
        ------
        RunFailed
            If the file cannot be written (disk full): the partial file is kept, nothing is
            renamed.

        Returns
        -------
        pathlib.Path
            ``final_path``.
        """
        if self._closed:
            if self._failure is not None:
                raise self._failure
            return self.final_path
        with deferred_signals():
            try:
                self._put_chunk()
                self._pipe.finish()
                self._w.finish()
                self._file.flush()
                late = _sync_beside(self._file.fileno(), while_syncing)
            except OSError as exc:
                raise self._write_error(exc) from exc
            finally:
                self._closed = True
                with contextlib.suppress(OSError):
                    self._file.close()
            os.replace(self.partial_path, self.final_path)
        if late is not None:
            raise late
        return self.final_path

    def _write_error(self, exc: OSError) -> RunFailed:
        """Stop writing after a failed write; the error to raise names the kept partial."""
        self._closed = True
        self._stop_pipe()
        with contextlib.suppress(OSError):  # the buffered rest fails the same way
            self._file.close()
        self._failure = RunFailed(
            f"{write_failure(exc)}: the recording could not be finished; what reached the "
            f"disk is kept in {self.partial_path} ('washout-sim recover' reads it)",
            file=self.final_path,
        )
        return self._failure

    @property
    def write_failed(self) -> bool:
        """Whether a write failed (the partial file is kept, see :meth:`abort`)."""
        return self._failure is not None

    def abort(self) -> None:
        """Stop writing and delete the partial file; ``final_path`` is left untouched.

        After a failed write the partial file is kept: it is all there is of the run.
        """
        if self._closed:
            return
        self._closed = True
        self._stop_pipe()
        with contextlib.suppress(OSError):
            self._file.close()
        self.partial_path.unlink(missing_ok=True)

    def _stop_pipe(self) -> None:
        """Wait for the writer thread to end (its error, if any, is already reported or
        moot: the file is given up)."""
        with contextlib.suppress(Exception):
            self._pipe.finish()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
