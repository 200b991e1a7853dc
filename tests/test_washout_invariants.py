"""Invariants and signs of the classical washout (ARCHITECTURE sec. 2 and sec. 7)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from washout_sim.cueing.base import MAX_BODY_RATE
from washout_sim.cueing.classical import OUTPUT_FIELDS, PRESETS, ClassicalWashout, WashoutOutput
from washout_sim.cueing.classical.filters import tilt_tf
from washout_sim.cueing.classical.params import TranslationalAxis
from washout_sim.infra.config_error import ConfigError
from washout_sim.maths.frames import (
    G,
    body_rates_to_euler_rates,
    euler_to_matrix,
    g_B,
    specific_force_body,
)
from washout_sim.maths.lti import tustin

DT = 1.0 / 120.0
LEVEL = np.array([0.0, 0.0, -G])
PRESET_NAMES = sorted(PRESETS)


def inputs(seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time, level-flight specific force and zero rates, shapes (n,), (n, 3), (n, 3)."""
    t = np.arange(0.0, seconds, DT)
    f = np.tile(LEVEL, (len(t), 1))
    return t, f, np.zeros((len(t), 3))


# Every output but f_scaled, which is f_s itself ((0, 0, -G) in level flight): all zero at
# neutral.
MOTION = [name for name, _ in OUTPUT_FIELDS if name != "f_scaled"]


def as_row(out: WashoutOutput, names=MOTION) -> np.ndarray:
    return np.concatenate([getattr(out, name) for name in names])


def as_rows(res, names=MOTION) -> np.ndarray:
    return np.concatenate([getattr(res, name) for name in names], axis=1)


# -- neutral --------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_level_flight_stays_exactly_at_neutral(preset: str) -> None:
    wo = ClassicalWashout(PRESETS[preset], DT)
    _, f, w = inputs(20.0)
    assert not as_rows(wo.run(f, w)).any()
    for _ in range(240):
        out = wo.step(LEVEL, np.zeros(3))
    assert not as_row(out).any() and not out.input_fault
    np.testing.assert_array_equal(out.f_scaled, LEVEL)  # f_scaled is f_s itself


def test_step_returns_the_preallocated_output() -> None:
    wo = ClassicalWashout(PRESETS["paper"], DT)
    arrays = [getattr(wo.output, name) for name, _ in OUTPUT_FIELDS]
    out = wo.step(LEVEL + [1.0, 0.0, 0.0], np.array([0.1, 0.0, 0.0]))
    assert out is wo.output
    assert all(getattr(out, name) is a for (name, _), a in zip(OUTPUT_FIELDS, arrays, strict=True))
    assert out.acceleration_B[0] > 0.0


# -- translational channel and tilt ---------------------------------------------------------

