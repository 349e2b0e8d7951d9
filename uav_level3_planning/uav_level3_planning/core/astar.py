"""Route planning by a modified A* on a grid with heading state (mission planning agent, level 3).

Seed 000: "a modified A* search algorithm, which attempts to minimize a
suitable cost function consisting of the weighted sum of distance, hazard and
maneuverability measures"; ARCHITECTURE.md §5 (mission_planning_agent) and
§6.4: cost = w_d·distance + w_h·hazard + w_m·turn penalty, respecting no-fly
zones and the vehicle's minimum turn radius.

Grid (ENU metres): cell ``(i, j)`` covers ``[x0 + i·c, x0 + (i+1)·c) ×
[y0 + j·c, y0 + (j+1)·c)``, ``i`` along x (east), ``j`` along y (north);
arrays over the grid have shape ``(nx, ny)`` and are indexed ``[i, j]``.
Paths join cell centres.

State lattice: a state is a cell, the heading of the last move (one of 8,
``h·45°`` counter-clockwise from east; "none" at a start without heading)
and the turn-radius bookkeeping below.  A move goes to one of the 8
neighbours; a diagonal move may not cut the corner of a blocked cell (both
orthogonal neighbours must be free, so the segment between the two centres
stays inside free cells).

Edge cost from cell a to b, length L (c or c·√2), heading change Δψ::

    w_d·L + w_h·L·(H_a + H_b)/2 + w_m·|Δψ|

(hazard density ``H`` >= 0 sampled at cell centres, integrated with the
trapezoid rule; ``|Δψ|`` in radians, a multiple of 45°).

Turn-radius discretisation.  The path is a polyline whose vertices are the
cell centres where the heading changes.  Flying a vertex with heading change
Δψ on an arc of radius R tangent to both segments needs a straight length
``T(Δψ) = R·tan(|Δψ|/2)`` on each side of the vertex.  So a polyline is
flyable with minimum turn radius R iff (i) every vertex turns by at most
``max_turn_deg`` (45°, 90° or 135°; 180° never) and (ii) every segment is at
least as long as the tangents of its two end vertices,
``len ≥ T(Δψ_prev) + T(Δψ_next)``.  The last segment needs ``T(Δψ_prev)``
before the goal.  The vehicle is assumed to reach the start flying straight
(along ``start_heading`` if given, else along its first move), so the first
segment needs ``T(Δψ_start) + T(Δψ_next)`` only if the path turns at the
start, and nothing otherwise.  The
search enforces exactly this with the state ``(last turn m in 45° steps,
straight steps k since it)``: a turn by m' is allowed iff ``k·L − T(m) ≥
T(m')``, and a state with ``k·L − T(m) ≥ T(max turn)`` is merged into one
"free" state, which keeps the graph finite.  :func:`polyline_flyable` checks
the same rule on any polyline (tests, smoothing).

Heuristic (what makes it fast at size).  A* uses the exact cost-to-go of
the *relaxed* problem: the cell graph (8-neighbour moves, no corner cutting,
edge cost ``w_d·L + w_h·L·(H_a + H_b)/2``, no heading, no turn penalty, no
turn limit), computed for every cell at once by one Dijkstra from the goal in
compiled code (:func:`cell_graph`, :func:`cost_to_go`;
``scipy.sparse.csgraph``; the cell graph is symmetric, so the distance from
the goal is the cost to it).  Every edge of the state graph is an edge of the
cell graph costing at least as much (the turn term is >= 0), so this ``h``
is admissible and consistent and A* still returns the optimum of the state
graph; it is exact wherever the optimum does not turn, so A* expands little
more than the optimal corridor (ties on ``f`` are broken towards the larger
``g``).  An unreachable goal is known before the search (``h = inf`` at the
start).  ``heuristic='euclid'`` keeps the former ``h = w_d·|p − goal|``
(pure-Python heap, about 20 µs a state: 15 s on 500 × 500 with hazards);
:func:`dijkstra` searches the same state graph without a heuristic, the
test reference.  ``scripts/bench_planning.py`` prints the times.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra as _csgraph_dijkstra

__all__ = [
    "Grid",
    "HazardZone",
    "PathResult",
    "PlannerConfig",
    "astar",
    "cell_graph",
    "circle_polygon",
    "cost_to_go",
    "dijkstra",
    "extract_waypoints",
    "hazard_field",
    "path_cost",
    "polyline_flyable",
    "rasterize_polygons",
    "segment_clear",
    "smooth_path",
]

Point = tuple[float, float]
Cell = tuple[int, int]

# Heading h -> unit step (di, dj); h = 0 east, counter-clockwise in 45° steps.
_STEPS: tuple[Cell, ...] = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))
_NO_HEADING = 8
# Tolerance on the turn-radius slack comparisons (m), so exact ties are allowed.
_SLACK_TOL = 1e-9


@dataclass(frozen=True)
class Grid:
    """A uniform grid over the mission area.

    Attributes:
        origin: (x0, y0), the south-west corner of cell (0, 0), m, ENU.
        cell: cell size, m (> 0).
        shape: (nx, ny) number of cells along x (east) and y (north).
    """

    origin: Point
    cell: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        try:
            x0, y0 = (float(v) for v in self.origin)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"grid origin must be (x0, y0) in m; got {self.origin!r}") from exc
        if not (math.isfinite(x0) and math.isfinite(y0)):
            raise ValueError(f"grid origin must be finite; got {self.origin!r}")
        cell = float(self.cell)
        if not (math.isfinite(cell) and cell > 0.0):
            raise ValueError(f"grid cell size must be finite and > 0 m; got {self.cell!r}")
        try:
            nx, ny = (int(v) for v in self.shape)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"grid shape must be (nx, ny); got {self.shape!r}") from exc
        if nx < 1 or ny < 1 or (nx, ny) != tuple(self.shape):
            raise ValueError(f"grid shape must be two positive integers; got {self.shape!r}")
        object.__setattr__(self, "origin", (x0, y0))
        object.__setattr__(self, "cell", cell)
        object.__setattr__(self, "shape", (nx, ny))

    @classmethod
    def covering(cls, xmin: float, ymin: float, xmax: float, ymax: float, cell: float) -> Grid:
        """The smallest grid of ``cell``-sized cells from (xmin, ymin) that covers the box up to (xmax, ymax)."""
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(f"empty box ({xmin}, {ymin}) - ({xmax}, {ymax})")
        nx = max(1, math.ceil((xmax - xmin) / cell - 1e-9))
        ny = max(1, math.ceil((ymax - ymin) / cell - 1e-9))
        return cls((xmin, ymin), cell, (nx, ny))

    def center(self, cell: Cell) -> Point:
        """World coordinates of a cell centre, m."""
        i, j = cell
        return (self.origin[0] + (i + 0.5) * self.cell, self.origin[1] + (j + 0.5) * self.cell)

    def contains(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.shape[0] and 0 <= cell[1] < self.shape[1]

    def cell_of(self, point: ArrayLike) -> Cell:
        """The cell containing ``point`` (ValueError outside the grid)."""
        x, y = (float(v) for v in np.asarray(point, dtype=float).reshape(-1)[:2])
        i = math.floor((x - self.origin[0]) / self.cell)
        j = math.floor((y - self.origin[1]) / self.cell)
        if not self.contains((i, j)):
            raise ValueError(f"point ({x:.1f}, {y:.1f}) is outside the grid {self}")
        return (i, j)

    def centers(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(X, Y) arrays of cell-centre coordinates, shape (nx, ny)."""
        xs = self.origin[0] + (np.arange(self.shape[0]) + 0.5) * self.cell
        ys = self.origin[1] + (np.arange(self.shape[1]) + 0.5) * self.cell
        return np.meshgrid(xs, ys, indexing="ij")


