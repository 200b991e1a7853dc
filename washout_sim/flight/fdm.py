"""A JSBSim flight model opened quietly, with its output kept out of the user's way.

JSBSim prints a banner and trim reports on the C++ standard output and some aircraft
write CSV files into the working directory. Both are routed away here: the C++ output is
captured at the file-descriptor level and passed to Python logging, and JSBSim's output
path points into a private temporary directory.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where a model is opened: listing scenarios needs no numpy
    import jsbsim

__all__ = ["available_aircraft", "open_fdm", "captured_output", "FdmError"]

log = logging.getLogger("washout_sim.jsbsim")


class FdmError(RuntimeError):
    """JSBSim could not load or trim the aircraft."""


def available_aircraft() -> list[str]:
    """Names of the aircraft shipped with the installed jsbsim wheel."""
    # the wheel's data root is its package directory (jsbsim.get_default_root_dir())
    root = Path(importlib.util.find_spec("jsbsim").submodule_search_locations[0]) / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.xml").is_file())


@contextlib.contextmanager
def captured_output(logger: logging.Logger = log) -> Iterator[None]:
    """Capture what C/C++ code writes to fd 1 and 2 and send it to ``logger`` (debug level)."""
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(1), os.dup(2)
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            for line in sink.read().decode(errors="replace").splitlines():
                if line.strip():
                    logger.debug("%s", line.rstrip())


def open_fdm(aircraft: str, dt: float, workdir: Path) -> jsbsim.FGFDMExec:
    """Create a JSBSim executive with ``aircraft`` loaded, stepping at ``dt`` seconds.

    Parameters
    ----------
    aircraft : str
        Name of an aircraft shipped with the jsbsim wheel (see :func:`available_aircraft`).
    dt : float
        Integration step, s.
    workdir : pathlib.Path
        Directory that receives any output files JSBSim writes.

    Raises
    ------
    FdmError
        If the aircraft does not exist or fails to load.
    """
    if aircraft not in available_aircraft():
        raise FdmError(f"unknown aircraft {aircraft!r}")
    import jsbsim

    with captured_output():
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_output_path(str(workdir))
        ok = fdm.load_model(aircraft)
    if not ok:
        raise FdmError(f"JSBSim failed to load aircraft {aircraft!r}")
    fdm.disable_output()  # no CSV files from aircraft that declare outputs
    fdm.set_dt(dt)
    return fdm