STEP = 2.5  # m/s^2: the step stays below the limit's knee (3 m/s^2)


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_forward_step_is_washed_out_and_tilt_takes_over(preset: str) -> None:
    p = PRESETS[preset]
    x = p.translational.x
    assert STEP < 0.5 * x.limit_mps2  # linear part of the limit: exact formula
    t, f, w = inputs(90.0)
    f[t >= 1.0, 0] += STEP
    res = ClassicalWashout(p, DT).run(f, w)
    on = np.flatnonzero(t >= 1.0)[0]

    # Signs (ARCHITECTURE sec. 2): forward f_x -> forward platform acceleration, pitch up.
    assert res.acceleration_B[on, 0] > 0.0 and res.position_B[on + 12, 0] > 0.0
    assert res.tilt[on + 12, 1] > 0.0 and res.attitude[on + 12, 1] > 0.0

    # Tilt settles at atan(k2 step / g) (seed eq. 6): the cab's specific force then has the
    # direction of the sustained (k2 step, 0, -g).
    theta = math.atan(p.tilt.gain * STEP / G)
    assert res.tilt[-1, 1] == pytest.approx(theta, abs=1e-9)
    assert res.attitude[-1, 1] == pytest.approx(theta, abs=1e-9)
    f_platform = specific_force_body(res.attitude[-1], np.zeros(3))
    assert f_platform[0] / -f_platform[2] == pytest.approx(p.tilt.gain * STEP / G, rel=1e-8)

    # The tilt rate never exceeds the limit, and the limit is active (not a vacuous check).
    limit = math.radians(p.tilt.rate_limit_deg_s)
    assert np.abs(res.tilt_rate).max() <= limit * (1.0 + 1e-12)
    assert np.abs(res.tilt_rate[:, 1]).max() == pytest.approx(limit, rel=1e-12)

    # Washed out: the platform comes to rest.
    assert np.abs(res.acceleration_B[-1]).max() < 1e-6
    assert np.abs(res.velocity_B[-1]).max() < 1e-6
    # Position: back to neutral with the third-order filter; with the second-order one it
    # settles where HP/s^2 = 1/(s^2 + 2 zeta w s + w^2) puts the sustained demand. That
    # demand is k1 (step cos(theta) - g sin(theta)) (the tilt's gravity component, seed
    # eq. 2; k1 scales the high-pass channel, eq. 5), k1 cos(theta) step (1 - k2): zero
    # when k2 = 1.
    demand = x.gain * (STEP * math.cos(theta) - G * math.sin(theta))
    expected = 0.0 if x.omega_b > 0.0 else demand / x.omega_hp**2
    assert res.position_B[-1, 0] == pytest.approx(expected, abs=1e-6)
    assert res.demand_B[-1, 0] == pytest.approx(demand, abs=1e-9)
    if x.omega_b == 0.0 and p.tilt.gain != 1.0:
        assert abs(expected) > 1e-3  # the two cases really differ


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_rightward_step_gives_right_acceleration_and_left_roll_tilt(preset: str) -> None:
    p = PRESETS[preset]
    t, f, w = inputs(60.0)
    f[t >= 1.0, 1] += STEP
    res = ClassicalWashout(p, DT).run(f, w)
    on = np.flatnonzero(t >= 1.0)[0]
    assert res.acceleration_B[on, 1] > 0.0 and res.position_B[on + 12, 1] > 0.0
    # f_y = -g sin(phi) > 0 needs phi < 0.
    phi = -math.atan(p.tilt.gain * STEP / G)
    assert res.tilt[on + 12, 0] < 0.0
    assert res.tilt[-1, 0] == pytest.approx(phi, abs=1e-9)
    f_platform = specific_force_body(res.attitude[-1], np.zeros(3))
    assert f_platform[1] / -f_platform[2] == pytest.approx(p.tilt.gain * STEP / G, rel=1e-8)
    assert np.abs(res.tilt_rate).max() <= math.radians(p.tilt.rate_limit_deg_s) * (1 + 1e-12)
    assert np.abs(res.acceleration_B[-1]).max() < 1e-6


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_pull_up_gives_upward_platform_acceleration_then_washes_out(preset: str) -> None:
    """f_z more negative than -G (load factor 1.2) -> upward = negative z in {B}."""
    p = PRESETS[preset]
    t, f, w = inputs(120.0)
    f[t >= 1.0, 2] = -1.2 * G
    res = ClassicalWashout(p, DT).run(f, w)
    on = np.flatnonzero(t >= 1.0)[0]
    assert res.acceleration_B[on, 2] < 0.0 and res.position_B[on + 12, 2] < 0.0
    assert not res.tilt.any() and not res.attitude.any()  # heave does not tilt
    assert p.translational.z.omega_b > 0.0  # both presets: third-order heave
    assert np.abs(res.position_B[-1]).max() < 1e-6  # a sustained load factor is washed out
    assert np.abs(res.acceleration_B[-1]).max() < 1e-6


def test_tilt_above_the_knee_uses_the_smooth_limit() -> None:
    p = PRESETS["paper"]
    x = p.translational.x
    big = 2.0 * x.limit_mps2  # far into the bent part
    t, f, w = inputs(30.0)
    f[:, 0] += big
    res = ClassicalWashout(p, DT).run(f, w)
    assert res.f_scaled[-1, 0] < x.limit_mps2
    assert res.f_scaled[-1, 0] > 0.5 * x.limit_mps2
    theta = math.atan(p.tilt.gain * res.f_scaled[-1, 0] / G)
    assert res.tilt[-1, 1] == pytest.approx(theta, abs=1e-9)


