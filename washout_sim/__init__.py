"""washout-sim: open motion-cueing toolchain for flight simulators."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("washout-sim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
