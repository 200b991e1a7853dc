"""A scripted pilot that flies each manoeuvre in closed loop from the aircraft's own state.

Loops (all PI/PID with conditional-integration anti-windup: an integrator only runs while
its actuator is not saturated in the direction that would wind it further):

- longitudinal: flight-path hold (outer loop gamma -> pitch) or pitch hold, inner loop
  pitch -> elevator with pitch-rate damping;
- lateral: bank hold, or heading-rate hold (coordinated-turn feed-forward
  ``phi = atan(psi_dot V / g)`` plus an integral trim), bank -> aileron with roll damping;
- directional: coordinated rudder (sideslip to zero, yaw damper) in the air, nose-wheel
  steering to the initial heading on the ground;
- speed: airspeed -> throttle, or a fixed throttle; brakes on the ground.

JSBSim's command signs (measured on c172p, 737 and f16): positive elevator pitches nose
down, positive aileron rolls right, positive rudder yaws nose left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from washout_sim.flight.scenario import EXCLUSIVE, Scenario, Segment
from washout_sim.frames import KT, G

__all__ = ["PilotGains", "GAINS", "PilotInput", "Controls", "TargetSchedule", "ScriptedPilot"]


@dataclass(frozen=True)
class PilotGains:
    """Loop gains for one aircraft (normalised control per rad, rad/s, or m/s)."""

    pitch_kp: float = 2.0
    pitch_ki: float = 0.6
    pitch_kq: float = 0.6
    gamma_kp: float = 1.0
    gamma_ki: float = 0.3
    bank_kp: float = 1.5
    bank_ki: float = 0.5
    bank_kp_rate: float = 0.3
    heading_rate_ki: float = 0.2
    beta_k: float = 2.0
    yaw_damper: float = 0.5
    steer_k: float = 3.0
    speed_kp: float = 0.08
    speed_ki: float = 0.02
    max_bank_deg: float = 65.0


#: Gains per aircraft, tuned on the bundled scenarios.
GAINS: dict[str, PilotGains] = {
    "c172p": PilotGains(pitch_kp=3.0, pitch_kq=0.5, gamma_ki=0.1, bank_kp=3.0, bank_ki=0.2),
    # The 737's normalised elevator is about a third as effective per unit as the c172p's.
    "737": PilotGains(
        pitch_kp=8.0,
        pitch_ki=2.0,
        pitch_kq=3.0,
        gamma_kp=0.5,
        gamma_ki=0.1,
        bank_kp=1.2,
        bank_kp_rate=0.4,
        speed_kp=0.05,
    ),
    # The f16 flies fly-by-wire: stick commands load factor and roll rate, so the pitch
    # loop needs little damping and the roll loop little gain.
    "f16": PilotGains(
        pitch_kp=1.2, pitch_ki=0.8, pitch_kq=0.15, bank_kp=1.0, bank_kp_rate=0.05, speed_kp=0.03
    ),
}


@dataclass
class PilotInput:
    """What the pilot reads of the aircraft, SI units (angles rad, speeds m/s)."""

    t: float = 0.0
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    p: float = 0.0
    q: float = 0.0
    r: float = 0.0
    gamma: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0
    psi_dot: float = 0.0
    airspeed: float = 0.0
    agl: float = 0.0
    on_ground: bool = False


@dataclass
class Controls:
    """Normalised control commands as JSBSim takes them."""

    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0
    brake: float = 0.0


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _measured(key: str, s: PilotInput, throttle: float) -> float:
    """The aircraft's current value of the quantity a target ``key`` sets (edge units)."""
    return {
        "flight_path_deg": math.degrees(s.gamma),
        "pitch_deg": math.degrees(s.theta),
        "bank_deg": math.degrees(s.phi),
        "heading_rate_deg_s": math.degrees(s.psi_dot),
        "airspeed_kt": s.airspeed / KT,
        "throttle": throttle,
        "brake": 0.0,
    }[key]