def test_no_rate_limit_means_the_tilt_follows_the_low_pass() -> None:
    base = PRESETS["paper"]
    p = replace(base, tilt=replace(base.tilt, rate_limit_deg_s=0.0))
    t, f, w = inputs(5.0)
    f[t >= 1.0, 0] += STEP
    res = ClassicalWashout(p, DT).run(f, w)
    assert np.abs(res.tilt_rate).max() > math.radians(3.0)  # faster than the default limit
    b, a = tustin(tilt_tf(p.tilt), DT)  # seed eq. 6, discretised independently
    lp = signal.lfilter(b, a, p.tilt.gain * res.f_scaled[:, 0])
    np.testing.assert_allclose(res.tilt[:, 1], np.arctan(lp / G), atol=1e-14)


# -- rotational channel ---------------------------------------------------------------------


@pytest.mark.parametrize("preset", PRESET_NAMES)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_positive_body_rate_gives_positive_initial_euler_rate(preset: str, axis: int) -> None:
    wo = ClassicalWashout(PRESETS[preset], DT)
    rate = np.zeros(3)
    rate[axis] = 0.2
    out = wo.step(LEVEL, rate)
    assert out.euler_rates[axis] > 0.0 and out.attitude_rate[axis] > 0.0
    for _ in range(11):
        out = wo.step(LEVEL, rate)
    assert out.attitude[axis] > 0.0
    assert np.count_nonzero(out.attitude) == 1  # a single axis stays a single axis


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_sustained_yaw_rate_is_washed_out(preset: str) -> None:
    """Seed Fig. 7-8 input: yaw rate rising to 15 deg/s in 10 s, then held."""
    t, f, w = inputs(80.0)
    w[:, 2] = math.radians(15.0) * np.clip(t / 10.0, 0.0, 1.0)
    res = ClassicalWashout(PRESETS[preset], DT).run(f, w)
    assert res.euler_rates[:, 2].max() > 0.0  # the onset is cued ...
    assert abs(res.euler_rates[-1, 2]) < 1e-5  # ... then washed out,
    assert abs(res.attitude[-1, 2]) < 1e-4  # and (second-order high-pass) the angle too
    assert np.abs(res.attitude[:, :2]).max() == 0.0


def test_outputs_are_consistent_with_frames_and_each_other() -> None:
    """Euler rates are seed eq. 4 (frames) at the last attitude; the demand is eq. 1-2."""
    rng = np.random.default_rng(7)
    n = 1500
    f = LEVEL + np.cumsum(rng.normal(0.0, 0.3, (n, 3)), axis=0) * 0.1
    w = np.cumsum(rng.normal(0.0, 0.02, (n, 3)), axis=0)
    p = PRESETS["paper"]
    res = ClassicalWashout(p, DT).run(f, w)
    prev = np.vstack([np.zeros(3), res.attitude[:-1]])
    np.testing.assert_allclose(
        res.euler_rates, body_rates_to_euler_rates(prev, res.body_rates_hp), atol=1e-12
    )
    demand = np.einsum("nij,nj->ni", euler_to_matrix(res.attitude), res.f_scaled) + g_B()
    k1 = [getattr(p.translational, a).gain for a in "xyz"]  # seed eq. 5 scales the demand
    np.testing.assert_allclose(res.demand_B, k1 * demand, atol=1e-12)
    np.testing.assert_allclose(
        res.attitude, res.attitude_rot + np.column_stack([res.tilt, np.zeros(n)]), atol=1e-15
    )
    np.testing.assert_allclose(
        res.attitude_rate[:, :2], res.euler_rates[:, :2] + res.tilt_rate, atol=1e-15
    )
    # Trapezoidal integration of the Euler rates (the Tustin integrator).
    np.testing.assert_allclose(
        np.diff(res.attitude_rot, axis=0),
        DT / 2 * (res.euler_rates[1:] + res.euler_rates[:-1]),
        atol=1e-14,
    )
    # Position, velocity, acceleration: one Tustin substitution s = c (z-1)/(z+1), so each
    # is the warped trapezoidal integral of the next (filters.py).
    for i, axis in enumerate("xyz"):
        wn = getattr(p.translational, axis).omega_hp
        c = wn / math.tan(wn * DT / 2)
        for lo, hi in (("position_B", "velocity_B"), ("velocity_B", "acceleration_B")):
            y, dy = getattr(res, lo)[:, i], getattr(res, hi)[:, i]
            np.testing.assert_allclose(np.diff(y), (dy[1:] + dy[:-1]) / c, atol=1e-9)


