"""Foxglove-standard protobuf messages for the platform pose, transforms and legs.

The per-step messages (``foxglove.PoseInFrame``, ``foxglove.FrameTransform`` base ->
platform, ``foxglove.SceneUpdate`` of the legs) are encoded in batches through fixed byte
templates (:mod:`washout_sim.record.protowire`): every double is always written and the
timestamp's ``seconds`` and ``nanos`` are 5-byte padded varints, so each message type has one
layout and a batch is a few numpy assignments. The protobuf library parses the bytes to
exactly the values given. Schemas are embedded as ``FileDescriptorSet`` (schema encoding
``protobuf``), so any MCAP reader decodes them without this code.
"""

from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from mcap_protobuf.schema import build_file_descriptor_set

from washout_sim.infra.layout import Layout

from .protowire import Wire, padded_varints

__all__ = [
    "FoxgloveTemplates",
    "timestamp_bytes",
    "POSE_STEP",
    "protobuf_schema",
    "frame_transform_bytes",
]

_NS = 1_000_000_000
# Varint bytes of Timestamp.seconds / .nanos: 2**35 > 1e9 nanos, and > the seconds of any
# uint64 ns time (1.8e10 s), so every log time fits.
_TS_WIDTH = 5

#: The values of one step that the pose messages are made of (rows of ``fill_*``): the
#: platform origin from the base origin in {B}, m; the rotation {P} -> {B}; the lower and
#: upper joint centres in {B}, m; the stroke use of each leg in [0, 1].
POSE_STEP = Layout(
    "pose step",
    [
        ("p_BP_B", 3),
        ("quat_xyzw", 4),
        ("legs_base_B", (6, 3)),
        ("legs_top_B", (6, 3)),
        ("leg_use", 6),
    ],
)


_P, _Q = POSE_STEP.at("p_BP_B"), POSE_STEP.at("quat_xyzw")
# the legs' colours follow the pose step's values in a row of the messages' source
_RED, _GREEN = POSE_STEP.size, POSE_STEP.size + 6
_USE = POSE_STEP.slice("leg_use")


def protobuf_schema(message_class) -> tuple[str, bytes]:
    """Schema name and serialised ``FileDescriptorSet`` (with dependencies) of a message class."""
    fds = build_file_descriptor_set(message_class)
    return message_class.DESCRIPTOR.full_name, fds.SerializeToString()


def frame_transform_bytes(
    t_ns: int, parent: str, child: str, translation: np.ndarray, quat_xyzw: np.ndarray
) -> bytes:
    """One serialised ``foxglove.FrameTransform`` (child pose in the parent frame)."""
    msg = FrameTransform(parent_frame_id=parent, child_frame_id=child)
    msg.timestamp.seconds, msg.timestamp.nanos = divmod(int(t_ns), _NS)
    msg.translation.x, msg.translation.y, msg.translation.z = (float(v) for v in translation)
    r = msg.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in quat_xyzw)
    return msg.SerializeToString()


def _timestamp() -> Wire:
    # google.protobuf.Timestamp: seconds 1, nanos 2 (varints, written at 5 bytes each)
    return Wire().fixed_varint(1, _TS_WIDTH).fixed_varint(2, _TS_WIDTH)


