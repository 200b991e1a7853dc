"""The recording contract (ARCHITECTURE sec. 5): which loop outputs go to which topic.

The loop's stages declare their buffers (:class:`~washout_sim.infra.layout.Layout`); this module
says, by name, which of their fields each signal topic records, under which topic field
name, and with which unit. :class:`TopicRows` says which columns of a stage's rows a
topic's values are (the recorder gathers them: ``McapRecorder.step_sources``). Nothing
here knows an offset.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from washout_sim.infra.layout import Layout

__all__ = [
    "MOTION_INPUT",
    "F_A",
    "W_A",
    "TOPIC_AIRCRAFT",
    "TOPIC_COMMAND",
    "TOPIC_ACTUATORS",
    "TOPIC_POSE",
    "TOPIC_CAB",
    "ACTUATORS",
    "POSE",
    "CAB",
    "UNITS",
    "TopicRows",
]

TOPIC_AIRCRAFT = "/aircraft/cues"
TOPIC_COMMAND = "/washout/command"
TOPIC_ACTUATORS = "/platform/actuators"
TOPIC_POSE = "/platform/pose"
TOPIC_CAB = "/platform/cues"

#: The first fields of every ``/aircraft/cues`` row (a flight's ``CUE_FIELDS``, a replay
#: input's): what the motion loop runs on.
MOTION_INPUT = Layout(
    "aircraft cues, motion input", [("specific_force", 3), ("angular_velocity", 3)]
)
#: Columns of an ``/aircraft/cues`` row: ``f_A`` (m/s^2, body FRD) and ``w_A`` (rad/s).
F_A, W_A = MOTION_INPUT.slice("specific_force"), MOTION_INPUT.slice("angular_velocity")

#: ``(topic field, platform stage output field)`` of the platform's topics.
ACTUATORS: tuple[tuple[str, str], ...] = (
    ("commanded_length", "commanded_length"),
    ("length", "length"),
    ("velocity", "velocity"),
    ("acceleration", "acceleration"),
    ("limiter_scale", "scale"),
)
#: ``/platform/pose``: achieved pose (FK of the achieved lengths) and health.
POSE: tuple[tuple[str, str], ...] = (
    ("position", "position"),
    ("attitude", "attitude"),
    ("limited_position", "limited_position"),
    ("limited_attitude", "limited_attitude"),
    ("fk_residual_m", "fk_residual"),
    ("fk_iterations", "fk_iterations"),
    ("jacobian_condition", "jacobian_condition"),
    ("parked", "parked"),
)
#: ``/platform/cues``: what the pilot in the cab feels.
CAB: tuple[tuple[str, str], ...] = (
    ("specific_force", "cab_specific_force"),
    ("angular_velocity", "cab_angular_velocity"),
)

UNITS = {
    TOPIC_AIRCRAFT: {
        "specific_force": "m/s^2, body FRD at the pilot's head, f = a - g",
        "angular_velocity": "rad/s, body (p, q, r)",
        "angular_acceleration": "rad/s^2, body",
        "attitude": "rad, Z-Y-X Euler (roll, pitch, yaw)",
    },
    TOPIC_COMMAND: {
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
    TOPIC_ACTUATORS: {
        "commanded_length": "m, after the safety guard",
        "length": "m, achieved (servo model)",
        "velocity": "m/s, achieved",
        "acceleration": "m/s^2, achieved",
        "limiter_scale": "1 = no limiting, 0 = fully scaled to neutral",
    },
    TOPIC_POSE: {
        "position": "m, p_BP_B achieved (FK), {B}",
        "attitude": "rad, achieved (roll, pitch, yaw) of {P} in {B}",
        "limited_position": "m, commanded after the smooth limiter, {B}",
        "limited_attitude": "rad, commanded after the smooth limiter",
    },
    TOPIC_CAB: {
        "specific_force": "m/s^2, cab frame {P} at the pilot's head",
        "angular_velocity": "rad/s, cab frame {P}",
    },
}


class TopicRows:
    """A topic's fields and their columns in a stage's rows, by name.

    Parameters
    ----------
    layout : Layout
        The stage's buffer.
    pairs : sequence of (str, str)
        ``(topic field, layout field)`` in topic order.

    Attributes
    ----------
    fields : tuple of (str, int)
        The topic's fields and widths (what ``McapRecorder.add_signal`` takes).
    index : numpy.ndarray of int
        The layout's columns of the topic's values, in topic order.
    """

    def __init__(self, layout: Layout, pairs: Sequence[tuple[str, str]]) -> None:
        self.fields = tuple((topic, layout.width(name)) for topic, name in pairs)
        self.index = np.concatenate(
            [np.arange(layout.at(name), layout.at(name) + layout.width(name)) for _, name in pairs]
        )
