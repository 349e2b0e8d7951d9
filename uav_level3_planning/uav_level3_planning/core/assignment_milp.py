"""Exact task allocation by set partitioning with ``scipy.optimize.milp`` (the reference of the auction at size).

Same problem and objective as :mod:`uav_level3_planning.core.auction`
(lexicographic: most tasks, then least total route duration; capabilities,
endurance, range, optional return home).  Two exact steps:

1. **Route enumeration** per vehicle: every task subset S the vehicle can
   serve within its limits, with its fastest order.  A Held–Karp DP over
   "open paths" (start -> tasks of S, ending at task j) grows S one task at a
   time and keeps only the (S, j) whose open path fits the limits: with
   metric legs (triangle inequality: straight lines, shortest-path lengths)
   dropping a task never lengthens a path, so the fitting sets are
   downward-closed and pruning loses nothing.  A route's time is
   ``min_j open(S, j) + leg(j, home)`` (time and length are one affine
   function of the length flown, so the fastest order is also the shortest
   and decides both limits).
2. **Set partitioning MILP** (HiGHS through ``scipy.optimize.milp``): one
   binary per enumerated route (the empty route included), exactly one route
   per vehicle, each task in at most one chosen route, minimise
   ``sum(cost_r - M |S_r|)`` with ``M`` larger than any total cost, i.e.
   most tasks first, then least cost.

Cost grows with the number of fitting subsets, not with 2^n: instances whose
routes hold up to ~5 tasks (binding endurance) with 20+ tasks are solved in
seconds; ``max_routes`` bounds the enumeration (ValueError beyond it).

Pure Python + numpy/scipy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix

from .auction import Allocation, DistanceFn, Task, Vehicle, _Problem

__all__ = ["enumerate_routes", "solve_milp"]


def enumerate_routes(prob: _Problem, v: int, max_routes: int = 200_000) -> list[tuple[int, float, tuple[int, ...]]]:
    """Every feasible route of vehicle ``v``: ``(task bitmask, time s, order)``, the empty route first."""
    veh = prob.vehicles[v]
    tasks = prob.tasks
    nt = len(tasks)
    cand = [t for t in range(nt) if prob.capable[v][t]]
    dh = prob.d_home[v]
    out: list[tuple[int, float, tuple[int, ...]]] = [(0, prob.cost(v, []), ())]
    # layer: mask -> {last: (length flown incl. service lengths, service time, parent last)}
    layer: dict[int, dict[int, tuple[float, float, int]]] = {}
    back: list[dict[int, dict[int, tuple[float, float, int]]]] = []
    for t in cand:
        length = prob.d_start[v][t] + tasks[t].service_length
        time = length / veh.speed + tasks[t].service_time
        if prob.fits(v, time, length):
            layer[1 << t] = {t: (length, tasks[t].service_time, -1)}
    while layer:
        back.append(layer)
        for mask, ends in layer.items():
            best: tuple[float, float, int] | None = None
            for j, (length, st, _) in ends.items():
                total = length + (dh[j] if dh is not None else 0.0)
                time = total / veh.speed + st
                if prob.fits(v, time, total) and (best is None or time < best[0]):
                    best = (time, total, j)
            if best is not None:
                out.append((mask, best[0], _order(back, mask, best[2])))
                if len(out) > max_routes:
                    raise ValueError(f"vehicle {veh.id}: more than max_routes={max_routes} feasible routes")
        nxt: dict[int, dict[int, tuple[float, float, int]]] = {}
        for mask, ends in layer.items():
            for t in cand:
                bit = 1 << t
                if mask & bit:
                    continue
                task = tasks[t]
                for j, (length, st, _) in ends.items():
                    nl = length + prob.d[j][t] + task.service_length
                    ns = st + task.service_time
                    if not prob.fits(v, nl / veh.speed + ns, nl):
                        continue
                    slot = nxt.setdefault(mask | bit, {})
                    old = slot.get(t)
                    if old is None or nl < old[0]:
                        slot[t] = (nl, ns, j)
        layer = nxt
    return out


def _order(back: list[dict[int, dict[int, tuple[float, float, int]]]], mask: int, last: int) -> tuple[int, ...]:
    seq = []
    level = bin(mask).count("1") - 1
    while last >= 0:
        seq.append(last)
        parent = back[level][mask][last][2]
        mask &= ~(1 << last)
        last = parent
        level -= 1
    return tuple(reversed(seq))


def solve_milp(
    vehicles: Sequence[Vehicle],
    tasks: Sequence[Task],
    *,
    distance: DistanceFn | None = None,
    max_routes: int = 200_000,
    time_limit: float = 120.0,
) -> Allocation:
    """Exact optimum (most tasks, then least total cost) by route enumeration and a set-partitioning MILP.

    Raises:
        ValueError: invalid problem data, or more than ``max_routes`` feasible routes for one vehicle.
        RuntimeError: the MILP solver did not prove optimality within ``time_limit`` s.
    """
    prob = _Problem(vehicles, tasks, distance)
    nv, nt = len(prob.vehicles), len(prob.tasks)
    cols: list[tuple[int, int, float, tuple[int, ...]]] = []  # (vehicle, mask, cost, order)
    for v in range(nv):
        cols.extend((v, m, c, o) for m, c, o in enumerate_routes(prob, v, max_routes))
    if not math.isfinite(sum(abs(c[2]) for c in cols)):
        raise ValueError("a route cost is not finite")
    big = 1.0 + sum(max(c[2] for c in cols if c[0] == v) for v in range(nv))
    nc = len(cols)
    cost = np.array([c - big * bin(m).count("1") for _, m, c, _ in cols])
    rows, idx = [], []
    for k, (v, m, _, _) in enumerate(cols):
        rows.append(v)
        idx.append(k)
        t = 0
        while m:
            if m & 1:
                rows.append(nv + t)
                idx.append(k)
            m >>= 1
            t += 1
    a = csr_matrix((np.ones(len(rows)), (rows, idx)), shape=(nv + nt, nc))
    lo = np.concatenate([np.ones(nv), np.zeros(nt)])
    hi = np.ones(nv + nt)
    res = milp(
        cost,
        constraints=LinearConstraint(a, lo, hi),
        integrality=np.ones(nc),
        bounds=Bounds(0, 1),
        options={"time_limit": float(time_limit), "mip_rel_gap": 0.0},
    )
    if res.status != 0 or res.x is None:
        raise RuntimeError(f"MILP not solved to optimality: status {res.status} ({res.message})")
    routes: list[list[int]] = [[] for _ in range(nv)]
    for k in np.nonzero(res.x > 0.5)[0]:
        v, _, _, order = cols[int(k)]
        routes[v] = list(order)
    return prob.allocation(routes, "milp")
