"""washout-sim: open motion-cueing toolchain for flight simulators."""

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    # looked up at first use: importlib.metadata costs ~50 ms, which --help need not pay
    if name != "__version__":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("washout-sim")
    except PackageNotFoundError:  # running from a source tree that is not installed
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value
