"""Modified A* at size (issue 13, deliverable 5): the fast search returns the optimum of the same cost.

The default ``heuristic='cells'`` search (relaxed cell graph in compiled code,
corridor search of the heading lattice) is checked against the former
pure-Python searches on the same state graph: Dijkstra without a heuristic
(the reference) and A* with the Euclidean heuristic, over a random campaign of
maps, weights, turn limits, turn radii and start headings.  Times are printed
by ``scripts/bench_planning.py``; no timed assertions here.
"""

from __future__ import annotations

import math

import numpy as np

from uav_level3_planning.core.astar import (
    Grid,
    HazardZone,
    PlannerConfig,
    astar,
    cell_graph,
    circle_polygon,
    cost_to_go,
    dijkstra,
    hazard_field,
    path_cost,
    rasterize_polygons,
)


def _case(seed: int):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(8, 22))
    cell = 10.0
    grid = Grid((0.0, 0.0), cell, (n, int(rng.integers(8, 22))))
    size = np.array(grid.shape) * cell
    polys = [
        circle_polygon(rng.uniform(0, 1, 2) * size, float(rng.uniform(8, 30)), 6)
        for _ in range(int(rng.integers(0, 5)))
    ]
    zones = [
        HazardZone(tuple(rng.uniform(0, 1, 2) * size), float(rng.uniform(20, 80)), float(rng.uniform(0, 3)))
        for _ in range(3)
    ]
    blocked = rasterize_polygons(grid, polys)
    hazard = hazard_field(grid, zones)
    if rng.uniform() < 0.3:
        hazard = np.round(hazard)  # ties
    free = np.argwhere(~blocked)
    s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
    cfg = PlannerConfig(
        w_d=float(rng.uniform(0.5, 2.0)),
        w_h=float(rng.choice([0.0, rng.uniform(0, 3)])),
        w_m=float(rng.choice([0.0, rng.uniform(0, 20)])),
        min_turn_radius=float(rng.choice([0.0, 0.0, rng.uniform(0, 25)])),
        max_turn_deg=float(rng.choice([45, 90, 135])),
    )
    heading = None if rng.uniform() < 0.5 else float(rng.uniform(-math.pi, math.pi))
    return grid, blocked, hazard, grid.center(tuple(s)), grid.center(tuple(g)), cfg, heading


def test_fast_astar_cost_equals_the_reference_searches_on_random_maps() -> None:
    agree, failing, runs = 0, [], 120
    for seed in range(runs):
        grid, blk, haz, s, g, cfg, hd = _case(seed)
        kw = {"hazard": haz, "blocked": blk, "config": cfg, "start_heading": hd}
        fast = astar(grid, s, g, **kw)
        ref = dijkstra(grid, s, g, **kw)
        old = astar(grid, s, g, heuristic="euclid", **kw)
        assert fast.found == ref.found == old.found, seed
        if not ref.found:
            agree += 1
            continue
        tol = 1e-9 * max(1.0, ref.cost)
        # the fast path's reported cost is its path's true cost, and the path is a path of the lattice
        c, *_ = path_cost(grid, fast.cells, hazard=haz, config=cfg, start_heading=hd)
        assert abs(c - fast.cost) <= tol, seed
        assert not any(blk[cc] for cc in fast.cells), seed
        if abs(fast.cost - ref.cost) <= tol and abs(old.cost - ref.cost) <= tol:
            agree += 1
        else:
            failing.append((seed, fast.cost, ref.cost, old.cost))
    assert agree == runs, f"fast A* differs from Dijkstra on seeds {failing}"


def test_cell_graph_cost_to_go_is_a_lower_bound_of_the_lattice_cost() -> None:
    for seed in range(20):
        grid, blk, haz, s, g, cfg, hd = _case(1000 + seed)
        ctg = cost_to_go(grid, grid.cell_of(g), hazard=haz, blocked=blk, config=cfg)
        ref = dijkstra(grid, s, g, hazard=haz, blocked=blk, config=cfg, start_heading=hd)
        if ref.found:
            assert ctg[grid.cell_of(s)] <= ref.cost + 1e-9 * max(1.0, ref.cost)
        else:
            assert math.isinf(ctg[grid.cell_of(s)]) or not ref.found
    g0 = cell_graph(Grid((0.0, 0.0), 1.0, (3, 3)))
    assert g0.shape == (9, 9)
    assert abs(g0[4, 8] - math.sqrt(2.0)) < 1e-12  # centre -> corner, w_d = 1, no hazard


def test_fast_astar_reports_an_enclosed_goal_without_searching() -> None:
    grid = Grid((0.0, 0.0), 1.0, (30, 30))
    blk = np.zeros(grid.shape, dtype=bool)
    blk[10:20, 10] = blk[10:20, 19] = blk[10, 10:20] = blk[19, 10:20] = True
    res = astar(grid, (2.5, 2.5), (15.5, 15.5), blocked=blk, config=PlannerConfig(w_m=2.0))
    assert not res.found and res.expanded == 0 and "unreachable" in res.reason