# -- anti-windup hook -----------------------------------------------------------------------


def _pulse_then_level(axis_f: int | None, axis_w: int | None) -> tuple[np.ndarray, np.ndarray]:
    _, f, w = inputs(4.0)
    if axis_f is not None:
        f[:120, axis_f] += 2.0
    if axis_w is not None:
        w[:120, axis_w] = 0.3
    return f, w


@pytest.mark.parametrize("scale", [0.0, 0.37, 1.0])
@pytest.mark.parametrize(("axis_f", "axis_w", "field", "col"), [
    (2, None, "position_B", 2),
    (2, None, "acceleration_B", 2),
    (None, 0, "attitude", 0),
    (None, 2, "euler_rates", 2),
])  # fmt: skip
def test_apply_limit_scales_the_free_response(scale, axis_f, axis_w, field, col) -> None:
    """Heave and single-axis rotation are linear: after apply_limit(s) the free response
    (level input from then on) is exactly s times the unlimited one."""
    f, w = _pulse_then_level(axis_f, axis_w)
    ref, lim = ClassicalWashout(PRESETS["simona"], DT), ClassicalWashout(PRESETS["simona"], DT)
    ref.run(f[:120], w[:120])
    lim.run(f[:120], w[:120])
    lim.apply_limit(scale)
    a = getattr(ref.run(f[120:], w[120:]), field)[:, col]
    b = getattr(lim.run(f[120:], w[120:]), field)[:, col]
    peak = np.abs(a).max()
    assert peak > 1e-4
    # Rounding: the direct-form states carry ~1e-12 noise (test_washout_step_run.py).
    np.testing.assert_allclose(b, scale * a, rtol=0, atol=1e-9 * peak)


def test_apply_limit_zero_is_neutral_and_odd_scales_are_safe() -> None:
    wo = ClassicalWashout(PRESETS["paper"], DT)
    _, f, w = inputs(3.0)
    f[:, :] += (3.0, -2.0, -4.0)
    w[:, :] = (0.2, -0.1, 0.3)
    wo.run(f, w)
    wo.apply_limit(float("nan"))  # taken as 0: the safe side is neutral
    _, f0, w0 = inputs(2.0)
    assert not as_rows(wo.run(f0, w0)).any()
    wo.run(f, w)
    before = as_row(wo.output).copy()
    wo.apply_limit(7.0)  # above 1: no change
    wo.apply_limit(1.0)
    again = ClassicalWashout(PRESETS["paper"], DT)
    again.run(f, w)
    np.testing.assert_array_equal(as_row(again.output), before)
    np.testing.assert_array_equal(
        as_row(wo.step(LEVEL, np.zeros(3))), as_row(again.step(LEVEL, np.zeros(3)))
    )


def test_limiter_every_step_keeps_the_washout_bounded_and_it_recovers() -> None:
    """A limiter that halves the command every step on a 10 g demand: no wind-up."""
    wo = ClassicalWashout(PRESETS["paper"], DT)
    for _ in range(2400):
        out = wo.step(LEVEL + (10 * G, -10 * G, -10 * G), np.array([3.0, -3.0, 3.0]))
        assert np.isfinite(as_row(out)).all()
        wo.apply_limit(0.5)
    assert np.abs(out.position_B).max() < 0.1
    assert np.abs(out.attitude).max() < 0.1
    for _ in range(6000):
        out = wo.step(LEVEL, np.zeros(3))
    # Translation and tilt return to neutral. The rotational angles keep a small residual:
    # the high-pass gives each body rate a zero integral, but rotations about different
    # axes do not commute, so the Euler angles (seed eq. 4) of the combined motion need not
    # return to zero (here 3 rad/s about all three axes at once).
    for name in ("position_B", "velocity_B", "acceleration_B", "tilt", "euler_rates"):
        assert np.abs(getattr(out, name)).max() < 1e-6, name
    assert np.abs(out.attitude).max() < 1e-3


