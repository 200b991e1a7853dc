"""The MPC against the classical presets over the scenario library (issue 16, item 6).

Flies each bundled scenario once (:func:`washout_sim.tune.library.fly_library`: the
aircraft cues do not depend on the motion side), then for every flight runs

* the MPC (``--params FILE.toml``, default the ``mpc`` preset) step by step into the
  platform stage (:func:`washout_sim.mpc.library.run_mpc`), and
* the classical ``paper`` and ``simona`` presets through ``MotionLoop.run_block`` (what
  ``fly`` and ``replay`` run),

computes the cue metrics and the fidelity score of each from the same fields a recording
holds, and prints the ``washout-sim table`` of all of them, then the issue's criteria:

1. the MPC beats the better of paper and simona (lower score) in at least 6 of 7
   scenarios;
2. its library score is at least 25 % below the better preset's library score;
3. its false-cue time over the library is not higher (than the better preset's; the
   other preset's figure is printed beside it);
4. peak stroke, velocity and acceleration use <= 100 %, and no more limiter interventions
   over the library than the better preset.

``--tune N`` searches the preset's weights and shares first (Optuna TPE, ``N`` trials,
seeded: the same search every time), minimising the library score plus penalties for
breaking criteria 3 and 4, and prints the best set as TOML (how the ``mpc`` preset was
tuned: see its comment in :mod:`washout_sim.mpc.params`).

Run from the checkout: ``.venv/bin/python scripts/mpc_library.py [--markdown]
[--params FILE] [--cues CACHE.npz] [--tune N] [--jobs 2]``. ``--cues`` keeps the flown cues
in a file and reads them back on the next run.
"""

from __future__ import annotations

import argparse
import glob
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from washout_sim.config_error import load_toml  # noqa: E402
from washout_sim.metrics import compute_metrics, metrics_to_json  # noqa: E402
from washout_sim.metrics.score import library_score  # noqa: E402
from washout_sim.metrics.table import format_runs_table, runs_table  # noqa: E402
from washout_sim.mpc import MPC_PRESETS, MpcParams, mpc_from_dict, mpc_to_dict  # noqa: E402
from washout_sim.mpc.library import mpc_cue_signals, run_mpc  # noqa: E402
from washout_sim.platform import load_platform  # noqa: E402
from washout_sim.tune.library import FlownScenario, fly_library, scenario_metrics  # noqa: E402
from washout_sim.washout import load_washout  # noqa: E402

CLASSICAL = ("paper", "simona")


def flights(cache: str | None) -> list[FlownScenario]:
    """The library's aircraft cues: flown, or read from ``cache`` (written if absent)."""
    if cache and Path(cache).is_file():
        d = np.load(cache)
        names = sorted({k.split("__")[0] for k in d.files})
        return [FlownScenario(n, float(d[f"{n}__rate"]), d[f"{n}__f"], d[f"{n}__w"]) for n in names]
    names = sorted(glob.glob(str(ROOT / "aircraft_scenarios" / "*.toml")))
    out = fly_library(names, progress=lambda m: print(m, file=sys.stderr))
    if cache:
        arrays = {}
        for s in out:
            arrays.update({f"{s.name}__f": s.f_A, f"{s.name}__w": s.w_A})
            arrays[f"{s.name}__rate"] = np.array(s.rate_hz)
        np.savez(cache, **arrays)
    return out


def mpc_doc(args: tuple[FlownScenario, MpcParams]) -> dict:
    """The metrics document of one flight with the MPC."""
    sc, params = args
    geom = load_platform("default")
    dt = 1.0 / sc.rate_hz
    run = run_mpc(params, geom, dt, sc.f_A, sc.w_A)
    ms = compute_metrics(mpc_cue_signals(run, params, geom, dt, sc.f_A, sc.w_A))
    doc = metrics_to_json(ms, scenario=sc.name, algorithm="mpc", params_hash="", washout="mpc")
    doc["solve_failures"] = sum(1 for _, kind, _ in run.events if kind == "mpc_solve_failed")
    return doc


def classical_doc(args: tuple[FlownScenario, str]) -> dict:
    """The metrics document of one flight with a classical preset."""
    sc, preset = args
    ms = scenario_metrics(sc, load_washout(preset), load_platform("default"))
    return metrics_to_json(ms, scenario=sc.name, algorithm="classical", params_hash="",
                           washout=preset)  # fmt: skip


def _v(doc: dict, name: str) -> float:
    v = doc["metrics"][name]["value"]
    return math.nan if v is None else float(v)


def _total(docs: list[dict], name: str) -> float:
    return float(sum(_v(d, name) for d in docs))


