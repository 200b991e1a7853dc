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
    "FRAME_BASE",
    "FRAME_PLATFORM",
    "FRAME_WORLD",
    "McapRecorder",
    "Q_WORLD_BASE_XYZW",
    "Recording",
    "RecordingError",
    "RecoverReport",
    "RerunGeometry",
    "RerunLogger",
    "SignalChannel",
    "SignalLayout",
    "TOPIC_EVENTS",
    "TOPIC_LEGS",
    "TOPIC_POSE_FOXGLOVE",
    "TOPIC_TF",
    "Viewer",
    "euler_to_quat_xyzw",
    "geometry_from_run_metadata",
    "leg_use",
    "log_recording",
    "open_viewer",
    "partial_path_for",
    "read_recording",
    "recover",
    "use_to_rgb",
    "view",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