class TargetSchedule:
    """Pilot targets over time from a scenario's segments (steps and linear ramps).

    Segments fire in order: each one's trigger (time, airspeed above, height below) is only
    checked once the previous segment has fired. When a segment fires, each target it names
    ramps from its current value to the new one over ``ramp_s``.
    """

    def __init__(self, segments: tuple[Segment, ...], initial: dict[str, float]) -> None:
        self.segments = segments
        self.next = 0
        # key -> (start value, end value, start time, ramp duration)
        self.ramps: dict[str, tuple[float, float, float, float]] = {
            k: (v, v, 0.0, 0.0) for k, v in initial.items()
        }
        self.fired: list[tuple[int, float]] = []
        self._settle()

    def _settle(self) -> None:
        # Once every ramp has ended the targets stay put until the next segment fires.
        self._final = {k: v1 for k, (_, v1, _, _) in self.ramps.items()}
        self._settled_from = max(
            (t0 + dur for _, _, t0, dur in self.ramps.values() if dur > 0.0), default=-math.inf
        )

    def targets(self, t: float) -> dict[str, float]:
        """All targets set at time ``t``, key -> value (the same values as :meth:`value`).

        The pilot reads several targets a step: one call instead of one per key, and once
        the ramps have ended a dict kept from the last change. Do not modify it.
        """
        if t >= self._settled_from:
            return self._final
        return {k: self.value(k, t) for k in self.ramps}

    def value(self, key: str, t: float) -> float | None:
        """The target for ``key`` at time ``t`` (``None`` if never set)."""
        ramp = self.ramps.get(key)
        if ramp is None:
            return None
        v0, v1, t0, dur = ramp
        if dur <= 0.0 or t >= t0 + dur:
            return v1
        return v0 + (v1 - v0) * (t - t0) / dur

    def update(self, s: PilotInput, throttle: float = 0.0) -> int | None:
        """Fire the next segment if its trigger holds; return its index if it fired."""
        if self.next >= len(self.segments):
            return None
        seg = self.segments[self.next]
        if seg.at_s is not None:
            hit = s.t >= seg.at_s - 1e-9
        elif seg.airspeed_above_kt is not None:
            hit = s.airspeed >= seg.airspeed_above_kt * KT
        else:
            hit = s.agl <= seg.agl_below_ft * 0.3048
        if not hit:
            return None
        for key, v in seg.targets:
            cur = self.value(key, s.t)
            if cur is None:  # a new mode for this axis ramps from where the aircraft is
                cur = _measured(key, s, throttle)
            for pair in EXCLUSIVE:
                if key in pair:  # choosing one mode of an axis clears the other
                    for other in pair:
                        if other != key:
                            self.ramps.pop(other, None)
            self.ramps[key] = (cur, v, s.t, seg.ramp_s)
        idx = self.next
        self.fired.append((idx, s.t))
        self.next += 1
        self._settle()
        return idx