@dataclass(frozen=True)
class HazardZone:
    """A circular hazard (threat, weather): density ``peak`` at the centre, falling linearly to 0 at ``radius``."""

    center: Point
    radius: float  # m
    peak: float  # hazard density at the centre (cost per metre flown, before w_h)


@dataclass(frozen=True)
class PlannerConfig:
    """Weights and vehicle limits of the planner.

    Attributes:
        w_d: weight of distance (per m), > 0 (the heuristic relies on it).
        w_h: weight of hazard exposure (per unit of ∫H ds), >= 0.
        w_m: weight of the manoeuvre penalty (per radian of heading change), >= 0.
        min_turn_radius: vehicle minimum turn radius R, m (>= 0; 0 = any turn
            up to ``max_turn_deg`` at any vertex).
        max_turn_deg: largest heading change at one vertex: 45, 90 or 135.
    """

    w_d: float = 1.0
    w_h: float = 1.0
    w_m: float = 0.0
    min_turn_radius: float = 0.0
    max_turn_deg: float = 90.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w_d) and self.w_d > 0.0):
            raise ValueError(f"w_d must be finite and > 0; got {self.w_d!r}")
        for name in ("w_h", "w_m", "min_turn_radius"):
            val = getattr(self, name)
            if not (math.isfinite(val) and val >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0; got {val!r}")
        if self.max_turn_deg not in (45, 90, 135):
            raise ValueError(f"max_turn_deg must be 45, 90 or 135 (lattice headings); got {self.max_turn_deg!r}")

    @property
    def max_turn_steps(self) -> int:
        return int(round(self.max_turn_deg / 45.0))

    def tangent(self, steps: int) -> float:
        """Straight length a turn of ``steps``·45° needs on each side of its vertex: R·tan(steps·π/8), m."""
        return self.min_turn_radius * math.tan(steps * math.pi / 8.0)


@dataclass(frozen=True)
class PathResult:
    """Result of :func:`astar` / :func:`dijkstra`.

    Attributes:
        found: a path exists.
        cells: visited cells, start to goal.
        points: their centres, m, ENU.
        headings: heading of each move, rad (len(cells) - 1 entries).
        cost: total cost (w_d·distance + w_h·hazard_exposure + w_m·turn_angle).
        distance: path length, m.
        hazard_exposure: ∫H ds along the path (trapezoid per edge).
        turn_angle: sum of |heading changes| between moves, rad (the turn at
            the start, from a given start heading, included).
        expanded: states taken off the open list.
        reason: why no path was found ("" if found).
    """

    found: bool
    cells: tuple[Cell, ...]
    points: tuple[Point, ...]
    headings: tuple[float, ...]
    cost: float
    distance: float
    hazard_exposure: float
    turn_angle: float
    expanded: int
    reason: str = ""


# ---------------------------------------------------------------------------------------------------------------------
# Maps: no-fly polygons and hazard fields


def circle_polygon(center: ArrayLike, radius: float, n: int = 16) -> NDArray[np.float64]:
    """A regular n-gon circumscribed about the circle (so it covers it): (n, 2) vertices, m."""
    if not (radius > 0.0 and math.isfinite(radius)):
        raise ValueError(f"radius must be finite and > 0; got {radius!r}")
    if n < 3:
        raise ValueError(f"n must be >= 3; got {n}")
    c = np.asarray(center, dtype=float).reshape(2)
    r = radius / math.cos(math.pi / n)
    a = 2.0 * math.pi * np.arange(n) / n
    return np.column_stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)])


