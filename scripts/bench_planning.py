#!/usr/bin/env python3
"""Benchmark of the level-3 planners (issue 13, deliverable 5): prints CPU seconds, no assertions.

* Modified A* (``uav_level3_planning.core.astar``) on N x N grids with
  hazard cones and no-fly polygons, corner to corner, default costs plus a
  turn penalty (the mission planner's configuration, ``w_m > 0``).
* The polished auction (``uav_level3_planning.core.auction``) for V vehicles
  x T tasks, and the exact MILP reference (``core.assignment_milp``) on the
  small sizes.

Each case is run ``--runs`` times; the table shows min / median CPU seconds
(``time.process_time``: this process only) and the wall time, and the machine
load (``os.getloadavg``) is printed with it: on a shared 2-core machine wall
times are distorted by the others' load, CPU times much less.

    python scripts/bench_planning.py            # 500, 1000, 2000 grids; 20x100 auction
    python scripts/bench_planning.py --quick    # 200 and 500 grids, 10x40 auction
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("uav_level3_planning",):
    sys.path.insert(0, str(_ROOT / _pkg))

from uav_level3_planning.core import astar as A  # noqa: E402


def _timed(fn, runs: int) -> tuple[list[float], list[float], object]:
    cpu, wall, out = [], [], None
    for _ in range(runs):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return cpu, wall, out


def grid_case(n: int, seed: int = 0, cell: float = 10.0):
    """An n x n map (cell 10 m): 12 hazard cones and 10 random no-fly polygons, start and goal in opposite corners."""
    rng = np.random.default_rng(seed)
    grid = A.Grid((0.0, 0.0), cell, (n, n))
    size = n * cell
    zones = [
        A.HazardZone(
            tuple(rng.uniform(0.1, 0.9, 2) * size), float(rng.uniform(0.05, 0.2) * size), float(rng.uniform(0.5, 3))
        )
        for _ in range(12)
    ]
    polys = []
    for _ in range(10):
        c = rng.uniform(0.15, 0.85, 2) * size
        k = int(rng.integers(3, 8))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(0.03, 0.1) * size * rng.uniform(0.5, 1.0, k)
        polys.append(np.column_stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)]))
    return grid, zones, polys, (0.5 * cell, 0.5 * cell), (size - 0.5 * cell, size - 0.5 * cell)


def bench_astar(sizes, runs: int, w_m: float) -> list[str]:
    rows = []
    for n in sizes:
        grid, zones, polys, s, g = grid_case(n)
        cfg = A.PlannerConfig(w_d=1.0, w_h=1.0, w_m=w_m)

        def full(grid=grid, polys=polys, zones=zones, s=s, g=g, cfg=cfg):
            blocked = A.rasterize_polygons(grid, polys)
            hazard = A.hazard_field(grid, zones)
            return A.astar(grid, s, g, hazard=hazard, blocked=blocked, config=cfg)

        cpu, wall, res = _timed(full, runs)
        rows.append(
            f"| A* {n}x{n}, w_m={w_m:g} (maps + search) | {min(cpu):.3f} | {statistics.median(cpu):.3f} | "
            f"{statistics.median(wall):.3f} | cost {res.cost:.1f}, {res.expanded} states expanded, {len(res.cells)} cells |"
        )
        print(rows[-1], flush=True)
    return rows


def auction_instance(nv: int, nt: int, seed: int = 1, box: float = 5000.0, endurance=(1500.0, 4000.0)):
    """nv heterogeneous vehicles (speed 15-30 m/s, capabilities, half return home), nt tasks in a box (m)."""
    from uav_level3_planning.core.auction import Task, Vehicle

    rng = np.random.default_rng(seed)
    caps = ("camera", "ir", "lidar")
    vehicles = [
        Vehicle(
            f"v{i}",
            tuple(rng.uniform(0, box, 2)),
            float(rng.uniform(15, 30)),
            {c for c in caps if rng.random() < 0.7},
            endurance=float(rng.uniform(*endurance)),
            home=tuple(rng.uniform(0, box, 2)) if rng.random() < 0.5 else None,
        )
        for i in range(nv)
    ]
    tasks = [
        Task(
            f"t{j}",
            tuple(rng.uniform(0, box, 2)),
            {c for c in caps if rng.random() < 0.2},
            float(rng.uniform(0, 60)),
            float(rng.choice([0.0, rng.uniform(0, 800)])),
        )
        for j in range(nt)
    ]
    return vehicles, tasks


def bench_auction(cases, runs: int, milp: bool) -> list[str]:
    from uav_level3_planning.core.assignment_milp import solve_milp
    from uav_level3_planning.core.auction import sequential_auction

    rows = []
    for nv, nt in cases:
        vehicles, tasks = auction_instance(nv, nt)
        cpu, wall, res = _timed(lambda v=vehicles, t=tasks: sequential_auction(v, t), runs)
        note = f"total cost {res.total_cost:.1f} s, {res.n_assigned}/{nt} tasks"
        rows.append(
            f"| polished auction {nv} x {nt} | {min(cpu):.3f} | {statistics.median(cpu):.3f} | "
            f"{statistics.median(wall):.3f} | {note} |"
        )
        print(rows[-1], flush=True)
    if milp:
        for seed in range(3):
            vehicles, tasks = auction_instance(8, 20, seed, box=3000.0, endurance=(120.0, 260.0))
            cpu, wall, ex = _timed(lambda v=vehicles, t=tasks: solve_milp(v, t), 1)
            a = sequential_auction(vehicles, tasks)
            rows.append(
                f"| MILP reference 8 x 20 (seed {seed}) | {min(cpu):.3f} | {statistics.median(cpu):.3f} | "
                f"{statistics.median(wall):.3f} | optimum {ex.total_cost:.1f} s ({ex.n_assigned} tasks); auction "
                f"{a.total_cost:.1f} s ({a.n_assigned} tasks), ratio {a.total_cost / ex.total_cost:.4f} |"
            )
            print(rows[-1], flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (CI)")
    ap.add_argument("--runs", type=int, default=3, help="runs per case (default 3)")
    ap.add_argument("--skip-auction", action="store_true")
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    sizes = (200, 500) if a.quick else (500, 1000, 2000)
    la = os.getloadavg()
    print(f"# bench_planning: {os.cpu_count()} CPUs, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, runs {a.runs}")
    print("| case | CPU s min | CPU s median | wall s median | result |")
    print("|---|---|---|---|---|")
    bench_astar(sizes, a.runs, 0.0)
    bench_astar(sizes, a.runs, 5.0)
    if not a.skip_auction:
        bench_auction(((10, 40),) if a.quick else ((8, 20), (20, 100)), a.runs, milp=not a.quick)
    la = os.getloadavg()
    print(f"# load average at the end {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
