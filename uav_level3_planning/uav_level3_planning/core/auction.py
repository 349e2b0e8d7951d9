"""Task allocation by auction for the mission planning agent (level 3).

Seed 000 ("mission planning ... task allocation ... market based methods,
and especially auction theory"; ARCHITECTURE.md §5 mission_planning_agent and
§6.4): tasks are allocated to heterogeneous vehicles by auction, a vehicle's
bid being the **marginal cost of inserting the task into its current route**
at the best position, with capability and endurance constraints, and the
tasks of a lost vehicle are re-auctioned among the survivors.

Model (ENU metres, seconds):

* a :class:`Vehicle` starts at ``position``, flies straight legs at ``speed``
  and, if ``home`` is set, must end its route there (the return leg is part
  of the cost);
* a :class:`Task` is serviced at ``location`` (a point, or the centroid of
  an area); servicing takes ``service_time`` seconds plus ``service_length``
  metres flown at the vehicle's speed (e.g. a survey pattern that starts and
  ends at the centroid), and needs every capability in ``required``;
* the cost of a route is its duration: ``(travel + Σ service_length) / speed
  + Σ service_time`` (s).  It must not exceed the vehicle's ``endurance`` (s)
  and its length (travel + service lengths) must not exceed ``max_range`` (m);
* the team objective is lexicographic: as many tasks as possible, then the
  least total cost (sum of route durations, "min-sum").  An empty route is
  always allowed (it costs the return leg home if ``home`` is set).

Leg lengths are straight-line distances unless a ``distance`` callable is
given (e.g. A* path lengths from :mod:`uav_level3_planning.core.astar`); it
should satisfy the triangle inequality (shortest-path lengths do), otherwise
removing a task could lengthen a route (the polish then skips such moves).

Algorithms:

* :func:`sequential_auction` — sequential single-item auction: each round
  every vehicle bids its best-insertion marginal cost on every unassigned
  task and the lowest bid over all (vehicle, task) pairs wins; then, by
  default, a polish (local search, ruin-and-recreate re-auctions of a few
  tasks, route consolidation; moves accepted only if every constraint still
  holds) that brings it within a few per cent of the optimum;
* :func:`improve_allocation` — the local search alone, on any allocation;
* :func:`cbba` — consensus-based bundle algorithm (Choi, Brunet & How 2009)
  simulated with synchronous message rounds over a communication graph;
  bids are warped (non-decreasing along a bundle) so it converges;
* :func:`reauction` — re-allocate the tasks of a lost vehicle into the
  survivors' current routes;
* :func:`solve_exact` — exact optimum for small instances (Held–Karp route
  DP per vehicle and subset, then a subset DP over vehicles), the reference
  of the tests;
* :func:`check_allocation` — lists every constraint an allocation violates.

Pure Python: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

__all__ = [
    "Allocation",
    "RouteEval",
    "Task",
    "Unassigned",
    "Vehicle",
    "VehicleRoute",
    "cbba",
    "check_allocation",
    "evaluate_route",
    "improve_allocation",
    "reauction",
    "sequential_auction",
    "solve_exact",
]

Point = tuple[float, float]
DistanceFn = Callable[[Point, Point], float]

# Route evaluations remembered by _Problem.time_length (cleared when full).
_MEMO_SIZE: int = 200_000
# Problems larger than this (vehicles x tasks) get proportionally fewer ruin-and-recreate rounds.
_POLISH_FULL_SIZE: int = 400
# Above this many tasks the local search uses granular neighbourhoods of the _GRANULAR_K nearest tasks.
_GRANULAR_ABOVE: int = 30
_GRANULAR_K: int = 10
# Slack on endurance / range comparisons (relative to the limit), so that a route that exactly meets a limit is kept.
_REL_TOL: float = 1e-9
# A local-search move must lower the total cost by at least this much (s) to be accepted.
_IMPROVE_EPS: float = 1e-9
# Record-to-record acceptance of the polish: a candidate within this fraction of the best cost may replace the current.
_RRT_THRESHOLD: float = 0.05
# Relative bid noise of the randomised recreate step of the polish.
_RECREATE_NOISE: float = 0.5


def _point(value: object, what: str) -> Point:
    try:
        x, y = (float(c) for c in value)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a pair of numbers (x, y) in m, ENU; got {value!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{what} must be finite; got {value!r}")
    return (x, y)


def _string_set(value: object, what: str) -> frozenset[str]:
    if isinstance(value, str):
        raise ValueError(f"{what} must be a set of strings, not the string {value!r} (write {{{value!r}}})")
    try:
        items = frozenset(value)  # type: ignore[arg-type]
    except TypeError as exc:
        raise ValueError(f"{what} must be a set of strings; got {value!r}") from exc
    if not all(isinstance(s, str) and s for s in items):
        raise ValueError(f"{what} must contain non-empty strings only; got {sorted(map(repr, items))}")
    return items


@dataclass(frozen=True)
class Vehicle:
    """A bidder.

    Attributes:
        id: vehicle id (unique in a problem).
        position: current position (x, y), m, ENU.
        speed: cruise ground speed, m/s (> 0).
        capabilities: what the vehicle can do, e.g. ``{"camera", "fixed_wing"}``.
        endurance: remaining flight time available for the route, s (> 0, may be inf).
        max_range: remaining distance available for the route, m (> 0, may be inf).
        home: if set, the route ends there (return leg included in cost and limits).
    """

    id: str
    position: Point
    speed: float
    capabilities: frozenset[str] = frozenset()
    endurance: float = math.inf
    max_range: float = math.inf
    home: Point | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"vehicle id must be a non-empty string; got {self.id!r}")
        object.__setattr__(self, "position", _point(self.position, f"vehicle {self.id} position"))
        if self.home is not None:
            object.__setattr__(self, "home", _point(self.home, f"vehicle {self.id} home"))
        object.__setattr__(self, "capabilities", _string_set(self.capabilities, f"vehicle {self.id} capabilities"))
        speed = float(self.speed)
        if not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"vehicle {self.id}: speed must be finite and > 0 m/s; got {self.speed!r}")
        object.__setattr__(self, "speed", speed)
        for name in ("endurance", "max_range"):
            val = float(getattr(self, name))
            if math.isnan(val) or val <= 0.0:
                raise ValueError(f"vehicle {self.id}: {name} must be > 0 (inf for unlimited); got {val!r}")
            object.__setattr__(self, name, val)


@dataclass(frozen=True)
class Task:
    """An item to allocate.

    Attributes:
        id: task id (unique in a problem).
        location: where it is serviced (point, or area centroid), m, ENU.
        required: capabilities a vehicle needs for it.
        service_time: time spent servicing independent of the vehicle, s (>= 0).
        service_length: distance flown while servicing (survey pattern from and
            back to ``location``), m (>= 0); takes ``service_length / speed``.
    """

    id: str
    location: Point
    required: frozenset[str] = frozenset()
    service_time: float = 0.0
    service_length: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"task id must be a non-empty string; got {self.id!r}")
        object.__setattr__(self, "location", _point(self.location, f"task {self.id} location"))
        object.__setattr__(self, "required", _string_set(self.required, f"task {self.id} required"))
        for name in ("service_time", "service_length"):
            val = float(getattr(self, name))
            if not (math.isfinite(val) and val >= 0.0):
                raise ValueError(f"task {self.id}: {name} must be finite and >= 0; got {val!r}")
            object.__setattr__(self, name, val)


@dataclass(frozen=True)
class RouteEval:
    """Duration, length and feasibility of one vehicle's route (see :func:`evaluate_route`)."""

    time: float  # s, the route cost
    length: float  # m, travel + service lengths
    capable: bool  # the vehicle has every capability the tasks need
    within_endurance: bool
    within_range: bool

    @property
    def feasible(self) -> bool:
        return self.capable and self.within_endurance and self.within_range


