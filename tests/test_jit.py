"""The kernel toolkit: what the compiled-kernel cache is keyed on, and array packs."""

from __future__ import annotations

import numpy as np
import pytest

from washout_sim import _jit
from washout_sim._jit import ArrayPack, njit, unpack


def test_the_cache_key_covers_every_kernel_module_and_what_it_imports():
    names = {p.relative_to(_jit._PACKAGE).as_posix() for p in _jit._kernel_sources()}
    kernels = {
        p.relative_to(_jit._PACKAGE).as_posix()
        for p in _jit._PACKAGE.rglob("*.py")
        if "@njit" in p.read_text("utf-8")
    }
    assert kernels <= names
    # constants the kernels read come from these (G from frames, field layouts, ...)
    assert {"frames.py", "washout/classical.py", "platform/stage.py", "pipeline.py"} <= names
    # the CLI and the whole-run plumbing do not invalidate compiled kernels
    assert not {"cli.py", "runs.py", "record/writer.py"} & names


@njit
def _sum_of(address, size, i):
    a = unpack(address, size, i)
    s = 0.0
    for v in a:
        s += v
    a[0] = -1.0  # a view: the caller's array changes
    return s


def test_a_pack_gives_kernels_views_of_the_arrays():
    a, b = np.arange(3.0), np.arange(10.0)
    pack = ArrayPack([a, b])
    assert _sum_of(pack.address, pack.size, 1) == 45.0
    assert b[0] == -1.0 and a[0] == 0.0


@pytest.mark.parametrize(
    "bad",
    [np.zeros((2, 3)), np.zeros(6)[::2], np.zeros(3, dtype=np.float32), [0.0, 1.0]],
    ids=["2-d", "strided", "float32", "list"],
)
def test_a_pack_refuses_what_a_kernel_cannot_view(bad):
    with pytest.raises(TypeError, match="array 1"):
        ArrayPack([np.zeros(3), bad])
