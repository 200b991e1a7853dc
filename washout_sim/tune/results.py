"""What a study found, in its directory: ``best.toml``, ``trials.csv`` and PNG figures."""

from __future__ import annotations

import contextlib
import csv
import math
import os
from collections.abc import Iterator
from pathlib import Path

from washout_sim.cueing.classical import WashoutParams
from washout_sim.cueing.loader import cueing_to_toml
from washout_sim.infra.run_failed import RunFailed, write_failure
from washout_sim.tune.space import Space, apply_params

__all__ = ["best_params", "write_best", "write_trials_csv", "write_figures"]


def best_params(space: Space, trial) -> WashoutParams:
    """The start parameters with the trial's values: the tuned washout."""
    return apply_params(space.start, dict(trial.params))


@contextlib.contextmanager
def _replacing(path: Path) -> Iterator[Path]:
    """A temporary file the block writes, then renamed to ``path``: a write that fails (a
    full disk) leaves ``path`` as it was, and no partial file, and is a :class:`RunFailed`."""
    tmp = path.with_name(f".{path.name}.partial")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        reason = f"{write_failure(exc)}; the study is kept in its journal"
        raise RunFailed(reason, file=path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _atomic_write(path: Path, text: str) -> None:
    with _replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_best(study_dir: Path, space: Space, trial, platform: dict | None = None) -> Path:
    """``best.toml``: the complete washout file of the best trial (``fly --washout`` reads it);
    its header names the platform (``{"name", "hash"}``) the trials ran on."""
    head = (
        f"# washout-sim tune: trial {trial.number} of {space.path.name}, "
        f"objective {trial.value:.6g} (library score, lower is better)\n"
    )
    if platform is not None:
        head += f"# tuned on platform {platform['name']!r} (hash {platform['hash']})\n"
    path = study_dir / "best.toml"
    _atomic_write(path, head + cueing_to_toml(best_params(space, trial)))
    return path


def write_trials_csv(study_dir: Path, space: Space, scenarios: list[str], trials) -> Path:
    """``trials.csv``: one row per finished trial (complete or failed; a running one has no
    result yet), its values, objective, scores and constraints."""
    from optuna.trial import TrialState

    names = [p.name for p in space.parameters]
    cons = [k for k, _ in space.constraints.bounds]
    path = study_dir / "trials.csv"
    with _replacing(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            ["trial", "state", "objective", "feasible", *names,
             *(f"score.{s}" for s in scenarios), *(f"violation.{c}" for c in cons)]
        )  # fmt: skip
        for t in trials:
            if t.state == TrialState.RUNNING:
                continue
            ua = t.user_attrs
            scores = ua.get("scores", [math.nan] * len(scenarios))
            viol = ua.get("violations", [math.nan] * len(cons))
            w.writerow(
                [t.number, t.state.name, "" if t.value is None else repr(t.value),
                 ua.get("feasible", ""), *(repr(t.params.get(n, math.nan)) for n in names),
                 *(repr(float(s)) for s in scores), *(repr(float(v)) for v in viol)]
            )  # fmt: skip
    return path


def write_figures(study_dir: Path, space: Space, trials, best_number: int | None) -> list[Path]:
    """PNGs: the objective against trial number, and each parameter against the objective."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [t for t in trials if t.value is not None]
    nums = [t.number for t in done]
    vals = [t.value for t in done]
    ok = [bool(t.user_attrs.get("feasible", False)) for t in done]
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.scatter(nums, vals, c=["tab:blue" if f else "tab:red" for f in ok], s=14)
    run_best, best_so_far = [], math.inf
    for v, f in zip(vals, ok, strict=True):
        best_so_far = min(best_so_far, v) if f else best_so_far
        run_best.append(best_so_far if math.isfinite(best_so_far) else math.nan)
    ax.step(nums, run_best, where="post", color="k", lw=1, label="best feasible so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (library score, lower is better)")
    ax.set_title("objective by trial (red: breaks a constraint)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    paths.append(study_dir / "objective.png")
    _save(fig, paths[-1])
    for p in space.parameters:
        fig, ax = plt.subplots(figsize=(6, 4))
        xs = [t.params[p.name] for t in done]
        ax.scatter(xs, vals, c=["tab:blue" if f else "tab:red" for f in ok], s=14)
        for t in done:
            if t.number == best_number:
                ax.scatter([t.params[p.name]], [t.value], marker="*", s=160, c="gold",
                           edgecolors="k", zorder=3, label=f"best (trial {t.number})")  # fmt: skip
                ax.legend(loc="upper right")
        if p.log:
            ax.set_xscale("log")
        ax.set_xlabel(p.name)
        ax.set_ylabel("objective")
        ax.set_title(f"{p.name} against the objective")
        fig.tight_layout()
        paths.append(study_dir / f"param-{p.name}.png")
        _save(fig, paths[-1])
    return paths


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    try:
        with _replacing(path) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
    finally:
        plt.close(fig)