class ScriptedPilot:
    """Closed-loop pilot for one scenario.

    Parameters
    ----------
    scenario : Scenario
    dt : float
        Loop step, s.
    trim : Controls
        Controls at the trimmed initial state (the loops act around them).
    """

    def __init__(self, scenario: Scenario, dt: float, trim: Controls) -> None:
        self.g = GAINS.get(scenario.aircraft, PilotGains())
        self.dt = dt
        self.trim = trim
        self.heading0 = math.radians(scenario.initial.heading_deg)
        init = {
            "flight_path_deg": scenario.initial.flight_path_deg,
            "bank_deg": 0.0,
        }
        if scenario.initial.on_ground:
            init = {"pitch_deg": 0.0, "throttle": trim.throttle, "brake": 0.0}
        else:
            init["airspeed_kt"] = scenario.initial.airspeed_kt
        self.schedule = TargetSchedule(scenario.segments, init)
        self.i_pitch = 0.0
        self.i_gamma = 0.0
        self.i_bank = 0.0
        self.i_hrate = 0.0
        self.i_speed = 0.0
        self.out = Controls(throttle=trim.throttle)
        #: Index of the segment that fired in the last step, if one did.
        self.fired: int | None = None

    def _pitch_cmd(self, s: PilotInput, targets: dict[str, float]) -> float:
        g = self.g
        pitch = targets.get("pitch_deg")
        if pitch is not None:
            return math.radians(pitch)
        gamma_cmd = math.radians(targets.get("flight_path_deg") or 0.0)
        e = gamma_cmd - s.gamma
        self.i_gamma = _clip(self.i_gamma + g.gamma_ki * e * self.dt, -0.3, 0.3)
        return gamma_cmd + s.alpha * math.cos(s.phi) + g.gamma_kp * e + self.i_gamma

    def _bank_cmd(self, s: PilotInput, targets: dict[str, float]) -> float:
        g = self.g
        lim = math.radians(g.max_bank_deg)
        hrate = targets.get("heading_rate_deg_s")
        if hrate is None:
            return _clip(math.radians(targets.get("bank_deg") or 0.0), -lim, lim)
        w_cmd = math.radians(hrate)
        ff = math.atan(w_cmd * max(s.airspeed, 1.0) / G)
        e = w_cmd - s.psi_dot
        cmd = ff + self.i_hrate
        if not (abs(cmd) >= lim and e * cmd > 0):  # anti-windup at the bank limit
            self.i_hrate = _clip(self.i_hrate + g.heading_rate_ki * e * self.dt, -0.5, 0.5)
        return _clip(ff + self.i_hrate, -lim, lim)

    def step(self, s: PilotInput) -> Controls:
        """Compute the controls for this step from the aircraft state ``s``."""
        g, dt, out = self.g, self.dt, self.out
        self.fired = self.schedule.update(s, out.throttle)
        targets = self.schedule.targets(s.t)

        # Pitch: elevator positive = nose down, so the nose-up demand is subtracted.
        theta_cmd = self._pitch_cmd(s, targets)
        e = theta_cmd - s.theta
        # Damp pitch rate about what a steady level turn needs, so the damper does not
        # fight the turn (q_turn = g sin(phi) tan(phi) / V).
        cphi = max(math.cos(s.phi), 0.2)
        q_turn = G * math.sin(s.phi) ** 2 / cphi / max(s.airspeed, 1.0)
        demand = g.pitch_kp * e + self.i_pitch - g.pitch_kq * (s.q - q_turn)
        elev = self.trim.elevator - demand
        if -1.0 < elev < 1.0 or (elev >= 1.0) == (e > 0):
            self.i_pitch = _clip(self.i_pitch + g.pitch_ki * e * dt, -1.0, 1.0)
        out.elevator = _clip(elev, -1.0, 1.0)

        # Roll and yaw.
        if s.on_ground:
            out.aileron = 0.0
            head_err = math.remainder(self.heading0 - s.psi, math.tau)
            out.rudder = _clip(-g.steer_k * head_err + g.yaw_damper * s.r, -1.0, 1.0)
            self.i_bank = 0.0
        else:
            phi_cmd = self._bank_cmd(s, targets)
            e_phi = phi_cmd - s.phi
            ail = g.bank_kp * e_phi + self.i_bank - g.bank_kp_rate * s.p
            if abs(ail) < 1.0:
                self.i_bank = _clip(self.i_bank + g.bank_ki * e_phi * dt, -0.3, 0.3)
            out.aileron = _clip(ail, -1.0, 1.0)
            # Rudder positive = nose left and raises sideslip: oppose beta, damp yaw rate
            # about its steady-turn value.
            r_turn = G * math.sin(s.phi) * math.cos(s.theta) / max(s.airspeed, 1.0)
            out.rudder = _clip(
                self.trim.rudder + g.beta_k * -s.beta + g.yaw_damper * (s.r - r_turn), -1.0, 1.0
            )

        # Speed.
        thr = targets.get("throttle")
        if thr is not None:
            out.throttle = thr
        else:
            v_cmd = (targets.get("airspeed_kt") or 0.0) * KT
            e_v = v_cmd - s.airspeed
            u = self.trim.throttle + g.speed_kp * e_v + self.i_speed
            if 0.0 < u < 1.0 or (u >= 1.0) != (e_v > 0):
                self.i_speed = _clip(self.i_speed + g.speed_ki * e_v * dt, -1.0, 1.0)
            out.throttle = _clip(u, 0.0, 1.0)
        out.brake = targets.get("brake") or 0.0
        return out
