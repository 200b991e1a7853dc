"""The MPC against the classical presets over the scenario library (issue 16, item 6).

Flies each bundled scenario once (:func:`washout_sim.tune.library.fly_library`: the
aircraft cues do not depend on the motion side), then for every flight runs

* the MPC (``--params FILE.toml``, default the ``mpc`` preset) step by step into the
  motion loop (:func:`washout_sim.tune.mpc_library.run_mpc`), and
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
breaking criteria 3 and 4; ``--refine N`` then runs ``N`` steps of a seeded local search
from that set (or from ``--params``): every weight scaled by a random factor, shares,
margin, horizon and tilt limits moved, a step kept when it scores lower. Either prints the
best set as TOML (how the ``mpc`` preset was tuned: see its comment in
:mod:`washout_sim.cueing.mpc.params`).

``--preview`` lets the MPC know each flight's cues ahead over its horizon, as ``replay
--preview`` does (:meth:`~washout_sim.cueing.mpc.algorithm.MpcCueing.set_preview`); the searches
then tune for that.

``--per-scenario N`` runs the local search on each scenario alone (``N`` steps each, from
``--params``, the same penalties against that scenario's presets) and prints the library
score of those seven sets: what the MPC's structure reaches if its parameters may depend on
the scenario (an oracle that knows which one it flies), beside the 25 % target.

``--bound`` then prints, per scenario, the lower bound of an ideal drive (the whole future
known, the workspace the only limit) beside every drive's score, and the share of paper's
distance to it each closes: by default the joint bound
(:mod:`washout_sim.cueing.mpc.joint_bound`: surge with pitch, sway with roll, each pair one
convex problem in its joint workspace), with ``--bound-kind axes-apart`` the earlier one
(:mod:`washout_sim.cueing.mpc.bound`: each axis alone). ``--bounds-json FILE`` writes them
for ``washout-sim table --bounds`` (the file says which bound it holds); ``--bounds FILE``
reads them instead of computing them (the joint bound: a few minutes on one core per
scenario pair, two workers).

The table has a column per scenario and drive: the MPC, ``paper``, ``simona`` and the
motionless drive (``no motion``: every gain of paper 0). The library score is the geometric
mean of each scenario's score ratio to paper's (:func:`~washout_sim.metrics.score.library_ratio`).

Run from the checkout: ``.venv/bin/python scripts/mpc_library.py [--markdown]
[--params FILE] [--cues CACHE.npz] [--tune N] [--refine N] [--jobs 2] [--figure PNG]
[--bound] [--bound-kind joint|axes-apart] [--bounds FILE] [--bounds-json FILE] [--preview]
[--per-scenario N]``.
``--cues`` keeps the flown cues in a file and reads them back on the next run; ``--figure``
draws the aircraft's and the cab's perceived specific force (x, z) of the three algorithms
on ``level-to-climb`` and ``turbulence-cruise``.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from washout_sim.cueing.loader import load_cueing  # noqa: E402
from washout_sim.cueing.mpc import MPC_PRESETS, MpcParams, mpc_from_dict, mpc_to_dict  # noqa: E402
from washout_sim.infra.toml_reader import load_toml  # noqa: E402
from washout_sim.metrics.block_signals import block_cue_signals  # noqa: E402
from washout_sim.metrics.score import library_ratio, shares_closed  # noqa: E402
from washout_sim.metrics.table import format_runs_table, runs_table  # noqa: E402
from washout_sim.platform import load_platform  # noqa: E402
from washout_sim.run.loop import MotionLoop  # noqa: E402
from washout_sim.tune.library import FlownScenario, fly_library  # noqa: E402
from washout_sim.tune.mpc_library import (  # noqa: E402
    CLASSICAL,
    NO_MOTION,
    classical_doc,
    compare,
    mpc_doc,
    run_mpc,
)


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


def _mpc(args: tuple[FlownScenario, MpcParams, bool]) -> dict:
    sc, params, preview = args
    return mpc_doc(sc, params, load_platform("default"), preview=preview)


def _classical(args: tuple[FlownScenario, str]) -> dict:
    sc, preset = args
    return classical_doc(sc, preset, load_platform("default"))


def criteria(mpc: list[dict], classical: dict[str, list[dict]]) -> tuple[list[str], bool, float]:
    """The issue's criteria as lines of text, whether all hold, and a tuning penalty."""
    c = compare(mpc, {k: classical[k] for k in CLASSICAL})
    checks = c.checks()
    lines = [f"{i}. {text}: {'yes' if ok else 'NO'}" for i, (text, ok) in enumerate(checks, 1)]
    lines.append(f"   (MPC solve failures over the library: {c.solve_failures})")
    b = c.best
    penalty = max(0.0, c.false_cue_s["mpc"] - c.false_cue_s[b]) / 10.0
    penalty += max(0.0, c.interventions["mpc"] - c.interventions[b]) / 5.0
    penalty += 10.0 * max(0.0, c.peak_use_pct - 100.0)
    return lines, all(ok for _, ok in checks), penalty


