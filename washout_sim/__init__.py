"""washout-sim: open motion-cueing toolchain for flight simulators."""

__all__ = ["__version__"]

#: The one statement of the version (``pyproject.toml`` reads it, ``[tool.hatch.version]``):
#: importlib.metadata would cost ~40 ms at every start, in both processes of ``fly``.
__version__ = "0.1.0"