@dataclass(frozen=True)
class VehicleRoute:
    """One vehicle's part of an allocation: tasks in visiting order and the route's cost."""

    vehicle_id: str
    task_ids: tuple[str, ...]
    cost: float  # s, route duration
    length: float  # m


@dataclass(frozen=True)
class Unassigned:
    """A task no vehicle got, and why."""

    task_id: str
    reason: str


@dataclass(frozen=True)
class Allocation:
    """Result of an allocation.

    Attributes:
        routes: one entry per vehicle (in the order the vehicles were given).
        unassigned: tasks left out, with the reason.
        total_cost: sum of the route costs, s.
        method: ``"ssi"``, ``"ssi+ls"``, ``"cbba"``, ``"exact"``, ``"reauction"``...
        rounds: auction rounds / CBBA message rounds used (0 for the exact solver).
        converged: False only if CBBA hit its round limit (conflicts were then
            resolved by the lowest bid).
    """

    routes: tuple[VehicleRoute, ...]
    unassigned: tuple[Unassigned, ...]
    total_cost: float
    method: str
    rounds: int = 0
    converged: bool = True

    def route(self, vehicle_id: str) -> VehicleRoute:
        """The route of ``vehicle_id`` (ValueError if the vehicle is not in the allocation)."""
        for r in self.routes:
            if r.vehicle_id == vehicle_id:
                return r
        raise ValueError(f"vehicle {vehicle_id!r} is not in this allocation")

    @property
    def assignment(self) -> dict[str, str]:
        """task id -> vehicle id for every assigned task."""
        return {t: r.vehicle_id for r in self.routes for t in r.task_ids}

    @property
    def n_assigned(self) -> int:
        return sum(len(r.task_ids) for r in self.routes)


# ---------------------------------------------------------------------------------------------------------------------
# Problem data (indices, distance matrices) shared by all solvers.


def _euclid(a: Point, b: Point) -> float:
    return math.hypot(b[0] - a[0], b[1] - a[1])


class _Problem:
    """Vehicles, tasks and precomputed leg lengths, all by index."""

    def __init__(self, vehicles: Sequence[Vehicle], tasks: Sequence[Task], distance: DistanceFn | None) -> None:
        self.vehicles = tuple(vehicles)
        self.tasks = tuple(tasks)
        for v in self.vehicles:
            if not isinstance(v, Vehicle):
                raise ValueError(f"vehicles must be Vehicle instances; got {type(v).__name__}")
        for t in self.tasks:
            if not isinstance(t, Task):
                raise ValueError(f"tasks must be Task instances; got {type(t).__name__}")
        _unique([v.id for v in self.vehicles], "vehicle")
        _unique([t.id for t in self.tasks], "task")
        dist = distance or _euclid
        nt = len(self.tasks)
        loc = [t.location for t in self.tasks]
        self.d = [[0.0 if a == b else _leg(dist, loc[a], loc[b]) for b in range(nt)] for a in range(nt)]
        self.d_start = [[_leg(dist, v.position, loc[b]) for b in range(nt)] for v in self.vehicles]
        self.d_home = [
            [_leg(dist, loc[a], v.home) for a in range(nt)] if v.home is not None else None for v in self.vehicles
        ]
        self.d_start_home = [_leg(dist, v.position, v.home) if v.home is not None else 0.0 for v in self.vehicles]
        self.task_index = {t.id: i for i, t in enumerate(self.tasks)}
        self.vehicle_index = {v.id: i for i, v in enumerate(self.vehicles)}
        self.capable = [[t.required <= v.capabilities for t in self.tasks] for v in self.vehicles]
        self._memo: dict[tuple[int, tuple[int, ...]], tuple[float, float]] = {}  # route -> (time, length)
        # granular neighbourhoods for large problems: moves only towards routes holding one of a task's nearest
        self.near: list[frozenset[int]] | None = None
        if nt > _GRANULAR_ABOVE:
            self.near = [
                frozenset(sorted(range(nt), key=lambda b, a=a: (self.d[a][b], b))[1 : _GRANULAR_K + 1])
                for a in range(nt)
            ]

    def near_route(self, t: int, seq: Sequence[int]) -> bool:
        """Is route ``seq`` a candidate for task ``t`` (always, below the granular size; else empty or near)?"""
        if self.near is None or not seq:
            return True
        nb = self.near[t]
        return any(u in nb for u in seq)

    # -- route evaluation --------------------------------------------------------------------------------------------

    def travel(self, v: int, seq: Sequence[int]) -> float:
        if not seq:
            return self.d_start_home[v]
        s = self.d_start[v][seq[0]]
        d = self.d
        for a, b in zip(seq, seq[1:], strict=False):
            s += d[a][b]
        dh = self.d_home[v]
        if dh is not None:
            s += dh[seq[-1]]
        return s

    def service(self, seq: Iterable[int]) -> tuple[float, float]:
        tl = self.tasks
        st = sl = 0.0
        for i in seq:
            st += tl[i].service_time
            sl += tl[i].service_length
        return st, sl

    def time_length(self, v: int, seq: Sequence[int]) -> tuple[float, float]:
        key = (v, tuple(seq))
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        st, sl = self.service(seq)
        length = self.travel(v, seq) + sl
        out = (length / self.vehicles[v].speed + st, length)
        if len(self._memo) >= _MEMO_SIZE:
            self._memo.clear()
        self._memo[key] = out
        return out

    def fits(self, v: int, time: float, length: float) -> bool:
        veh = self.vehicles[v]
        return time <= veh.endurance * (1.0 + _REL_TOL) and length <= veh.max_range * (1.0 + _REL_TOL)

    def feasible(self, v: int, seq: Sequence[int]) -> bool:
        """Capabilities, endurance and range of a route (an empty route is always allowed)."""
        if not seq:
            return True
        if not all(self.capable[v][i] for i in seq):
            return False
        return self.fits(v, *self.time_length(v, seq))

    def cost(self, v: int, seq: Sequence[int]) -> float:
        return self.time_length(v, seq)[0]

    def best_insertion(self, v: int, seq: Sequence[int], t: int) -> tuple[float, int] | None:
        """Cheapest feasible position for task ``t`` in route ``seq`` of vehicle ``v``: ``(marginal s, pos)``."""
        if not self.capable[v][t]:
            return None
        veh = self.vehicles[v]
        time, length = self.time_length(v, seq)
        task = self.tasks[t]
        extra_len = task.service_length
        extra_time = task.service_time
        dt = self.d[t]
        dh = self.d_home[v]
        best: tuple[float, int] | None = None
        n = len(seq)
        for pos in range(n + 1):
            d_prev_t = self.d_start[v][t] if pos == 0 else self.d[seq[pos - 1]][t]
            if pos < n:
                d_t_next = dt[seq[pos]]
                d_prev_next = self.d_start[v][seq[0]] if pos == 0 else self.d[seq[pos - 1]][seq[pos]]
            elif dh is not None:  # appended before the return leg home
                d_t_next = dh[t]
                d_prev_next = self.d_start_home[v] if n == 0 else dh[seq[-1]]
            else:  # appended at the open end
                d_t_next = d_prev_next = 0.0
            dlen = d_prev_t + d_t_next - d_prev_next + extra_len
            if not math.isfinite(dlen):  # an unreachable leg (a distance function may return inf)
                continue
            dtime = dlen / veh.speed + extra_time
            if not self.fits(v, time + dtime, length + dlen):
                continue
            if best is None or dtime < best[0] - 1e-12:
                best = (dtime, pos)
        return best

    # -- results -----------------------------------------------------------------------------------------------------

    def allocation(
        self,
        routes: Sequence[Sequence[int]],
        method: str,
        rounds: int = 0,
        converged: bool = True,
        reasons: Mapping[int, str] | None = None,
    ) -> Allocation:
        out = []
        assigned: set[int] = set()
        for v, seq in enumerate(routes):
            time, length = self.time_length(v, seq)
            out.append(VehicleRoute(self.vehicles[v].id, tuple(self.tasks[i].id for i in seq), time, length))
            assigned.update(seq)
        missing = [i for i in range(len(self.tasks)) if i not in assigned]
        unassigned = tuple(
            Unassigned(self.tasks[i].id, (reasons or {}).get(i) or self.why_unassigned(i, routes)) for i in missing
        )
        return Allocation(tuple(out), unassigned, sum(r.cost for r in out), method, rounds, converged)

    def why_unassigned(self, t: int, routes: Sequence[Sequence[int]]) -> str:
        task = self.tasks[t]
        capable = [v for v in range(len(self.vehicles)) if self.capable[v][t]]
        if not self.vehicles:
            return "no vehicles"
        if not capable:
            have = set().union(*(v.capabilities for v in self.vehicles))
            missing = sorted(task.required - have)
            if missing:
                return f"capability: no vehicle has {missing} (task needs {sorted(task.required)})"
            return f"capability: no single vehicle has all of {sorted(task.required)}"
        parts = []
        for v in capable:
            veh = self.vehicles[v]
            alone_time, alone_len = self.time_length(v, [t])
            if not self.fits(v, alone_time, alone_len):
                parts.append(
                    f"{veh.id} alone needs {alone_time:.1f} s / {alone_len:.0f} m"
                    f" (endurance {veh.endurance:.1f} s, range {veh.max_range:.0f} m)"
                )
            else:
                time, length = self.time_length(v, routes[v])
                parts.append(f"{veh.id} is loaded ({time:.1f} s / {length:.0f} m used, no room left)")
        return "endurance/range: " + "; ".join(parts)


