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
parameters, and prints the best set as TOML: how the ``mpc6`` preset was tuned.

Run from the checkout: ``.venv/bin/python scripts/mpc6_library.py [--cues CACHE.npz]
[--params FILE] [--bounds aircraft_scenarios/baselines/bounds.json | --bound
[--bound-kind joint|axes-apart] [--bounds-json FILE]] [--refine N] [--markdown] [--json OUT]
[--preview]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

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
            print(ml._toml(params, mpc6_to_dict))
        every = {
            "mpc6": evaluate(pool, lib, params, "mpc6", args.preview),
            "mpc": evaluate(pool, lib, MPC_PRESETS["mpc"], "mpc", args.preview),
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
