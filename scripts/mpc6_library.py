"""The coupled MPC (``mpc6``) beside the decoupled one and the classical presets (issue 31).

Flies the library once (or reads ``--cues``), then scores in the same run: the coupled MPC
(``--params FILE.toml``, default the ``mpc6`` preset), the decoupled ``mpc`` preset,
``paper``, ``simona`` and the motionless drive; prints the ``washout-sim table`` (with
``--bound``: computed, by default the joint bound of :mod:`washout_sim.cueing.mpc.joint_bound`,
``--bound-kind axes-apart`` the earlier one, ``--bounds-json FILE`` writes it; or read with
``--bounds FILE``: the ideal-drive bound and the share of paper's distance to it closed),
then the issue's targets, each with its number, under both threshold sets:

1. ``mpc6`` scores lower than the better classical preset in every scenario;
2. its library ratio to paper is <= 0.70 and lower than ``mpc``'s;
3. it closes >= 50 % of paper's distance to the bound over the library, >= 25 % in each
   scenario (with ``--bound`` or ``--bounds``);
4. its false and missing cue time is not above ``mpc``'s; its failed solves and limiter
   interventions are printed beside.

``--refine N`` first runs ``N`` steps of the decoupled script's seeded local search
(:func:`mpc_library.refine`, its perturbations and penalties) on the coupled MPC's
parameters, and prints the best set as TOML. ``--search N`` runs ``N`` steps of this
script's own (:func:`search`, seed ``--seed``): each step moves one to four parameters of
:data:`SPACE` (the weights, reference time constants, tilt limits, ``margin``, the horizon
and the trust region), kept when :func:`objective` is lower: the library ratio plus
penalties for every target that holds today (each scenario won under both threshold sets,
a library ratio below the decoupled ``mpc`` preset's under both, no failed solve, no
limiter intervention, peak stroke use <= 100 %) and for false and missing cue time above
the ``mpc`` preset's (target 4), the best set printed as TOML: how the ``mpc6`` preset
was tuned (its comment in :mod:`washout_sim.cueing.mpc.coupled_params`). Both write each
step to stderr.

Run from the checkout: ``.venv/bin/python scripts/mpc6_library.py [--cues CACHE.npz]
[--params FILE] [--bounds aircraft_scenarios/baselines/bounds.json | --bound
[--bound-kind joint|axes-apart] [--bounds-json FILE]] [--refine N] [--search N [--seed S]]
[--markdown] [--json OUT] [--preview]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import mpc_library as ml  # noqa: E402

from washout_sim.cueing.mpc import MPC_PRESETS  # noqa: E402
from washout_sim.cueing.mpc.coupled_params import (  # noqa: E402
    MPC6_PRESETS,
    mpc6_from_dict,
    mpc6_to_dict,
)
from washout_sim.infra.toml_reader import load_toml  # noqa: E402
from washout_sim.metrics.score import library_ratio, score_name, shares_closed  # noqa: E402
from washout_sim.metrics.table import format_runs_table, runs_table  # noqa: E402
from washout_sim.platform import load_platform  # noqa: E402
from washout_sim.tune.mpc_library import CLASSICAL, NO_MOTION, mpc_doc  # noqa: E402

THRESHOLDS = ("design", "measured")

_WEIGHTS = {
    ("surge", "sway", "heave"): ("error", "raw_error", "position", "velocity", "input"),
    ("roll", "pitch", "yaw"): ("error", "raw_error", "angle", "rate", "input"),
}


def _space() -> tuple[tuple[str, str, tuple[float, float] | None], ...]:
    out: list[tuple[str, str, tuple[float, float] | None]] = []
    for dofs, weights in _WEIGHTS.items():
        for dof in dofs:
            out += [(f"{dof}.weight_{w}", "log", None) for w in weights]
            out.append((f"{dof}.reference_tau_s", "lin", (0.2, 10.0)))
    return (
        *out,
        ("tilt.rate_limit_deg_s", "lin", (0.5, 3.0)),  # <= 3 deg/s: below the rotation threshold
        ("tilt.max_deg", "lin", (5.0, 30.0)),
        ("tilt.weight_input", "log", None),
        ("margin", "lin", (0.15, 0.4)),
        ("horizon_s", "lin", (1.5, 4.0)),
        ("trust_m", "log", (0.001, 0.2)),
        ("trust_deg", "log", (0.05, 10.0)),
    )


#: What ``--search`` moves: ``(path, kind, range)``; ``log``: times ``exp(N(0, sigma))`` (a
#: zero stays zero), clipped into the range if one is given; ``lin``: plus
#: ``N(0, sigma / 4)`` of the range, clipped into it. The shares stay as they are (with the
#: legs bounding the workspace a share only rescales its DOF's cost and input bound).
SPACE = _space()


def _doc(args) -> dict:
    sc, params, label, preview = args
    d = mpc_doc(sc, params, load_platform("default"), preview=preview)
    d["washout"] = label
    d["algorithm"] = params.algorithm
    return d


def evaluate(pool, lib, params, label: str, preview: bool = False) -> list[dict]:
    """The metrics documents of ``params`` over the library, labelled ``label``
    (``preview``: knowing the cues ahead, as ``replay --preview``)."""
    return list(pool.map(_doc, [(sc, params, label, preview) for sc in lib]))


def _score(doc: dict, ts: str) -> float:
    v = doc["metrics"][score_name(ts)]["value"]
    return math.nan if v is None else float(v)


def closed(docs: list[dict], paper: dict, bounds: dict, ts: str) -> dict[str, float]:
    """Per scenario the share of paper's distance to the bound closed, and ``library``:
    their mean."""
    sh = shares_closed(docs, paper, bounds, thresholds=ts)
    return {**sh, "library": sum(sh.values()) / len(sh)}


def _cue_time(docs: list[dict]) -> float:
    total = 0.0
    for d in docs:
        m = d["metrics"]
        for k, v in m.items():
            if (
                k in ("overall.perceived.false_cue_time_s", "overall.perceived.missing_cue_time_s")
                and v["value"]
            ):
                total += float(v["value"])
    return total


def _get(params, path: str) -> float:
    obj = params
    for part in path.split("."):
        obj = getattr(obj, part)
    return float(obj)


def _set(params, path: str, value: float):
    """``params`` with ``path`` (``key`` or ``table.key``) set to ``value`` (checked)."""
    table, _, key = path.rpartition(".")
    if not table:
        return replace(params, **{key: value})
    return replace(params, **{table: replace(getattr(params, table), **{key: value})})


def perturb(params, rng: np.random.Generator, sigma: float):
    """``params`` with one to four parameters of :data:`SPACE` moved (``sigma``: the step),
    and the moves as ``path=value`` strings. Raises ``ConfigError`` for an invalid set."""
    k = int(rng.integers(1, 5))
    moved = []
    for i in rng.choice(len(SPACE), size=k, replace=False):
        path, kind, bounds = SPACE[i]
        v = _get(params, path)
        if kind == "log":
            if v <= 0.0:
                continue
            nv = v * math.exp(rng.normal(0.0, sigma))
            if bounds:
                nv = min(bounds[1], max(bounds[0], nv))
        else:
            lo, hi = bounds
            nv = min(hi, max(lo, v + rng.normal(0.0, sigma / 4.0) * (hi - lo)))
        params = _set(params, path, float(nv))
        moved.append(f"{path}={nv:.4g}")
    return params, moved


#: --search's penalty per second of false and missing cue time above the mpc preset's
#: (0.05: the 8.3 s of the earlier preset weighed as 0.42 of library ratio)
CUE_PENALTY = 0.05


def objective(docs: list[dict], mpc: list[dict], classical: dict[str, list[dict]]) -> float:
    """What ``--search`` minimises: the library ratio (design thresholds) plus penalties for
    every held target it would break (module docstring) and for false and missing cue time
    above the decoupled ``mpc`` preset's ``mpc`` documents (:data:`CUE_PENALTY` per s)."""
    paper = {d["scenario"]: d for d in classical["paper"]}
    v = library_ratio(docs, paper)
    v += CUE_PENALTY * max(0.0, _cue_time(docs) - _cue_time(mpc))
    for ts in THRESHOLDS:
        best = [
            min(_score(d, ts) for d in row)
            for row in zip(*(classical[k] for k in CLASSICAL), strict=True)
        ]
        v += 0.2 * sum(not _score(d, ts) < b for d, b in zip(docs, best, strict=True))
        gap = library_ratio(docs, paper, thresholds=ts) - library_ratio(mpc, paper, thresholds=ts)
        v += 5.0 * max(0.0, gap + 0.002)
    m = [d["metrics"] for d in docs]
    v += 0.2 * sum(d["solve_failures"] for d in docs)
    v += 0.2 * sum(x["limiter.interventions"]["value"] for x in m)
    v += 10.0 * max(0.0, max(x["stroke.peak_use_pct"]["value"] for x in m) - 100.0)
    return v