def _polygon(poly: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(poly, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
        raise ValueError(f"a polygon must be an (n >= 3, 2) array of vertices; got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("polygon vertices must be finite")
    return p


def _points_in_polygon(px: NDArray[np.float64], py: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray:
    """Even-odd rule, vectorised over points."""
    inside = np.zeros(px.shape, dtype=bool)
    x1, y1 = poly[:, 0], poly[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    for a, b, c, d in zip(x1, y1, x2, y2, strict=True):
        if b == d:
            continue
        crosses = (b > py) != (d > py)
        xint = a + (py - b) * (c - a) / (d - b)
        inside ^= crosses & (px < xint)
    return inside


def _segment_hits_boxes(
    p: NDArray[np.float64], q: NDArray[np.float64], cx: NDArray, cy: NDArray, half: float
) -> NDArray[np.bool_]:
    """Separating-axis test: does segment pq meet the axis-aligned squares (centres cx, cy, half size)?"""
    lo_x, hi_x = min(p[0], q[0]), max(p[0], q[0])
    lo_y, hi_y = min(p[1], q[1]), max(p[1], q[1])
    hit = (cx + half >= lo_x) & (cx - half <= hi_x) & (cy + half >= lo_y) & (cy - half <= hi_y)
    d = q - p
    n = np.array([-d[1], d[0]])
    if np.any(n != 0.0):
        dist = np.abs(n[0] * (cx - p[0]) + n[1] * (cy - p[1]))
        hit &= dist <= (abs(n[0]) + abs(n[1])) * half * (1.0 + 1e-12)
    return hit


def rasterize_polygons(grid: Grid, polygons: Sequence[ArrayLike], margin: float = 0.0) -> NDArray[np.bool_]:
    """Conservative rasterisation of no-fly polygons: (nx, ny) bool, True = blocked.

    A cell is blocked if its square, grown by ``margin`` metres on each side,
    meets a polygon (interior or boundary): either its centre is inside, or a
    polygon edge crosses the grown square.  So every point of a free cell is
    at least ``margin`` (in the max-norm) from every polygon, and a path
    through free cells (without corner cutting) never enters one.
    """
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be finite and >= 0; got {margin!r}")
    blocked = np.zeros(grid.shape, dtype=bool)
    X, Y = grid.centers()
    half = 0.5 * grid.cell + margin
    for raw in polygons:
        poly = _polygon(raw)
        # only cells whose grown square meets the polygon's bounding box can be blocked
        lo = poly.min(axis=0) - half
        hi = poly.max(axis=0) + half
        i0 = max(0, math.floor((lo[0] - grid.origin[0]) / grid.cell))
        i1 = min(grid.shape[0], math.ceil((hi[0] - grid.origin[0]) / grid.cell) + 1)
        j0 = max(0, math.floor((lo[1] - grid.origin[1]) / grid.cell))
        j1 = min(grid.shape[1], math.ceil((hi[1] - grid.origin[1]) / grid.cell) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        cx, cy = X[i0:i1, j0:j1], Y[i0:i1, j0:j1]
        hit = _points_in_polygon(cx, cy, poly)
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            hit |= _segment_hits_boxes(a, b, cx, cy, half)
        blocked[i0:i1, j0:j1] |= hit
    return blocked


def hazard_field(grid: Grid, zones: Sequence[HazardZone]) -> NDArray[np.float64]:
    """Hazard density at the cell centres, (nx, ny): the sum of the zones' linear cones."""
    X, Y = grid.centers()
    h = np.zeros(grid.shape)
    for z in zones:
        if not (z.radius > 0.0 and z.peak >= 0.0 and math.isfinite(z.radius) and math.isfinite(z.peak)):
            raise ValueError(f"hazard zone needs radius > 0 and peak >= 0 (finite); got {z}")
        # only the cells whose centre can be inside the cone (its bounding box, one cell of slack)
        i0 = max(0, math.floor((z.center[0] - z.radius - grid.origin[0]) / grid.cell) - 1)
        i1 = min(grid.shape[0], math.ceil((z.center[0] + z.radius - grid.origin[0]) / grid.cell) + 1)
        j0 = max(0, math.floor((z.center[1] - z.radius - grid.origin[1]) / grid.cell) - 1)
        j1 = min(grid.shape[1], math.ceil((z.center[1] + z.radius - grid.origin[1]) / grid.cell) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        d = np.hypot(X[i0:i1, j0:j1] - z.center[0], Y[i0:i1, j0:j1] - z.center[1])
        h[i0:i1, j0:j1] += z.peak * np.clip(1.0 - d / z.radius, 0.0, None)
    return h


# ---------------------------------------------------------------------------------------------------------------------
# Search


def _check_maps(
    grid: Grid, hazard: ArrayLike | None, blocked: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    if hazard is None:
        haz = np.zeros(grid.shape)
    else:
        haz = np.asarray(hazard, dtype=float)
        if haz.shape != grid.shape:
            raise ValueError(f"hazard must have the grid shape {grid.shape}; got {haz.shape}")
        if not np.all(np.isfinite(haz)) or np.any(haz < 0.0):
            raise ValueError("hazard must be finite and >= 0 everywhere (use blocked for no-fly cells)")
    if blocked is None:
        blk = np.zeros(grid.shape, dtype=bool)
    else:
        blk = np.asarray(blocked, dtype=bool)
        if blk.shape != grid.shape:
            raise ValueError(f"blocked must have the grid shape {grid.shape}; got {blk.shape}")
    return haz, blk


def _fmt(point: ArrayLike) -> str:
    x, y = (float(v) for v in np.asarray(point, dtype=float).reshape(-1)[:2])
    return f"({x:.1f}, {y:.1f})"


def _heading_index(heading: float | None) -> int:
    if heading is None:
        return _NO_HEADING
    if not math.isfinite(heading):
        raise ValueError(f"start_heading must be finite (rad) or None; got {heading!r}")
    return int(round(heading / (math.pi / 4.0))) % 8


def _search(
    grid: Grid,
    start: ArrayLike,
    goal: ArrayLike,
    hazard: ArrayLike | None,
    blocked: ArrayLike | None,
    config: PlannerConfig,
    start_heading: float | None,
    heuristic: str,
) -> PathResult:
    if heuristic not in ("cells", "euclid", "none"):
        raise ValueError(f"heuristic must be 'cells', 'euclid' or 'none'; got {heuristic!r}")
    haz, blk = _check_maps(grid, hazard, blocked)
    s_cell, g_cell = grid.cell_of(start), grid.cell_of(goal)
    if blk[s_cell]:
        raise ValueError(f"start {_fmt(start)} is in a no-fly cell {s_cell}")
    if blk[g_cell]:
        raise ValueError(f"goal {_fmt(goal)} is in a no-fly cell {g_cell}")
    h0 = _heading_index(start_heading)
    nx, ny = grid.shape
    c = grid.cell
    step_len = [c * (math.sqrt(2.0) if h % 2 else 1.0) for h in range(8)]
    max_m = config.max_turn_steps
    tan = [config.tangent(m) for m in range(max_m + 1)]
    t_max = tan[max_m]
    w_d, w_h, w_m = config.w_d, config.w_h, config.w_m
    turn_cost = [w_m * m * math.pi / 4.0 for m in range(5)]
    gx, gy = g_cell

    unreachable = PathResult(
        False,
        (),
        (),
        (),
        math.inf,
        math.inf,
        math.inf,
        math.inf,
        0,
        "goal unreachable: no-fly zones, grid border or turn-radius limits separate it from the start",
    )
    if heuristic == "cells":
        graph = cell_graph(grid, hazard=haz, blocked=blk, config=config)
        ctg = _from_cell(graph, grid, g_cell)
        if not math.isfinite(float(ctg[s_cell])):
            return unreachable  # not even the relaxed cell graph joins them
        if config.min_turn_radius == 0.0:
            fast = _corridor_search(grid, graph, ctg, s_cell, g_cell, haz, blk, config, h0)
            if fast is not None:
                return fast
        h_list = ctg.tolist()

        def h_fn(i: int, j: int) -> float:
            return h_list[i][j]

    elif heuristic == "euclid":

        def h_fn(i: int, j: int) -> float:
            return w_d * c * math.hypot(i - gx, j - gy)

    else:

        def h_fn(i: int, j: int) -> float:
            return 0.0

    hz = haz.tolist()
    bl = blk.tolist()
    # state = (i, j, heading, m, k); (m, k) = (0, 0) is "free"
    start_state = (s_cell[0], s_cell[1], h0, 0, 0)

    def is_goal(state: tuple[int, int, int, int, int]) -> bool:
        i, j, h, m, k = state
        if (i, j) != (gx, gy):
            return False
        return (m == 0 and k == 0) or k * step_len[h] - tan[m] >= -_SLACK_TOL

    g_best: dict[tuple[int, int, int, int, int], float] = {start_state: 0.0}
    parent: dict[tuple[int, int, int, int, int], tuple[int, int, int, int, int] | None] = {start_state: None}
    closed: set[tuple[int, int, int, int, int]] = set()
    counter = 0
    # (f, -g, counter, state): ties on f go to the deeper state, then first in first out
    heap: list[tuple[float, float, int, tuple[int, int, int, int, int]]] = [(h_fn(*s_cell), 0.0, counter, start_state)]
    expanded = 0
    goal_state = None
    while heap:
        _, _, _, state = heapq.heappop(heap)
        if state in closed:
            continue
        closed.add(state)
        expanded += 1
        if is_goal(state):
            goal_state = state
            break
        i, j, h, m, k = state
        g = g_best[state]
        free = m == 0 and k == 0
        slack = math.inf if free else k * step_len[h] - tan[m]
        for nh in range(8):
            if h == _NO_HEADING:
                dm = 0
            else:
                dm = abs(((nh - h + 4) % 8) - 4)
                if dm > max_m:
                    continue
                if dm and slack < tan[dm] - _SLACK_TOL:
                    continue
            di, dj = _STEPS[nh]
            ni, nj = i + di, j + dj
            if not (0 <= ni < nx and 0 <= nj < ny) or bl[ni][nj]:
                continue
            if di and dj and (bl[i + di][j] or bl[i][j + dj]):
                continue  # no corner cutting
            length = step_len[nh]
            if dm:
                nm, nk = dm, 1
            elif free or h == _NO_HEADING:
                nm, nk = 0, 0
            else:
                nm, nk = m, k + 1
            if nk and nk * length - tan[nm] >= t_max - _SLACK_TOL:
                nm, nk = 0, 0
            new_state = (ni, nj, nh, nm, nk)
            if new_state in closed:
                continue
            ng = g + w_d * length + w_h * length * 0.5 * (hz[i][j] + hz[ni][nj]) + turn_cost[dm]
            if ng < g_best.get(new_state, math.inf):
                g_best[new_state] = ng
                parent[new_state] = state
                counter += 1
                hn = h_fn(ni, nj)
                if hn < math.inf:
                    heapq.heappush(heap, (ng + hn, -ng, counter, new_state))
    if goal_state is None:
        return PathResult(False, (), (), (), math.inf, math.inf, math.inf, math.inf, expanded, unreachable.reason)
    chain = []
    st: tuple[int, int, int, int, int] | None = goal_state
    while st is not None:
        chain.append(st)
        st = parent[st]
    chain.reverse()
    cells = tuple((s[0], s[1]) for s in chain)
    headings = tuple(s[2] * math.pi / 4.0 for s in chain[1:])
    cost, dist, exposure, turn = _decompose(grid, cells, haz, config, start_heading)
    return PathResult(
        True,
        cells,
        tuple(grid.center(cc) for cc in cells),
        headings,
        g_best[goal_state],
        dist,
        exposure,
        turn,
        expanded,
    )


def cell_graph(
    grid: Grid,
    *,
    hazard: ArrayLike | None = None,
    blocked: ArrayLike | None = None,
    config: PlannerConfig | None = None,
) -> csr_matrix:
    """The relaxed cell graph as a CSR matrix (nx·ny nodes, node ``i·ny + j``), built vectorised.

    Edge a -> b for every 8-neighbour move between free cells that does not
    cut the corner of a blocked cell, weight ``w_d·L + w_h·L·(H_a + H_b)/2``:
    the state graph's edge cost without the turn term.  Each node has 8 slots;
    a move that is not allowed is stored as a self-loop (harmless to a
    shortest-path search), so the matrix is built without sorting.
    """
    cfg = config or PlannerConfig()
    haz, blk = _check_maps(grid, hazard, blocked)
    nx, ny = grid.shape
    n = nx * ny
    node = np.arange(n, dtype=np.int32).reshape(nx, ny)
    free = ~blk
    pad_f = np.zeros((nx + 2, ny + 2), dtype=bool)
    pad_f[1:-1, 1:-1] = free
    pad_h = np.zeros((nx + 2, ny + 2))
    pad_h[1:-1, 1:-1] = haz
    indices = np.empty((nx, ny, 8), dtype=np.int32)
    data = np.empty((nx, ny, 8))
    for h, (di, dj) in enumerate(_STEPS):
        length = grid.cell * math.hypot(di, dj)
        ok = free & pad_f[1 + di : nx + 1 + di, 1 + dj : ny + 1 + dj]
        if di and dj:
            ok &= pad_f[1 + di : nx + 1 + di, 1 : ny + 1] & pad_f[1 : nx + 1, 1 + dj : ny + 1 + dj]
        hb = pad_h[1 + di : nx + 1 + di, 1 + dj : ny + 1 + dj]
        indices[:, :, h] = np.where(ok, node + (di * ny + dj), node)
        data[:, :, h] = np.where(ok, cfg.w_d * length + cfg.w_h * length * 0.5 * (haz + hb), 1.0)
    indptr = np.arange(0, 8 * n + 1, 8, dtype=np.int32)
    return csr_matrix((data.reshape(-1), indices.reshape(-1), indptr), shape=(n, n))


def cost_to_go(
    grid: Grid,
    goal_cell: Cell,
    *,
    hazard: ArrayLike | None = None,
    blocked: ArrayLike | None = None,
    config: PlannerConfig | None = None,
) -> NDArray[np.float64]:
    """(nx, ny) least cost from every cell to ``goal_cell`` on :func:`cell_graph` (inf where unreachable).

    A lower bound of the state graph's cost to the goal (the A* heuristic).
    """
    i, j = int(goal_cell[0]), int(goal_cell[1])
    if not grid.contains((i, j)):
        raise ValueError(f"goal cell {goal_cell} is outside the grid {grid.shape}")
    return _from_cell(cell_graph(grid, hazard=hazard, blocked=blocked, config=config), grid, (i, j))


def _from_cell(graph: csr_matrix, grid: Grid, cell: Cell, predecessors: bool = False):
    """Least costs from ``cell`` on the (symmetric) cell graph, (nx, ny); with the predecessor array if asked."""
    src = int(cell[0]) * grid.shape[1] + int(cell[1])
    if predecessors:
        d, pred = _csgraph_dijkstra(graph, directed=True, indices=src, return_predecessors=True)
        return np.asarray(d, dtype=float).reshape(grid.shape), pred
    d = _csgraph_dijkstra(graph, directed=True, indices=src, min_only=True)
    return np.asarray(d, dtype=float).reshape(grid.shape)


def _corridor_search(
    grid: Grid,
    graph: csr_matrix,
    ctg: NDArray[np.float64],
    s_cell: Cell,
    g_cell: Cell,
    haz: NDArray[np.float64],
    blk: NDArray[np.bool_],
    config: PlannerConfig,
    h0: int,
) -> PathResult | None:
    """Exact search of the heading lattice for ``min_turn_radius = 0`` in compiled code (None = not applicable).

    1. ``d_s`` = relaxed costs from the start (with its shortest-path tree),
       ``ctg`` = relaxed costs to the goal.  The relaxed optimum P is a lower
       bound ``C_r = d_s[goal]``.
    2. If P is a path of the state graph (turn limit, start heading) its true
       cost ``C_P`` (with the turn term) is an upper bound; if ``C_P = C_r``
       P is optimal and returned (always the case for ``w_m = 0`` unless a
       turn limit bites).  If P is not feasible: None (the heap A* runs).
    3. Otherwise every state path of cost <= C_P only visits cells with
       ``d_s + ctg <= C_P`` (its prefix costs >= d_s, its suffix >= ctg); the
       (cell, heading) graph restricted to that corridor is built vectorised
       and searched by one compiled Dijkstra from the start state.  Exact.
       The corridor is searched in stages (a narrow one first; its optimum is
       an upper bound that ends the search when it lies inside the stage's
       threshold), which cuts the 2000 x 2000 case with a turn penalty about
       in half: the optimum lies close to ``C_r``, ``C_P`` far above it.
    """
    nx, ny = grid.shape
    d_s, pred = _from_cell(graph, grid, s_cell, predecessors=True)
    c_r = float(d_s[g_cell])
    src, dst = s_cell[0] * ny + s_cell[1], g_cell[0] * ny + g_cell[1]
    chain = [dst]
    while chain[-1] != src:
        chain.append(int(pred[chain[-1]]))
    cells = [(c // ny, c % ny) for c in reversed(chain)]
    max_m = config.max_turn_steps
    prev = h0
    for a, b in zip(cells, cells[1:], strict=False):
        h = _STEPS.index((b[0] - a[0], b[1] - a[1]))
        if prev != _NO_HEADING and abs(((h - prev + 4) % 8) - 4) > max_m:
            return None
        prev = h
    start_heading = None if h0 == _NO_HEADING else h0 * math.pi / 4.0
    cost_p = _decompose(grid, cells, haz, config, start_heading)[0]
    tol = 1e-9 * max(1.0, abs(cost_p))
    if cost_p <= c_r + tol:
        return _result(grid, cells, haz, config, start_heading, cost_p, len(cells))
    # Staged corridors: search the cells with d_s + ctg <= thr for a small thr first.  Its optimum U is a
    # feasible path, so an upper bound; if U <= thr, every path of cost <= U lies in that corridor and U is
    # the global optimum.  Otherwise the next stage searches corridor(min(U, the next threshold)).  The last
    # stage is corridor(upper bound), exact as before.  The relaxed optimum's turn count makes C_P a loose
    # bound (a staircase of 45° turns); the optimum is typically within 0.1-0.5 % of C_r.
    upper, best_path = cost_p, None
    slack = cost_p - c_r
    for frac in (0.05, 0.25, 1.0):
        thr = min(upper, c_r + frac * slack)
        found = _lattice_in_corridor(grid, d_s + ctg <= thr + tol, s_cell, g_cell, haz, blk, config, h0, upper + tol)
        if found is not None and found[0] <= upper + tol:
            upper, best_path = found[0], found
        if best_path is not None and upper <= thr + tol:
            break
    if best_path is None:
        return None
    cost, cells2, settled = best_path
    return _result(grid, cells2, haz, config, start_heading, cost, settled)


def _lattice_in_corridor(
    grid: Grid,
    corr: NDArray[np.bool_],
    s_cell: Cell,
    g_cell: Cell,
    haz: NDArray[np.float64],
    blk: NDArray[np.bool_],
    config: PlannerConfig,
    h0: int,
    limit: float,
) -> tuple[float, list[Cell], int] | None:
    """Least cost of the (cell, heading) graph restricted to the cells ``corr`` (cost, cells, states settled).

    One compiled Dijkstra from the start state, bounded by ``limit``; None if the goal is not reached.
    """
    nx, ny = grid.shape
    corr = corr & ~blk
    if not (corr[s_cell] and corr[g_cell]):
        return None
    ci, cj = np.nonzero(corr)
    m = ci.size
    local = np.full((nx, ny), -1, dtype=np.int64)
    local[ci, cj] = np.arange(m)
    max_m = config.max_turn_steps
    start_node = 8 * m  # the start state (heading h0 or none); states (cell c, heading h) = 8 c + h
    rows, cols, vals = [], [], []
    w_d, w_h, w_m = config.w_d, config.w_h, config.w_m
    for nh, (di, dj) in enumerate(_STEPS):
        length = grid.cell * math.hypot(di, dj)
        ti, tj = ci + di, cj + dj
        ok = (ti >= 0) & (ti < nx) & (tj >= 0) & (tj < ny)
        ti_c, tj_c = np.clip(ti, 0, nx - 1), np.clip(tj, 0, ny - 1)
        ok &= corr[ti_c, tj_c]
        if di and dj:
            ok &= ~blk[np.clip(ci + di, 0, nx - 1), cj] & ~blk[ci, np.clip(cj + dj, 0, ny - 1)]
        a_idx, b_idx = np.nonzero(ok)[0], local[ti_c, tj_c][ok]
        base = w_d * length + w_h * length * 0.5 * (haz[ci[ok], cj[ok]] + haz[ti_c[ok], tj_c[ok]])
        for h in range(8):
            dm = abs(((nh - h + 4) % 8) - 4)
            if dm > max_m:
                continue
            rows.append(8 * a_idx + h)
            cols.append(8 * b_idx + nh)
            vals.append(base + w_m * dm * math.pi / 4.0)
        # moves out of the start state
        k = np.nonzero(ok & (ci == s_cell[0]) & (cj == s_cell[1]))[0]
        if k.size:
            dm = 0 if h0 == _NO_HEADING else abs(((nh - h0 + 4) % 8) - 4)
            if dm <= max_m:
                rows.append(np.array([start_node]))
                cols.append(8 * local[ti_c[k], tj_c[k]] + nh)
                vals.append(base[np.searchsorted(a_idx, k)] + w_m * dm * math.pi / 4.0)
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    # a zero-cost edge would vanish in a sparse matrix; costs are >= w_d * cell > 0
    g2 = csr_matrix((v, (r, c)), shape=(8 * m + 1, 8 * m + 1))
    dist, pr = _csgraph_dijkstra(g2, directed=True, indices=start_node, return_predecessors=True, limit=limit)
    gl = int(local[g_cell])
    goal_states = 8 * gl + np.arange(8)
    best = int(goal_states[int(np.argmin(dist[goal_states]))])
    if not math.isfinite(float(dist[best])):
        return None
    chain = [best]
    while chain[-1] != start_node:
        chain.append(int(pr[chain[-1]]))
    cells2 = [s_cell] + [(int(ci[q // 8]), int(cj[q // 8])) for q in reversed(chain[:-1])]
    return float(dist[best]), cells2, int(np.isfinite(dist).sum())


def _result(
    grid: Grid,
    cells: Sequence[Cell],
    haz: NDArray[np.float64],
    config: PlannerConfig,
    start_heading: float | None,
    cost: float,
    expanded: int,
) -> PathResult:
    cells = tuple((int(a), int(b)) for a, b in cells)
    headings = tuple(
        _STEPS.index((b[0] - a[0], b[1] - a[1])) * math.pi / 4.0 for a, b in zip(cells, cells[1:], strict=False)
    )
    _, dist, exposure, turn = _decompose(grid, cells, haz, config, start_heading)
    return PathResult(
        True, cells, tuple(grid.center(cc) for cc in cells), headings, cost, dist, exposure, turn, expanded
    )


def _decompose(
    grid: Grid,
    cells: Sequence[Cell],
    haz: NDArray[np.float64],
    config: PlannerConfig,
    start_heading: float | None,
) -> tuple[float, float, float, float]:
    dist = exposure = turn = 0.0
    prev_h = _heading_index(start_heading)
    for a, b in zip(cells, cells[1:], strict=False):
        di, dj = b[0] - a[0], b[1] - a[1]
        if max(abs(di), abs(dj)) != 1:
            raise ValueError(f"cells {a} and {b} are not 8-neighbours")
        h = _STEPS.index((di, dj))
        length = grid.cell * math.hypot(di, dj)
        dist += length
        exposure += length * 0.5 * (haz[a] + haz[b])
        if prev_h != _NO_HEADING:
            turn += abs(((h - prev_h + 4) % 8) - 4) * math.pi / 4.0
        prev_h = h
    cost = config.w_d * dist + config.w_h * exposure + config.w_m * turn
    return cost, dist, exposure, turn


def astar(
    grid: Grid,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    hazard: ArrayLike | None = None,
    blocked: ArrayLike | None = None,
    config: PlannerConfig | None = None,
    start_heading: float | None = None,
    heuristic: str = "cells",
) -> PathResult:
    """Least-cost path from ``start`` to ``goal`` (points, m, ENU) by A* on the heading lattice.

    Args:
        grid: the lattice.
        start, goal: world points; they are snapped to their cells.
        hazard: (nx, ny) hazard density >= 0 (None = 0).
        blocked: (nx, ny) no-fly mask, e.g. from :func:`rasterize_polygons`.
        config: weights and turn limits (default :class:`PlannerConfig`).
        start_heading: current heading, rad CCW from east (rounded to the
            nearest 45°); None lets the first move go any way.
        heuristic: ``'cells'`` (default: exact cost-to-go of the relaxed cell
            graph, module docstring), ``'euclid'`` (``w_d·|p − goal|``, the
            former one) or ``'none'`` (Dijkstra).  All return the same cost.

    Returns:
        A :class:`PathResult`; ``found`` is False (with ``reason``) if no path exists.

    Raises:
        ValueError: start or goal outside the grid or in a no-fly cell, maps of
            the wrong shape, negative or non-finite hazard.
    """
    return _search(grid, start, goal, hazard, blocked, config or PlannerConfig(), start_heading, heuristic)


def dijkstra(
    grid: Grid,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    hazard: ArrayLike | None = None,
    blocked: ArrayLike | None = None,
    config: PlannerConfig | None = None,
    start_heading: float | None = None,
) -> PathResult:
    """Reference: the same state graph and cost as :func:`astar`, searched without the heuristic."""
    return _search(grid, start, goal, hazard, blocked, config or PlannerConfig(), start_heading, "none")


def path_cost(
    grid: Grid,
    cells: Sequence[Cell],
    *,
    hazard: ArrayLike | None = None,
    config: PlannerConfig | None = None,
    start_heading: float | None = None,
) -> tuple[float, float, float, float]:
    """Recompute ``(cost, distance m, hazard exposure, turn angle rad)`` of a cell path (8-neighbour steps)."""
    haz, _ = _check_maps(grid, hazard, None)
    return _decompose(grid, list(cells), haz, config or PlannerConfig(), start_heading)


# ---------------------------------------------------------------------------------------------------------------------
# Geometry checks, waypoints and smoothing


def polyline_flyable(
    points: ArrayLike,
    min_turn_radius: float,
    max_turn_deg: float = 135.0,
    *,
    start_heading: float | None = None,
    tol: float = 1e-6,
) -> bool:
    """Can a vehicle with this minimum turn radius fly the polyline (tangent-arc rule of the module docstring)?

    Each vertex turns by at most ``max_turn_deg`` and each segment is at least
    ``R·tan(|Δψ_a|/2) + R·tan(|Δψ_b|/2)`` long (its two end vertices; the goal
    has no turn).  The vehicle reaches the start flying straight, along
    ``start_heading`` if given (a turn there counts) or else along the first
    segment, so the first segment has no length requirement unless the path
    turns at the start.
    Repeated points and interior points on a straight continuation are merged first.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must be (n, 2); got {p.shape}")
    # drop repeated points
    keep = [0]
    for n in range(1, len(p)):
        if np.hypot(*(p[n] - p[keep[-1]])) > tol:
            keep.append(n)
    p = p[keep]
    # drop interior points where the polyline goes straight on
    n = 1
    while 1 < len(p) - 1 and n < len(p) - 1:
        d0, d1 = p[n] - p[n - 1], p[n + 1] - p[n]
        cross = d0[0] * d1[1] - d0[1] * d1[0]
        if abs(cross) <= tol * np.hypot(*d0) * np.hypot(*d1) and float(d0 @ d1) > 0.0:
            p = np.delete(p, n, axis=0)
        else:
            n += 1
    if len(p) < 2:
        return True
    seg = np.diff(p, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    ang = np.arctan2(seg[:, 1], seg[:, 0])
    turns = np.zeros(len(p))  # turn at each vertex
    if start_heading is not None:
        turns[0] = abs(math.remainder(ang[0] - start_heading, 2.0 * math.pi))
    for n in range(1, len(p) - 1):
        turns[n] = abs(math.remainder(ang[n] - ang[n - 1], 2.0 * math.pi))
    if np.any(turns > math.radians(max_turn_deg) + 1e-9):
        return False
    tang = min_turn_radius * np.tan(turns / 2.0)
    need = tang[:-1] + tang[1:]
    if turns[0] == 0.0:
        need[0] = 0.0  # the first segment continues the straight flight that led to the start
    return bool(np.all(lengths >= need - tol))


def extract_waypoints(result: PathResult) -> tuple[Point, ...]:
    """Start, every vertex where the heading changes, and goal (cell centres): the lattice path without collinear points."""
    pts = result.points
    if len(pts) <= 2:
        return tuple(pts)
    out = [pts[0]]
    for n in range(1, len(pts) - 1):
        if result.headings[n] != result.headings[n - 1]:
            out.append(pts[n])
    out.append(pts[-1])
    return tuple(out)


def segment_clear(grid: Grid, blocked: ArrayLike, p: ArrayLike, q: ArrayLike) -> bool:
    """True if the segment pq stays inside the grid and meets no blocked cell (closed squares, exact test)."""
    blk = np.asarray(blocked, dtype=bool)
    a = np.asarray(p, dtype=float)
    b = np.asarray(q, dtype=float)
    try:
        ca, cb = grid.cell_of(a), grid.cell_of(b)
    except ValueError:
        return False
    i0, i1 = sorted((ca[0], cb[0]))
    j0, j1 = sorted((ca[1], cb[1]))
    i0, j0 = max(0, i0 - 1), max(0, j0 - 1)
    i1, j1 = min(grid.shape[0], i1 + 2), min(grid.shape[1], j1 + 2)
    sub = blk[i0:i1, j0:j1]
    if not sub.any():
        return True
    X, Y = grid.centers()
    hit = _segment_hits_boxes(a, b, X[i0:i1, j0:j1][sub], Y[i0:i1, j0:j1][sub], 0.5 * grid.cell)
    return not bool(hit.any())


def _segment_exposure(grid: Grid, haz: NDArray[np.float64], p: NDArray, q: NDArray) -> float:
    """∫H ds along pq, H taken from the cell containing each sample (samples every cell/4)."""
    length = float(np.hypot(*(q - p)))
    if length == 0.0:
        return 0.0
    n = max(2, math.ceil(4.0 * length / grid.cell) + 1)
    s = np.linspace(0.0, 1.0, n)
    pts = p[None, :] + s[:, None] * (q - p)[None, :]
    i = np.clip(((pts[:, 0] - grid.origin[0]) // grid.cell).astype(int), 0, grid.shape[0] - 1)
    j = np.clip(((pts[:, 1] - grid.origin[1]) // grid.cell).astype(int), 0, grid.shape[1] - 1)
    vals = haz[i, j]
    return float(length * np.trapezoid(vals, s))


def smooth_path(
    grid: Grid,
    waypoints: Sequence[Point],
    *,
    blocked: ArrayLike | None = None,
    hazard: ArrayLike | None = None,
    config: PlannerConfig | None = None,
    start_heading: float | None = None,
) -> tuple[Point, ...]:
    """Shorten a waypoint list by line-of-sight shortcuts (string pulling) without breaking the plan's constraints.

    From each kept waypoint, the farthest later waypoint is taken such that
    the straight segment (i) meets no blocked cell (:func:`segment_clear`),
    (ii) costs no more in ``w_d·length + w_h·exposure`` than the waypoints it
    replaces (exposure sampled along the segment), and (iii) leaves the whole
    polyline — smoothed part, shortcut, remaining original waypoints —
    flyable with the configured turn radius (:func:`polyline_flyable`).  If
    the input is flyable, so is the output, and it is never longer.
    """
    cfg = config or PlannerConfig()
    haz, blk = _check_maps(grid, hazard, blocked)
    pts = [np.asarray(p, dtype=float) for p in waypoints]
    if len(pts) <= 2:
        return tuple((float(p[0]), float(p[1])) for p in pts)

    def leg_cost(a: NDArray, b: NDArray) -> float:
        return cfg.w_d * float(np.hypot(*(b - a))) + cfg.w_h * _segment_exposure(grid, haz, a, b)

    out = [0]
    i = 0
    while i < len(pts) - 1:
        chosen = i + 1
        for j in range(len(pts) - 1, i + 1, -1):
            if not segment_clear(grid, blk, pts[i], pts[j]):
                continue
            original = sum(leg_cost(pts[n], pts[n + 1]) for n in range(i, j))
            if leg_cost(pts[i], pts[j]) > original + 1e-9:
                continue
            trial = [pts[n] for n in out] + [pts[n] for n in range(j, len(pts))]
            if not polyline_flyable(
                np.array(trial), cfg.min_turn_radius, cfg.max_turn_deg, start_heading=start_heading
            ):
                continue
            chosen = j
            break
        out.append(chosen)
        i = chosen
    return tuple((float(pts[n][0]), float(pts[n][1])) for n in out)