def timestamp_bytes(t_ns: np.ndarray) -> np.ndarray:
    """Bodies of ``google.protobuf.Timestamp`` messages with 5-byte varints.

    Parameters
    ----------
    t_ns : numpy.ndarray of uint64, shape (n,)

    Returns
    -------
    numpy.ndarray of uint8, shape (n, 12)
    """
    t = np.asarray(t_ns, dtype=np.uint64)
    n = t.shape[0]
    ns = np.uint64(_NS)
    v = padded_varints(np.concatenate((t // ns, t % ns)), _TS_WIDTH)
    out = np.empty((n, 2 + 2 * _TS_WIDTH), dtype=np.uint8)
    out[:, 0] = 0x08  # field 1, varint
    out[:, 1 : 1 + _TS_WIDTH] = v[:n]
    out[:, 1 + _TS_WIDTH] = 0x10  # field 2, varint
    out[:, 2 + _TS_WIDTH :] = v[n:]
    return out


def _xyz(prefix: str) -> Wire:
    w = Wire()
    for i, c in enumerate("xyz", start=1):
        w.double(i, slot=prefix + c)
    return w


def _quat(prefix: str) -> Wire:
    w = Wire()
    for i, c in enumerate("xyzw", start=1):
        w.double(i, slot=prefix + c)
    return w


def _point() -> Wire:
    return Wire().double(1, slot="x").double(2, slot="y").double(3, slot="z")


def _color(rgba: tuple[float, float, float, float] | None) -> Wire:
    w = Wire()
    if rgba is None:  # per-vertex leg colour: r and g vary, blue 0, opaque
        return w.double(1, slot="r").double(2, slot="g").double(3, 0.0).double(4, 1.0)
    for i, v in enumerate(rgba, start=1):
        w.double(i, v)
    return w


def _identity_pose() -> bytes:
    p = Pose()
    p.orientation.w = 1.0
    return p.SerializeToString()


def _line(kind: int, thickness: float, n_points: int, points_slot: str, color) -> Wire:
    # LinePrimitive fields: type 1, pose 2, thickness 3, points 5, color 6, colors 7.
    w = Wire().varint_field(1, kind).raw_len(2, _identity_pose()).double(3, thickness)
    w.repeated(5, _point(), n_points, slot=points_slot)
    if isinstance(color, tuple):
        w.message(6, _color(color))
    else:
        w.repeated(7, _color(None), n_points, slot=color)
    return w


class FoxgloveTemplates:
    """Batch encoder of the per-step pose, transform and scene messages.

    Parameters
    ----------
    base_frame, platform_frame : str
        Frame ids of {B} and {P}.
    leg_thickness_m : float
        Drawn leg diameter.
    base_order, top_order : sequence of int, shape (6,)
        Joint order that draws each outline as a loop
        (:func:`washout_sim.record.geometry.loop_order`).

    Attributes
    ----------
    pose, tf, scene : Wire
        Message templates (``PoseInFrame``, ``FrameTransform``, ``SceneUpdate``).
    pose_columns, tf_columns, scene_columns : dict
        Per template slot, its columns in a row of the messages' source: the
        :data:`POSE_STEP` values, then the legs' colours (:meth:`colours`); :attr:`width`
        columns in all. The slot ``ts`` of each is the step's timestamp (a stamp slot of
        :class:`~washout_sim.record._chunk.MessageKind`).
    width : int
        Columns of that source row.
    """

    width = POSE_STEP.size + 12

    def __init__(
        self,
        base_frame: str,
        platform_frame: str,
        base_order,
        top_order,
        leg_thickness_m: float = 0.03,
    ):
        base_order = np.asarray(base_order, dtype=np.intp).reshape(6)
        top_order = np.asarray(top_order, dtype=np.intp).reshape(6)
        # columns of the pose values that give the scene's points, (24 points, xyz):
        # 12 leg ends (base_i, top_i alternating), base outline, top outline
        joint = 3 * np.arange(6)[:, None] + np.arange(3)
        base_cols = POSE_STEP.at("legs_base_B") + joint
        top_cols = POSE_STEP.at("legs_top_B") + joint
        legs = np.stack([base_cols, top_cols], axis=1).reshape(12, 3)
        points = np.concatenate([legs, base_cols[base_order], top_cols[top_order]])  # (24, 3)
        xyz = {c: _P + i for i, c in enumerate("xyz")}
        quat = {c: _Q + i for i, c in enumerate("xyzw")}
        pose_columns = {"p" + c: v for c, v in xyz.items()} | {"q" + c: v for c, v in quat.items()}
        red = _RED + np.repeat(np.arange(6), 2)  # both ends of a leg in its colour
        self.pose_columns = self.tf_columns = pose_columns
        self.scene_columns = {
            "legs": {c: points[:12, i] for i, c in enumerate("xyz")},
            "base": {c: points[12:18, i] for i, c in enumerate("xyz")},
            "top": {c: points[18:, i] for i, c in enumerate("xyz")},
            "colors": {"r": red, "g": red + (_GREEN - _RED)},
        }
        # PoseInFrame: timestamp 1, frame_id 2, pose 3 {position 1, orientation 2}
        pose = Wire().message(1, _xyz("p")).message(2, _quat("q"))
        self.pose = Wire().message(1, _timestamp(), slot="ts").string(2, base_frame)
        self.pose.message(3, pose)
        # FrameTransform: timestamp 1, parent 2, child 3, translation 4, rotation 5
        self.tf = (
            Wire()
            .message(1, _timestamp(), slot="ts")
            .string(2, base_frame)
            .string(3, platform_frame)
            .message(4, _xyz("p"))
            .message(5, _quat("q"))
        )
        # SceneEntity: timestamp 1, frame_id 2, id 3, metadata 6, lines 11
        meta = KeyValuePair(key="colour", value="legs green (mid-stroke) to red (at a limit)")
        ent = Wire().message(1, _timestamp(), slot="ts").string(2, base_frame).string(3, "stewart")
        ent.raw_len(6, meta.SerializeToString())
        legs = _line(LinePrimitive.LINE_LIST, leg_thickness_m, 12, "legs", "colors")
        ent.message(11, legs)
        half = 0.5 * leg_thickness_m
        ent.message(11, _line(LinePrimitive.LINE_LOOP, half, 6, "base", (0.5, 0.5, 0.5, 1.0)))
        ent.message(11, _line(LinePrimitive.LINE_LOOP, half, 6, "top", (0.2, 0.4, 1.0, 1.0)))
        self.scene = Wire().message(2, ent)  # SceneUpdate.entities = 2

    #: Columns of the pose block's source row (:attr:`width`) that the colours are made
    #: of and go to (:meth:`colours`): the legs' stroke use, red, green.
    colour_columns = (
        np.arange(_USE.start, _USE.stop),
        np.arange(_RED, _RED + 6),
        np.arange(_GREEN, _GREEN + 6),
    )

    def colours(self, values: np.ndarray) -> None:
        """Write the legs' colours into ``values`` (n, :attr:`width`) from their
        :data:`POSE_STEP` columns: red = the leg's stroke use clipped to [0, 1] (a NaN use
        shows as red), green = 1 - red (the ``use_to_rgb`` ramp, green -> red)."""
        use = values[:, _USE]
        red = values[:, _RED : _RED + 6]
        np.clip(use, 0.0, 1.0, out=red)
        np.copyto(red, 1.0, where=use != use)
        np.subtract(1.0, red, out=values[:, _GREEN : _GREEN + 6])