def _leg(dist: DistanceFn, a: Point, b: Point) -> float:
    d = float(dist(a, b))
    if not (d >= 0.0) or math.isnan(d):
        raise ValueError(f"distance({a}, {b}) must be >= 0 (inf for unreachable); got {d!r}")
    return d


def _unique(ids: Sequence[str], what: str) -> None:
    seen: set[str] = set()
    for i in ids:
        if i in seen:
            raise ValueError(f"duplicate {what} id {i!r}")
        seen.add(i)


def _initial_routes(prob: _Problem, initial: Mapping[str, Sequence[str]] | None) -> list[list[int]]:
    routes: list[list[int]] = [[] for _ in prob.vehicles]
    if not initial:
        return routes
    used: set[str] = set()
    for vid, tids in initial.items():
        if vid not in prob.vehicle_index:
            raise ValueError(f"initial route for unknown vehicle {vid!r}")
        v = prob.vehicle_index[vid]
        for tid in tids:
            if tid not in prob.task_index:
                raise ValueError(f"initial route of {vid} names unknown task {tid!r}")
            if tid in used:
                raise ValueError(f"task {tid!r} appears in more than one initial route")
            used.add(tid)
            routes[v].append(prob.task_index[tid])
        seq = routes[v]
        if not all(prob.capable[v][i] for i in seq):
            bad = [prob.tasks[i].id for i in seq if not prob.capable[v][i]]
            raise ValueError(f"initial route of {vid} contains tasks it lacks the capabilities for: {bad}")
        time, length = prob.time_length(v, seq)
        if seq and not prob.fits(v, time, length):
            veh = prob.vehicles[v]
            raise ValueError(
                f"initial route of {vid} already exceeds its limits: {time:.1f} s / {length:.0f} m"
                f" (endurance {veh.endurance:.1f} s, range {veh.max_range:.0f} m)"
            )
    return routes


# ---------------------------------------------------------------------------------------------------------------------
# Sequential single-item auction and local search.


def _ssi(
    prob: _Problem,
    routes: list[list[int]],
    pending: Sequence[int],
    rng: random.Random | None = None,
    noise: float = 0.0,
) -> int:
    """Sequential single-item auction of ``pending`` into ``routes`` (in place); returns the number of rounds.

    With ``rng`` and ``noise`` > 0 (used by the polish only) each bid is
    scaled by a random factor in [1, 1 + noise) when bids are compared.
    """
    unassigned = sorted(pending)
    rounds = 0
    if not (rng is not None and noise > 0.0):
        return _ssi_cached(prob, routes, unassigned)
    while unassigned:
        rounds += 1
        best: tuple[float, int, int, int] | None = None  # (bid, vehicle, task, pos)
        for t in unassigned:
            for v in range(len(prob.vehicles)):
                ins = prob.best_insertion(v, routes[v], t)
                if ins is None:
                    continue
                bid = ins[0] * (1.0 + noise * rng.random()) if rng is not None and noise > 0.0 else ins[0]
                if best is None or bid < best[0] - 1e-12:
                    best = (bid, v, t, ins[1])
        if best is None:
            break
        _, v, t, pos = best
        routes[v].insert(pos, t)
        unassigned.remove(t)
    return rounds


def _ssi_cached(prob: _Problem, routes: list[list[int]], unassigned: list[int]) -> int:
    """:func:`_ssi` without noise, with a bid table: a round changes only the winner's route, so only its bids
    are recomputed (the same bids, the same winner in the same order: the result is identical)."""
    nv = len(prob.vehicles)
    bids: dict[int, list[tuple[float, int] | None]] = {
        t: [prob.best_insertion(v, routes[v], t) for v in range(nv)] for t in unassigned
    }
    rounds = 0
    while unassigned:
        rounds += 1
        best: tuple[float, int, int, int] | None = None  # (bid, vehicle, task, pos)
        for t in unassigned:
            row = bids[t]
            for v in range(nv):
                ins = row[v]
                if ins is not None and (best is None or ins[0] < best[0] - 1e-12):
                    best = (ins[0], v, t, ins[1])
        if best is None:
            break
        _, v, t, pos = best
        routes[v].insert(pos, t)
        unassigned.remove(t)
        del bids[t]
        for u in unassigned:
            bids[u][v] = prob.best_insertion(v, routes[v], u)
    return rounds


