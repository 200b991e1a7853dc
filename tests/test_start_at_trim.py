"""The motion side starts at the steady state of its first input sample (issue 12, item 3).

A flight starts at trim, not in level flight: a washout and platform started at neutral
spend the first second catching up with the trim specific force, a start transient that
the aircraft never had (a ~3 deg/s pitch-rate spike at t = 0.3 s in coordinated-turn).
Started at the steady state of the first sample, a constant input gives no motion at all.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import run_cli
from washout_sim.cueing.classical import PRESETS, ClassicalWashout
from washout_sim.cueing.classical.washout import WASHOUT
from washout_sim.cueing.loader import load_cueing
from washout_sim.maths.frames import G
from washout_sim.platform import load_platform
from washout_sim.platform.stage import OUTPUT
from washout_sim.record import read_recording
from washout_sim.run.loop import MotionLoop

DT = 1.0 / 120.0
GEOM = load_platform("default")
PITCH = math.radians(6.0)  # a climb attitude: trim f_A = -g in body axes
TRIM_F = np.array([G * math.sin(PITCH), 0.0, -G * math.cos(PITCH)])
# a 25 deg banked level turn at 60 m/s: constant body rates, f_z = -g / cos(bank)
BANK = math.radians(25.0)
PSI_DOT = G * math.tan(BANK) / 60.0
TURN_F = np.array([0.0, 0.0, -G / math.cos(BANK)])
TURN_W = np.array([0.0, PSI_DOT * math.sin(BANK), PSI_DOT * math.cos(BANK)])


def constant(f: np.ndarray, w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(f, (n, 1)), np.tile(w, (n, 1))


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_washout_reset_to_a_sample_is_its_steady_state(preset: str) -> None:
    p = PRESETS[preset]
    wo = ClassicalWashout(p, DT)
    assert wo.reset(TRIM_F, np.zeros(3))
    f, w = constant(TRIM_F, np.zeros(3), 600)
    res = wo.run(f, w)
    theta = math.atan(p.tilt.gain * TRIM_F[0] / G)  # seed eq. 6, sustained
    assert theta > math.radians(3.0)
    for name in ("attitude", "tilt", "position_B", "velocity_B", "acceleration_B"):
        rows = getattr(res, name)
        np.testing.assert_array_equal(rows, np.tile(rows[0], (len(rows), 1)), err_msg=name)
    assert res.tilt[0, 1] == pytest.approx(theta, abs=1e-15)
    assert not res.tilt_rate.any() and not res.velocity_B.any()
    # the same from stepping
    wo2 = ClassicalWashout(p, DT)
    wo2.reset(TRIM_F, np.zeros(3))
    out = wo2.step(TRIM_F, np.zeros(3))
    np.testing.assert_array_equal(out.attitude, res.attitude[0])
    np.testing.assert_array_equal(out.position_B, res.position_B[0])


def test_washout_reset_without_a_valid_sample_is_neutral() -> None:
    wo = ClassicalWashout(PRESETS["paper"], DT)
    for f, w in [
        (np.array([math.nan, 0.0, -G]), np.zeros(3)),
        (TRIM_F, np.array([0.0, math.inf, 0.0])),
        (TRIM_F, np.array([0.0, 0.0, 1e3])),  # beyond MAX_BODY_RATE
    ]:
        assert not wo.reset(f, w)
        assert not wo.st.any() and not wo.flat.any()
        banks = WASHOUT.view(wo.buffer)
        assert not banks["ind"]["st"].any() and not banks["trans"]["st"].any()
    wo.reset()
    assert not wo.st.any()


def loop_rows(loop: MotionLoop, f, w, *, blocks: bool):
    """The cueing rows, the platform rows (and their named views) and the events."""
    if blocks:
        blk = loop.run_block(f, w)
        return blk.cueing, blk.platform, OUTPUT.rows(blk.platform), blk.events
    W, P, E = [], [], []
    for k in range(f.shape[0]):
        wo, po = loop.step(f[k], w[k])
        W.append(loop.cueing.out.copy())
        P.append(loop.platform.out_flat.copy())
        E += [(k, ev) for ev in po.events]
    P = np.array(P)
    return np.array(W), P, OUTPUT.rows(P), E


@pytest.mark.parametrize("blocks", [False, True], ids=["step", "run_block"])
def test_a_constant_trim_input_gives_no_platform_motion_from_the_first_step(blocks) -> None:
    loop = MotionLoop(load_cueing("paper"), GEOM, DT)
    f, w = constant(TRIM_F, np.zeros(3), 480)
    W, P, S, events = loop_rows(loop, f, w, blocks=blocks)
    assert events == []
    np.testing.assert_array_equal(P, np.tile(P[0], (len(P), 1)))  # every platform output
    np.testing.assert_array_equal(W, np.tile(W[0], (len(W), 1)))
    po = loop.platform.out
    assert not po.velocity.any() and not po.acceleration.any()
    assert po.pose[4] > math.radians(3.0)  # at the trim tilt, not at neutral
    assert S["scale"][0] == 1.0  # the limiter does not intervene
    # The cab feels the trim's specific-force direction from the first step.
    f_cab = S["cab_specific_force"][0]
    assert f_cab[0] / -f_cab[2] == pytest.approx(0.9 * TRIM_F[0] / G, rel=1e-9)


@pytest.mark.parametrize("blocks", [False, True], ids=["step", "run_block"])
def test_a_steady_turn_starts_without_a_transient(blocks) -> None:
    """Constant body rates: the rotational high-pass starts washed out (no rotation)."""
    loop = MotionLoop(load_cueing("paper"), GEOM, DT)
    f, w = constant(TURN_F, TURN_W, 480)
    W, P, S, events = loop_rows(loop, f, w, blocks=blocks)
    pose = np.hstack([S["position"], S["attitude"]])
    assert np.abs(pose - pose[0]).max() < 1e-12
    assert np.abs(S["velocity"]).max() < 1e-9 and np.abs(S["acceleration"]).max() < 1e-9
    assert np.abs(S["cab_angular_velocity"]).max() < 1e-9


def test_step_and_run_block_start_alike_on_a_varying_stream() -> None:
    t = np.arange(0.0, 3.0, DT)
    f = np.tile(TRIM_F, (t.size, 1))
    f[:, 0] += 0.8 * np.sin(2.0 * t)
    w = np.zeros_like(f)
    w[:, 1] = 0.05 * np.sin(1.3 * t)
    a = loop_rows(MotionLoop(load_cueing("paper"), GEOM, DT), f, w, blocks=False)
    b = MotionLoop(load_cueing("paper"), GEOM, DT)
    rows = [b.run_block(f[i : i + 37], w[i : i + 37]) for i in range(0, t.size, 37)]
    np.testing.assert_array_equal(a[0], np.vstack([r.cueing for r in rows]))
    np.testing.assert_array_equal(a[1], np.vstack([r.platform for r in rows]))


@pytest.mark.parametrize("blocks", [False, True], ids=["step", "run_block"])
def test_a_non_finite_first_sample_still_parks(blocks) -> None:
    loop = MotionLoop(load_cueing("paper"), GEOM, DT)
    f, w = constant(TRIM_F, np.zeros(3), 60)
    f[0, 0] = math.nan
    W, P, S, events = loop_rows(loop, f, w, blocks=blocks)
    assert [ev.kind for k, ev in events if k == 0][:2] == ["fault_nonfinite", "park"]
    assert S["parked"][-1] == 1.0
    np.testing.assert_array_equal(S["length"][0], GEOM.neutral_lengths_m)  # from neutral


# -- through the CLI -------------------------------------------------------------------------


def test_replay_of_a_constant_trim_has_no_platform_motion(tmp_path: Path) -> None:
    csv = tmp_path / "trim.csv"
    rows = ["t,f_x,f_y,f_z,p,q,r"]
    fx, fz = float(TRIM_F[0]), float(TRIM_F[2])
    rows += [f"{k / 50:.2f},{fx!r},0.0,{fz!r},0.0,0.0,0.0" for k in range(251)]
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "trim.mcap"
    res = run_cli("replay", str(csv), "-o", str(out), "-q")
    assert res.returncode == 0, res.stderr
    rec = read_recording(out)
    pose, act = rec.signals["/platform/pose"], rec.signals["/platform/actuators"]
    assert len(pose["position"]) == 601  # 5 s at 120 Hz
    for name in ("position", "attitude"):
        np.testing.assert_array_equal(pose[name], np.tile(pose[name][0], (601, 1)))
    assert pose["attitude"][0, 1] > math.radians(3.0)  # tilted to the trim, not neutral
    assert not act["velocity"].any() and not act["acceleration"].any()
    np.testing.assert_array_equal(act["length"], np.tile(act["length"][0], (601, 1)))
    cues = rec.signals["/platform/cues"]["angular_velocity"]
    assert not cues.any()
    assert not [e for e in rec.events if e["kind"] != "replay.input"]


def test_a_flight_starts_without_a_transient(flown) -> None:
    """coordinated-turn used to show a ~3 deg/s cab pitch rate at t = 0.3 s."""
    rec = read_recording(flown["coordinated-turn"])
    t = rec.log_time_ns["/platform/cues"] / 1e9
    w_cab = rec.signals["/platform/cues"]["angular_velocity"]
    first = t < 1.0
    assert np.abs(np.degrees(w_cab[first])).max() < 0.3