def evaluate(
    pool, lib: list[FlownScenario], params: MpcParams, preview: bool = False
) -> list[dict]:
    """The MPC's metrics documents over the library (``preview``: knowing the cues ahead)."""
    return list(pool.map(_mpc, [(sc, params, preview) for sc in lib]))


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


def tune(pool, lib, classical, base: MpcParams, n_trials: int, preview: bool) -> MpcParams:
    """Optuna TPE over :func:`_suggest`'s space; returns the best set."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=16))
    study.enqueue_trial({})  # the base set first

    def objective(trial) -> float:
        p = _suggest(trial, base)
        docs = evaluate(pool, lib, p, preview)
        _, _, penalty = criteria(docs, classical)
        value = library_ratio(docs, _paper(classical)) + penalty
        print(f"trial {trial.number}: {value:.4f} (penalty {penalty:.3f})", file=sys.stderr)
        return value

    study.optimize(objective, n_trials=n_trials)
    return _suggest(optuna.trial.FixedTrial(study.best_params), base)


def _perturb(p: MpcParams, rng: np.random.Generator, sigma: float) -> MpcParams:
    """``p`` with every weight times ``exp(N(0, sigma))`` and every share, the margin, the
    tilt limits and every non-zero reference time constant (0 stays held) moved by
    ``N(0, sigma / 4)`` of their range (clipped into it)."""

    def w(v: float) -> float:
        return float(v * math.exp(rng.normal(0.0, sigma))) if v > 0.0 else v

    def a(v: float, lo: float, hi: float) -> float:
        return float(min(hi, max(lo, v + rng.normal(0.0, sigma / 4.0) * (hi - lo))))

    tables = {}
    for dof in ("surge", "sway", "heave", "roll", "pitch", "yaw"):
        t = getattr(p, dof)
        changes = {f.name: w(getattr(t, f.name)) for f in fields(t) if f.name.startswith("weight")}
        tau = a(t.reference_tau_s, 0.2, 10.0) if t.reference_tau_s > 0.0 else 0.0
        tables[dof] = replace(t, share=a(t.share, 0.1, 1.0), reference_tau_s=tau, **changes)
    ti = p.tilt
    tilt = replace(
        ti,
        rate_limit_deg_s=a(ti.rate_limit_deg_s, 0.5, 3.0),
        max_deg=a(ti.max_deg, 5.0, 30.0),
        weight_input=w(ti.weight_input),
    )
    return replace(
        p,
        tilt=tilt,
        margin=a(p.margin, 0.1, 0.4),
        horizon_s=a(p.horizon_s, 1.5, 4.0),
        **tables,
    )


def refine(pool, lib, classical, base: MpcParams, n_trials: int, preview: bool) -> MpcParams:
    """A seeded (1+1) local search from ``base``: keep a perturbation when it scores lower
    (library score plus the criteria penalty); the step shrinks after failures."""
    rng = np.random.default_rng(16)

    def value(p: MpcParams) -> float:
        docs = evaluate(pool, lib, p, preview)
        return library_ratio(docs, _paper(classical)) + criteria(docs, classical)[2]

    best, best_v, sigma = base, value(base), 0.3
    print(f"refine start: {best_v:.4f}", file=sys.stderr)
    for i in range(n_trials):
        cand = _perturb(best, rng, sigma)
        v = value(cand)
        if v < best_v:
            best, best_v = cand, v
            sigma = min(0.5, sigma * 1.5)
        else:
            sigma = max(0.05, sigma * 0.85)
        print(f"refine {i}: {v:.4f} (best {best_v:.4f}, sigma {sigma:.3f})", file=sys.stderr)
    return best


def per_scenario(pool, lib, classical, base: MpcParams, n_steps: int, preview: bool) -> str:
    """:func:`refine` on each scenario alone; their scores and library score, as text."""
    lines, docs = [], []
    for i, sc in enumerate(lib):
        alone = {k: [v[i]] for k, v in classical.items()}
        p = refine(pool, [sc], alone, base, n_steps, preview)
        d = evaluate(pool, [sc], p, preview)[0]
        docs.append(d)
        lines.append(f"{sc.name:18s} {d['metrics']['score']['value']:7.3f}")
    paper = _paper(classical)
    best = min(CLASSICAL, key=lambda k: library_ratio(classical[k], paper))
    ref = library_ratio(classical[best], paper)
    lib_s = library_ratio(docs, paper)
    lines.append(
        f"library score (ratio to paper), each scenario's own set: {lib_s:.3f} "
        f"({100 * (1 - lib_s / ref):.1f} % better than {best}'s {ref:.3f}; 25 % needs "
        f"<= {0.75 * ref:.3f})"
    )
    return "\n".join(lines)


def _cab_f(sc: FlownScenario, algorithm: str, params: MpcParams) -> np.ndarray:
    """Cab specific force of one flight, ``(n, 3)``, with the MPC or a classical preset."""
    geom = load_platform("default")
    dt = 1.0 / sc.rate_hz
    if algorithm == "mpc":
        return run_mpc(params, geom, dt, sc.f_A, sc.w_A).f_cab
    loop = MotionLoop(load_cueing(algorithm), geom, dt)
    return block_cue_signals(loop, sc.f_A, sc.w_A, loop.run_block(sc.f_A, sc.w_A)).f_cab


def figure(lib: list[FlownScenario], params: MpcParams, path: str) -> None:
    """Aircraft and cab perceived specific force (x and z) of the three algorithms on
    ``level-to-climb`` and ``turbulence-cruise``, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from washout_sim.perception import perceive

    shown = [sc for sc in lib if sc.name in ("level-to-climb", "turbulence-cruise")]
    fig, axes = plt.subplots(2, len(shown), figsize=(6.5 * len(shown), 6.5), squeeze=False)
    for c, sc in enumerate(shown):
        dt = 1.0 / sc.rate_hz
        t = np.arange(sc.f_A.shape[0]) * dt
        w0 = np.zeros_like(sc.f_A)
        curves = {"aircraft": perceive(t, sc.f_A, w0, dt)[0]}
        for name in ("paper", "simona", "mpc"):
            curves[name] = perceive(t, _cab_f(sc, name, params), w0, dt)[0]
        for r, (axis, label) in enumerate(((0, "f_x"), (2, "f_z"))):
            ax = axes[r][c]
            for name, f in curves.items():
                style = {"color": "black", "lw": 2.0} if name == "aircraft" else {"lw": 1.0}
                ax.plot(t, f[:, axis], label=name, **style)
            ax.set_title(f"{sc.name}: perceived {label}")
            ax.set_xlabel("t, s")
            ax.set_ylabel(f"perceived {label}, m/s^2")
            ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _moving(doc: dict) -> list[str]:
    """The axes a run's score averages: those with a perceived correlation (active)."""
    from washout_sim.perception import AXES

    m = doc["metrics"]
    return [a for a in AXES if m[f"{a}.perceived.correlation"]["value"] is not None]