def _local_search(prob: _Problem, routes: list[list[int]], max_passes: int = 200) -> None:
    """Improve ``routes`` in place: leftovers, 2-opt, relocate, or-opt, exchange; first improvement, to a local optimum.

    Every move keeps all routes feasible; a move is taken only if it assigns a
    leftover task (more tasks first) or lowers the total cost by more than
    ``_IMPROVE_EPS``.
    """
    nv = len(prob.vehicles)
    costs = [prob.cost(v, r) for v, r in enumerate(routes)]

    def set_route(v: int, seq: list[int]) -> None:
        routes[v] = seq
        costs[v] = prob.cost(v, seq)

    for _ in range(max_passes):
        improved = False
        # 0. leftovers: a task nobody has, if it now fits anywhere.
        assigned = {t for r in routes for t in r}
        leftovers = [t for t in range(len(prob.tasks)) if t not in assigned]
        if leftovers:
            before = len(leftovers)
            _ssi(prob, routes, leftovers)
            for t in [t for t in leftovers if not any(t in r for r in routes)]:
                _eject_insert(prob, routes, t)
            if sum(len(r) for r in routes) > len(prob.tasks) - before:
                for v in range(nv):
                    costs[v] = prob.cost(v, routes[v])
                improved = True
        # 1. 2-opt inside each route.
        for v in range(nv):
            seq = routes[v]
            n = len(seq)
            for i in range(n - 1):
                for j in range(i + 1, n):
                    cand = seq[:i] + seq[i : j + 1][::-1] + seq[j + 1 :]
                    c = prob.cost(v, cand)
                    if c < costs[v] - _IMPROVE_EPS:
                        set_route(v, cand)
                        seq = cand
                        improved = True
        # 2. relocate one task to the best position of any route (its own included).
        for a in range(nv):
            pos = 0
            while pos < len(routes[a]):
                t = routes[a][pos]
                rest = routes[a][:pos] + routes[a][pos + 1 :]
                if not prob.feasible(a, rest):  # only possible with a non-metric distance function
                    pos += 1
                    continue
                c_rest = prob.cost(a, rest)
                gain_remove = costs[a] - c_rest
                best: tuple[float, int, int] | None = None
                for b in range(nv):
                    base = rest if b == a else routes[b]
                    if b != a and not prob.near_route(t, base):
                        continue
                    ins = prob.best_insertion(b, base, t)
                    if ins is None:
                        continue
                    delta = ins[0] - gain_remove
                    if delta < -_IMPROVE_EPS and (best is None or delta < best[0]):
                        best = (delta, b, ins[1])
                if best is not None:
                    _, b, p = best
                    if b == a:
                        rest.insert(p, t)
                        set_route(a, rest)
                    else:
                        set_route(a, rest)
                        nb = list(routes[b])
                        nb.insert(p, t)
                        set_route(b, nb)
                    improved = True
                    continue  # same index now holds the next task
                pos += 1
        # 2b. or-opt: move a segment of 2 or 3 consecutive tasks (either direction) into another route.
        for a in range(nv):
            for seg_len in (2, 3):
                moved = False
                for i in range(len(routes[a]) - seg_len + 1):
                    seg = routes[a][i : i + seg_len]
                    rest = routes[a][:i] + routes[a][i + seg_len :]
                    if not prob.feasible(a, rest):
                        continue
                    gain_remove = costs[a] - prob.cost(a, rest)
                    for b in range(nv):
                        if b == a or not all(prob.capable[b][t] for t in seg):
                            continue
                        if not prob.near_route(seg[0], routes[b]):
                            continue
                        rb = routes[b]
                        for piece in (seg, seg[::-1]):
                            for p in range(len(rb) + 1):
                                cand = rb[:p] + piece + rb[p:]
                                time, length = prob.time_length(b, cand)
                                if time - costs[b] - gain_remove < -_IMPROVE_EPS and prob.fits(b, time, length):
                                    set_route(a, rest)
                                    set_route(b, cand)
                                    improved = moved = True
                                    break
                            if moved:
                                break
                        if moved:
                            break
                    if moved:
                        break
        # 3. exchange two tasks of different routes, each re-inserted at its best position.
        for a in range(nv):
            for b in range(a + 1, nv):
                done = False
                for ia, ta in enumerate(routes[a]):
                    if not prob.capable[b][ta]:
                        continue
                    for ib, tb in enumerate(routes[b]):
                        if not prob.capable[a][tb]:
                            continue
                        if prob.near is not None and tb not in prob.near[ta]:
                            continue
                        ra = routes[a][:ia] + routes[a][ia + 1 :]
                        rb = routes[b][:ib] + routes[b][ib + 1 :]
                        ins_a = prob.best_insertion(a, ra, tb)
                        ins_b = prob.best_insertion(b, rb, ta)
                        if ins_a is None or ins_b is None:
                            continue
                        ra.insert(ins_a[1], tb)
                        rb.insert(ins_b[1], ta)
                        ca, cb = prob.cost(a, ra), prob.cost(b, rb)
                        if ca + cb < costs[a] + costs[b] - _IMPROVE_EPS:
                            set_route(a, ra)
                            set_route(b, rb)
                            improved = done = True
                            break
                    if done:
                        break
        if not improved:
            return


def _improve_order(prob: _Problem, v: int, seq: list[int]) -> list[int]:
    """Intra-route 2-opt and or-opt (move one task) to a local optimum of the route duration."""
    seq = list(seq)
    cost = prob.cost(v, seq)
    improved = True
    while improved:
        improved = False
        n = len(seq)
        for i in range(n - 1):
            for j in range(i + 1, n):
                cand = seq[:i] + seq[i : j + 1][::-1] + seq[j + 1 :]
                c = prob.cost(v, cand)
                if c < cost - _IMPROVE_EPS:
                    seq, cost, improved = cand, c, True
        for i in range(n):
            rest = seq[:i] + seq[i + 1 :]
            for p in range(n):
                if p == i:
                    continue
                cand = rest[:p] + [seq[i]] + rest[p:]
                c = prob.cost(v, cand)
                if c < cost - _IMPROVE_EPS:
                    seq, cost, improved = cand, c, True
                    break
    return seq


def _tight_insert(prob: _Problem, v: int, seq: list[int], t: int) -> list[int] | None:
    """Route ``seq`` of ``v`` with task ``t`` added, feasible, or None.

    Tries the best insertion first; if no position fits the limits, inserts at
    each position and re-orders the route (:func:`_improve_order`), which finds
    feasible orders plain insertion misses when endurance is tight.
    """
    if not prob.capable[v][t]:
        return None
    ins = prob.best_insertion(v, seq, t)
    if ins is not None:
        return seq[: ins[1]] + [t] + seq[ins[1] :]
    best: tuple[float, list[int]] | None = None
    for pos in range(len(seq) + 1):
        cand = _improve_order(prob, v, seq[:pos] + [t] + seq[pos:])
        if prob.feasible(v, cand):
            c = prob.cost(v, cand)
            if best is None or c < best[0] - 1e-12:
                best = (c, cand)
    return None if best is None else best[1]


def _consolidate(prob: _Problem, routes: list[list[int]], max_passes: int = 20) -> None:
    """Give the tasks of one or two routes to one vehicle, if that lowers the total cost (in place).

    For every pair of routes (a, b), a == b included, and every vehicle c, the
    union of the two routes is merged into c's route (c in {a, b} merges one
    into the other; c elsewhere moves both); the best improving move is taken,
    followed by a local search, until none helps.  This escapes the optimum of
    single-task moves when one fast vehicle should serve a cluster several
    slower ones hold.
    """
    nv = len(prob.vehicles)
    for _ in range(max_passes):
        costs = [prob.cost(v, r) for v, r in enumerate(routes)]
        best: tuple[float, dict[int, list[int]]] | None = None
        for a in range(nv):
            if not routes[a]:
                continue
            for b in range(a, nv):
                if b != a and not routes[b]:
                    continue
                moved = routes[a] + (routes[b] if b != a else [])
                for c in range(nv):
                    if c == a and b == a:
                        continue
                    if not all(prob.capable[c][t] for t in moved):
                        continue
                    keep = [] if c in (a, b) else routes[c]
                    extra = [t for t in moved if t not in keep]
                    new_c = _merge_into(prob, c, routes[c] if c in (a, b) else keep, extra)
                    if new_c is None:
                        continue
                    change = {a: [], b: [], c: new_c}
                    delta = sum(prob.cost(v, r) - costs[v] for v, r in change.items())
                    if delta < -_IMPROVE_EPS and (best is None or delta < best[0]):
                        best = (delta, change)
        if best is None:
            return
        for v, r in best[1].items():
            routes[v] = r
        _local_search(prob, routes)


