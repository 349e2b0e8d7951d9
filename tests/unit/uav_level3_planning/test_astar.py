"""Modified A* route planner (seed 000: distance + hazard + manoeuvrability; ARCHITECTURE.md §6.4).

Acceptance (issue "Level 3 agents"): on random grids with hazards the A*
path cost equals a Dijkstra reference on the same cost function, and the path
never enters a no-fly zone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra as csgraph_dijkstra

from uav_level3_planning.core.astar import (
    Grid,
    HazardZone,
    PlannerConfig,
    astar,
    circle_polygon,
    dijkstra,
    extract_waypoints,
    hazard_field,
    path_cost,
    polyline_flyable,
    rasterize_polygons,
    smooth_path,
)

CELL = 50.0
N = 28


def _random_map(seed: int):
    rng = np.random.default_rng(seed)
    grid = Grid((-200.0, 100.0), CELL, (N, N))
    x0, y0 = grid.origin
    size = N * CELL
    polys = []
    for _ in range(int(rng.integers(2, 6))):
        c = np.array([x0, y0]) + rng.uniform(0, size, 2)
        k = int(rng.integers(3, 8))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(60, 250) * rng.uniform(0.5, 1.0, k)
        polys.append(np.column_stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)]))
    polys.append(circle_polygon(np.array([x0, y0]) + rng.uniform(0, size, 2), float(rng.uniform(50, 150)), 12))
    zones = [
        HazardZone(
            tuple(np.array([x0, y0]) + rng.uniform(0, size, 2)),
            float(rng.uniform(150, 500)),
            float(rng.uniform(0.5, 3)),
        )
        for _ in range(4)
    ]
    blocked = rasterize_polygons(grid, polys)
    hazard = hazard_field(grid, zones)
    free = np.argwhere(~blocked)
    s, g = free[rng.integers(len(free))], free[rng.integers(len(free))]
    heading = float(rng.uniform(-math.pi, math.pi))
    return grid, polys, blocked, hazard, grid.center(tuple(s)), grid.center(tuple(g)), heading


# --- independent geometry for "never enters a no-fly zone" -------------------------------------------------------


def _inside(pt, poly) -> bool:
    x, y = pt
    inside = False
    n = len(poly)
    for k in range(n):
        (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _segments_cross(p, q, a, b) -> bool:
    def orient(u, v, w):
        return (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])

    d1, d2, d3, d4 = orient(a, b, p), orient(a, b, q), orient(p, q, a), orient(p, q, b)
    return (d1 * d2 <= 0) and (d3 * d4 <= 0)


def _polyline_enters(points, poly) -> bool:
    if any(_inside(p, poly) for p in points):
        return True
    n = len(poly)
    return any(
        _segments_cross(p, q, poly[k], poly[(k + 1) % n])
        for p, q in zip(points, points[1:], strict=False)
        for k in range(n)
    )


CONFIGS = (
    PlannerConfig(w_d=1.0, w_h=2.0, w_m=0.0, min_turn_radius=0.0, max_turn_deg=135),
    PlannerConfig(w_d=1.0, w_h=2.0, w_m=20.0, min_turn_radius=60.0, max_turn_deg=90),
    PlannerConfig(w_d=1.0, w_h=1.0, w_m=10.0, min_turn_radius=150.0, max_turn_deg=135),
    PlannerConfig(w_d=1.0, w_h=1.0, w_m=5.0, min_turn_radius=100.0, max_turn_deg=45),
)


def test_astar_equals_dijkstra_and_never_enters_a_no_fly_zone() -> None:
    found = 0
    for seed in range(15):
        grid, polys, blocked, hazard, start, goal, heading = _random_map(seed)
        for cfg in CONFIGS:
            kw = dict(hazard=hazard, blocked=blocked, config=cfg, start_heading=heading)
            a = astar(grid, start, goal, **kw)
            d = dijkstra(grid, start, goal, **kw)
            assert a.found == d.found, (seed, cfg)
            if not a.found:
                continue
            found += 1
            assert a.cost == pytest.approx(d.cost, rel=1e-9, abs=1e-9), (seed, cfg)
            assert a.expanded <= d.expanded
            # the reported cost is the stated cost function of the returned cells
            cost, dist, exposure, turn = path_cost(grid, a.cells, hazard=hazard, config=cfg, start_heading=heading)
            assert cost == pytest.approx(a.cost, rel=1e-12)
            assert cost == pytest.approx(cfg.w_d * dist + cfg.w_h * exposure + cfg.w_m * turn)
            # never in a no-fly cell, and the continuous polyline never touches a no-fly polygon
            assert not any(blocked[c] for c in a.cells)
            assert not any(_polyline_enters(a.points, p) for p in polys), (seed, cfg)
            # flyable with the vehicle's turn radius (the lattice rule checked on the geometry)
            h0 = round(heading / (math.pi / 4)) * math.pi / 4
            assert polyline_flyable(np.array(a.points), cfg.min_turn_radius, cfg.max_turn_deg, start_heading=h0)
            assert a.cells[0] == grid.cell_of(start) and a.cells[-1] == grid.cell_of(goal)
    assert found >= 50


def _csgraph_reference(grid: Grid, blocked, hazard, start, goal, w_d: float, w_h: float) -> float:
    """Independent 8-connected cell graph (no heading state), same edge cost, solved by scipy."""
    nx, ny = grid.shape
    rows, cols, w = [], [], []
    for i in range(nx):
        for j in range(ny):
            if blocked[i, j]:
                continue
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if (di, dj) == (0, 0) or not (0 <= a < nx and 0 <= b < ny) or blocked[a, b]:
                        continue
                    if di and dj and (blocked[a, j] or blocked[i, b]):
                        continue
                    length = grid.cell * math.hypot(di, dj)
                    rows.append(i * ny + j)
                    cols.append(a * ny + b)
                    w.append(w_d * length + w_h * length * 0.5 * (hazard[i, j] + hazard[a, b]))
    graph = coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    si, sj = grid.cell_of(start)
    gi, gj = grid.cell_of(goal)
    return float(csgraph_dijkstra(graph, indices=si * ny + sj)[gi * ny + gj])


def test_astar_matches_an_independent_graph_dijkstra_without_turn_limits() -> None:
    for seed in range(6):
        grid, _, blocked, hazard, start, goal, _ = _random_map(100 + seed)
        cfg = PlannerConfig(w_d=1.0, w_h=3.0, w_m=0.0, min_turn_radius=0.0, max_turn_deg=135)
        ref = _csgraph_reference(grid, blocked, hazard, start, goal, cfg.w_d, cfg.w_h)
        res = astar(grid, start, goal, hazard=hazard, blocked=blocked, config=cfg)
        if math.isinf(ref):
            assert not res.found
        else:
            assert res.cost == pytest.approx(ref, rel=1e-9)


def test_hazard_weight_steers_around_a_threat() -> None:
    grid = Grid((0.0, 0.0), 25.0, (40, 20))
    hazard = hazard_field(grid, [HazardZone((500.0, 250.0), 200.0, 5.0)])
    start, goal = (12.5, 262.5), (987.5, 262.5)
    straight = astar(grid, start, goal, hazard=hazard, config=PlannerConfig(w_h=0.0))
    careful = astar(grid, start, goal, hazard=hazard, config=PlannerConfig(w_h=1.0))
    assert straight.distance == pytest.approx(975.0)
    assert careful.hazard_exposure < 0.2 * straight.hazard_exposure
    assert careful.distance > straight.distance


def test_turn_radius_forces_a_wide_turn_and_penalty_reduces_turning() -> None:
    grid = Grid((0.0, 0.0), 50.0, (30, 30))
    start, goal = (725.0, 725.0), (525.0, 725.0)  # goal 200 m behind a vehicle heading east
    tight = astar(grid, start, goal, start_heading=0.0, config=PlannerConfig(max_turn_deg=135))
    wide = astar(grid, start, goal, start_heading=0.0, config=PlannerConfig(min_turn_radius=200.0, max_turn_deg=90))
    assert tight.found and wide.found
    assert not polyline_flyable(np.array(tight.points), 200.0, 90.0, start_heading=0.0)
    assert polyline_flyable(np.array(wide.points), 200.0, 90.0, start_heading=0.0)
    assert wide.distance > tight.distance
    # the manoeuvre weight trades distance for less total turning
    free = astar(grid, (75.0, 75.0), (1275.0, 675.0), config=PlannerConfig(w_m=0.0))
    smooth = astar(grid, (75.0, 75.0), (1275.0, 675.0), config=PlannerConfig(w_m=200.0))
    assert smooth.turn_angle <= free.turn_angle
    assert smooth.distance == pytest.approx(free.distance)


def test_unreachable_goal_is_reported() -> None:
    grid = Grid((0.0, 0.0), 10.0, (20, 20))
    wall = [np.array([[95.0, -5.0], [105.0, -5.0], [105.0, 205.0], [95.0, 205.0]])]
    blocked = rasterize_polygons(grid, wall)
    res = astar(grid, (15.0, 15.0), (185.0, 15.0), blocked=blocked)
    assert not res.found and "unreachable" in res.reason
    assert not dijkstra(grid, (15.0, 15.0), (185.0, 15.0), blocked=blocked).found


def test_rasterisation_is_conservative() -> None:
    rng = np.random.default_rng(3)
    grid = Grid((0.0, 0.0), 20.0, (50, 50))
    poly = np.array([[130.0, 110.0], [610.0, 230.0], [420.0, 700.0], [300.0, 390.0], [160.0, 520.0]])
    for margin in (0.0, 15.0):
        blocked = rasterize_polygons(grid, [poly], margin=margin)
        # every point inside the polygon lies in a blocked cell
        pts = rng.uniform(0, 1000, (4000, 2))
        for p in pts[[_inside(p, poly) for p in pts]]:
            assert blocked[grid.cell_of(p)]
        # no point of a free cell (grown by the margin) is inside the polygon
        X, Y = grid.centers()
        fx, fy = X[~blocked], Y[~blocked]
        for u in (-1.0, 0.0, 1.0):
            for v in (-1.0, 0.0, 1.0):
                off = 0.5 * grid.cell + margin
                assert not any(_inside((x + u * off, y + v * off), poly) for x, y in zip(fx, fy, strict=True))
        # and the polygon is no more than one (grown) cell thicker
        assert blocked.sum() * grid.cell**2 < 2.0 * 0.5 * abs(
            np.dot(poly[:, 0], np.roll(poly[:, 1], 1)) - np.dot(poly[:, 1], np.roll(poly[:, 0], 1))
        )


def test_waypoints_and_smoothing_keep_constraints() -> None:
    for seed in range(5):
        grid, polys, blocked, hazard, start, goal, heading = _random_map(200 + seed)
        cfg = PlannerConfig(w_d=1.0, w_h=1.0, w_m=5.0, min_turn_radius=80.0, max_turn_deg=90)
        h0 = round(heading / (math.pi / 4)) * math.pi / 4
        res = astar(grid, start, goal, hazard=hazard, blocked=blocked, config=cfg, start_heading=heading)
        if not res.found:
            continue
        wps = extract_waypoints(res)
        assert wps[0] == res.points[0] and wps[-1] == res.points[-1]
        assert len(wps) <= len(res.points)
        sm = smooth_path(grid, wps, blocked=blocked, hazard=hazard, config=cfg, start_heading=h0)
        assert sm[0] == pytest.approx(wps[0]) and sm[-1] == pytest.approx(wps[-1])
        assert polyline_flyable(np.array(sm), cfg.min_turn_radius, cfg.max_turn_deg, start_heading=h0)
        assert not any(_polyline_enters(sm, p) for p in polys)
        length = sum(math.dist(p, q) for p, q in zip(sm, sm[1:], strict=False))
        assert length <= res.distance + 1e-6


def test_invalid_inputs_raise_value_errors() -> None:
    grid = Grid((0.0, 0.0), 10.0, (10, 10))
    blocked = np.zeros(grid.shape, dtype=bool)
    blocked[0, 0] = True
    with pytest.raises(ValueError, match="no-fly"):
        astar(grid, (5.0, 5.0), (55.0, 55.0), blocked=blocked)
    with pytest.raises(ValueError, match="no-fly"):
        astar(grid, (55.0, 55.0), (5.0, 5.0), blocked=blocked)
    with pytest.raises(ValueError, match="outside the grid"):
        astar(grid, (-5.0, 5.0), (55.0, 55.0))
    with pytest.raises(ValueError, match="grid shape"):
        astar(grid, (15.0, 15.0), (55.0, 55.0), hazard=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=">= 0"):
        astar(grid, (15.0, 15.0), (55.0, 55.0), hazard=-np.ones(grid.shape))
    with pytest.raises(ValueError, match="max_turn_deg"):
        PlannerConfig(max_turn_deg=60)
    with pytest.raises(ValueError, match="w_d"):
        PlannerConfig(w_d=0.0)
    with pytest.raises(ValueError, match="min_turn_radius"):
        PlannerConfig(min_turn_radius=-1.0)
    with pytest.raises(ValueError, match="cell size"):
        Grid((0.0, 0.0), 0.0, (10, 10))
    with pytest.raises(ValueError, match="polygon"):
        rasterize_polygons(grid, [np.zeros((2, 2))])
    with pytest.raises(ValueError, match="start_heading"):
        astar(grid, (15.0, 15.0), (55.0, 55.0), start_heading=math.nan)
