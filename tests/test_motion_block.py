"""The block path of the motion loop (what fly and replay run) is the online step.

``MotionLoop.run_block`` steps the same compiled kernel as ``MotionLoop.step`` but stays in
compiled code for the whole block, events and ongoing interventions included (the stage
records them in its event queue, worded after the block); for any aircraft-cue stream --
10 g steps, chirps, NaN, inf, 1e300 -- and any cut into blocks it must give the same
outputs, bit for bit, and the same events at the same steps, and the actuator limits must
hold at every step.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_platform_safety import DT, GEOM, limit_violations
from washout_sim.cueing.classical.washout import OUTPUT_FIELDS
from washout_sim.cueing.loader import load_cueing
from washout_sim.infra.layout import Layout
from washout_sim.maths.frames import G
from washout_sim.platform.stage import EVENT_CAPACITY, MAX_EVENTS_PER_STEP, OUTPUT
from washout_sim.run.loop import MotionLoop

WASHOUT = load_cueing("paper")
WASHOUT_OUT = Layout("washout output", OUTPUT_FIELDS)  # MotionBlock.cueing's rows

SEGMENTS = st.lists(
    st.tuples(
        st.sampled_from(["level", "step10g", "chirp", "rate", "huge", "nan", "inf"]),
        st.integers(1, 150),  # length in steps
        st.integers(0, 5),  # channel: f_A x y z, w_A p q r
        st.floats(-1.0, 1.0),  # signed size
    ),
    min_size=1,
    max_size=6,
)


def cue_stream(segments) -> np.ndarray:
    """Aircraft cues ``(n, 6)``: f_A then w_A, from segment descriptions."""
    rows = []
    for kind, n, ch, size in segments:
        t = np.arange(n) * DT
        seg = np.tile([0.0, 0.0, -G, 0.0, 0.0, 0.0], (n, 1))
        if kind == "step10g":
            seg[:, ch] += 10.0 * G * math.copysign(1.0, size) if ch < 3 else 3.0 * size
        elif kind == "chirp":  # up to 30 rad/s
            w = 30.0 * t / max(t[-1], DT)
            seg[:, ch] += (20.0 if ch < 3 else 2.0) * size * np.sin(w * t)
        elif kind == "rate":
            seg[:, 3 + ch % 3] = size
        elif kind == "huge":
            seg[n // 2 :, ch] = math.copysign(1e300, size)
        elif kind == "nan":
            seg[n // 2 :, ch] = math.nan
        elif kind == "inf":
            seg[n // 2 :, ch] = math.copysign(math.inf, size)
        rows.append(seg)
    return np.vstack(rows)


def violations_from(L_start: np.ndarray, c: np.ndarray) -> dict:
    """:func:`limit_violations` of ``c`` (n, 6) for a platform at rest at ``L_start`` before
    the first step (two steps at rest prepended, then dropped from the result)."""
    bad = limit_violations(GEOM, np.vstack([L_start, L_start, c]))
    return {k: v[v >= 2] - 2 for k, v in bad.items() if (v >= 2).any()}


@given(SEGMENTS, st.lists(st.integers(1, 200), min_size=1, max_size=5))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_blocks_equal_steps_and_hold_the_limits(segments, cuts):
    x = cue_stream(segments)
    n = x.shape[0]
    online, batch = MotionLoop(WASHOUT, GEOM, DT), MotionLoop(WASHOUT, GEOM, DT)
    wo_rows, plat_rows, faults, events = [], [], [], []
    for k in range(n):
        wo, po = online.step(x[k, :3], x[k, 3:])
        wo_rows.append(wo.position_B.tolist() + wo.attitude.tolist())
        plat_rows.append(po.flat.copy())
        faults.append(online.last_input_fault)
        events += [(k, ev) for ev in po.events]
    got_plat, got_wo, got_fault, got_events = [], [], [], []
    k0, i = 0, 0
    while k0 < n:  # blocks of the drawn sizes, cycled
        k1 = min(n, k0 + cuts[i % len(cuts)])
        blk = batch.run_block(x[k0:k1, :3], x[k0:k1, 3:])
        got_plat.append(blk.platform)
        wo_out = WASHOUT_OUT.rows(blk.cueing)
        got_wo.append(np.hstack([wo_out["position_B"], wo_out["attitude"]]))
        got_fault.append(blk.input_fault)
        got_events += [(k0 + k, ev) for k, ev in blk.events]
        k0, i = k1, i + 1
    assert np.array_equal(np.vstack(got_plat), np.array(plat_rows), equal_nan=True)
    assert np.array_equal(np.vstack(got_wo), np.array(wo_rows), equal_nan=True)
    assert np.concatenate(got_fault).tolist() == faults
    assert got_events == events
    out = OUTPUT.rows(np.vstack(got_plat))
    commanded = out["commanded_length"]
    # The loop starts at rest at the legs of its first sample's steady pose (start at trim).
    ref = MotionLoop(WASHOUT, GEOM, DT)
    ref.start(x[0, :3], x[0, 3:])
    assert violations_from(ref.platform.out.commanded_length.copy(), commanded) == {}
    # a non-finite sample parks the platform, for good
    bad = ~np.isfinite(x).all(axis=1)
    parked = out["parked"] != 0.0
    if bad.any():
        assert parked[int(np.argmax(bad)) :].all()


def pulse_train(n: int) -> np.ndarray:
    """Aircraft cues ``(n, 6)``: short surge, sway and pitch-rate pulses at three periods,
    each far enough apart for most interventions to end before the next (many events)."""
    x = np.tile([0.0, 0.0, -G, 0.0, 0.0, 0.0], (n, 1))
    k = np.arange(n)
    for period, channel, size in ((37, 0, 3.0 * G), (53, 1, -2.0 * G), (71, 4, 1.5)):
        x[k % period < 3, channel] += size
    return x


def test_a_block_with_more_events_than_the_queue_holds_equals_stepping():
    """One block with more event records than the stage's queue holds: the compiled loop
    hands back to Python to empty it, and the result is still that of stepping."""
    x = pulse_train(10_000)
    online, batch = MotionLoop(WASHOUT, GEOM, DT), MotionLoop(WASHOUT, GEOM, DT)
    rows, events = [], []
    for k in range(x.shape[0]):
        _, po = online.step(x[k, :3], x[k, 3:])
        rows.append(po.flat.copy())
        events += [(k, ev) for ev in po.events]
    blk = batch.run_block(x[:, :3], x[:, 3:])
    assert len(events) > EVENT_CAPACITY - MAX_EVENTS_PER_STEP  # the queue had to be emptied
    assert blk.events == events
    assert np.array_equal(blk.platform, np.array(rows), equal_nan=True)
    # the next block's events are indexed from its own start
    more = batch.run_block(x[:400, :3], x[:400, 3:])
    events = []
    for k in range(400):
        _, po = online.step(x[k, :3], x[k, 3:])
        events += [(k, ev) for ev in po.events]
    assert events and more.events == events


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cuts=st.lists(st.integers(1, 400), min_size=1, max_size=6),
    hint=st.one_of(st.none(), st.integers(1, 1500)),
)
def test_gathering_blocks_gives_the_one_block_signals(cuts, hint):
    """The summary's signals gathered block by block (any split, a length hint too small,
    right or absent: the arrays grow) equal those of the whole run as one block, bit for
    bit; interventions counted once each."""
    from washout_sim.metrics.block_signals import CueSignalsGatherer, block_cue_signals

    n = 1200
    t = np.arange(n) * DT
    f = np.column_stack([6.0 * np.sin(2.0 * t), 3.0 * np.cos(t), -G + 4.0 * np.sin(3.0 * t)])
    w = np.column_stack([0.4 * np.sin(t), 0.3 * np.cos(2.0 * t), 0.2 * np.sin(0.5 * t)])
    whole = MotionLoop(load_cueing("paper"), GEOM, DT)
    ref = block_cue_signals(whole, f, w, whole.run_block(f, w))
    loop = MotionLoop(load_cueing("paper"), GEOM, DT)
    gather = CueSignalsGatherer(loop, hint)
    t_ns = np.rint(np.arange(n) * DT * 1e9).astype(np.int64)
    edges = sorted({0, n, *(c * 3 for c in cuts if c * 3 < n)})
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        gather.add(t_ns[a:b], f[a:b], w[a:b], loop.run_block(f[a:b], w[a:b]))
    got = gather.signals()
    assert got.limiter_interventions == ref.limiter_interventions > 0
    for name in ("t", "f_aircraft", "w_aircraft", "f_cab", "w_cab", "tilt", "tilt_rate",
                 "leg_length", "leg_velocity", "leg_acceleration", "fk_residual"):  # fmt: skip
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