def search(pool, lib, classical, mpc: list[dict], base, n: int, preview: bool, seed: int):
    """A seeded (1+1) search from ``base``: :func:`perturb` the best set, keep it when
    :func:`objective` is lower (the step grows by 1.3 then, up to 1, and shrinks by 0.95
    otherwise, down to 0.1; an invalid set is skipped); returns the best set."""
    from washout_sim.infra.config_error import ConfigError

    rng = np.random.default_rng(seed)

    def value(p) -> float:
        return objective(evaluate(pool, lib, p, "mpc6", preview), mpc, classical)

    best, best_v, sigma = base, value(base), 0.5
    print(f"search start: {best_v:.4f}", file=sys.stderr)
    for i in range(n):
        try:
            cand, moved = perturb(best, rng, sigma)
            v = value(cand)
        except ConfigError as e:
            print(f"search {i}: invalid ({e})", file=sys.stderr)
            continue
        if v < best_v:
            best, best_v = cand, v
            sigma = min(1.0, sigma * 1.3)
        else:
            sigma = max(0.1, sigma * 0.95)
        print(f"search {i}: {v:.4f} (best {best_v:.4f}) {' '.join(moved)}", file=sys.stderr)
    return best


def targets(every: dict[str, list[dict]], bnd) -> list[str]:
    """The issue's targets as lines, each with its number."""
    paper = {d["scenario"]: d for d in every["paper"]}
    lines = []
    for ts in THRESHOLDS:
        lib = {k: library_ratio(v, paper, thresholds=ts) for k, v in every.items()}
        best = min(CLASSICAL, key=lambda k: lib[k])
        wins = []
        for a, b, c in zip(every["mpc6"], *(every[k] for k in CLASSICAL), strict=True):
            s6 = _score(a, ts)
            sc = min(_score(b, ts), _score(c, ts))
            wins.append((a["scenario"], s6 < sc, s6, sc))
        n = sum(w for _, w, _, _ in wins)
        lost = ", ".join(f"{s} {x:.3f} vs {y:.3f}" for s, w, x, y in wins if not w)
        lines.append(
            f"[{ts}] 1. wins {n}/7 vs the better classical preset"
            + (f" (lost: {lost})" if lost else "")
        )
        lines.append(
            f"[{ts}] 2. library ratio mpc6 {lib['mpc6']:.3f} (target <= 0.70), mpc "
            f"{lib['mpc']:.3f}, {best} {lib[best]:.3f}, no motion {lib[NO_MOTION]:.3f}"
        )
        if bnd is not None:
            b = {s: v[ts] for s, v in bnd.items()}
            for k in ("mpc6", "mpc"):
                sh = closed(every[k], paper, b, ts)
                per = ", ".join(f"{s} {100 * v:.0f} %" for s, v in sh.items() if s != "library")
                lines.append(f"[{ts}] 3. {k} closes {100 * sh['library']:.0f} % ({per})")
    lines.append(
        f"4. false + missing cue time: mpc6 {_cue_time(every['mpc6']):.1f} s, "
        f"mpc {_cue_time(every['mpc']):.1f} s; failed solves mpc6 "
        f"{sum(d['solve_failures'] for d in every['mpc6'])}, mpc "
        f"{sum(d['solve_failures'] for d in every['mpc'])}"
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", help="mpc6 parameter file (TOML); default the mpc6 preset")
    ap.add_argument("--cues", help="keep the flown cues in this .npz (read it if it exists)")
    ap.add_argument("--bounds", metavar="FILE", help="the ideal-drive bounds (bounds.json)")
    ap.add_argument("--bound", action="store_true", help="compute the ideal-drive bounds")
    ap.add_argument("--bound-kind", choices=("joint", "axes-apart"), default="joint",
                    help="with --bound: which bound (default joint)")  # fmt: skip
    ap.add_argument("--bounds-json", metavar="FILE", help="with --bound: write them here")
    ap.add_argument("--refine", type=int, default=0, metavar="N", help="N local-search steps")
    ap.add_argument("--search", type=int, default=0, metavar="N",
                    help="N steps of this script's search (cue time vs mpc's)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=1, help="--search's seed (default 1)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", metavar="OUT", help="write every document (for the tests)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--preview", action="store_true",
                    help="both MPCs know the cues ahead (as replay --preview)")  # fmt: skip
    args = ap.parse_args(argv)
    params = MPC6_PRESETS["mpc6"]
    if args.params:
        data, text = load_toml(args.params)
        params = mpc6_from_dict(data, file=args.params, text=text)
    lib = ml.flights(args.cues)
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        classical = {
            p: list(pool.map(ml._classical, [(sc, p) for sc in lib]))
            for p in (*CLASSICAL, NO_MOTION)
        }
        if args.refine:
            ml.evaluate = lambda pool_, lib_, p, preview=False: evaluate(
                pool_, lib_, p, "mpc", preview
            )
            params = ml.refine(pool, lib, classical, params, args.refine, args.preview)
        mpc = evaluate(pool, lib, MPC_PRESETS["mpc"], "mpc", args.preview)
        if args.search:
            params = search(pool, lib, classical, mpc, params, args.search, args.preview, args.seed)
        if args.refine or args.search:
            print(ml._toml(params, mpc6_to_dict))
        every = {
            "mpc6": evaluate(pool, lib, params, "mpc6", args.preview),
            "mpc": mpc,
            **classical,
        }
    bnd, kind = None, args.bound_kind
    if args.bound:
        bnd = ml.bounds(lib, classical, kind, args.jobs)
        if args.bounds_json:
            ml.write_bounds(args.bounds_json, kind, bnd)
    elif args.bounds:
        from washout_sim.metrics.table import read_bounds

        kind, bnd = read_bounds(args.bounds)
    docs = [d for i in range(len(lib)) for d in (v[i] for v in every.values())]
    print(format_runs_table(runs_table(docs, bnd), markdown=args.markdown))
    print()
    if bnd is not None:
        print(f"the {kind} bound")
    print("\n".join(targets(every, bnd)))
    if args.json:
        Path(args.json).write_text(json.dumps(every, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
