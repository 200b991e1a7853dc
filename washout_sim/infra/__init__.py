"""Infrastructure every layer uses; it imports nothing of the pipeline above it.

- :mod:`~washout_sim.infra.jit`: numba options, the kernel cache, the array pack.
- :mod:`~washout_sim.infra.compile_notice`: the cold cache's one line.
- :mod:`~washout_sim.infra.lazy`: a package's names imported at first use.
- :mod:`~washout_sim.infra.layout`: a flat buffer's named fields, declared once.
- :mod:`~washout_sim.infra.toml_reader`: TOML tables read with file/line/key errors.
- :mod:`~washout_sim.infra.config_error`, :mod:`~washout_sim.infra.run_failed`: the two
  one-line errors of bad input (exit 2) and of a failed run (exit 1).
- :mod:`~washout_sim.infra.output_path`: output files checked, written and renamed safely.
- :mod:`~washout_sim.infra.process_signals`: SIGINT/SIGTERM/SIGHUP as a clean stop.
- :mod:`~washout_sim.infra.bundled`: where the bundled scenarios are.
"""
