"""The line a cold kernel cache prints on stderr: half a minute of silence looks like a hang.

Kept apart from :mod:`washout_sim.infra.jit` (which imports numba) so that a command can ask for
it before anything is imported: ``fly`` forks its motion process before either side imports
numba. One line per run, whichever of the two processes compiles first: the flag that says
it was printed is a byte of memory the fork shares.
"""

from __future__ import annotations

import mmap
import sys

__all__ = ["NOTICE", "announce_compiling", "say"]

NOTICE = "compiling the loop's kernels (once, ~30 s)"
_wanted = False
_said = mmap.mmap(-1, 1)  # anonymous and shared: a forked child sees the parent's byte


def announce_compiling() -> None:
    """Say on stderr, once, when this process (or its forked motion process) first compiles
    a kernel, whether or not stdout or stderr is a terminal.

    Numba's ``numba:compile`` event fires only for a kernel that is not in the cache, so
    nothing is printed on a warm cache, and nothing before bad input has been rejected.
    """
    global _wanted
    _wanted = True


def say(cache_dir: object) -> None:
    """Print the notice if it was asked for and not yet printed in this run."""
    if _wanted and _said[0] == 0:
        _said[0] = 1
        print(f"{NOTICE} into {cache_dir}", file=sys.stderr, flush=True)
