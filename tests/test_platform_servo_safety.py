"""The stroke guarantee holds for the *achieved* leg motion (issue 13, item 1).

The guard's limits come from the servo model (``servo.linear_command_limits``) so that the
servo never saturates; with ``zeta >= 1`` its achieved length then stays inside the range of
the commanded lengths, i.e. inside the guard's usable stroke ``[min + margin, max -
margin]``. Checked here at every step, over hostile command streams and random accepted
servos, at the stage level (fast) and through the CLI on replayed hostile CSV cues. The
servo parameters of the issue (``zeta`` 0.05-0.5, ``omega`` 150-1000 rad/s) are refused by
the validator, with the key and line.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import run_cli
from washout_sim.maths.frames import G
from washout_sim.platform import PlatformStage, ServoModel, load_platform
from washout_sim.platform.presets import DEFAULT_TOML
from washout_sim.platform.servo import linear_command_limits
from washout_sim.record import read_recording

GEOM = load_platform("default")
DT = 1.0 / 120.0
TOL = 1e-9  # m, m/s, m/s^2: rounding


def _geom(**kw):
    return dataclasses.replace(GEOM, **kw)


def hostile_poses(kind: str, n: int, dt: float, amp: float, seed: int):
    """Commanded poses ``(n, 3)``, ``(n, 3)`` (position m, attitude rad) of one hostile kind."""
    rng = np.random.default_rng(seed)
    z0 = -GEOM.neutral_height_m
    P = np.zeros((n, 3))
    E = np.zeros((n, 3))
    P[:, 2] = z0
    t = np.arange(n) * dt
    axis = rng.integers(0, 6)
    sign = rng.choice([-1.0, 1.0], size=6)
    if kind == "step":  # a jump to far beyond the envelope, held
        q = np.where(np.arange(6) == axis, amp, 0.0) * sign
        P[n // 10 :] += q[:3]
        E[n // 10 :] += q[3:]
    elif kind == "alternate":  # every DOF between its extremes, every k steps
        k = int(rng.integers(1, 12))
        s = np.where((np.arange(n) // k) % 2 == 0, 1.0, -1.0)[:, None]
        P += amp * s * sign[:3]
        E += amp * s * sign[3:]
    elif kind == "chirp":  # 0.1 Hz to Nyquist
        f = 0.1 + (0.5 / dt - 0.1) * t / t[-1]
        s = np.sin(2 * np.pi * np.cumsum(f) * dt)[:, None]
        P += amp * s * sign[:3]
        E += amp * s * sign[3:]
    elif kind == "random":  # uniform noise over +-amp in every DOF
        P += rng.uniform(-amp, amp, (n, 3))
        E += rng.uniform(-amp, amp, (n, 3))
    elif kind in ("nan", "inf", "huge"):  # alternating extremes, then a burst of junk
        s = np.where((np.arange(n) // 3) % 2 == 0, 1.0, -1.0)[:, None]
        P += 0.3 * s * sign[:3]
        E += 0.3 * s * sign[3:]
        bad = {"nan": math.nan, "inf": math.inf, "huge": 1e300}[kind]
        i = int(rng.integers(n // 4, n // 2))
        P[i : i + 5, axis % 3] = bad
    else:
        raise AssertionError(kind)
    return P, E


def check_achieved(geom, dt, P, E):
    """Run the stage; assert the achieved legs within the usable stroke, velocity and
    acceleration limits at every step, and equal to the unsaturated linear servo."""
    stage = PlatformStage(geom, dt)
    r = stage.run(P, E)
    lo, hi = geom.usable_stroke_m
    L = r.length
    assert np.all(np.isfinite(L))
    worst = max(float(lo - L.min()), float(L.max() - hi))
    assert worst <= TOL, f"achieved length {worst:.3g} m outside the guard's stroke"
    assert geom.min_length_m < L.min() and L.max() < geom.max_length_m
    assert np.abs(r.velocity).max() <= geom.max_velocity_mps * (1 + TOL)
    assert np.abs(r.acceleration).max() <= geom.max_acceleration_mps2 * (1 + TOL)
    # no saturation ever acted: the same as a servo without any
    free = ServoModel(
        dataclasses.replace(geom, max_velocity_mps=1e12, max_acceleration_mps2=1e12), dt
    )
    free.reset(geom.neutral_lengths_m.tolist())
    L_free = np.array([free.step(c)[0].copy() for c in r.commanded_length])
    np.testing.assert_allclose(L, L_free, rtol=0, atol=1e-12)
    return r


# -- the issue's cases: refused with the key's line ----------------------------------------

REFUSED = [
    ("servo_zeta", "servo_zeta = 1.0", f"servo_zeta = {z}", "underdamped")
    for z in (0.05, 0.1, 0.3, 0.5)
] + [
    (
        "servo_omega_rad_s",
        "servo_omega_rad_s = 25.132741228718345",
        f"servo_omega_rad_s = {w}",
        "must be in [1, 60] rad/s",
    )
    for w in (150, 300, 1000)
]


def _hostile_csv(path, dt=DT, n=720):
    """10 g steps in every axis, then alternating extremes (+-10 g, +-10 rad/s) each step."""
    t = np.arange(n) * dt
    cols = np.zeros((n, 6))
    cols[:, 2] = -G
    cols[n // 6 : n // 3, 0:3] += 10 * G  # a 10 g step on every axis
    cols[n // 6 : n // 3, 3:6] = 10.0
    s = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
    alt = slice(n // 2, n)
    cols[alt] = s[alt] * np.array([10 * G, -10 * G, 10 * G, 10.0, -10.0, 10.0])
    with open(path, "w") as f:
        f.write("t,f_x,f_y,f_z,p,q,r\n")
        for ti, row in zip(t, cols, strict=True):
            f.write(f"{ti:.9f}," + ",".join(f"{x:.9g}" for x in row) + "\n")
    return path


@pytest.mark.parametrize(("key", "old", "new", "reason"), REFUSED)
def test_the_issues_servos_are_refused_by_replay(tmp_path, key, old, new, reason):
    text = DEFAULT_TOML.replace(old, new)
    plat = tmp_path / "plat.toml"
    plat.write_text(text)
    out = tmp_path / "out.mcap"
    res = run_cli(
        "replay", str(_hostile_csv(tmp_path / "c.csv", n=60)), "--platform", str(plat),
        "-o", str(out), "--rerun", "off", "-q",
    )  # fmt: skip
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.startswith(key))
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in res.stderr
    assert err[0].startswith(f"washout-sim: error: {plat}:{line}: {key}: "), err[0]
    assert reason in err[0]
    assert not out.exists()


# -- accepted servos, through the CLI ---------------------------------------------------------


@pytest.mark.parametrize(
    ("omega", "zeta", "delay", "rate"),
    [(60.0, 1.0, 0.0, 120), (1.0, 10.0, 0.0, 120), (25.132741228718345, 1.0, 0.05, 120),
     (60.0, 1.0, 0.0, 30)],
)  # fmt: skip
def test_replay_of_hostile_cues_keeps_achieved_legs_in_the_stroke(
    tmp_path, omega, zeta, delay, rate
):
    """The issue's reproduction, with accepted servos at the edges of their ranges: the MCAP's
    ``/platform/actuators.length`` stays in the guard's stroke at every step."""
    text = (
        DEFAULT_TOML.replace(
            "servo_omega_rad_s = 25.132741228718345", f"servo_omega_rad_s = {omega}"
        )
        .replace("servo_zeta = 1.0", f"servo_zeta = {zeta}")
        .replace("servo_delay_s = 0.0", f"servo_delay_s = {delay}")
    )
    plat = tmp_path / "plat.toml"
    plat.write_text(text)
    geom = load_platform(plat)
    out = tmp_path / "out.mcap"
    res = run_cli(
        "replay", str(_hostile_csv(tmp_path / "c.csv")), "--platform", str(plat),
        "--rate-hz", str(rate), "-o", str(out), "--rerun", "off", "-q",
    )  # fmt: skip
    assert res.returncode in (0, 1), res.stderr
    act = read_recording(out).signals["/platform/actuators"]
    L, c = np.asarray(act["length"]), np.asarray(act["commanded_length"])
    assert L.shape[0] >= 5 * rate and L.shape[1] == 6
    lo, hi = geom.usable_stroke_m
    assert lo - TOL <= L.min() and L.max() <= hi + TOL
    assert lo - TOL <= c.min() and c.max() <= hi + TOL
    assert np.abs(act["velocity"]).max() <= geom.max_velocity_mps * (1 + TOL)
    assert np.abs(act["acceleration"]).max() <= geom.max_acceleration_mps2 * (1 + TOL)
    # the stream really drives the commanded legs to the guard's stroke ends
    assert min(c.min() - lo, hi - c.max()) < 0.02


