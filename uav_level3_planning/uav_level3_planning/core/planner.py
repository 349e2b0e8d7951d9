"""Mission planning: task library -> allocation by auction -> routes by the modified A* (level 3, pure Python).

ARCHITECTURE.md §5 (mission_planning_agent) and §6.4. One call,
:func:`plan_mission`, turns a :class:`~uav_level3_planning.core.mission.Mission`
and the team's current state into a :class:`Plan`:

1. **Team tasks** (track_target): a formation flown by ``members`` capable
   vehicles (0 = every capable one). On a re-plan the members that are still
   available keep their place; missing ones are filled with the nearest free
   capable vehicles.
2. **Standing tasks** (orbit_point / escort without a duration): one
   dedicated vehicle each, by an optimal assignment on transit time.
3. **Single tasks** (survey_area, goto, timed orbit_point / escort): a sequential
   auction (core/auction.py) among the vehicles not in a formation — bids are
   marginal route durations, capabilities and endurance respected. A survey
   is serviced as a boustrophedon pattern (:func:`lawnmower`) whose length is
   part of the bid. On a re-plan the survivors keep their current routes
   (minus completed tasks) and the lost vehicle's tasks are auctioned into
   them.
4. **Routes**: every transit leg is planned by the modified A*
   (core/astar.py: distance, hazard exposure, turn penalty, no-fly zones and
   buildings blocked, minimum turn radius) and string-pulled; without any
   zone the leg is the straight line. Auction bids use the same leg lengths.

5. **Localize, then track**: a track_target task with ``localize_sigma``
   whose ``localize_<target>`` task is not completed gives its members that
   task first (type ``localize``: fly to the target's last reported position
   and orbit it at the formation radius, until level 3 has a fused fix good
   enough and re-plans); the formation follows in the same assignment. Once
   localized, the formation (and the routes to it) use the target's estimate
   from ``estimates``.

Vehicles that must return (an FDI action) get a ``return`` task and nothing
else; lost vehicles get nothing. Every task no vehicle can take is listed in
``Plan.unassigned`` with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from uav_level3_planning.core import astar as A
from uav_level3_planning.core.auction import Task as AuctionTask
from uav_level3_planning.core.auction import Vehicle as AuctionVehicle
from uav_level3_planning.core.auction import sequential_auction
from uav_level3_planning.core.mission import (
    TEAM_TASK_TYPES,
    FormationPlan,
    Mission,
    TaskRequest,
    formation_plan,
    localize_task_id,
    needs_localization,
)

Point = tuple[float, float]


@dataclass(frozen=True)
class PlannedTask:
    """One task in one vehicle's plan."""

    task: TaskRequest
    route: tuple[Point, ...]  # m, ENU: transit from the previous point, then (survey) the pattern
    pattern: tuple[Point, ...] = ()  # m, ENU survey lanes (empty for other tasks)
    formation: FormationPlan | None = None


@dataclass(frozen=True)
class Plan:
    assignments: dict[str, tuple[PlannedTask, ...]]  # vehicle id -> tasks in execution order
    unassigned: tuple[tuple[str, str], ...]  # (task id, reason)
    total_cost: float  # s, sum of route durations of the single-task routes
    routes: dict[str, tuple[str, ...]] = field(default_factory=dict)  # single-task routes (vehicle -> task ids)
    members: dict[str, tuple[str, ...]] = field(default_factory=dict)  # team task id -> members
    route_map: RouteMap | None = None  # the map the routes were planned on

    def tasks_of(self, vehicle_id: str) -> tuple[str, ...]:
        return tuple(p.task.id for p in self.assignments.get(vehicle_id, ()))


# ---------------------------------------------------------------------------------------------------------------------
# Survey pattern


