"""The recorder's gathered path: a block's values taken from the loop's arrays in one call.

``McapRecorder.write_gathered`` must write exactly what ``write_steps`` writes from the
same values (message for message, byte for byte, NaN payloads too), and its kernels must
give the bits of the numpy code they replace: ``leg_use`` and the legs' colours.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tests.test_record_mcap import ACT, CUES, _messages
from washout_sim.record import McapRecorder, euler_to_quat_xyzw, leg_use
from washout_sim.record._gather import StepGather, gather_rows, leg_use_rows
from washout_sim.record.foxglove import POSE_STEP, FoxgloveTemplates

DT_NS = 8_333_333
L_MIN, L_MAX = 1.2, 1.6  # any stroke: the kernels take it as numbers

_any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
_lengths = st.one_of(
    _any_float,
    st.floats(L_MIN - 0.5, L_MAX + 0.5),
    st.sampled_from([L_MIN, L_MAX, 0.5 * (L_MIN + L_MAX), -0.0, 0.0, 1e308, -1e308]),
)


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 9), st.just(6)), elements=_lengths))
def test_leg_use_kernel_is_leg_use_bit_for_bit(L):
    out = np.empty_like(L)
    leg_use_rows(out, L, np.arange(6, dtype=np.intp), L_MIN, L_MAX)
    with np.errstate(over="ignore"):  # 1e308 lengths
        want = leg_use(L, L_MIN, L_MAX)
    assert out.view(np.uint64).tolist() == want.view(np.uint64).tolist()
    assert ((out >= 0.0) & (out <= 1.0)).all()


def _nan_with_payload(payload: int) -> float:
    return float(np.array([0x7FF8000000000000 | payload], dtype=np.uint64).view(np.float64)[0])


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_gather_copies_the_sources_bits_and_colours_as_numpy(data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n = data.draw(st.integers(1, 12))
    widths = data.draw(st.lists(st.integers(1, 9), min_size=1, max_size=4))
    sources = [rng.normal(size=(n, w)) for w in widths]
    sources[0][0, 0] = _nan_with_payload(0x1234)  # a NaN's payload survives the copy
    width = data.draw(st.integers(18, 40))
    g = StepGather(width)
    ref_src, ref_col = np.full(width, -1), np.zeros(width, dtype=int)
    const = rng.normal(size=width)
    use, red, green = np.arange(6), np.arange(6, 12), np.arange(12, 18)
    g.colours(use, red, green)
    for j in range(width):
        if j in red or j in green:
            continue
        if data.draw(st.booleans()):
            s = data.draw(st.integers(0, len(sources) - 1))
            c = data.draw(st.integers(0, widths[s] - 1))
            g.take(j, s, [c])
            ref_src[j], ref_col[j] = s, c
        else:
            g.fix(j, [const[j]])
    g.check(sources)
    padded = [*sources, *[np.zeros((0, 0))] * (4 - len(sources))]
    values = np.full((n, width), 7.0)
    gather_rows(values, *padded, g.segments(), g.const, g.use, g.red, g.green)
    want = np.empty((n, width))
    for j in range(width):
        if j in red or j in green:
            continue
        want[:, j] = const[j] if ref_src[j] < 0 else sources[ref_src[j]][:, ref_col[j]]
    r = np.clip(want[:, use], 0.0, 1.0)
    np.copyto(r, 1.0, where=want[:, use] != want[:, use])
    want[:, red], want[:, green] = r, 1.0 - r
    assert values.view(np.uint64).tolist() == want.view(np.uint64).tolist()


def test_a_column_given_twice_or_not_at_all_is_refused():
    g = StepGather(4)
    g.take(0, 0, [0, 1])
    with pytest.raises(ValueError, match="twice"):
        g.fix(1, [1.0])
    with pytest.raises(ValueError, match="not given"):
        g.check([np.zeros((1, 2))])
    g.fix(2, [1.0, 2.0])
    with pytest.raises(ValueError, match="column 1 of 1"):
        g.check([np.zeros((1, 1))])
    g.check([np.zeros((1, 2))])


@pytest.mark.parametrize("block", [1, 13, 60])
def test_write_gathered_writes_what_write_steps_writes(tmp_path, block):
    """The same steps through both paths: the files hold the same messages, in order."""
    rng = np.random.default_rng(4)
    n = 150
    air = rng.normal(size=(n, 7))
    air[5, 2] = np.nan
    act = rng.normal(size=(n, 12))
    p = rng.normal(scale=0.1, size=(n, 3))
    q = euler_to_quat_xyzw(rng.normal(scale=0.1, size=(n, 3)))
    base = rng.normal(size=(6, 3))
    top = rng.normal(size=(n, 6, 3))
    use = rng.uniform(-0.5, 1.5, size=(n, 6))
    use[7, 3] = np.nan
    # the gathered path's sources: the aircraft rows, and one wide "stage" array holding the
    # actuators, the pose parts and the use in a shuffled column order
    parts = np.concatenate([act, p, q, top.reshape(n, 18), use], axis=1)
    order = rng.permutation(parts.shape[1])
    stage = np.ascontiguousarray(parts[:, order])
    where = np.argsort(order)  # column of stage holding column j of parts

    def cols(a, b):
        return where[a:b]

    paths = {}
    for how in ("steps", "gathered"):
        path = paths[how] = tmp_path / f"{how}.mcap"
        with McapRecorder(path, metadata={"run": {"rate": "120"}}) as rec:
            ch_air = rec.add_signal("/aircraft/cues", CUES)
            ch_act = rec.add_signal("/platform/actuators", ACT)
            spec = rec.step_sources(
                [
                    (ch_air, [(0, j) for j in range(7)]),
                    (ch_act, [(1, int(c)) for c in cols(0, 12)]),
                ],
                {
                    "p_BP_B": (1, cols(12, 15)),
                    "quat_xyzw": (1, cols(15, 19)),
                    "legs_base_B": base,
                    "legs_top_B": (1, cols(19, 37)),
                    "leg_use": (1, cols(37, 43)),
                },
            )
            for k0 in range(0, n, block):
                k = slice(k0, min(k0 + block, n))
                t = np.arange(k.start, k.stop) * DT_NS
                ev = [(1, int(t[0]), "test.event", f"block {k0}")] if k0 % 3 == 0 else []
                if how == "steps":
                    pose = (p[k], q[k], base, top[k], use[k])
                    rec.write_steps(t, [(ch_air, air[k]), (ch_act, act[k])], pose, ev)
                else:
                    rec.write_gathered(t, (air[k].copy(), stage[k].copy()), spec, ev)
    a, b = _messages(paths["steps"]), _messages(paths["gathered"])
    topics = [m[0] for m in b]
    assert topics.count("/aircraft/cues") == topics.count("/platform/legs") == n
    assert topics.count("/events") == sum(1 for k0 in range(0, n, block) if k0 % 3 == 0)
    assert a == b


def test_write_gathered_refuses_sources_that_do_not_fit(tmp_path):
    with McapRecorder(tmp_path / "x.mcap", metadata={}) as rec:
        ch = rec.add_signal("/aircraft/cues", CUES)
        with pytest.raises(ValueError, match="7 values"):
            rec.step_sources([(ch, [(0, 0)])])
        spec = rec.step_sources([(ch, [(0, j) for j in range(7)])])
        t = np.arange(3) * DT_NS
        with pytest.raises(ValueError, match="float64"):
            rec.write_gathered(t, (np.zeros((2, 7)),), spec)
        with pytest.raises(ValueError, match="C-contiguous"):
            rec.write_gathered(t, (np.zeros((7, 3)).T,), spec)
        with pytest.raises(ValueError, match="column 6 of 5"):
            rec.write_gathered(t, (np.zeros((3, 5)),), spec)
        rec.write_gathered(t, (np.zeros((3, 7)),), spec)


def test_pose_step_parts_are_what_step_sources_asks_for(tmp_path):
    with McapRecorder(tmp_path / "x.mcap", metadata={}) as rec:
        ch = rec.add_signal("/aircraft/cues", CUES)
        with pytest.raises(ValueError, match="parts"):
            rec.step_sources([(ch, [(0, j) for j in range(7)])], {"p_BP_B": (0, [0, 1, 2])})
    assert FoxgloveTemplates.colour_columns[0].tolist() == list(
        range(POSE_STEP.at("leg_use"), POSE_STEP.at("leg_use") + 6)
    )
