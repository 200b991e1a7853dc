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

from washout_sim.infra.lazy import lazy_exports

# name -> defining module, imported at first use (washout_sim.infra.lazy)
_EXPORTS = {
    "CabCues": ".cues",
    "DOFS": ".envelope",
    "MOOG_6DOF2000E": ".envelope",
    "envelope": ".envelope",
    "format_envelope": ".envelope",
    "EVENT_KINDS": ".events",
    "Event": ".events",
    "PlatformGeometry": ".geometry",
    "hexapod_joints": ".geometry",
    "load_platform": ".geometry",
    "platform_from_dict": ".geometry",
    "platform_from_toml": ".geometry",
    "platform_to_dict": ".geometry",
    "preset_names": ".geometry",
    "ActuatorGuard": ".guard",
    "max_step_to_stop": ".guard",
    "FKError": ".kinematics",
    "FKResult": ".kinematics",
    "Kinematics": ".kinematics",
    "fk": ".kinematics",
    "ik": ".kinematics",
    "jacobian_condition": ".kinematics",
    "leg_vectors": ".kinematics",
    "pose_jacobian": ".kinematics",
    "SmoothLimiter": ".limiter",
    "soft_knee": ".limiter",
    "ParkPlanner": ".park",
    "format_ik": ".report",
    "ik_report": ".report",
    "ServoModel": ".servo",
    "PlatformOutput": ".stage",
    "PlatformRun": ".stage",
    "PlatformStage": ".stage",
}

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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
