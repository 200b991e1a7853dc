"""Stewart platform stage: geometry, kinematics, envelope, safety limiter, servo, cab cues.

Pose convention: ``(x, y, z, roll, pitch, yaw)`` with ``(x, y, z) = p_BP_B`` in {B}
(x forward, y right, z down; neutral ``(0, 0, -neutral_height_m)``) and Z-Y-X Euler
angles of ``R_BP``. Command-line poses are displacements from neutral along the same
axes (heave + down), see :mod:`.report`.

Modules, one concept each:

* :mod:`.geometry` -- :class:`PlatformGeometry`, TOML loading, :mod:`.presets`;
* :mod:`.kinematics` -- :func:`ik` (vectorised), :func:`pose_jacobian`, :func:`fk`;
* :mod:`.envelope` -- single-DOF envelope, the Moog 6DOF2000E reference;
* :mod:`.report` -- leg lengths of a pose for people;
* :mod:`.limiter` -- smooth platform-frame limiter (common scale, soft knee);
* :mod:`.guard` -- per-actuator position/velocity/acceleration guard;
* :mod:`.park` -- return to neutral after a fault;
* :mod:`.servo` -- second-order leg servos;
* :mod:`.cues` -- specific force and angular velocity in the cab;
* :mod:`.events` -- intervention and fault events;
* :mod:`.stage` -- :class:`PlatformStage`, all of the above in loop order.
"""

from washout_sim.platform.cues import CabCues
from washout_sim.platform.envelope import DOFS, MOOG_6DOF2000E, envelope, format_envelope
from washout_sim.platform.events import EVENT_KINDS, Event
from washout_sim.platform.geometry import (
    PlatformGeometry,
    hexapod_joints,
    load_platform,
    platform_from_dict,
    platform_from_toml,
    platform_to_dict,
    preset_names,
)
from washout_sim.platform.guard import ActuatorGuard, max_step_to_stop
from washout_sim.platform.kinematics import (
    FKError,
    FKResult,
    Kinematics,
    fk,
    ik,
    jacobian_condition,
    leg_vectors,
    pose_jacobian,
)
from washout_sim.platform.limiter import SmoothLimiter, soft_knee
from washout_sim.platform.park import ParkPlanner
from washout_sim.platform.report import format_ik, ik_report
from washout_sim.platform.servo import ServoModel
from washout_sim.platform.stage import PlatformOutput, PlatformRun, PlatformStage

__all__ = [
    "PlatformGeometry",
    "hexapod_joints",
    "load_platform",
    "platform_from_dict",
    "platform_from_toml",
    "platform_to_dict",
    "preset_names",
    "FKError",
    "FKResult",
    "Kinematics",
    "fk",
    "ik",
    "jacobian_condition",
    "leg_vectors",
    "pose_jacobian",
    "DOFS",
    "MOOG_6DOF2000E",
    "envelope",
    "format_envelope",
    "format_ik",
    "ik_report",
    "SmoothLimiter",
    "soft_knee",
    "ActuatorGuard",
    "max_step_to_stop",
    "ParkPlanner",
    "ServoModel",
    "CabCues",
    "EVENT_KINDS",
    "Event",
    "PlatformOutput",
    "PlatformRun",
    "PlatformStage",
]