def polygon_area(poly: Iterable[Point]) -> float:
    p = np.asarray(list(poly), dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def lawnmower(poly: Iterable[Point], spacing: float) -> tuple[Point, ...]:
    """Boustrophedon lanes `spacing` apart over a polygon, along its longer bounding-box side.

    Lanes are at spacing/2 from the edge so that a sensor swath `spacing` wide
    covers the polygon; each lane is clipped to the polygon (its outermost
    crossings, so a concave polygon is overflown across its notches).
    """
    p = np.asarray(list(poly), dtype=float)
    if p.ndim != 2 or p.shape[0] < 3 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise ValueError(f"survey area must be a polygon of >= 3 finite (x, y) points, got {p.tolist()}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"lane spacing must be > 0 m, got {spacing}")
    swap = np.ptp(p[:, 1]) > np.ptp(p[:, 0])  # lanes along y if the area is taller than wide
    q = p[:, ::-1] if swap else p
    y0, y1 = q[:, 1].min(), q[:, 1].max()
    n = max(1, math.ceil((y1 - y0) / spacing - 1e-9))
    lanes = [y0 + (i + 0.5) * (y1 - y0) / n for i in range(n)]
    out: list[Point] = []
    for k, y in enumerate(lanes):
        xs = []
        for a, b in zip(q, np.roll(q, -1, axis=0), strict=True):
            if (a[1] - y) * (b[1] - y) <= 0 and a[1] != b[1]:
                xs.append(a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]))
        if len(xs) < 2:
            continue
        seg = [(min(xs), y), (max(xs), y)]
        if k % 2:
            seg.reverse()
        out.extend(seg)
    if swap:
        out = [(y, x) for x, y in out]
    return tuple((float(x), float(y)) for x, y in out)


def path_length(points: Iterable[Point]) -> float:
    pts = list(points)
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False))


# ---------------------------------------------------------------------------------------------------------------------
# Route map: A* legs over the mission's zones


class RouteMap:
    """Transit legs between points: modified A* around no-fly zones / buildings and through hazards (cached)."""

    def __init__(self, mission: Mission, points: Iterable[Point]) -> None:
        cfg = mission.planning
        self.zones = mission.zones
        self._cache: dict[tuple[Point, Point], tuple[float, tuple[Point, ...]]] = {}
        self.grid = None
        if not self.zones:
            return
        pts = list(points)
        for z in self.zones:
            if z.polygon:
                pts.extend(z.polygon)
            else:
                pts.extend(
                    [(z.center[0] - z.radius, z.center[1] - z.radius), (z.center[0] + z.radius, z.center[1] + z.radius)]
                )
        xy = np.asarray(pts, dtype=float)
        lo, hi = xy.min(axis=0) - cfg.margin, xy.max(axis=0) + cfg.margin
        self.grid = A.Grid.covering(lo[0], lo[1], hi[0], hi[1], cfg.cell)
        polys = [
            np.asarray(z.polygon) if z.polygon else A.circle_polygon(z.center, z.radius)
            for z in self.zones
            if z.kind in ("no_fly", "building")
        ]
        self.blocked = A.rasterize_polygons(self.grid, polys) if polys else np.zeros(self.grid.shape, dtype=bool)
        circles = [
            A.HazardZone(z.center, z.radius, z.hazard_cost) for z in self.zones if z.kind == "hazard" and not z.polygon
        ]
        haz = A.hazard_field(self.grid, circles) if circles else np.zeros(self.grid.shape)
        for z in self.zones:
            if z.kind == "hazard" and z.polygon:
                haz = haz + z.hazard_cost * A.rasterize_polygons(self.grid, [np.asarray(z.polygon)])
        self.hazard = haz
        self.config = A.PlannerConfig(w_d=1.0, w_h=cfg.w_hazard, w_m=cfg.w_turn)

    def _free(self, p: Point) -> Point:
        """p, or the nearest free cell centre if p lies in a blocked cell or off the grid."""
        g = self.grid
        if self._inside(p):
            i, j = g.cell_of(p)
            if not self.blocked[i, j]:
                return p
        i = min(max(math.floor((p[0] - g.origin[0]) / g.cell), 0), g.shape[0] - 1)
        j = min(max(math.floor((p[1] - g.origin[1]) / g.cell), 0), g.shape[1] - 1)
        free = np.argwhere(~self.blocked)
        if free.size == 0:
            raise ValueError("every cell of the route grid is blocked")
        k = int(np.argmin(np.hypot(free[:, 0] - i, free[:, 1] - j)))
        return g.center((int(free[k, 0]), int(free[k, 1])))

    def _inside(self, p: Point) -> bool:
        g = self.grid
        return (
            g.origin[0] <= p[0] < g.origin[0] + g.shape[0] * g.cell
            and g.origin[1] <= p[1] < g.origin[1] + g.shape[1] * g.cell
        )

    def leg(self, a: Point, b: Point) -> tuple[float, tuple[Point, ...]]:
        """(length m, waypoints from a to b) of the planned transit leg."""
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if a == b:
            return 0.0, (a,)
        key = (a, b)
        if key in self._cache:
            return self._cache[key]
        if self.grid is None or A.segment_clear(self.grid, self.blocked, a, b) and not self.hazard.any():
            out = (math.dist(a, b), (a, b))
        else:
            fa, fb = self._free(a), self._free(b)
            res = A.astar(self.grid, fa, fb, hazard=self.hazard, blocked=self.blocked, config=self.config)
            if not res.found:
                out = (math.inf, (a, b))
            else:
                wps = A.smooth_path(
                    self.grid, A.extract_waypoints(res), blocked=self.blocked, hazard=self.hazard, config=self.config
                )
                # keep the lattice's end cell centres: a shortcut from the exact end point could clip a blocked cell
                pts = tuple(q for n, q in enumerate((a, *wps, b)) if n == 0 or q != (a, *wps, b)[n - 1])
                out = (path_length(pts), pts)
        self._cache[key] = out
        return out

    def distance(self, a: Point, b: Point) -> float:
        return self.leg(a, b)[0]