# -- stage level: named cases and the property ---------------------------------------------


@pytest.mark.parametrize("kind", ["step", "alternate", "chirp", "random", "nan", "inf", "huge"])
@pytest.mark.parametrize(
    ("omega", "zeta", "dt"),
    [(60.0, 1.0, DT), (40.0, 1.0, DT), (60.0, 1.0, 1 / 30), (1.0, 10.0, DT)],
)
def test_hostile_poses_keep_achieved_legs_in_the_stroke(kind, omega, zeta, dt):
    geom = _geom(servo_omega_rad_s=omega, servo_zeta=zeta)
    P, E = hostile_poses(kind, 480, dt, 1.0, seed=7)
    check_achieved(geom, dt, P, E)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    omega=st.floats(1.0, 60.0),
    zeta=st.floats(1.0, 10.0),
    delay=st.floats(0.0, 0.1),
    rate=st.sampled_from([30.0, 60.0, 100.0, 120.0, 250.0]),
    kind=st.sampled_from(["step", "alternate", "chirp", "random", "nan", "inf", "huge"]),
    amp=st.sampled_from([0.05, 0.3, 1.0, 1e3, 1e300]),
    seed=st.integers(0, 2**31 - 1),
)
def test_property_achieved_legs_within_limits(omega, zeta, delay, rate, kind, amp, seed):
    """Random accepted servos, random hostile streams: achieved length inside the guard's
    stroke (so inside [min, max] with the guard margin to spare), achieved velocity and
    acceleration inside the leg limits, at every step."""
    dt = 1.0 / rate
    geom = _geom(servo_omega_rad_s=omega, servo_zeta=zeta, servo_delay_s=delay)
    with np.errstate(all="ignore"):
        P, E = hostile_poses(kind, 240, dt, amp, seed)
    check_achieved(geom, dt, P, E)


