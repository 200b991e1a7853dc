"""Recording of a run: MCAP writer/reader/recovery, Rerun logging, blueprint and viewer.

Signal topics are protobuf with run-time generated message types (:class:`SignalLayout`),
encoded in batches through fixed byte templates; ``/events`` is JSON; the pose is also
published as Foxglove protobuf messages.

Depends on numpy, mcap, protobuf, foxglove-schemas-protobuf and rerun-sdk only (plus
:mod:`washout_sim.maths.frames`), never on a pipeline stage.
"""

import os

from washout_sim.infra.lazy import lazy_exports

# Rerun's SDK prints its own coloured log lines to stderr (on a full disk, an ERROR before
# our one-line error says the same); its Rust logger reads RUST_LOG once, when rerun is
# first imported, and every import of rerun here passes through this package first. A user
# who sets RUST_LOG (e.g. RUST_LOG=warn) sees them again.
os.environ.setdefault("RUST_LOG", "off")

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "Q_WORLD_BASE_XYZW": ".geometry",
    "euler_to_quat_xyzw": ".geometry",
    "leg_use": ".geometry",
    "use_to_rgb": ".geometry",
    "SignalLayout": ".proto_signals",
    "Recording": ".reader",
    "RecordingError": ".reader",
    "read_recording": ".reader",
    "RecoverReport": ".recover",
    "recover": ".recover",
    "RerunGeometry": ".rerun_logger",
    "RerunLogger": ".rerun_logger",
    "Viewer": ".viewer",
    "geometry_from_run_metadata": ".viewer",
    "log_recording": ".viewer",
    "open_viewer": ".viewer",
    "view": ".viewer",
    "FRAME_BASE": ".writer",
    "FRAME_PLATFORM": ".writer",
    "FRAME_WORLD": ".writer",
    "TOPIC_EVENTS": ".writer",
    "TOPIC_LEGS": ".writer",
    "TOPIC_POSE_FOXGLOVE": ".writer",
    "TOPIC_TF": ".writer",
    "McapRecorder": ".writer",
    "SignalChannel": ".writer",
    "partial_path_for": ".writer",
}

__all__ = [
    "McapRecorder",
    "SignalChannel",
    "SignalLayout",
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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
