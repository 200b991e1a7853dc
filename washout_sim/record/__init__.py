"""Recording of a run: MCAP writer/reader/recovery, Rerun logging, blueprint and viewer.

Signal topics are protobuf with run-time generated message types (:class:`SignalLayout`),
encoded in batches through fixed byte templates; ``/events`` is JSON; the pose is also
published as Foxglove protobuf messages.

Depends on numpy, mcap, protobuf, foxglove-schemas-protobuf and rerun-sdk only (plus
:mod:`washout_sim.frames`), never on a pipeline stage.
"""

from .geometry import Q_WORLD_BASE_XYZW, euler_to_quat_xyzw, leg_use, use_to_rgb
from .proto_signals import SignalLayout
from .reader import Recording, RecordingError, read_recording
from .recover import RecoverReport, recover
from .rerun_logger import RerunGeometry, RerunLogger
from .viewer import Viewer, geometry_from_run_metadata, log_recording, open_viewer, view
from .writer import (
    FRAME_BASE,
    FRAME_PLATFORM,
    FRAME_WORLD,
    TOPIC_EVENTS,
    TOPIC_LEGS,
    TOPIC_POSE_FOXGLOVE,
    TOPIC_TF,
    McapRecorder,
    SignalChannel,
    deferred_signals,
    install_signal_handlers,
    partial_path_for,
)

__all__ = [
    "McapRecorder",
    "SignalChannel",
    "SignalLayout",
    "install_signal_handlers",
    "deferred_signals",
    "partial_path_for",
    "recover",
    "RecoverReport",
    "read_recording",
    "Recording",
    "RecordingError",
    "RerunLogger",
    "RerunGeometry",
    "view",
    "open_viewer",
    "Viewer",
    "log_recording",
    "geometry_from_run_metadata",
    "euler_to_quat_xyzw",
    "leg_use",
    "use_to_rgb",
    "Q_WORLD_BASE_XYZW",
    "TOPIC_EVENTS",
    "TOPIC_POSE_FOXGLOVE",
    "TOPIC_TF",
    "TOPIC_LEGS",
    "FRAME_WORLD",
    "FRAME_BASE",
    "FRAME_PLATFORM",
]