# ---------------------------------------------------------------------------------------------------------------------
# The planner


def _location(task: TaskRequest, positions: Mapping[str, Point]) -> Point:
    if task.type == "survey_area":
        p = np.asarray(task.area, dtype=float)
        return (float(p[:, 0].mean()), float(p[:, 1].mean()))
    if task.type == "escort":
        return positions.get(task.target, (0.0, 0.0))
    if task.point is not None:
        return task.point
    return (0.0, 0.0)


def plan_mission(
    mission: Mission,
    positions: Mapping[str, Point],
    *,
    available: Iterable[str] | None = None,
    returning: Iterable[str] = (),
    completed: Iterable[str] = (),
    previous: Plan | None = None,
    homes: Mapping[str, Point] | None = None,
    estimates: Mapping[str, Point] | None = None,
) -> Plan:
    """Plan (or re-plan) the mission for the vehicles that are available.

    Args:
        mission: the mission.
        positions: current (x, y) of each vehicle, m ENU (a vehicle without a
            position is planned from its home, else the origin).
        available: vehicles that can take tasks (default: every mission vehicle).
        returning: vehicles that must go home (they get a return task only).
        completed: task ids already done (not planned again).
        previous: the plan in force: formation members and single-task routes are kept where still valid.
        homes: home (x, y) per vehicle (default: the mission's, else the current position).
        estimates: current (x, y) estimate of targets (fused tracks), m ENU; default the mission's positions.
    """
    done = set(completed)
    ret = [v for v in mission.vehicles if v in set(returning)]
    avail = [v for v in mission.vehicles if (available is None or v in set(available)) and v not in ret]
    homes = dict(homes or {})
    pos: dict[str, Point] = {}
    for v in mission.vehicles:
        info = mission.info(v)
        home = homes.get(v) or info.home
        p = positions.get(v) or home or (0.0, 0.0)
        pos[v] = (float(p[0]), float(p[1]))
        homes.setdefault(v, home or pos[v])
    assignments: dict[str, list[PlannedTask]] = {v: [] for v in mission.vehicles}
    unassigned: list[tuple[str, str]] = []
    members_of: dict[str, tuple[str, ...]] = {}

    singles = [t for t in mission.tasks if t.type not in TEAM_TASK_TYPES and t.type != "return" and t.id not in done]
    patterns = {t.id: lawnmower(t.area, t.lane_spacing) for t in singles if t.type == "survey_area"}
    locs = {t.id: _location(t, pos) for t in singles}
    est = {k: (float(v[0]), float(v[1])) for k, v in (estimates or {}).items()}

    def target_xy(target_id: str) -> Point:
        return est.get(target_id) or tuple(mission.target(target_id).position[:2])

    centres = [target_xy(t.target) for t in mission.tasks if t.type in TEAM_TASK_TYPES]
    centres += [mission.target(t.target).position[:2] for t in mission.tasks if needs_localization(t)]
    rmap = RouteMap(
        mission,
        [*pos.values(), *homes.values(), *locs.values(), *centres, *(p for pat in patterns.values() for p in pat)],
    )

    # 1.-2. team tasks and standing tasks (orbit / escort without a duration never end) need dedicated vehicles.
    # A formation of `members: 0` takes every capable vehicle first; the slots of sized formations and the
    # standing tasks are then filled together by an optimal assignment on transit time (scipy's Hungarian
    # method), a vehicle keeping its previous task at no cost. With fewer vehicles than slots, the lower
    # priority rows go first (at equal priority a formation slot outranks a standing task).
    busy: set[str] = set()
    team = [t for t in mission.tasks if t.type in TEAM_TASK_TYPES and t.id not in done]
    standing = [t for t in singles if t.type in ("orbit_point", "escort") and t.duration == 0]
    singles = [t for t in singles if t not in standing]
    members: dict[str, list[str]] = {t.id: [] for t in team}
    for task in (t for t in team if t.members == 0):
        members[task.id] = [v for v in avail if v not in busy and task.required <= mission.info(v).capabilities]
        busy.update(members[task.id])
    prev_owner: dict[str, set[str]] = {}
    if previous is not None:
        for v, ts in previous.assignments.items():
            for pt in ts:
                prev_owner.setdefault(pt.task.id, set()).add(v)
    where = {t.id: target_xy(t.target) for t in team}
    where.update({t.id: locs[t.id] for t in standing})
    rows = [(t, k) for t in team if t.members > 0 for k in range(t.members)] + [(t, 0) for t in standing]
    rows.sort(key=lambda r: (-r[0].priority, r[0].type not in TEAM_TASK_TYPES, r[1]))
    free = [v for v in avail if v not in busy]
    capable_rows = [r for r in rows if any(r[0].required <= mission.info(v).capabilities for v in free)]
    rows = capable_rows[: len(free)]
    if rows:
        cost = np.full((len(rows), len(free)), 1e12)
        for i, (t, _) in enumerate(rows):
            for j, v in enumerate(free):
                info = mission.info(v)
                if t.required <= info.capabilities:
                    d = rmap.distance(pos[v], where[t.id])
                    if math.isfinite(d):
                        cost[i, j] = 0.0 if v in prev_owner.get(t.id, ()) else d / info.speed
        for i, j in zip(*linear_sum_assignment(cost), strict=True):
            if cost[i, j] >= 1e12:
                continue
            t, v = rows[i][0], free[j]
            busy.add(v)
            if t.type in TEAM_TASK_TYPES:
                members[t.id].append(v)
            else:
                assignments[v].append(PlannedTask(t, rmap.leg(pos[v], where[t.id])[1]))
    for task in team:
        got = tuple(sorted(members[task.id], key=mission.vehicles.index))
        want = task.members or len(got)
        if not got:
            why = f"needs {sorted(task.required)}" if task.required else "no vehicle free"
            unassigned.append((task.id, f"no available vehicle for the formation ({why})"))
            continue
        if len(got) < want:
            unassigned.append((task.id, f"only {len(got)} of {want} formation members available (flying with them)"))
        members_of[task.id] = got
        fp = formation_plan(mission, task, got, center=est.get(task.target))
        lid = localize_task_id(task.target)
        search = None
        if needs_localization(task) and lid not in done:
            f = task.formation
            p0 = tuple(float(c) for c in mission.target(task.target).position[:2])
            search = TaskRequest(
                lid, "localize", task.target, point=p0, radius=f.radius, altitude=f.altitude, speed=f.airspeed,
                required=task.required, priority=task.priority,
            )  # fmt: skip
        for v in got:
            here = pos[v]
            if search is not None:
                leg = rmap.leg(here, search.point)[1]
                assignments[v].append(PlannedTask(search, leg))
                here = search.point
            assignments[v].append(PlannedTask(task, rmap.leg(here, where[task.id])[1], formation=fp))
    placed = {p.task.id for ts in assignments.values() for p in ts}
    for t in standing:
        if t.id not in placed:
            unassigned.append(
                (t.id, f"no free vehicle with {sorted(t.required) or 'any capability'} for a standing task")
            )

    # 3. finite single tasks by auction
    bidders = [v for v in avail if v not in busy]
    routes: dict[str, tuple[str, ...]] = {}
    total = 0.0
    if singles and bidders:
        avs = [
            AuctionVehicle(
                v, pos[v], mission.info(v).speed, mission.info(v).capabilities, mission.info(v).endurance, home=homes[v]
            )
            for v in bidders
        ]
        ats = []
        for t in singles:
            length = 0.0
            if t.id in patterns:
                pat = patterns[t.id]
                length = rmap.distance(locs[t.id], pat[0]) + path_length(pat) + rmap.distance(pat[-1], locs[t.id])
            ats.append(AuctionTask(t.id, locs[t.id], t.required, service_time=t.duration, service_length=length))
        initial = None
        if previous is not None:
            ids = {t.id for t in singles}
            initial = {v: [t for t in previous.routes.get(v, ()) if t in ids] for v in bidders}
        try:
            alloc = sequential_auction(avs, ats, initial=initial, distance=rmap.distance)
        except ValueError:  # a kept route became infeasible (the vehicle moved, endurance dropped): start afresh
            alloc = sequential_auction(avs, ats, distance=rmap.distance)
        total = alloc.total_cost
        by_id = {t.id: t for t in singles}
        for r in alloc.routes:
            routes[r.vehicle_id] = r.task_ids
            here = pos[r.vehicle_id]
            for tid in r.task_ids:
                t = by_id[tid]
                pat = patterns.get(tid, ())
                goal = pat[0] if pat else locs[tid]
                _, leg = rmap.leg(here, goal)
                assignments[r.vehicle_id].append(PlannedTask(t, leg + pat[1:] if pat else leg, pattern=pat))
                here = pat[-1] if pat else goal
        unassigned.extend((u.task_id, u.reason) for u in alloc.unassigned)
    elif singles:
        unassigned.extend(
            (t.id, "no vehicle free for single tasks (all are in formations or unavailable)") for t in singles
        )

    # 4. returns
    for v in ret:
        t = TaskRequest(f"return_{v}", "return", point=homes[v])
        _, leg = rmap.leg(pos[v], homes[v])
        assignments[v].append(PlannedTask(t, leg))
    return Plan({v: tuple(ts) for v, ts in assignments.items()}, tuple(unassigned), total, routes, members_of, rmap)


__all__ = ["Plan", "PlannedTask", "RouteMap", "lawnmower", "path_length", "plan_mission", "polygon_area"]