def _paper(classical: dict[str, list[dict]]) -> dict[str, dict]:
    """Scenario -> paper's metrics document: the library score's reference."""
    return {d["scenario"]: d for d in classical["paper"]}


def _bound_one(args: tuple[FlownScenario, list[str], str, dict | None]) -> tuple[dict, dict]:
    sc, moving, kind, regions = args
    geom = load_platform("default")
    if kind == "axes-apart":
        from washout_sim.cueing.mpc.bound import scenario_bound

        return scenario_bound(sc, geom, moving)
    from washout_sim.cueing.mpc.joint_bound import scenario_bound_joint

    return scenario_bound_joint(sc, geom, moving, regions=regions)


def bounds(
    lib: list[FlownScenario], classical: dict, kind: str = "joint", jobs: int = 2
) -> dict[str, dict[str, float]]:
    """The ideal drive's bound (``kind``: ``joint`` or ``axes-apart``) per scenario and
    threshold set, over paper's moving axes; the longest scenarios first (two workers)."""
    regions = None
    if kind == "joint":
        from washout_sim.cueing.mpc.joint_bound import PAIRS, pair_region

        geom = load_platform("default")
        regions = {p: pair_region(geom, p) for p in PAIRS}
    args = [(sc, _moving(d), kind, regions) for sc, d in zip(lib, classical["paper"], strict=True)]
    order = sorted(range(len(lib)), key=lambda i: -lib[i].f_A.shape[0])
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        out = dict(zip(order, pool.map(_bound_one, [args[i] for i in order]), strict=True))
    return {sc.name: out[i][0] for i, sc in enumerate(lib)}


