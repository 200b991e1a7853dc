"""MCAP writer of one run (ARCHITECTURE sec. 5).

Contract: one self-describing MCAP file per run (every channel's schema embedded), log_time =
simulation time in integer ns from the run's start, one message per loop step on each signal
topic. Signal topics are JSON with an embedded JSON Schema; ``/events`` is JSON too; the pose is
also published as Foxglove-standard protobuf messages so Foxglove and ``rerun file.mcap`` show
the platform moving.

Frames are published as they are (x forward, y right, z down). A static ``world -> base``
transform (180 deg about x, written once at t = 0 on ``/tf``) makes the scene upright in z-up
viewers; pick ``world`` as the display frame there.

Safe writing: the file is written as ``.<name>.partial`` in the destination directory and
renamed to its final name by :meth:`McapRecorder.close` only once complete, so a half-written
file never sits under the final name. Chunks are closed and handed to the OS at least every
``flush_interval_s`` of simulation time, so a killed process (SIGKILL, power cut of the process)
loses at most that much data; :func:`washout_sim.record.recover` turns the ``.partial`` file
into a valid recording. Leaving the ``with`` block by any exception (Ctrl-C, SIGTERM through
:func:`install_signal_handlers`, or a crash) still finishes and renames the file: a stopped run
is a complete, valid recording of what happened up to the stop. Only :meth:`McapRecorder.abort`
discards it.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from ._mcap_file import McapFile
from .foxglove import FoxgloveEncoder, frame_transform_bytes, protobuf_schema
from .geometry import Q_WORLD_BASE_XYZW
from .json_signals import EVENT_SCHEMA, SignalEncoder, signal_schema

__all__ = [
    "McapRecorder",
    "SignalChannel",
    "install_signal_handlers",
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

_PROFILE = ""  # no ROS profile: plain JSON / protobuf channels
_LIBRARY = "washout-sim"
_SEQ_MASK = 0xFFFFFFFF


def partial_path_for(final_path: str | os.PathLike) -> Path:
    """Path of the in-progress file of ``final_path``: ``<dir>/.<name>.partial``."""
    p = Path(final_path)
    return p.with_name(f".{p.name}.partial")


class SignalChannel:
    """Handle of one JSON signal channel, returned by :meth:`McapRecorder.add_signal`.

    Attributes
    ----------
    topic : str
    fields : tuple of (str, int)
    size : int
        Number of values a :meth:`McapRecorder.write` call takes.
    """

    __slots__ = ("topic", "channel_id", "encoder", "fields", "size", "seq")

    def __init__(self, topic: str, channel_id: int, encoder: SignalEncoder):
        self.topic = topic
        self.channel_id = channel_id
        self.encoder = encoder
        self.fields = encoder.fields
        self.size = encoder.size
        self.seq = 0

    def __repr__(self) -> str:
        return f"SignalChannel({self.topic!r}, fields={self.fields})"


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


@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM while the file is being finished, then deliver them.

    A second Ctrl-C during ``close()`` must not leave a half-finished file. Only the main thread
    can change handlers; elsewhere this is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in sigs}

    def hold(signum, frame):
        pending.append(signum)

    for s in sigs:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for s in dict.fromkeys(pending):
            handler = old[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(s)


@contextlib.contextmanager
def install_signal_handlers() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into clean exceptions for the duration of the block.

    SIGINT raises ``KeyboardInterrupt`` (Python's default, re-installed here in case the process
    inherited SIGINT ignored, as background jobs do); SIGTERM raises ``SystemExit(143)``
    (128 + 15, the shell convention). Either unwinds the ``with`` blocks, so an open
    :class:`McapRecorder` finishes its file. The previous handlers are restored on exit. Only
    possible in the main thread; elsewhere this is a no-op.

    Examples
    --------
    >>> with install_signal_handlers(), McapRecorder(path, metadata=meta) as rec:  # doctest: +SKIP
    ...     run_loop(rec)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum, frame):
        raise SystemExit(128 + signum)

    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    old_term = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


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
        Simulation time after which the current chunk is closed and handed to the OS: the most
        a killed process can lose.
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
    ...     rec.write(cues, 0, [0.0, 0.0, -9.80665, 51.4])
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
        # "xb": never clobber the leftovers of a killed run; they may be all there is.
        try:
            self._file = open(self.partial_path, "xb")  # noqa: SIM115 (closed in close/abort)
        except FileExistsError:
            raise FileExistsError(
                f"{self.partial_path} exists (an unfinished run?): recover it with "
                f"washout_sim.record.recover() or delete it"
            ) from None
        self._closed = False
        try:
            self._w = McapFile(self._file, chunk_size=chunk_size, compression=comp[compression])
            self._w.start(profile=_PROFILE, library=_LIBRARY)
            for name, rec in meta.items():
                self._w.add_metadata(name, rec)
            for name, media_type, data in attach:
                self._w.add_attachment(0, 0, name, media_type, data)
            self._file.flush()
            self._channels: dict[str, int] = {}
            self._signals: dict[str, SignalChannel] = {}
            self._seq: dict[int, int] = {}
            self._events_id = self._json_channel(TOPIC_EVENTS, EVENT_SCHEMA)
            self._fox = FoxgloveEncoder(FRAME_BASE, FRAME_PLATFORM)
            self._pose_id = self._proto_channel(TOPIC_POSE_FOXGLOVE, PoseInFrame)
            self._tf_id = self._proto_channel(TOPIC_TF, FrameTransform)
            self._legs_id = self._proto_channel(TOPIC_LEGS, SceneUpdate)
            self._add(
                self._tf_id,
                0,
                frame_transform_bytes(0, FRAME_WORLD, FRAME_BASE, np.zeros(3), Q_WORLD_BASE_XYZW),
            )
            for parent, child, t, q in statics:
                self._add(self._tf_id, 0, frame_transform_bytes(0, parent, child, t, q))
        except BaseException:
            self._file.close()
            self.partial_path.unlink(missing_ok=True)
            raise

    # -- channels -----------------------------------------------------------------------
    def _register(self, topic: str, encoding: str, schema_name: str, schema_enc: str, data: bytes):
        if topic in self._channels:
            raise ValueError(f"topic {topic!r} already registered")
        sid = self._w.register_schema(name=schema_name, encoding=schema_enc, data=data)
        cid = self._w.register_channel(topic=topic, message_encoding=encoding, schema_id=sid)
        self._channels[topic] = cid
        self._seq[cid] = 0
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
        """Register a JSON signal topic.

        Parameters
        ----------
        topic : str
            E.g. ``"/aircraft/cues"``.
        fields : sequence of (str, int)
            Field name and size: 1 = a number, k > 1 = an array of k numbers.
        description : str, optional
            Schema description.
        units : mapping of str to str, optional
            Unit and frame per field (schema documentation), e.g.
            ``{"specific_force": "m/s^2, body FRD"}``.
        schema_name : str, optional
            Defaults to ``washout_sim.<topic with / -> .>``.

        Returns
        -------
        SignalChannel
            Pass it to :meth:`write`.
        """
        self._check_open()
        if not topic.startswith("/"):
            raise ValueError(f"topic must start with '/', got {topic!r}")
        enc = SignalEncoder(fields)
        title = schema_name or "washout_sim." + topic.strip("/").replace("/", ".")
        schema = signal_schema(title, enc.fields, description=description, units=units)
        cid = self._json_channel(topic, schema)
        ch = SignalChannel(topic, cid, enc)
        self._signals[topic] = ch
        return ch

    # -- hot path -----------------------------------------------------------------------
    def _add(self, cid: int, t_ns: int, data: bytes) -> None:
        seq = self._seq[cid]
        self._seq[cid] = (seq + 1) & _SEQ_MASK
        self._w.add_message(cid, t_ns, data, seq)
        if t_ns >= self._next_flush_ns:
            # Close the chunk and hand it to the OS: bounds what a SIGKILL can lose.
            self._w.flush()
            self._next_flush_ns = t_ns + self._flush_interval_ns

    def write(self, channel: SignalChannel, t_ns: int, values) -> None:
        """Write one message on a signal topic.

        Parameters
        ----------
        channel : SignalChannel
            From :meth:`add_signal`.
        t_ns : int
            Simulation time in ns from the run's start (>= 0).
        values : numpy.ndarray or sequence of float, shape (channel.size,)
            Field values flattened in field order; NaN/inf are written as null.
        """
        if self._closed:
            raise RuntimeError("recorder is closed")
        if t_ns < 0:
            raise ValueError(f"t_ns must be >= 0, got {t_ns}")
        data = channel.encoder.encode(values)
        seq = channel.seq
        channel.seq = (seq + 1) & _SEQ_MASK
        self._w.add_message(channel.channel_id, t_ns, data, seq)
        if t_ns >= self._next_flush_ns:
            self._w.flush()
            self._next_flush_ns = t_ns + self._flush_interval_ns

    def event(self, t_ns: int, kind: str, detail: str = "") -> None:
        """Write one ``/events`` message ``{t_s, kind, detail}``."""
        self._check_open()
        if t_ns < 0:
            raise ValueError(f"t_ns must be >= 0, got {t_ns}")
        msg = {"t_s": int(t_ns) / 1e9, "kind": str(kind), "detail": str(detail)}
        self._add(self._events_id, int(t_ns), json.dumps(msg).encode())

    def pose(
        self,
        t_ns: int,
        p_BP_B: np.ndarray,
        quat_xyzw: np.ndarray,
        legs_base_B: np.ndarray,
        legs_top_B: np.ndarray,
        leg_use: np.ndarray,
    ) -> None:
        """Write the Foxglove pose topics of one step.

        Writes ``/platform/pose/foxglove`` (``foxglove.PoseInFrame``, frame ``base``), ``/tf``
        (``foxglove.FrameTransform`` base -> platform) and ``/platform/legs``
        (``foxglove.SceneUpdate``: legs as a line list coloured green -> red by ``leg_use``,
        base and platform outlines).

        Parameters
        ----------
        t_ns : int
            Simulation time in ns.
        p_BP_B : array_like, shape (3,)
            Platform origin from the base origin, in {B}, m.
        quat_xyzw : array_like, shape (4,)
            Rotation {P} -> {B}.
        legs_base_B, legs_top_B : array_like, shape (6, 3)
            Lower and upper joint centres in {B}, m.
        leg_use : array_like, shape (6,)
            Stroke use in [0, 1], see :func:`washout_sim.record.geometry.leg_use`.
        """
        self._check_open()
        if t_ns < 0:
            raise ValueError(f"t_ns must be >= 0, got {t_ns}")
        pose, tf = self._fox.pose_and_tf(t_ns, p_BP_B, quat_xyzw)
        scene = self._fox.scene(t_ns, legs_base_B, legs_top_B, leg_use)
        self._add(self._pose_id, t_ns, pose)
        self._add(self._tf_id, t_ns, tf)
        self._add(self._legs_id, t_ns, scene)

    # -- life cycle ---------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("recorder is closed")

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def signals(self) -> dict[str, SignalChannel]:
        """Registered signal channels by topic."""
        return dict(self._signals)

    def close(self) -> Path:
        """Finish the file (summary, footer) and rename it to ``final_path``.

        SIGINT/SIGTERM arriving meanwhile are held and delivered afterwards. Idempotent.

        Returns
        -------
        pathlib.Path
            ``final_path``.
        """
        if self._closed:
            return self.final_path
        with _deferred_signals():
            self._closed = True
            try:
                self._w.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
            os.replace(self.partial_path, self.final_path)
        return self.final_path

    def abort(self) -> None:
        """Stop writing and delete the partial file; ``final_path`` is left untouched."""
        if self._closed:
            return
        self._closed = True
        self._file.close()
        self.partial_path.unlink(missing_ok=True)

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
