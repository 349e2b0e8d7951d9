"""Exact MILP reference of the auction at size (issue 13, deliverable 5).

``solve_milp`` (route enumeration + set partitioning with scipy.optimize.milp)
is checked against the Held–Karp ``solve_exact`` on small instances, then the
polished auction is compared with it on random 8-vehicle x 20-task instances
(binding endurance, capabilities, some vehicles return home).  Stated bound:
the auction serves as many tasks as the optimum and its total cost is within
5 % of it on every instance (mean within 2 %).  Times: scripts/bench_planning.py.
"""

from __future__ import annotations

import numpy as np

from uav_level3_planning.core.assignment_milp import solve_milp
from uav_level3_planning.core.auction import Task, Vehicle, check_allocation, sequential_auction, solve_exact

CAPS = ("camera", "ir", "lidar")


def instance(nv: int, nt: int, seed: int, endurance: tuple[float, float] = (120.0, 260.0)):
    rng = np.random.default_rng(seed)
    vehicles = [
        Vehicle(
            f"v{i}",
            tuple(rng.uniform(0, 3000, 2)),
            float(rng.uniform(15, 30)),
            {c for c in CAPS if rng.random() < 0.7},
            endurance=float(rng.uniform(*endurance)),
            home=tuple(rng.uniform(0, 3000, 2)) if rng.random() < 0.5 else None,
        )
        for i in range(nv)
    ]
    tasks = [
        Task(
            f"t{j}",
            tuple(rng.uniform(0, 3000, 2)),
            {c for c in CAPS if rng.random() < 0.2},
            float(rng.uniform(0, 30)),
            float(rng.choice([0.0, rng.uniform(0, 300)])),
        )
        for j in range(nt)
    ]
    return vehicles, tasks


def test_milp_equals_the_held_karp_optimum_on_small_instances() -> None:
    for seed in range(8):
        vehicles, tasks = instance(3, 7, seed, endurance=(150.0, 600.0))
        exact, m = solve_exact(vehicles, tasks), solve_milp(vehicles, tasks)
        assert check_allocation(m, vehicles, tasks) == [], seed
        assert m.n_assigned == exact.n_assigned, seed
        assert abs(m.total_cost - exact.total_cost) <= 1e-6 * max(1.0, exact.total_cost), seed


def test_auction_is_within_5_percent_of_the_milp_optimum_on_8x20_instances() -> None:
    ratios, failing = [], []
    for seed in range(4):
        vehicles, tasks = instance(8, 20, seed)
        m = solve_milp(vehicles, tasks)
        a = sequential_auction(vehicles, tasks)
        assert check_allocation(m, vehicles, tasks) == [] and check_allocation(a, vehicles, tasks) == [], seed
        assert a.n_assigned <= m.n_assigned, seed  # the optimum is never beaten
        r = a.total_cost / m.total_cost
        if a.n_assigned < m.n_assigned or r > 1.05:
            failing.append((seed, a.n_assigned, m.n_assigned, r))
        if a.n_assigned == m.n_assigned:
            assert r >= 1.0 - 1e-9, seed
            ratios.append(r)
    assert not failing, f"auction off the optimum (seed, tasks, optimal tasks, cost ratio): {failing}"
    assert float(np.mean(ratios)) <= 1.02, ratios