def write_bounds(path: str, kind: str, bnd: dict[str, dict[str, float]]) -> None:
    """Write the bounds for ``washout-sim table --bounds`` (``{"bound": kind, ...}``)."""
    from washout_sim.metrics.table import bounds_document

    doc = bounds_document(kind, bnd)
    Path(path).write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def bound_report(mpc: list[dict], classical: dict, bnd: dict[str, dict[str, float]]) -> str:
    """The ideal drive's bound per scenario beside the MPC and the presets, and the share of
    paper's distance to it each closes, as text."""
    paper = _paper(classical)
    every = {"mpc": mpc, **classical}
    closed = {
        ts: {
            k: shares_closed(v, paper, {s: b[ts] for s, b in bnd.items()}, thresholds=ts)
            for k, v in every.items()
        }
        for ts in ("design", "measured")
    }
    names = list(every)
    lines = [
        f"{'scenario':18s} {'bound':>7s} "
        + " ".join(f"{k:>9s}" for k in names)
        + "   share of paper's distance to the bound closed (design; measured)"
    ]
    for i, sc in enumerate(d["scenario"] for d in mpc):
        vals = " ".join(f"{every[k][i]['metrics']['score']['value']:9.3f}" for k in names)
        sh = ", ".join(
            f"{k} {100 * closed['design'][k][sc]:.0f} %; {100 * closed['measured'][k][sc]:.0f} %"
            for k in names
            if k != "paper"
        )
        lines.append(f"{sc:18s} {bnd[sc]['design']:7.3f} {vals}   {sh}")
    return "\n".join(lines)


def _toml(params: MpcParams, to_dict=mpc_to_dict) -> str:
    """The parameter set as TOML, by ``to_dict`` (``mpc6_library`` passes the coupled one)."""
    lines, tables = [], []
    for k, v in to_dict(params).items():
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
    ap.add_argument("--refine", type=int, default=0, metavar="N",
                    help="then N steps of a seeded local search")  # fmt: skip
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--figure", metavar="PNG", help="also draw the perceived-cue figure")
    ap.add_argument("--bound", action="store_true",
                    help="also an ideal drive's lower bound (--bound-kind)")  # fmt: skip
    ap.add_argument("--bound-kind", choices=("joint", "axes-apart"), default="joint",
                    help="with --bound: which bound (default joint)")  # fmt: skip
    ap.add_argument("--bounds", metavar="FILE",
                    help="read the bounds (--bound's, e.g. aircraft_scenarios/baselines/"
                    "bounds.json) instead of computing them")  # fmt: skip
    ap.add_argument("--bounds-json", metavar="FILE",
                    help="with --bound: write them for `washout-sim table --bounds`")  # fmt: skip
    ap.add_argument("--per-scenario", type=int, default=0, metavar="N",
                    help="also N local-search steps on each scenario alone")  # fmt: skip
    ap.add_argument("--preview", action="store_true",
                    help="the MPC knows the cues ahead (as replay --preview)")  # fmt: skip
    args = ap.parse_args(argv)
    params = MPC_PRESETS["mpc"]
    if args.params:
        data, text = load_toml(args.params)
        params = mpc_from_dict(data, file=args.params, text=text)
    lib = flights(args.cues)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        classical = {
            p: list(pool.map(_classical, [(sc, p) for sc in lib])) for p in (*CLASSICAL, NO_MOTION)
        }
        if args.tune:
            params = tune(pool, lib, classical, params, args.tune, args.preview)
        if args.refine:
            params = refine(pool, lib, classical, params, args.refine, args.preview)
        if args.tune or args.refine:
            print(_toml(params))
        mpc = evaluate(pool, lib, params, args.preview)
        oracle = (
            per_scenario(pool, lib, classical, params, args.per_scenario, args.preview)
            if args.per_scenario
            else ""
        )
    docs = [d for i in range(len(lib)) for d in (mpc[i], *(v[i] for v in classical.values()))]
    bnd, kind = None, args.bound_kind
    if args.bound:
        bnd = bounds(lib, classical, kind, args.jobs)
    elif args.bounds:
        from washout_sim.metrics.table import read_bounds

        kind, bnd = read_bounds(args.bounds)
    if bnd is not None and args.bounds_json:
        write_bounds(args.bounds_json, kind, bnd)
    print(format_runs_table(runs_table(docs, bnd), markdown=args.markdown))
    if args.figure:
        figure(lib, params, args.figure)
    print()
    lines, ok, _ = criteria(mpc, classical)
    print("\n".join(lines))
    if oracle:
        print()
        print(oracle)
    if bnd is not None:
        print()
        print(f"the {kind} bound")
        print(bound_report(mpc, classical, bnd))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