def _merge_into(prob: _Problem, v: int, seq: Sequence[int], extra: Sequence[int]) -> list[int] | None:
    """Route ``seq`` of ``v`` with every task of ``extra`` not already in it inserted, re-ordered; None if infeasible."""
    route = list(seq)
    for t in extra:
        if t in route:
            continue
        new = _tight_insert(prob, v, route, t)
        if new is None:
            return None
        route = new
    route = _improve_order(prob, v, route)
    return route if prob.feasible(v, route) else None


def _eject_insert(prob: _Problem, routes: list[list[int]], t: int) -> bool:
    """Place leftover task ``t`` by ejecting one task ``u`` of a route and re-inserting ``u`` anywhere (in place).

    Takes the cheapest such (t in, u moved) pair; returns False if there is none.
    """
    nv = len(prob.vehicles)
    base = sum(prob.cost(v, r) for v, r in enumerate(routes))
    best: tuple[float, int, list[int], int, list[int]] | None = None  # (total, b, new route b, c, new route c)
    for b in range(nv):
        if not prob.capable[b][t]:
            continue
        for iu, u in enumerate(routes[b]):
            rb = _tight_insert(prob, b, routes[b][:iu] + routes[b][iu + 1 :], t)
            if rb is None:
                continue
            cost_b = prob.cost(b, rb)
            for c in range(nv):
                rc = rb if c == b else routes[c]
                ins_u = prob.best_insertion(c, rc, u)
                if ins_u is None:
                    continue
                new_c = list(rc)
                new_c.insert(ins_u[1], u)
                if c == b:
                    total = base - prob.cost(b, routes[b]) + prob.cost(b, new_c)
                else:
                    total = base - prob.cost(b, routes[b]) - prob.cost(c, routes[c]) + cost_b + prob.cost(c, new_c)
                if best is None or total < best[0] - 1e-12:
                    best = (total, b, rb, c, new_c)
    if best is None:
        return False
    _, b, rb, c, new_c = best
    routes[b] = rb
    routes[c] = new_c
    return True


def _regret_insert(prob: _Problem, routes: list[list[int]], pending: Sequence[int]) -> None:
    """Regret-2 insertion of ``pending`` into ``routes`` (in place), used to recreate in the polish.

    Each step places the task whose second-best vehicle bid exceeds its best
    by the most (a task only one vehicle can still take has infinite regret),
    so tasks with few options are not crowded out by cheap ones.  A bid may
    re-order the route when plain insertion breaks the limits (:func:`_tight_insert`).
    """
    left = sorted(pending)
    nv = len(prob.vehicles)
    costs = [prob.cost(v, r) for v, r in enumerate(routes)]
    # table of each pending task's route with it added, per vehicle; a step changes one route, so one column
    table = {t: [_tight_insert(prob, v, routes[v], t) for v in range(nv)] for t in left}
    while left:
        pick: tuple[float, float, int, int, list[int]] | None = None  # (-regret, best bid, task, vehicle, new route)
        for t in left:
            bids = []
            for v in range(nv):
                new = table[t][v]
                if new is not None:
                    bids.append((prob.cost(v, new) - costs[v], v, new))
            if not bids:
                continue
            bids.sort(key=lambda b: (b[0], b[1]))
            regret = bids[1][0] - bids[0][0] if len(bids) > 1 else math.inf
            cand = (-regret, bids[0][0], t, bids[0][1], bids[0][2])
            if pick is None or cand[:4] < pick[:4]:
                pick = cand
        if pick is None:
            return
        _, _, t, v, new = pick
        routes[v] = new
        costs[v] = prob.cost(v, new)
        left.remove(t)
        del table[t]
        for u in left:
            table[u][v] = _tight_insert(prob, v, routes[v], u)