# -- faulty input ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad_f, bad_w",
    [
        ((math.nan, 0.0, -G), (0.0, 0.0, 0.0)),
        ((0.0, math.inf, -G), (0.0, 0.0, 0.0)),
        ((0.0, 0.0, -G), (0.0, -math.inf, 0.0)),
        ((0.0, 0.0, -G), (0.0, 0.0, 2 * MAX_BODY_RATE)),
    ],
)
def test_faulty_sample_is_taken_as_level_flight_and_flagged(bad_f, bad_w) -> None:
    rng = np.random.default_rng(3)
    n = 600
    f = LEVEL + rng.normal(0.0, 1.0, (n, 3))
    w = rng.normal(0.0, 0.2, (n, 3))
    f_bad, w_bad = f.copy(), w.copy()
    f_bad[200], w_bad[200] = bad_f, bad_w
    f[200], w[200] = LEVEL, 0.0
    a = ClassicalWashout(PRESETS["paper"], DT)
    b = ClassicalWashout(PRESETS["paper"], DT)
    ra, rb = a.run(f, w), b.run(f_bad, w_bad)
    np.testing.assert_array_equal(as_rows(ra), as_rows(rb))
    assert rb.input_fault.tolist() == [i == 200 for i in range(n)]
    assert not ra.input_fault.any()
    # Stepping flags the same sample.
    c = ClassicalWashout(PRESETS["paper"], DT)
    flags = [c.step(f_bad[k], w_bad[k]).input_fault for k in range(n)]
    assert flags == rb.input_fault.tolist()


def test_a_stream_of_nan_returns_to_neutral() -> None:
    wo = ClassicalWashout(PRESETS["simona"], DT)
    _, f, w = inputs(2.0)
    f[:, 0] += 3.0
    wo.run(f, w)
    _, f, w = inputs(200.0)
    f[:] = np.nan
    res = wo.run(f, w)
    assert res.input_fault.all() and np.isfinite(as_rows(res)).all()
    assert np.abs(as_rows(res)[-1]).max() < 1e-6


# -- construction ---------------------------------------------------------------------------


def test_the_registry_builds_the_classical_washout() -> None:
    from washout_sim.cueing import make_cueing
    from washout_sim.platform import load_platform

    algo = make_cueing(PRESETS["simona"], DT, load_platform("default"))
    assert isinstance(algo.washout, ClassicalWashout) and algo.washout.dt == DT
    assert algo.out is algo.washout.flat
    with pytest.raises(ConfigError) as e:
        type(PRESETS["paper"])(
            translational=PRESETS["paper"].translational,
            tilt=PRESETS["paper"].tilt,
            rotational=PRESETS["paper"].rotational,
            algorithm="mpc",
        )
    assert e.value.key == "algorithm" and "classical" in e.value.reason


def test_filter_above_nyquist_is_a_config_error() -> None:
    base = PRESETS["paper"]
    x = TranslationalAxis(gain=0.9, limit_mps2=6.0, omega_hp=400.0, zeta_hp=1.0, omega_b=0.0)
    p = type(base)(
        translational=type(base.translational)(x=x, y=x, z=x),
        tilt=base.tilt,
        rotational=base.rotational,
    )
    with pytest.raises(ConfigError) as e:
        ClassicalWashout(p, DT)
    assert e.value.key == "translational.x.omega_hp" and "Nyquist" in e.value.reason
    ClassicalWashout(p, 1.0 / 1000.0)  # fine at a higher rate


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
def test_bad_dt_is_rejected(dt: float) -> None:
    with pytest.raises(ValueError):
        ClassicalWashout(PRESETS["paper"], dt)


def test_run_rejects_bad_shapes() -> None:
    wo = ClassicalWashout(PRESETS["paper"], DT)
    with pytest.raises(ValueError):
        wo.run(np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError):
        wo.run(np.zeros((5, 4)), np.zeros((5, 4)))
    twin = ClassicalWashout(PRESETS["paper"], DT)
    for x in (wo, twin):
        x.run(LEVEL + np.ones((50, 3)), np.full((50, 3), 0.1))
    empty = wo.run(np.zeros((0, 3)), np.zeros((0, 3)))
    assert empty.position_B.shape == (0, 3) and empty.input_fault.shape == (0,)
    np.testing.assert_array_equal(  # an empty run leaves the state alone
        as_row(wo.step(LEVEL, np.zeros(3))), as_row(twin.step(LEVEL, np.zeros(3)))
    )
