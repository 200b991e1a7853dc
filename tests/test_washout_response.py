"""Frequency response of the discrete washout against its continuous design.

Criterion: gain within 1 % and phase within 2 degrees at the ICAO 9625 OMCT test
frequencies up to 10 rad/s (REFERENCE.md, "ICAO 9625 Objective Motion Cueing Test"; the
list there is marked unverified, it is the 10^0.2 spacing from 0.1 rad/s).

Two levels: the discrete filters of the bank directly (``freqz`` against
``ContinuousTF.freqresp``), and the whole washout end to end through ``run()`` with a small
multi-sine (below the knee of the input limit, below the tilt-rate limit), measured by a
least-squares sine fit after the transients have died out.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from washout_sim.cueing.classical import PRESETS, ClassicalWashout
from washout_sim.cueing.classical.filters import rotational_tf, tilt_tf, translational_tfs
from washout_sim.maths.frames import G
from washout_sim.maths.lti import ContinuousTF

# ICAO 9625 OMCT frequencies up to 10 rad/s (REFERENCE.md).
OMCT = np.array([0.100, 0.158, 0.251, 0.398, 0.631, 1.000, 1.585, 2.512, 3.981, 6.310, 10.00])
DT = 1.0 / 120.0  # the loop rate of ARCHITECTURE sec. 1
GAIN_TOL = 0.01
PHASE_TOL_DEG = 2.0


def assert_response_close(h_meas: np.ndarray, h_design: np.ndarray, what: str) -> None:
    ratio = h_meas / h_design
    gain_err = np.abs(np.abs(ratio) - 1.0)
    phase_err = np.abs(np.degrees(np.angle(ratio)))
    bad = (gain_err > GAIN_TOL) | (phase_err > PHASE_TOL_DEG)
    assert not bad.any(), (
        f"{what}: at {OMCT[bad]} rad/s gain error {gain_err[bad]}, phase error {phase_err[bad]} deg"
    )


def discrete_response(b: np.ndarray, a: np.ndarray, omega: np.ndarray) -> np.ndarray:
    return signal.freqz(b, a, worN=omega * DT)[1]


def trapezoid(omega: np.ndarray) -> np.ndarray:
    """Response of the trapezoidal integrator y_k = y_k-1 + dt/2 (u_k + u_k-1)."""
    z = np.exp(1j * omega * DT)
    return DT / 2.0 * (z + 1.0) / (z - 1.0)


# -- the filter bank ------------------------------------------------------------------------


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_translational_filters_match_design(preset: str) -> None:
    p = PRESETS[preset]
    wo = ClassicalWashout(p, DT)
    bank = wo._trans
    for i, axis in enumerate("xyz"):
        tfs = translational_tfs(getattr(p.translational, axis))
        for kind, name in enumerate(("position", "velocity", "acceleration")):
            ch = 3 * kind + i  # bank channel order: position xyz, velocity xyz, accel. xyz
            h_d = discrete_response(bank.b[ch], bank.a[ch], OMCT)
            assert_response_close(h_d, tfs[kind].freqresp(OMCT), f"{preset} {name} {axis}")


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_tilt_and_rotational_filters_match_design(preset: str) -> None:
    p = PRESETS[preset]
    bank = ClassicalWashout(p, DT)._ind
    lp = tilt_tf(p.tilt)
    for ch in (0, 1):
        h_d = discrete_response(bank.b[ch], bank.a[ch], OMCT)
        assert_response_close(h_d, lp.freqresp(OMCT), f"{preset} tilt low-pass")
    for ch, axis in enumerate(("roll", "pitch", "yaw"), start=2):
        tf = rotational_tf(getattr(p.rotational, axis))
        h_d = discrete_response(bank.b[ch], bank.a[ch], OMCT)
        assert_response_close(h_d, tf.freqresp(OMCT), f"{preset} {axis} rate high-pass")
        # Angle = trapezoidal integral of the rate; design: HP/s.
        s = 1j * OMCT
        assert_response_close(
            h_d * trapezoid(OMCT), tf.freqresp(OMCT) / s, f"{preset} {axis} angle"
        )


def test_design_is_the_seed_equation_5() -> None:
    """Acceleration design of x for the paper set is seed eq. 5 with Table 1 numbers."""
    x = PRESETS["paper"].translational.x
    s = 1j * OMCT
    # eq. 5 without k1 (it scales the filter's input): s^2/(s^2+2 d w s+w^2) * s/(s+w_1)
    want = s**2 / (s**2 + 2 * 1.0 * 2.6 * s + 2.6**2) * s / (s + x.omega_b)
    np.testing.assert_allclose(translational_tfs(x)[2].freqresp(OMCT), want, rtol=1e-12)
    lp = tilt_tf(PRESETS["paper"].tilt)  # eq. 6 without k2: w^2/(s^2 + 2 d w s + w^2)
    np.testing.assert_allclose(
        lp.freqresp(OMCT), 25.0 / (s**2 + 2 * 1.0 * 5.0 * s + 25.0), rtol=1e-12
    )


# -- end to end through run() ---------------------------------------------------------------

T_SETTLE = 80.0  # s: slowest pole is SIMONA heave's w_b = 0.2 rad/s, e^(-16) left
T_FIT = 200.0  # s: separates 0.100 from 0.158 rad/s (beat period 108 s)


def measure(wo: ClassicalWashout, axis: str, amplitude: float, outputs: dict) -> dict:
    """Feed a multi-sine into one input channel; fitted complex response of each output."""
    t = np.arange(0.0, T_SETTLE + T_FIT, DT)
    phases = np.linspace(0.0, 2 * np.pi, len(OMCT), endpoint=False)  # low crest factor
    u = amplitude * np.sin(np.outer(t, OMCT) + phases).sum(axis=1)
    f = np.zeros((len(t), 3))
    f[:, 2] = -G
    w = np.zeros((len(t), 3))
    if axis in ("fx", "fy", "fz"):
        f[:, "xyz".index(axis[1])] += u
    else:
        w[:, "pqr".index(axis)] = u
    res = wo.run(f, w)
    keep = t >= T_SETTLE
    basis = np.hstack(
        [
            np.sin(np.outer(t[keep], OMCT) + phases),
            np.cos(np.outer(t[keep], OMCT) + phases),
            np.ones((keep.sum(), 1)),
        ]
    )
    out = {}
    for name, (field, col) in outputs.items():
        y = getattr(res, field)[keep, col]
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        n = len(OMCT)
        out[name] = (coef[:n] + 1j * coef[n : 2 * n]) / amplitude
    return out


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("axis", ["x", "y"])
def test_end_to_end_surge_sway_and_tilt(preset: str, axis: str) -> None:
    """f_x -> x and pitch tilt, f_y -> y and roll tilt, small-signal, with the tilt path.

    Linearised, the base-frame demand is ``k1 f (1 - k2 LP)`` and the tilt ``k2 LP f / G``
    (seed eqs. 5-6; k2 alone on the tilt): the tilt's gravity component
    takes over the sustained part (ARCHITECTURE sec. 2 signs make the two cancel).
    """
    p = PRESETS[preset]
    ax = getattr(p.translational, axis)
    i = "xy".index(axis)
    tilt_col = 1 if axis == "x" else 0  # tilt = (roll, pitch)
    sign = 1.0 if axis == "x" else -1.0  # pitch up for +f_x; roll left (phi < 0) for +f_y
    got = measure(
        ClassicalWashout(p, DT),
        "f" + axis,
        0.01,  # m/s^2 per sine: far below the knee and the 3 deg/s tilt-rate limit
        {
            "acc": ("acceleration_B", i),
            "pos": ("position_B", i),
            "tilt": ("tilt", tilt_col),
        },
    )
    pos_tf, _, acc_tf = translational_tfs(ax)
    lp = tilt_tf(p.tilt).freqresp(OMCT)
    k2 = p.tilt.gain
    demand = ax.gain * (1.0 - k2 * lp)
    assert_response_close(got["acc"], demand * acc_tf.freqresp(OMCT), f"{preset} {axis} accel.")
    assert_response_close(got["pos"], demand * pos_tf.freqresp(OMCT), f"{preset} {axis} pos.")
    assert_response_close(got["tilt"], sign * k2 * lp / G, f"{preset} {axis} tilt")


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_end_to_end_heave(preset: str) -> None:
    p = PRESETS[preset]
    z = p.translational.z
    got = measure(
        ClassicalWashout(p, DT),
        "fz",
        0.01,
        {"acc": ("acceleration_B", 2), "pos": ("position_B", 2)},
    )
    pos_tf, _, acc_tf = translational_tfs(z)
    assert_response_close(got["acc"], z.gain * acc_tf.freqresp(OMCT), f"{preset} heave accel.")
    assert_response_close(got["pos"], z.gain * pos_tf.freqresp(OMCT), f"{preset} heave pos.")


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("axis", ["p", "q", "r"])
def test_end_to_end_rotational(preset: str, axis: str) -> None:
    p = PRESETS[preset]
    i = "pqr".index(axis)
    ra = getattr(p.rotational, ("roll", "pitch", "yaw")[i])
    got = measure(
        ClassicalWashout(p, DT),
        axis,
        1e-3,  # rad/s per sine
        {"rate": ("euler_rates", i), "angle": ("attitude", i)},
    )
    hp = rotational_tf(ra).freqresp(OMCT)
    assert_response_close(got["rate"], ra.gain * hp, f"{preset} {axis} rate")
    assert_response_close(got["angle"], ra.gain * hp / (1j * OMCT), f"{preset} {axis} angle")


def test_response_check_can_fail() -> None:
    """The criterion rejects a design that is off by one sample of delay at 120 Hz."""
    tf = ContinuousTF((1.0, 0.0, 0.0), (1.0, 2.0, 1.0), 1.0)
    delayed = tf.freqresp(OMCT) * np.exp(-1j * OMCT * DT * 2)
    with pytest.raises(AssertionError):
        assert_response_close(delayed, tf.freqresp(OMCT), "delayed")