def _ruin_recreate(
    prob: _Problem, routes: list[list[int]], initial: Sequence[Sequence[int]], iterations: int, seed: int
) -> list[list[int]]:
    """Large-neighbourhood polish: withdraw some tasks, re-auction them, local search (ruin and recreate).

    Withdrawals cycle through random tasks, a task with its nearest
    neighbours, and whole routes (one or more); recreation cycles through
    regret insertion (:func:`_regret_insert`), the cheapest-bid auction
    (:func:`_ssi`) and the auction with noisy bids.
    Acceptance is record-to-record travel: a candidate with at least as many
    tasks is accepted as the current solution if its cost is within
    ``_RRT_THRESHOLD`` (shrinking linearly to 0) of the best; the best (more
    tasks, then lower cost) is returned.  Deterministic for a given ``seed``
    (a private RNG).  The first candidate recreates everything beyond
    ``initial`` by regret insertion.
    """
    rng = random.Random(seed)
    nt = len(prob.tasks)

    def key(rs: list[list[int]]) -> tuple[int, float]:
        return (-sum(len(r) for r in rs), sum(prob.cost(v, r) for v, r in enumerate(rs)))

    def better(k1: tuple[int, float], k2: tuple[int, float]) -> bool:
        return k1[0] < k2[0] or (k1[0] == k2[0] and k1[1] < k2[1] - _IMPROVE_EPS)

    best = [list(r) for r in routes]
    best_key = key(best)
    current = best
    for it in range(iterations + 1):
        if it == 0:
            cand = [list(r) for r in initial]
        else:
            assigned = [t for r in current for t in r]
            if not assigned:
                break
            mode = it % 3
            if mode == 0:
                drop = set(rng.sample(assigned, min(len(assigned), rng.randint(1, max(2, len(assigned) // 2)))))
            elif mode == 1:
                seed_t = rng.choice(assigned)
                near = sorted(assigned, key=lambda j: prob.d[seed_t][j])
                drop = set(near[: rng.randint(2, max(2, len(assigned) // 2))])
            else:
                nonempty = [r for r in current if r]
                drop = {t for r in rng.sample(nonempty, rng.randint(1, len(nonempty))) for t in r}
            cand = [[t for t in r if t not in drop] for r in current]
        taken = {t for r in cand for t in r}
        pending = [t for t in range(nt) if t not in taken]
        recreate = 0 if it == 0 else (it // 3) % 3
        if recreate == 0:
            _regret_insert(prob, cand, pending)
        elif recreate == 1:
            _ssi(prob, cand, pending)
        else:
            _ssi(prob, cand, pending, rng, _RECREATE_NOISE)
        _local_search(prob, cand)
        if not all(prob.feasible(v, r) for v, r in enumerate(cand)):  # a non-metric distance can break a ruin
            continue
        k = key(cand)
        if better(k, best_key):
            best, best_key = cand, k
        threshold = _RRT_THRESHOLD * (1.0 - it / max(1, iterations))
        if k[0] <= best_key[0] and k[1] <= best_key[1] * (1.0 + threshold):
            current = cand
    return best


def sequential_auction(
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    initial: Mapping[str, Sequence[str]] | None = None,
    improve: bool = True,
    polish_iterations: int = 40,
    seed: int = 0,
    distance: DistanceFn | None = None,
) -> Allocation:
    """Sequential single-item auction (ARCHITECTURE.md §6.4), by default followed by a polish.

    Each round every vehicle bids on every unassigned task the marginal cost
    (s) of inserting it at the best position of its current route (no bid if
    it lacks a required capability or the insertion would break its endurance
    or range); the lowest bid over all pairs wins and the task is inserted
    there.  Rounds go on until every task is placed or no feasible bid is
    left.

    With ``improve`` (default) the auction result is then polished, because
    the bare auction is myopic (on the random test instances it strands a
    task that the optimum serves in ~12 % of cases and is up to ~30 % over
    the optimum cost):

    1. local search to a local optimum — leftover insertion (with one
       ejection), intra-route 2-opt and or-opt, relocation of one task or of
       a 2–3 task segment to another route, exchange of two tasks;
    2. ``polish_iterations`` rounds of ruin and recreate: withdraw some tasks
       (random ones, a cluster, whole routes) and re-auction them (cheapest
       bid, regret bid or noisy bid), then local search; record-to-record
       acceptance, the best kept (deterministic for a given ``seed``);
    3. consolidation: hand one or two routes to a single vehicle if cheaper.

    Every move keeps all constraints; the number of tasks served never drops
    and, for the same number, the total cost never rises.

    Args:
        vehicles, tasks: the problem (ids unique).
        initial: current routes (vehicle id -> task ids in order) that the
            auction extends ("current load"); those tasks are not auctioned.
        improve: run the polish after the auction (it may also reorder or
            move the ``initial`` tasks between vehicles).
        polish_iterations: ruin-and-recreate rounds of the polish.
        seed: seed of the polish's private random generator.
        distance: leg length (m) between two points; straight line by default.

    Raises:
        ValueError: duplicate ids, unknown ids or an infeasible ``initial`` route.
    """
    prob = _Problem(vehicles, tasks, distance)
    routes = _initial_routes(prob, initial)
    taken = {t for r in routes for t in r}
    fixed = [list(r) for r in routes]
    rounds = _ssi(prob, routes, [t for t in range(len(prob.tasks)) if t not in taken])
    if improve:
        size = len(prob.vehicles) * len(prob.tasks)
        iterations = polish_iterations
        if size > _POLISH_FULL_SIZE:
            iterations = max(min(3, polish_iterations), (polish_iterations * _POLISH_FULL_SIZE) // (3 * size))
        _local_search(prob, routes)
        routes = _ruin_recreate(prob, routes, fixed, iterations, seed)
        if size <= _POLISH_FULL_SIZE:
            _consolidate(prob, routes)
    return prob.allocation(routes, "ssi+ls" if improve else "ssi", rounds=rounds)


def improve_allocation(
    allocation: Allocation,
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    distance: DistanceFn | None = None,
) -> Allocation:
    """Local search on an allocation: insert leftovers, relocate, exchange, 2-opt, until no move helps.

    Moves keep every constraint; the total cost never increases and the number
    of assigned tasks never decreases.  The vehicles of ``allocation`` must all
    be in ``vehicles``.
    """
    prob = _Problem(vehicles, tasks, distance)
    initial = {r.vehicle_id: r.task_ids for r in allocation.routes}
    routes = _initial_routes(prob, initial)
    _local_search(prob, routes)
    return prob.allocation(routes, allocation.method + "+ls", rounds=allocation.rounds)


def reauction(
    allocation: Allocation,
    lost_vehicle: str,
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    completed: Iterable[str] = (),
    improve: bool = True,
    distance: DistanceFn | None = None,
) -> Allocation:
    """Re-auction the tasks of a lost vehicle among the survivors (seed 000 re-planning, ARCHITECTURE.md §5).

    The survivors keep their current routes (minus ``completed`` tasks) as
    their load; the lost vehicle's remaining tasks, and the tasks that were
    already unassigned, are auctioned into those routes
    (:func:`sequential_auction` with ``initial``).  Every task that still
    cannot be placed is reported in ``unassigned`` with the reason
    (capability or endurance/range).

    Args:
        allocation: the allocation in force.
        lost_vehicle: id of the vehicle that is gone (must be in ``allocation``).
        vehicles: the vehicles as they are now (current positions and remaining
            endurance); the lost vehicle is ignored if present.  Every survivor
            of ``allocation`` must be listed.
        tasks: all tasks of ``allocation`` (completed ones may be left out).
        completed: ids of tasks already done; they are dropped.
        improve: allow the local-search pass (it may re-order survivors' routes).
        distance: leg length function, as in :func:`sequential_auction`.

    Raises:
        ValueError: unknown lost vehicle, a survivor missing from ``vehicles``,
            a task of the allocation missing from ``tasks``, or a survivor's
            current route that is already infeasible.
    """
    vehicle_ids = [r.vehicle_id for r in allocation.routes]
    if lost_vehicle not in vehicle_ids:
        raise ValueError(f"lost vehicle {lost_vehicle!r} is not in the allocation (vehicles: {vehicle_ids})")
    done = set(completed)
    survivors = [v for v in vehicles if v.id != lost_vehicle]
    given = {v.id for v in survivors}
    missing = [vid for vid in vehicle_ids if vid != lost_vehicle and vid not in given]
    if missing:
        raise ValueError(f"survivors {missing} of the allocation are not in vehicles")
    task_ids = {t.id for t in tasks}
    needed = [tid for r in allocation.routes for tid in r.task_ids] + [u.task_id for u in allocation.unassigned]
    absent = [tid for tid in needed if tid not in task_ids and tid not in done]
    if absent:
        raise ValueError(f"tasks {absent} of the allocation are not in tasks (and not completed)")
    remaining = [t for t in tasks if t.id not in done]
    initial = {r.vehicle_id: [t for t in r.task_ids if t not in done] for r in allocation.routes}
    del initial[lost_vehicle]
    result = sequential_auction(survivors, remaining, initial=initial, improve=improve, distance=distance)
    return Allocation(result.routes, result.unassigned, result.total_cost, "reauction", result.rounds, True)


# ---------------------------------------------------------------------------------------------------------------------
# CBBA


def _connected_components(n: int, nbrs: Sequence[Sequence[int]]) -> int:
    seen = [False] * n
    comps = 0
    for s in range(n):
        if seen[s]:
            continue
        comps += 1
        stack = [s]
        seen[s] = True
        while stack:
            u = stack.pop()
            for w in nbrs[u]:
                if not seen[w]:
                    seen[w] = True
                    stack.append(w)
    return comps


def _diameter(n: int, nbrs: Sequence[Sequence[int]]) -> int:
    best = 0
    for s in range(n):
        dist = {s: 0}
        frontier = [s]
        while frontier:
            nxt = []
            for u in frontier:
                for w in nbrs[u]:
                    if w not in dist:
                        dist[w] = dist[u] + 1
                        nxt.append(w)
            frontier = nxt
        best = max(best, max(dist.values()))
    return best


def cbba(
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    links: Iterable[tuple[str, str]] | None = None,
    max_bundle: int | None = None,
    max_rounds: int = 500,
    distance: DistanceFn | None = None,
) -> Allocation:
    """Consensus-based bundle algorithm (Choi, Brunet & How, IEEE T-RO 2009), cost form.

    Simulated with synchronous rounds; each round every vehicle

    1. **builds its bundle**: repeatedly adds the task with the lowest bid it
       can still win, the bid being the best-insertion marginal cost of the
       task into its current path, *warped* to ``max(marginal, previous bid in
       the bundle)`` so that bids are non-decreasing along a bundle (the
       diminishing-marginal-gain condition that guarantees convergence);
    2. **exchanges** its winning bids ``y``, winners ``z`` and time stamps
       ``s`` with its neighbours and applies the CBBA update / reset / leave
       table, comparing bids lexicographically (bid, winner index) so that
       ties are broken by vehicle order;
    3. drops from its bundle the first task it was outbid on and every task
       added after it.

    Stops when nothing changed for ``diameter + 1`` rounds.  The communication
    graph must be connected.

    Args:
        links: undirected communication links between vehicle ids; ``None``
            means all-to-all.
        max_bundle: bundle length limit per vehicle (default: number of tasks).
        max_rounds: round limit; if reached, ``converged`` is False and any
            remaining conflict is resolved by the lowest bid.

    Raises:
        ValueError: unknown vehicle ids in ``links``, a self-link or a
            disconnected graph; ``max_bundle`` < 1 or ``max_rounds`` < 1.
    """
    prob = _Problem(vehicles, tasks, distance)
    nv, nt = len(prob.vehicles), len(prob.tasks)
    if max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1; got {max_rounds}")
    lt = nt if max_bundle is None else int(max_bundle)
    if lt < 1:
        raise ValueError(f"max_bundle must be >= 1; got {max_bundle}")
    nbrs: list[set[int]] = [set() for _ in range(nv)]
    if links is None:
        for i in range(nv):
            nbrs[i] = {k for k in range(nv) if k != i}
    else:
        for a, b in links:
            if a not in prob.vehicle_index or b not in prob.vehicle_index:
                raise ValueError(f"link ({a!r}, {b!r}) names an unknown vehicle")
            if a == b:
                raise ValueError(f"self-link on {a!r}")
            ia, ib = prob.vehicle_index[a], prob.vehicle_index[b]
            nbrs[ia].add(ib)
            nbrs[ib].add(ia)
    nbr_lists = [sorted(s) for s in nbrs]
    if nv and _connected_components(nv, nbr_lists) != 1:
        raise ValueError("CBBA needs a connected communication graph")
    if nv == 0 or nt == 0:
        return prob.allocation([[] for _ in range(nv)], "cbba")
    diameter = _diameter(nv, nbr_lists)

    inf = math.inf
    y = [[inf] * nt for _ in range(nv)]  # winning bid believed by i
    z = [[-1] * nt for _ in range(nv)]  # winner believed by i
    s = [[0] * nv for _ in range(nv)]  # time stamp of the latest info from k believed by i
    bundle: list[list[int]] = [[] for _ in range(nv)]
    bids: list[list[float]] = [[] for _ in range(nv)]  # warped bid of each bundle entry
    path: list[list[int]] = [[] for _ in range(nv)]

    def better(y1: float, z1: int, y2: float, z2: int) -> bool:
        """(y1, z1) beats (y2, z2): lower bid, ties to the lower vehicle index; no winner loses to anyone."""
        if z1 < 0:
            return False
        if z2 < 0:
            return True
        return (y1, z1) < (y2, z2)

    def build(i: int) -> bool:
        changed = False
        while len(bundle[i]) < lt:
            floor = bids[i][-1] if bids[i] else 0.0
            best: tuple[float, int, int] | None = None
            for j in range(nt):
                if j in bundle[i]:
                    continue
                ins = prob.best_insertion(i, path[i], j)
                if ins is None:
                    continue
                bid = max(ins[0], floor)
                if not better(bid, i, y[i][j], z[i][j]):
                    continue
                if best is None or bid < best[0] - 1e-12:
                    best = (bid, j, ins[1])
            if best is None:
                break
            bid, j, pos = best
            bundle[i].append(j)
            bids[i].append(bid)
            path[i].insert(pos, j)
            y[i][j], z[i][j] = bid, i
            changed = True
        return changed

    def release(i: int) -> bool:
        for n, j in enumerate(bundle[i]):
            if z[i][j] != i:
                for jj in bundle[i][n + 1 :]:
                    if z[i][jj] == i:
                        y[i][jj], z[i][jj] = inf, -1
                drop = set(bundle[i][n:])
                bundle[i] = bundle[i][:n]
                bids[i] = bids[i][:n]
                path[i] = [t for t in path[i] if t not in drop]
                return True
        return False

    quiet = 0
    rounds = 0
    converged = False
    for rnd in range(1, max_rounds + 1):
        rounds = rnd
        changed = False
        for i in range(nv):
            changed |= build(i)
        snap_y = [row[:] for row in y]
        snap_z = [row[:] for row in z]
        snap_s = [row[:] for row in s]
        for i in range(nv):
            for k in nbr_lists[i]:
                for j in range(nt):
                    action = _cbba_rule(i, k, snap_y[k][j], snap_z[k][j], y[i][j], z[i][j], snap_s[k], s[i], better)
                    if action == "update":
                        if (y[i][j], z[i][j]) != (snap_y[k][j], snap_z[k][j]):
                            changed = True
                        y[i][j], z[i][j] = snap_y[k][j], snap_z[k][j]
                    elif action == "reset":
                        if z[i][j] != -1:
                            changed = True
                        y[i][j], z[i][j] = inf, -1
            # time stamps: direct neighbours now, others through the freshest neighbour
            for m in range(nv):
                if m == i:
                    s[i][m] = rnd
                elif m in nbrs[i]:
                    s[i][m] = rnd
                else:
                    s[i][m] = max([s[i][m]] + [snap_s[k][m] for k in nbr_lists[i]])
        for i in range(nv):
            changed |= release(i)
        quiet = 0 if changed else quiet + 1
        if quiet > diameter:
            converged = True
            break

    # Final routes: each vehicle keeps the path tasks it believes it won; conflicts (only if not converged) go to the
    # lowest bid.
    owner: dict[int, tuple[float, int]] = {}
    for i in range(nv):
        for j, b in zip(bundle[i], bids[i], strict=True):
            if j not in owner or (b, i) < owner[j]:
                owner[j] = (b, i)
    routes = [[j for j in path[i] if owner.get(j, (0.0, -1))[1] == i] for i in range(nv)]
    return prob.allocation(routes, "cbba", rounds=rounds, converged=converged)


def _cbba_rule(
    i: int,
    k: int,
    y_k: float,
    z_k: int,
    y_i: float,
    z_i: int,
    s_k: Sequence[int],
    s_i: Sequence[int],
    better: Callable[[float, int, float, int], bool],
) -> str:
    """CBBA action for receiver ``i`` on one task after a message from ``k`` (Choi et al. 2009, Table I).

    ``z = -1`` means "no winner".  Returns ``"update"``, ``"reset"`` or ``"leave"``.
    """
    sender_better = better(y_k, z_k, y_i, z_i)
    if z_k == k:
        if z_i == i:
            return "update" if sender_better else "leave"
        if z_i == k:
            return "update"
        if z_i == -1:
            return "update"
        m = z_i
        return "update" if (s_k[m] > s_i[m] or sender_better) else "leave"
    if z_k == i:
        if z_i == i:
            return "leave"
        if z_i == k:
            return "reset"
        if z_i == -1:
            return "leave"
        m = z_i
        return "reset" if s_k[m] > s_i[m] else "leave"
    if z_k >= 0:  # sender thinks m = z_k (neither i nor k) won
        m = z_k
        if z_i == i:
            return "update" if (s_k[m] > s_i[m] and sender_better) else "leave"
        if z_i == k:
            return "update" if s_k[m] > s_i[m] else "reset"
        if z_i == m:
            return "update" if s_k[m] > s_i[m] else "leave"
        if z_i == -1:
            return "update" if s_k[m] > s_i[m] else "leave"
        n = z_i
        if s_k[m] > s_i[m] and s_k[n] > s_i[n]:
            return "update"
        if s_k[m] > s_i[m] and sender_better:
            return "update"
        if s_k[n] > s_i[n] and s_i[m] > s_k[m]:
            return "reset"
        return "leave"
    # sender knows no winner
    if z_i == i or z_i == -1:
        return "leave"
    if z_i == k:
        return "update"
    m = z_i
    return "update" if s_k[m] > s_i[m] else "leave"


# ---------------------------------------------------------------------------------------------------------------------
# Exact solver


def solve_exact(
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    max_tasks: int = 10,
    distance: DistanceFn | None = None,
) -> Allocation:
    """Exact optimum for small instances: most tasks assigned, then least total cost.

    For each vehicle, a Held–Karp DP gives the shortest route (from its start,
    through a subset of the tasks it is capable of, back home if it has one)
    for every subset; subsets whose route breaks endurance or range are
    dropped (the shortest route is also the fastest and the shortest in length,
    so it decides feasibility).  A DP over vehicles then combines disjoint
    subsets: ``f_v(S) = min_{A ⊆ S} f_{v-1}(S \\ A) + c_v(A)``.  Cost
    ``O(V·(2^n n² + 3^n))``.

    Raises:
        ValueError: more than ``max_tasks`` tasks (the DP is exponential), or
            invalid problem data.
    """
    prob = _Problem(vehicles, tasks, distance)
    nt, nv = len(prob.tasks), len(prob.vehicles)
    if nt > max_tasks:
        raise ValueError(f"solve_exact is exponential in the number of tasks: {nt} > max_tasks={max_tasks}")
    full = (1 << nt) - 1
    inf = math.inf
    per_vehicle: list[dict[int, tuple[float, tuple[int, ...]]]] = []  # global mask -> (cost, order)
    for v in range(nv):
        per_vehicle.append(_held_karp_routes(prob, v))
    f = [inf] * (1 << nt)
    f[0] = 0.0
    choice: list[list[int]] = []
    for v in range(nv):
        routes_v = per_vehicle[v]
        cap_mask = 0
        for j in range(nt):
            if prob.capable[v][j]:
                cap_mask |= 1 << j
        g = [inf] * (1 << nt)
        ch = [0] * (1 << nt)
        for mask in range(1 << nt):
            fm = f[mask]
            if fm == inf:
                continue
            comp = full & ~mask & cap_mask
            sub = comp
            while True:
                entry = routes_v.get(sub)
                if entry is not None:
                    c = fm + entry[0]
                    if c < g[mask | sub]:
                        g[mask | sub] = c
                        ch[mask | sub] = sub
                if sub == 0:
                    break
                sub = (sub - 1) & comp
        f = g
        choice.append(ch)
    best_mask, best_cost = 0, f[0]
    for mask in range(1 << nt):
        if f[mask] == inf:
            continue
        cnt, bcnt = mask.bit_count(), best_mask.bit_count()
        if cnt > bcnt or (cnt == bcnt and f[mask] < best_cost - 1e-12):
            best_mask, best_cost = mask, f[mask]
    routes: list[list[int]] = [[] for _ in range(nv)]
    mask = best_mask
    for v in range(nv - 1, -1, -1):
        sub = choice[v][mask]
        routes[v] = list(per_vehicle[v][sub][1])
        mask &= ~sub
    return prob.allocation(routes, "exact")


def _held_karp_routes(prob: _Problem, v: int) -> dict[int, tuple[float, tuple[int, ...]]]:
    """Every feasible task subset of vehicle ``v`` (as a global bit mask) -> (route cost s, best order)."""
    cap = [j for j in range(len(prob.tasks)) if prob.capable[v][j]]
    k = len(cap)
    inf = math.inf
    d = prob.d
    ds = prob.d_start[v]
    dh = prob.d_home[v]
    dp = [[inf] * k for _ in range(1 << k)]
    parent = [[-1] * k for _ in range(1 << k)]
    for a in range(k):
        dp[1 << a][a] = ds[cap[a]]
    for mask in range(1, 1 << k):
        row = dp[mask]
        for last in range(k):
            cur = row[last]
            if cur == inf:
                continue
            dl = d[cap[last]]
            for nxt in range(k):
                bit = 1 << nxt
                if mask & bit:
                    continue
                c = cur + dl[cap[nxt]]
                nm = mask | bit
                if c < dp[nm][nxt]:
                    dp[nm][nxt] = c
                    parent[nm][nxt] = last
    out: dict[int, tuple[float, tuple[int, ...]]] = {0: (prob.cost(v, []), ())}
    for mask in range(1, 1 << k):
        best, best_last = inf, -1
        for last in range(k):
            c = dp[mask][last]
            if c == inf:
                continue
            if dh is not None:
                c += dh[cap[last]]
            if c < best:
                best, best_last = c, last
        if best_last < 0:
            continue
        order: list[int] = []
        m, last = mask, best_last
        while last >= 0:
            order.append(cap[last])
            prev = parent[m][last]
            m &= ~(1 << last)
            last = prev
        order.reverse()
        time, length = prob.time_length(v, order)
        if not prob.fits(v, time, length):
            continue
        gmask = 0
        for j in order:
            gmask |= 1 << j
        out[gmask] = (time, tuple(order))
    return out


# ---------------------------------------------------------------------------------------------------------------------
# Checks


def evaluate_route(vehicle: Vehicle, route: Sequence[Task], *, distance: DistanceFn | None = None) -> RouteEval:
    """Duration (s), length (m) and constraint status of ``vehicle`` flying ``route`` in order."""
    prob = _Problem([vehicle], list(route), distance)
    seq = list(range(len(route)))
    time, length = prob.time_length(0, seq)
    capable = all(prob.capable[0])
    veh = prob.vehicles[0]
    return RouteEval(
        time,
        length,
        capable,
        time <= veh.endurance * (1.0 + _REL_TOL),
        length <= veh.max_range * (1.0 + _REL_TOL),
    )


def check_allocation(
    allocation: Allocation,
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    distance: DistanceFn | None = None,
    cost_tol: float = 1e-6,
) -> list[str]:
    """Every problem with ``allocation``: capability, endurance, range, duplicates, unknown ids, wrong costs.

    Returns an empty list if the allocation is valid.  Empty routes are always valid.
    """
    problems: list[str] = []
    vmap = {v.id: v for v in vehicles}
    tmap = {t.id: t for t in tasks}
    seen: dict[str, str] = {}
    for r in allocation.routes:
        veh = vmap.get(r.vehicle_id)
        if veh is None:
            problems.append(f"route for unknown vehicle {r.vehicle_id!r}")
            continue
        route_tasks = []
        for tid in r.task_ids:
            if tid not in tmap:
                problems.append(f"{r.vehicle_id}: unknown task {tid!r}")
                continue
            if tid in seen:
                problems.append(f"task {tid} assigned to both {seen[tid]} and {r.vehicle_id}")
            seen[tid] = r.vehicle_id
            route_tasks.append(tmap[tid])
        if not route_tasks:
            continue
        ev = evaluate_route(veh, route_tasks, distance=distance)
        if not ev.capable:
            lacking = sorted({c for t in route_tasks for c in t.required - veh.capabilities})
            problems.append(f"{r.vehicle_id}: lacks capabilities {lacking}")
        if not ev.within_endurance:
            problems.append(f"{r.vehicle_id}: route takes {ev.time:.3f} s > endurance {veh.endurance:.3f} s")
        if not ev.within_range:
            problems.append(f"{r.vehicle_id}: route is {ev.length:.3f} m > max_range {veh.max_range:.3f} m")
        if abs(ev.time - r.cost) > cost_tol * max(1.0, ev.time):
            problems.append(f"{r.vehicle_id}: reported cost {r.cost:.6f} s != recomputed {ev.time:.6f} s")
    for u in allocation.unassigned:
        if u.task_id in seen:
            problems.append(f"task {u.task_id} is both assigned and unassigned")
        seen.setdefault(u.task_id, "")
    for tid in tmap:
        if tid not in seen:
            problems.append(f"task {tid} is neither assigned nor reported unassigned")
    total = sum(r.cost for r in allocation.routes)
    if abs(total - allocation.total_cost) > cost_tol * max(1.0, total):
        problems.append(f"total_cost {allocation.total_cost:.6f} != sum of routes {total:.6f}")
    return problems
