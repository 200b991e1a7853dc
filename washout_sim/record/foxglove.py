"""Foxglove-standard protobuf messages for the platform pose, transforms and legs.

The messages are built once and updated in place each step (allocation of protobuf objects
dominates otherwise). Schemas are embedded as ``FileDescriptorSet`` (schema encoding
``protobuf``), so any MCAP reader decodes them without this code.
"""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from .geometry import loop_order

__all__ = ["FoxgloveEncoder", "protobuf_schema", "frame_transform_bytes"]

_NS = 1_000_000_000


def protobuf_schema(message_class) -> tuple[str, bytes]:
    """Schema name and serialised ``FileDescriptorSet`` (with dependencies) of a message class."""
    fds = build_file_descriptor_set(message_class)
    return message_class.DESCRIPTOR.full_name, fds.SerializeToString()


def _stamp(ts, t_ns: int) -> None:
    ts.seconds, ts.nanos = divmod(int(t_ns), _NS)


def frame_transform_bytes(
    t_ns: int, parent: str, child: str, translation: np.ndarray, quat_xyzw: np.ndarray
) -> bytes:
    """One serialised ``foxglove.FrameTransform`` (child pose in the parent frame)."""
    msg = FrameTransform(parent_frame_id=parent, child_frame_id=child)
    _stamp(msg.timestamp, t_ns)
    msg.translation.x, msg.translation.y, msg.translation.z = (float(v) for v in translation)
    r = msg.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in quat_xyzw)
    return msg.SerializeToString()


class FoxgloveEncoder:
    """Reusable pose / transform / scene messages of the moving platform.

    Parameters
    ----------
    base_frame, platform_frame : str
        Frame ids of {B} and {P}.
    leg_thickness_m : float
        Drawn leg diameter.
    """

    def __init__(
        self,
        base_frame: str = "base",
        platform_frame: str = "platform",
        leg_thickness_m: float = 0.03,
    ):
        self._pose = PoseInFrame(frame_id=base_frame)
        self._tf = FrameTransform(parent_frame_id=base_frame, child_frame_id=platform_frame)
        self._scene = SceneUpdate()
        ent = self._scene.entities.add(frame_id=base_frame, id="stewart")
        ent.metadata.add(key="colour", value="legs green (mid-stroke) to red (at a limit)")
        legs = ent.lines.add(type=LinePrimitive.LINE_LIST, thickness=leg_thickness_m)
        legs.pose.orientation.w = 1.0
        base = ent.lines.add(type=LinePrimitive.LINE_LOOP, thickness=0.5 * leg_thickness_m)
        base.pose.orientation.w = 1.0
        base.color.r, base.color.g, base.color.b, base.color.a = 0.5, 0.5, 0.5, 1.0
        top = ent.lines.add(type=LinePrimitive.LINE_LOOP, thickness=0.5 * leg_thickness_m)
        top.pose.orientation.w = 1.0
        top.color.r, top.color.g, top.color.b, top.color.a = 0.2, 0.4, 1.0, 1.0
        self._entity = ent
        self._leg_points = [legs.points.add() for _ in range(12)]
        self._leg_colors = [legs.colors.add() for _ in range(12)]
        for c in self._leg_colors:
            c.a = 1.0
        self._base_points = [base.points.add() for _ in range(6)]
        self._top_points = [top.points.add() for _ in range(6)]
        self._base_order: list[int] | None = None
        self._base_l: list | None = None
        self._top_order: list[int] | None = None

    def pose_and_tf(
        self, t_ns: int, p_BP_B: np.ndarray, quat_xyzw: np.ndarray
    ) -> tuple[bytes, bytes]:
        """Serialised ``PoseInFrame`` and ``FrameTransform`` of {P} in {B}.

        Parameters
        ----------
        t_ns : int
            Simulation time in ns (message timestamp).
        p_BP_B : array_like, shape (3,)
        quat_xyzw : array_like, shape (4,)
            Rotation {P} -> {B}.
        """
        x, y, z = np.asarray(p_BP_B, dtype=float).tolist()
        qx, qy, qz, qw = np.asarray(quat_xyzw, dtype=float).tolist()
        secs, nanos = divmod(int(t_ns), _NS)
        pm = self._pose
        pm.timestamp.seconds = secs
        pm.timestamp.nanos = nanos
        pos = pm.pose.position
        pos.x = x
        pos.y = y
        pos.z = z
        ori = pm.pose.orientation
        ori.x = qx
        ori.y = qy
        ori.z = qz
        ori.w = qw
        tf = self._tf
        tf.timestamp.seconds = secs
        tf.timestamp.nanos = nanos
        tr = tf.translation
        tr.x = x
        tr.y = y
        tr.z = z
        rot = tf.rotation
        rot.x = qx
        rot.y = qy
        rot.z = qz
        rot.w = qw
        return pm.SerializeToString(), tf.SerializeToString()

    def scene(
        self,
        t_ns: int,
        legs_base_B: np.ndarray,
        legs_top_B: np.ndarray,
        leg_use: np.ndarray,
    ) -> bytes:
        """Serialised ``SceneUpdate``: six legs (coloured by use), base and platform outlines.

        Parameters
        ----------
        t_ns : int
        legs_base_B, legs_top_B : array_like, shape (6, 3)
            Lower and upper joint centres in {B}.
        leg_use : array_like, shape (6,)
            Stroke use in [0, 1] (see :func:`washout_sim.record.geometry.leg_use`).
        """
        base = np.asarray(legs_base_B, dtype=float)
        top = np.asarray(legs_top_B, dtype=float)
        if base.shape != (6, 3) or top.shape != (6, 3):
            raise ValueError(f"legs must be (6, 3), got {base.shape} and {top.shape}")
        if self._base_order is None:
            self._base_order = loop_order(base).tolist()
            self._top_order = loop_order(top).tolist()
        use = np.asarray(leg_use, dtype=float).reshape(6).tolist()
        base_l = base.tolist()
        top_l = top.tolist()
        _stamp(self._entity.timestamp, t_ns)
        pts = self._leg_points
        cols = self._leg_colors
        for i in range(6):
            p0 = pts[2 * i]
            p0.x, p0.y, p0.z = base_l[i]
            p1 = pts[2 * i + 1]
            p1.x, p1.y, p1.z = top_l[i]
            # use_to_rgb ramp (green -> red), inlined: numpy costs more than the message here
            r = min(max(use[i], 0.0), 1.0) if use[i] == use[i] else 1.0
            c0 = cols[2 * i]
            c0.r = r
            c0.g = 1.0 - r
            c1 = cols[2 * i + 1]
            c1.r = r
            c1.g = 1.0 - r
        if base_l != self._base_l:  # the base is fixed: refresh its outline only on change
            self._base_l = base_l
            for p, k in zip(self._base_points, self._base_order, strict=True):
                p.x, p.y, p.z = base_l[k]
        for p, k in zip(self._top_points, self._top_order, strict=True):
            p.x, p.y, p.z = top_l[k]
        return self._scene.SerializeToString()
