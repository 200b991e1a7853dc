"""What the motion loop needs from a cueing algorithm (ARCHITECTURE sec. 1, the washout stage).

A cueing algorithm turns the aircraft's cues at the pilot's head (specific force ``f_A``
and body rates ``w_A``, body FRD) into the commanded platform motion in {B}. The loop
(:mod:`washout_sim.run.loop`) runs it, then the platform stage (smooth limiter, IK, guard,
servo, FK, cab cues), then feeds the limiter's scale back (:meth:`CueingAlgorithm.apply_limit`,
the anti-windup). Safety never depends on the algorithm: the limiter and guard behind it
hold the platform's limits for any command, NaN included.

An algorithm is one module: a class derived from :class:`CueingAlgorithm`, its parameter
set, and one line in :mod:`washout_sim.cueing.registry`. Optionally it provides a compiled
block kernel (:attr:`CueingAlgorithm.compiled`), which the loop then runs fused with the
compiled platform stage; any other algorithm is stepped in Python, one call per loop step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from washout_sim.infra.layout import Layout

__all__ = ["CueingAlgorithm", "MAX_BODY_RATE", "MOTION_RECORD_FIELDS", "REQUIRED_FIELDS"]

#: Body rates above this (rad/s, about 5700 deg/s) make an input sample faulty, for every
#: algorithm (physically meaningless; the loop then parks the platform).
MAX_BODY_RATE = 100.0

#: Fields every algorithm's :attr:`CueingAlgorithm.layout` has: the commanded
#: displacement ``p`` of {P} from its neutral position in {B} (m, z down) and the commanded
#: attitude (roll, pitch, yaw of {P} in {B}, rad).
REQUIRED_FIELDS: tuple[tuple[str, int], ...] = (("position_B", 3), ("attitude", 3))


#: ``/washout/command``'s motion fields as ``(topic field, layout field)``, for an algorithm
#: whose layout has them (the units are in ``washout_sim.record.contract.UNITS``).
MOTION_RECORD_FIELDS: tuple[tuple[str, str], ...] = (
    ("position", "position_B"),
    ("velocity", "velocity_B"),
    ("acceleration", "acceleration_B"),
    ("attitude", "attitude"),
    ("attitude_rate", "attitude_rate"),
    ("rotational_attitude", "attitude_rot"),
    ("tilt", "tilt"),
    ("tilt_rate", "tilt_rate"),
)


class CueingAlgorithm(ABC):
    """A cueing algorithm, stepped by the motion loop.

    Subclasses set the class attributes and implement the three methods; ``__init__``
    takes ``(params, dt, geometry)`` (its parameter set, the loop step in s, the
    :class:`~washout_sim.platform.PlatformGeometry`).

    Attributes
    ----------
    name : str
        The registry name (the washout TOML's ``algorithm``).
    layout : washout_sim.infra.layout.Layout
        Its output buffer's fields; at least :data:`REQUIRED_FIELDS`.
    record_fields : tuple of (str, str)
        ``(topic field, layout field)`` pairs recorded on ``/washout/command``, in order
        (the loop appends ``input_fault``). Fields an algorithm does not have are simply
        absent from its recordings; metrics, figures and Rerun do without them.
    out : numpy.ndarray
        The output buffer (``layout.size`` float64), overwritten by every :meth:`step`.
    params
        Its parameter set (a frozen dataclass with ``algorithm`` and
        ``tilt_rate_limit_rad_s``).
    units : Mapping of str to str
        Units of recorded fields the contract does not know (``record.contract.UNITS``
        has the interface's), by topic field; default none.
    uses_preview : bool
        Whether :meth:`set_preview` is implemented (``replay --preview``); default False.
    compiled : object or None
        The optional compiled form (see :mod:`washout_sim.cueing.compiled`): its
        ``buffer`` (the algorithm's one float64 buffer) and ``block`` (its block kernel,
        called with the platform stage's buffer, the loop's and that one); None: the loop
        steps this object in Python.
    """

    name: ClassVar[str]
    layout: ClassVar[Layout]
    record_fields: ClassVar[tuple[tuple[str, str], ...]]
    units: ClassVar[Mapping[str, str]] = {}
    uses_preview: ClassVar[bool] = False
    compiled = None
    out: np.ndarray

    @abstractmethod
    def reset(self, f_A: np.ndarray | None = None, w_A: np.ndarray | None = None) -> bool:
        """Back to neutral (no sample), or to the steady state of the sample held constant.

        Returns
        -------
        bool
            Whether the state is that of the sample (False: neutral, e.g. a faulty sample).
            After a True, :attr:`out` is the output of holding the sample; holding it from
            the first step then moves nothing.
        """

    @abstractmethod
    def step(self, f_A: np.ndarray, w_A: np.ndarray) -> bool:
        """Advance one loop step; writes :attr:`out`.

        Parameters
        ----------
        f_A : numpy.ndarray, shape ``(3,)``
            Specific force at the pilot's head, body FRD, m/s^2 (level: ``(0, 0, -G)``).
        w_A : numpy.ndarray, shape ``(3,)``
            Body rates (p, q, r), rad/s.

        Returns
        -------
        bool
            ``input_fault``: the sample was not usable (non-finite, absurd). Then the loop
            parks the platform (a host fault), so what :attr:`out` holds no longer matters.
        """

    @abstractmethod
    def apply_limit(self, scale: float) -> None:
        """Anti-windup: the limiter scaled this step's commanded deviation by ``scale``.

        Move the algorithm's state towards neutral accordingly (so that nothing winds up);
        ``scale`` is in ``[0, 1)`` when called (the loop calls it only when ``scale < 1``);
        treat NaN as 0.
        """

    def set_preview(self, f_A: np.ndarray | None, w_A: np.ndarray | None = None) -> None:
        """Know the aircraft's cues ahead (row ``k``: step ``k`` after :meth:`reset`), or
        forget them (``None``). Only an algorithm with :attr:`uses_preview` has it.

        Raises
        ------
        TypeError
            This algorithm cannot use a known future.
        """
        raise TypeError(f"the {self.name} algorithm cannot use a known future")

    def take_events(self) -> list[tuple[int, str, str]]:
        """The algorithm's own events since the last call: ``(step index, kind, detail)``.

        Step indices count :meth:`step` calls since :meth:`reset` (0-based). Default: none.
        """
        return []

    def view(self) -> np.void:
        """Named views of :attr:`out` (``self.view()["position_B"]``)."""
        return self.layout.view(self.out)

    @property
    def output(self):
        """The last step's output by name (default :meth:`view`; an algorithm may give an
        object of its own, e.g. the classical washout's ``WashoutOutput``)."""
        return self.view()