def criteria(mpc: list[dict], classical: dict[str, list[dict]]) -> tuple[list[str], bool, float]:
    """The issue's criteria as lines of text, whether all hold, and a tuning penalty."""
    lib = {k: library_score(v) for k, v in classical.items()}
    best = min(lib, key=lib.get)
    other = next(k for k in lib if k != best)
    per_best = [
        min(_v(a, "score"), _v(b, "score")) for a, b in zip(*classical.values(), strict=True)
    ]
    wins = sum(_v(m, "score") < b for m, b in zip(mpc, per_best, strict=True))
    s_mpc = library_score(mpc)
    gain = 1.0 - s_mpc / lib[best]
    fc = {k: _total(v, "overall.perceived.false_cue_time_s") for k, v in classical.items()}
    fc_mpc = _total(mpc, "overall.perceived.false_cue_time_s")
    lim = {k: _total(v, "limiter.interventions") for k, v in classical.items()}
    lim_mpc = _total(mpc, "limiter.interventions")
    peak = max(
        _v(m, f"{k}.peak_use_pct") for m in mpc for k in ("stroke", "velocity", "acceleration")
    )
    ok = [wins >= 6, gain >= 0.25, fc_mpc <= fc[best], peak <= 100.0 and lim_mpc <= lim[best]]
    lines = [
        f"1. beats the better of paper and simona in {wins} of {len(mpc)} scenarios (>= 6): "
        f"{'yes' if ok[0] else 'NO'}",
        f"2. library score {s_mpc:.4g} vs {best} {lib[best]:.4g} ({other} {lib[other]:.4g}): "
        f"{100 * gain:.1f} % better (>= 25 %): {'yes' if ok[1] else 'NO'}",
        f"3. false-cue time {fc_mpc:.3g} s vs {best} {fc[best]:.3g} s ({other} {fc[other]:.3g} s):"
        f" {'yes' if ok[2] else 'NO'}",
        f"4. peak use {peak:.1f} % (<= 100 %), limiter interventions {lim_mpc:g} vs {best} "
        f"{lim[best]:g} ({other} {lim[other]:g}): {'yes' if ok[3] else 'NO'}",
    ]
    failures = sum(int(d.get("solve_failures", 0)) for d in mpc)
    lines.append(f"   (MPC solve failures over the library: {failures})")
    penalty = max(0.0, fc_mpc - fc[best]) / 10.0 + max(0.0, lim_mpc - lim[best]) / 5.0
    penalty += 10.0 * max(0.0, peak - 100.0)
    return lines, all(ok), penalty


def evaluate(pool, lib: list[FlownScenario], params: MpcParams) -> list[dict]:
    """The MPC's metrics documents over the library."""
    return list(pool.map(mpc_doc, [(sc, params) for sc in lib]))


def _suggest(trial, base: MpcParams) -> MpcParams:
    """A parameter set of the search space around ``base`` (log-uniform weights)."""

    def w(name: str, lo: float, hi: float) -> float:
        return trial.suggest_float(name, lo, hi, log=True)

    def s(name: str, lo: float = 0.2, hi: float = 1.0) -> float:
        return trial.suggest_float(name, lo, hi)

    tables = {}
    for dof in ("surge", "sway", "heave"):
        t = getattr(base, dof)
        tables[dof] = replace(
            t,
            weight_error=w(f"{dof}.weight_error", 0.1, 10.0),
            weight_raw_error=w(f"{dof}.weight_raw_error", 0.01, 1.0),
            weight_position=w(f"{dof}.weight_position", 0.1, 30.0),
            weight_velocity=w(f"{dof}.weight_velocity", 0.01, 10.0),
            share=s(f"{dof}.share"),
        )
    for dof in ("roll", "pitch", "yaw"):
        t = getattr(base, dof)
        tables[dof] = replace(
            t,
            weight_error=w(f"{dof}.weight_error", 0.1, 10.0),
            weight_raw_error=w(f"{dof}.weight_raw_error", 0.01, 1.0),
            weight_angle=w(f"{dof}.weight_angle", 0.1, 30.0),
            weight_rate=w(f"{dof}.weight_rate", 0.01, 10.0),
            share=s(f"{dof}.share"),
        )
    tilt = replace(
        base.tilt, rate_limit_deg_s=trial.suggest_float("tilt.rate_limit_deg_s", 1.5, 3.0)
    )
    return replace(base, tilt=tilt, margin=trial.suggest_float("margin", 0.1, 0.3), **tables)


def tune(pool, lib, classical, base: MpcParams, n_trials: int) -> MpcParams:
    """Optuna TPE over :func:`_suggest`'s space; returns the best set."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=16))
    study.enqueue_trial({})  # the base set first

    def objective(trial) -> float:
        p = _suggest(trial, base)
        docs = evaluate(pool, lib, p)
        _, _, penalty = criteria(docs, classical)
        value = library_score(docs) + penalty
        print(f"trial {trial.number}: {value:.4f} (penalty {penalty:.3f})", file=sys.stderr)
        return value

    study.optimize(objective, n_trials=n_trials)
    return _suggest(optuna.trial.FixedTrial(study.best_params), base)


def _toml(params: MpcParams) -> str:
    lines, tables = [], []
    for k, v in mpc_to_dict(params).items():
        if isinstance(v, dict):
            tables.append(f"\n[{k}]")
            tables += [f"{kk} = {vv!r}" for kk, vv in v.items()]
        else:
            lines.append(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"')
    return "\n".join(lines + tables) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", help="MPC parameter file (TOML); default the mpc preset")
    ap.add_argument("--cues", help="keep the flown cues in this .npz (read it if it exists)")
    ap.add_argument("--markdown", action="store_true", help="the table as Markdown")
    ap.add_argument("--tune", type=int, default=0, metavar="N", help="search N trials first")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)
    params = MPC_PRESETS["mpc"]
    if args.params:
        data, text = load_toml(args.params)
        params = mpc_from_dict(data, file=args.params, text=text)
    lib = flights(args.cues)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        classical = {p: list(pool.map(classical_doc, [(sc, p) for sc in lib])) for p in CLASSICAL}
        if args.tune:
            params = tune(pool, lib, classical, params, args.tune)
            print(_toml(params))
        mpc = evaluate(pool, lib, params)
    docs = [d for i in range(len(lib)) for d in (mpc[i], classical["paper"][i],
                                                  classical["simona"][i])]  # fmt: skip
    print(format_runs_table(runs_table(docs), markdown=args.markdown))
    print()
    lines, ok, _ = criteria(mpc, classical)
    print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
