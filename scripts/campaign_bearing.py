#!/usr/bin/env python3
"""Random campaigns of the bearing-only circular formation (seed 002, issue 13): pass-rate tables.

Draws ``--runs`` scenarios with :func:`bearing_circular.random_scenario` over the whole claim
space (n 2..20, rho 0.5..5, wind 0..4 m/s from any direction, a target at 0..3 m/s on a
random straight, circular or waypoint path, one removal and one addition), flies each with
:func:`bearing_circular.run_scenario` (unicycle or JSBSim MAV, no ROS) and judges it with
:func:`bearing_circular.evaluate` (unicycle: radius within 2 % of 2V/(pi k), gaps within 2 deg of
360/n on the last 60 s; MAV: 10 % and 10 % of 360/n).  Prints a pass-rate table by team size and
by target motion, and every failing seed with its scenario (rerun one with
``scripts/experiments/bearing_circular.py run --random SEED [--model mav]``).

Usage::

    python scripts/campaign_bearing.py --model unicycle --runs 50 [--workers 2] [--json out.json]
    python scripts/campaign_bearing.py --model mav --runs 50 --workers 2
    python scripts/campaign_bearing.py --quick      # the suite's smoke run: a few short scenarios

Workers run under ``nice`` (os.nice(10)); at most 2 (the machine has two cores for everyone).
Exit code 0 when the campaign ran; 1 with ``--require RATE`` and a pass rate below it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

_EXPERIMENTS = Path(__file__).resolve().parent / "experiments"
if str(_EXPERIMENTS) not in sys.path:
    sys.path.insert(0, str(_EXPERIMENTS))

import bearing_circular as exp  # noqa: E402

MAX_WORKERS = 2


def _init_worker() -> None:
    try:
        os.nice(10)
    except OSError:
        pass


def run_one(args: tuple[int, str, dict[str, Any]]) -> dict[str, Any]:
    """One campaign run (picklable for the pool): the scenario, its verdict, or the error."""
    seed, model, overrides = args
    spec = exp.random_scenario(seed, model, exp.Ranges(**overrides.pop("ranges", {})), **overrides)
    row: dict[str, Any] = {"seed": seed, "scenario": exp.describe(spec), "n": spec.n, "target": spec.target.kind}
    try:
        row.update(exp.evaluate(exp.run_scenario(spec)))
    except Exception as exc:  # a crash is a failure with its reason, never a silent drop
        row.update(passed=False, error=f"{type(exc).__name__}: {exc}")
    return row


def campaign(
    model: str,
    seeds: Sequence[int],
    workers: int = 1,
    overrides: dict[str, Any] | None = None,
    progress: Any = None,
) -> list[dict[str, Any]]:
    """Run the seeds (a process pool of at most MAX_WORKERS under nice); rows in seed order."""
    jobs = [(s, model, dict(overrides or {})) for s in seeds]
    workers = max(1, min(int(workers), MAX_WORKERS))
    if workers == 1:
        _init_worker() if os.environ.get("CAMPAIGN_NICE") else None
        rows = []
        for j in jobs:
            rows.append(run_one(j))
            if progress is not None:
                progress(rows[-1])
        return rows
    rows = []
    with ProcessPoolExecutor(max_workers=workers, initializer=_init_worker) as pool:
        for row in pool.map(run_one, jobs):
            rows.append(row)
            if progress is not None:
                progress(row)
    return rows


def _bucket(n: int) -> str:
    return "2-4" if n <= 4 else "5-9" if n <= 9 else "10-14" if n <= 14 else "15-20"


def table(rows: list[dict[str, Any]], model: str) -> str:
    """Markdown pass-rate table (all, by team size, by target motion) and the failing seeds."""
    acc = exp.ACCEPT[model]
    tol = f"radius within {100 * acc['radius']:g} %, gaps within " + (
        f"{acc['gap_deg']:g} deg" if acc["gap_deg"] is not None else f"{100 * acc['gap_rel']:g} % of 360/n"
    )
    out = [
        f"{model}: {tol} (last {exp.JUDGE_WINDOW:g} s)",
        "",
        "| group | runs | passed | rate | worst radius % | worst gap deg |",
        "|---|---|---|---|---|---|",
    ]
    groups: dict[str, list[dict[str, Any]]] = {"all": rows}
    for r in rows:
        groups.setdefault(f"n {_bucket(r['n'])}", []).append(r)
    for r in rows:
        groups.setdefault(f"target {r['target']}", []).append(r)
    order = ["all"] + [f"n {b}" for b in ("2-4", "5-9", "10-14", "15-20")] + [f"target {k}" for k in exp.TARGET_KINDS]
    for g in order:
        rs = groups.get(g)
        if not rs:
            continue
        ok = sum(bool(r["passed"]) for r in rs)
        rad = max((r.get("max_radius_error_pct", math.inf) for r in rs), default=math.nan)
        gap = max((r.get("max_gap_error_deg", math.inf) for r in rs), default=math.nan)
        out.append(f"| {g} | {len(rs)} | {ok} | {100 * ok / len(rs):.0f} % | {rad:.2f} | {gap:.2f} |")
    fails = [r for r in rows if not r["passed"]]
    out += ["", f"failing seeds ({len(fails)}): " + (", ".join(str(r["seed"]) for r in fails) or "none")]
    for r in fails:
        why = r.get("error") or (
            f"radius {r.get('max_radius_error_pct', math.nan):.2f} %, gap {r.get('max_gap_error_deg', math.nan):.2f} deg"
            f" (tol {r.get('gap_tolerance_deg', math.nan):.2f}), settled {r.get('settled_s')}"
        )
        out.append(f"- seed {r['seed']}: {r['scenario']}: {why}")
    if model == "mav":
        iv = [r.get("interventions") or 0 for r in rows]
        seps = [r["min_separation_m"] for r in rows if r.get("min_separation_m") is not None]
        out.append(
            f"separation filter: {sum(iv)} interventions in all ({sum(1 for x in iv if x)} runs with any); "
            f"smallest separation {min(seps) if seps else math.nan:.1f} m"
        )
    return "\n".join(out)


QUICK = {"duration": 300.0, "ranges": {"n": (2, 6)}}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("--model", choices=exp.MODELS, default="unicycle")
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help=f"process pool size (at most {MAX_WORKERS})")
    ap.add_argument("--duration", type=float, help="simulated s per run (default: the scenario's sizing)")
    ap.add_argument("--target-velocity", choices=exp.TARGET_VELOCITY_SOURCES, default="fused")
    ap.add_argument("--json", type=Path, help="write the rows here")
    ap.add_argument("--require", type=float, help="exit 1 if the pass rate (0..1) is below this")
    ap.add_argument("--quick", action="store_true", help="3 short unicycle runs, n 2..6, 300 s (the suite's smoke run)")
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    overrides: dict[str, Any] = {"target_velocity": a.target_velocity}
    seeds = list(range(a.first_seed, a.first_seed + a.runs))
    model = a.model
    if a.quick:
        model, seeds = "unicycle", list(range(a.first_seed, a.first_seed + 3))
        overrides.update(QUICK, ranges=dict(QUICK["ranges"]))
    if a.duration is not None:
        overrides["duration"] = a.duration
    t0 = time.perf_counter()
    done: list[dict[str, Any]] = []

    def progress(row: dict[str, Any]) -> None:  # one line per run, and the rows so far on disk
        done.append(row)
        print(f"[{len(done)}/{len(seeds)}] seed {row['seed']}: {'pass' if row['passed'] else 'FAIL'} {row['scenario']} "
              f"radius {row.get('max_radius_error_pct', math.nan):.2f} % gap {row.get('max_gap_error_deg', math.nan):.2f} deg"
              f" {row.get('error', '')}", flush=True)  # fmt: skip
        if a.json:
            a.json.write_text(json.dumps(exp._jsonable({"model": model, "rows": done, "partial": True}), indent=1))

    rows = campaign(model, seeds, a.workers, overrides, progress if not a.quick else None)
    wall = time.perf_counter() - t0
    print(table(rows, model))
    try:
        load = os.getloadavg()
        load_s = f"load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}"
    except OSError:
        load_s = "load unknown"
    print(f"{len(rows)} runs in {wall:.0f} s wall with {min(a.workers, MAX_WORKERS)} worker(s); {load_s}")
    if a.json:
        a.json.write_text(json.dumps(exp._jsonable({"model": model, "rows": rows, "wall_s": wall}), indent=1) + "\n")
    rate = sum(bool(r["passed"]) for r in rows) / len(rows)
    return 1 if (a.require is not None and rate < a.require) else 0


if __name__ == "__main__":
    sys.exit(main())
