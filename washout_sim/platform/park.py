"""The park: after a fault, bring the legs back to their neutral lengths and stay there.

Two phases, both within the park limits (``park_velocity_mps``, ``park_acceleration_mps2``,
at most the leg limits), and both passed through the actuator guard like any command:

1. brake: every leg still moving is decelerated to rest at the park acceleration;
2. return: from rest, all legs move together along the straight line (in leg space) to
   neutral, ``c = c_neutral + sigma (c_start - c_neutral)``, with one progress variable
   ``sigma`` going from 1 to 0 on a discrete time-optimal profile (accelerate, cruise,
   brake; the same stopping rule as the guard's, :func:`.guard.max_step_to_stop`). Its
   limits are those of the leg that has the farthest to go, so no leg exceeds them and
   they all arrive at the same step, exactly at neutral.

Then it holds neutral until ``reset()``.
"""

from __future__ import annotations

from washout_sim.platform.guard import max_step_to_stop

__all__ = ["ParkPlanner"]

BRAKE, RETURN, DONE = "brake", "return", "done"


class ParkPlanner:
    """Desired leg lengths of a park.

    Parameters
    ----------
    neutral : sequence of float, 6
        Neutral leg lengths, m.
    velocity_mps, acceleration_mps2 : float
        Park limits per leg.
    dt : float
        Loop step, s.

    Attributes
    ----------
    phase : str
        ``"brake"``, ``"return"`` or ``"done"`` (at neutral, at rest).
    """

    def __init__(self, neutral, velocity_mps: float, acceleration_mps2: float, dt: float) -> None:
        self.neutral = [float(x) for x in neutral]
        self.w_max = velocity_mps * dt
        self.delta = acceleration_mps2 * dt * dt
        self.phase = DONE
        self.desired = [0.0] * 6
        self._start = [0.0] * 6
        self._e_max = 0.0
        self._sigma = 0.0
        self._w_sigma = 0.0

    def start(self) -> None:
        """Begin a park from whatever state the legs are in."""
        self.phase = BRAKE

    def step(self, c, c_prev) -> list[float]:
        """Desired lengths for this step, from the guarded state of the last step.

        Parameters
        ----------
        c, c_prev : sequence of float, 6
            The guard's last two commanded lengths.

        Returns
        -------
        list of float, 6
            :attr:`desired`.
        """
        out = self.desired
        if self.phase == BRAKE:
            moving = False
            for i in range(6):
                w = c[i] - c_prev[i]
                if w > self.delta:
                    w -= self.delta
                    moving = True
                elif w < -self.delta:
                    w += self.delta
                    moving = True
                else:
                    w = 0.0
                out[i] = c[i] + w
            if not moving:  # at rest after this step: plan the return from there
                self._begin_return(out)
            return out
        if self.phase == RETURN:
            dn = self.delta / self._e_max
            w = min(self._w_sigma + dn, self.w_max / self._e_max, max_step_to_stop(self._sigma, dn))
            w = max(w, 0.0)
            sigma = self._sigma - w
            if sigma <= 0.0:
                sigma = 0.0
                w = self._sigma
            self._sigma, self._w_sigma = sigma, w
            for i in range(6):
                out[i] = self.neutral[i] + sigma * (self._start[i] - self.neutral[i])
            if sigma == 0.0 and w == 0.0:
                self.phase = DONE
            return out
        out[:] = self.neutral
        return out

    def _begin_return(self, start) -> None:
        self._start[:] = start
        self._e_max = max(abs(s - n) for s, n in zip(start, self.neutral, strict=True))
        self._sigma = 1.0
        self._w_sigma = 0.0
        self.phase = RETURN if self._e_max > 0.0 else DONE