# -- the command limits themselves ----------------------------------------------------------


def test_default_servo_keeps_the_full_leg_limits():
    v, a = linear_command_limits(
        GEOM.servo_omega_rad_s, GEOM.servo_zeta, DT, GEOM.max_velocity_mps,
        GEOM.max_acceleration_mps2,
    )  # fmt: skip
    assert (v, a) == (GEOM.max_velocity_mps, GEOM.max_acceleration_mps2)


def test_limits_shrink_for_a_servo_fast_for_its_step():
    """omega = 60 rad/s at 120 Hz: a held 5 mm step asks 60^2 * 5 mm = 18 m/s^2 of the servo
    at once, so the guard must keep the change of step well below the 9 m/s^2 limit."""
    V, A = GEOM.max_velocity_mps, GEOM.max_acceleration_mps2
    v, a = linear_command_limits(60.0, 1.0, DT, V, A)
    assert 0.5 * V < v <= V and 0.3 * A < a < 0.7 * A
    v2, a2 = linear_command_limits(60.0, 1.0, 1 / 30, V, A)
    assert v2 < v  # coarser step, smaller limits


def test_underdamped_or_bad_arguments_raise():
    with pytest.raises(ValueError, match="zeta >= 1"):
        linear_command_limits(25.0, 0.7, DT, 0.6, 9.0)
    with pytest.raises(ValueError, match="dt > 0"):
        linear_command_limits(25.0, 1.0, 0.0, 0.6, 9.0)
