"""Layouts: a stage's one buffer, named fields nested as its sub-stages are, read and
written by name through its record, as the kernels do (with or without numba)."""

from __future__ import annotations

import numpy as np
import pytest

from washout_sim.infra.jit import njit
from washout_sim.infra.layout import Layout

INNER = Layout("inner", [("c", 6), ("n", ())])
OUTER = Layout("outer", [("k", ()), ("hist", (3, 6)), ("guard", INNER), ("tail", 2)])
_OUTER = OUTER.record_dtype


@njit
def _bump(flat, x):
    # the kernels' pattern: view the buffer once, then names only, sub-records passed down
    s = flat.view(_OUTER)[0]
    _bump_inner(s.guard, x)
    s.hist[2, 5] = s.guard.n * 2.0
    s.k += 1.0
    return s.guard.c[0]


@njit
def _bump_inner(g, x):
    for i in range(6):
        g.c[i] += x
    g.n += 1.0


def test_a_nested_layout_is_its_part_of_the_outer_buffer():
    assert OUTER.size == 1 + 18 + INNER.size + 2
    assert OUTER.width("guard") == INNER.size and OUTER.nested("guard") is INNER
    assert OUTER.nested("hist") is None and OUTER.shape("hist") == (3, 6)
    assert OUTER.at("guard") == 19 and OUTER.slice("tail") == slice(26, 28)
    buf = OUTER.zeros()
    part = OUTER.part(buf, "guard")
    assert np.shares_memory(part, buf) and part.shape == (INNER.size,)
    INNER.view(part)["n"] = 4.0  # a sub-stage writing its own buffer...
    assert OUTER.record(buf)[0].guard.n == 4.0  # ...is what the outer record reads
    assert buf[OUTER.at("guard") + INNER.at("n")] == 4.0


def test_a_kernel_reads_and_writes_the_buffer_by_name():
    buf = OUTER.zeros()
    assert _bump(buf, 0.5) == 0.5 and _bump(buf, 0.5) == 1.0
    v = OUTER.view(buf)
    assert v["k"] == 2.0 and v["guard"]["n"] == 2.0 and v["hist"][2, 5] == 4.0
    np.testing.assert_array_equal(v["guard"]["c"], np.full(6, 1.0))
    assert not v["tail"].any() and not v["hist"][:2].any()  # nothing else touched


@pytest.mark.parametrize(
    "bad",
    [np.zeros(INNER.size + 1), np.zeros(INNER.size, dtype=np.float32),
     np.zeros(2 * INNER.size)[::2]],
    ids=["size", "dtype", "strided"],
)  # fmt: skip
def test_a_buffer_of_the_wrong_kind_is_refused(bad):
    """A sub-stage handed the wrong memory must not quietly allocate or misread."""
    for use in (INNER.own, INNER.record, INNER.view):
        with pytest.raises(ValueError, match="inner"):
            use(bad)
    fresh = INNER.own(None)
    assert fresh.shape == (INNER.size,) and not fresh.any()
