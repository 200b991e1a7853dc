"""The files shipped with washout-sim: scenarios, the paper's cue CSVs, the live directive.

In the repository they live in ``aircraft_scenarios/`` beside the package, and stay there;
the wheel carries the same files as ``washout_sim/_data/aircraft_scenarios/`` (mapped in by
``[tool.hatch.build.targets.wheel.sources]`` in ``pyproject.toml``; the baselines, which only
the checkout's CI uses, are left out). :func:`data_dir` is the one place that knows both:
through :mod:`importlib.resources` it finds the wheel's folder inside the package, else,
in a checkout or an editable install (the package imported from the repository), the
repository's own folder. Everything else asks it.

Reading, listing and copying use only the :class:`~importlib.resources.abc.Traversable`
interface, so they work from a zipped package too; loading a scenario needs a file on
disk (:func:`bundled_path`), as every install pip or pipx makes has.
"""

from __future__ import annotations

import os
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from washout_sim.infra.config_error import ConfigError

__all__ = [
    "KINDS",
    "data_dir",
    "bundled_files",
    "bundled_scenarios",
    "find_bundled",
    "bundled_path",
    "copy_bundled",
    "nothing_found",
]

#: Suffixes of the bundled files: scenarios, cue CSVs, JSBSim output directives.
KINDS = (".toml", ".csv", ".xml")
_FOLDER = "aircraft_scenarios"


def _package() -> Traversable:
    """The installed package's folder (one name, so tests can stand in other layouts)."""
    return resources.files("washout_sim")


def data_dir() -> Traversable | None:
    """The folder of bundled files of this install, or None when it has none.

    Returns
    -------
    importlib.resources.abc.Traversable or None
        ``washout_sim/_data/aircraft_scenarios`` inside the installed package (a wheel),
        else ``aircraft_scenarios/`` of the repository the package was imported from (a
        checkout, an editable install: the folder beside the package, next to the
        project's ``pyproject.toml``), else None (an install without its data).
    """
    package = _package()
    packed = package / "_data" / _FOLDER
    if packed.is_dir():
        return packed
    if isinstance(package, Path):  # on disk: maybe the repository's own package folder
        repo = package.parent
        if (repo / "pyproject.toml").is_file() and (repo / _FOLDER).is_dir():
            return repo / _FOLDER
    return None


def nothing_found() -> str:
    """The one line that says this install has no bundled files, and where they were sought."""
    package = _package()
    return (
        f"no bundled files in this install (looked for {package / '_data' / _FOLDER}, and for "
        f"a checkout's {_FOLDER}/ beside the package): reinstall washout-sim"
    )


def bundled_files() -> list[Traversable]:
    """Every bundled file (scenarios first, then the others), each group sorted by name."""
    d = data_dir()
    if d is None:
        return []
    files = [f for f in d.iterdir() if f.is_file() and os.path.splitext(f.name)[1] in KINDS]
    return sorted(files, key=lambda f: (not f.name.endswith(".toml"), f.name))


def bundled_scenarios() -> list[Traversable]:
    """The bundled scenario files (``*.toml``), sorted by name."""
    return [f for f in bundled_files() if f.name.endswith(".toml")]


def find_bundled(name: str) -> Traversable:
    """A bundled file by its name (``paper-yaw-rate-ramp.csv``) or stem (``level-to-climb``).

    Raises
    ------
    ConfigError
        Naming the bundled files when ``name`` is none of them (or says none were found).
    """
    files = bundled_files()
    if not files:
        raise ConfigError(nothing_found())
    hits = [f for f in files if f.name == name] or [
        f for f in files if os.path.splitext(f.name)[0] == name
    ]
    if len(hits) == 1:
        return hits[0]
    names = ", ".join(f.name for f in (hits or files))
    what = "ambiguous" if hits else "not a bundled file"
    raise ConfigError(f"{what}: {name!r}; bundled: {names}")


def bundled_path(item: Traversable) -> Path:
    """A bundled file as a path on disk (what loading a scenario needs).

    Raises
    ------
    ConfigError
        When the package is not on disk (imported from a zip archive).
    """
    if isinstance(item, Path):
        return item
    raise ConfigError(
        "is inside an archive, not on disk: copy it out first "
        f"('washout-sim scenarios --copy {item.name} DIR')",
        file=str(item),
    )


def copy_bundled(name: str, directory: str | os.PathLike[str]) -> Path:
    """Write a bundled file into ``directory`` (made if missing), never over an existing one.

    Parameters
    ----------
    name : str
        As for :func:`find_bundled`.
    directory : str or os.PathLike

    Returns
    -------
    pathlib.Path
        The file written, ``directory / <the file's name>``.

    Raises
    ------
    ConfigError
        An unknown name, a directory that cannot be written, or a file of that name already
        there (left as it is). A failed write (a full disk) removes what it wrote.
    """
    from washout_sim.infra.output_path import check_output_dir

    item = find_bundled(name)
    out_dir = check_output_dir(directory)
    dest = out_dir / item.name
    data = item.read_bytes()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        f = open(dest, "xb")  # noqa: SIM115  ("x": refuses an existing file, atomically)
    except FileExistsError:
        reason = "exists; not overwritten (edit it, or copy elsewhere)"
        raise ConfigError(reason, file=dest) from None
    except OSError as exc:
        raise ConfigError(f"cannot write: {exc.strerror or exc}", file=dest) from None
    try:
        with f:
            f.write(data)
    except OSError as exc:
        dest.unlink(missing_ok=True)  # ours, just made: nothing of the user's is lost
        raise ConfigError(f"cannot write: {exc.strerror or exc}", file=dest) from None
    return dest
