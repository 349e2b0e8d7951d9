"""Task allocation by auction (seed 000 mission planning; ARCHITECTURE.md §5, §6.4).

Acceptance (issue "Level 3 agents"): on 100 random instances small enough to
solve exactly, the auction's total cost is within 5 % of the optimum, and no
capability or endurance constraint is ever violated; re-auction assigns every
task of a lost vehicle or says why it cannot; invalid inputs raise ValueError.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uav_level3_planning.core.auction import (
    Allocation,
    Task,
    Vehicle,
    VehicleRoute,
    cbba,
    check_allocation,
    evaluate_route,
    improve_allocation,
    reauction,
    sequential_auction,
    solve_exact,
)

CAPS = ("camera", "ir", "lidar")


def _instance(seed: int) -> tuple[list[Vehicle], list[Task]]:
    """2-4 heterogeneous vehicles, 4-8 tasks in a 2 km box; endurance often binding, some vehicles return home."""
    rng = np.random.default_rng(seed)
    nv, nt = int(rng.integers(2, 5)), int(rng.integers(4, 9))
    vehicles = []
    for i in range(nv):
        caps = {c for c in CAPS if rng.random() < 0.6}
        home = tuple(rng.uniform(0, 2000, 2)) if rng.random() < 0.5 else None
        vehicles.append(
            Vehicle(
                f"v{i}",
                tuple(rng.uniform(0, 2000, 2)),
                float(rng.uniform(12, 30)),
                caps,
                endurance=float(rng.uniform(150, 600)),
                home=home,
            )
        )
    tasks = []
    for j in range(nt):
        req = {c for c in CAPS if rng.random() < 0.25}
        survey = float(rng.choice([0.0, rng.uniform(0, 800)]))
        tasks.append(Task(f"t{j}", tuple(rng.uniform(0, 2000, 2)), req, float(rng.uniform(0, 60)), survey))
    return vehicles, tasks


INSTANCES = [_instance(seed) for seed in range(100)]


@pytest.fixture(scope="module")
def solved() -> list[dict[str, Allocation]]:
    """Every allocator on every instance, computed once for the tests below."""
    out = []
    for vehicles, tasks in INSTANCES:
        out.append(
            {
                "exact": solve_exact(vehicles, tasks),
                "ssi+ls": sequential_auction(vehicles, tasks),
                "ssi": sequential_auction(vehicles, tasks, improve=False),
                "cbba": cbba(vehicles, tasks),
                "cbba_line": cbba(vehicles, tasks, links=[(a.id, b.id) for a, b in itertools.pairwise(vehicles)]),
            }
        )
    return out


def test_auction_is_within_5_percent_of_the_optimum_on_100_random_instances(solved) -> None:
    ratios = []
    plain_short = 0
    for seed, ((vehicles, tasks), res) in enumerate(zip(INSTANCES, solved, strict=True)):
        exact, auction = res["exact"], res["ssi+ls"]
        assert check_allocation(exact, vehicles, tasks) == [], seed
        assert check_allocation(auction, vehicles, tasks) == [], seed
        # same number of tasks served (the objective is lexicographic: tasks first, then cost)
        assert auction.n_assigned == exact.n_assigned, (seed, auction.unassigned, exact.unassigned)
        ratios.append(auction.total_cost / exact.total_cost)
        plain_short += res["ssi"].n_assigned < exact.n_assigned
    r = np.array(ratios)
    assert r.min() >= 1.0 - 1e-9, "the exact solver must not be beaten"
    assert r.max() <= 1.05, f"worst ratio {r.max():.4f}, mean {r.mean():.4f}"
    assert r.mean() <= 1.01, f"worst ratio {r.max():.4f}, mean {r.mean():.4f}"
    # the improvement pass matters: the bare auction strands tasks on some of these instances
    assert plain_short > 0


def test_no_allocator_ever_violates_capability_or_endurance(solved) -> None:
    for (vehicles, tasks), res in zip(INSTANCES, solved, strict=True):
        for alloc in res.values():
            assert check_allocation(alloc, vehicles, tasks) == [], alloc.method
            vmap = {v.id: v for v in vehicles}
            tmap = {t.id: t for t in tasks}
            for route in alloc.routes:
                veh = vmap[route.vehicle_id]
                for tid in route.task_ids:
                    assert tmap[tid].required <= veh.capabilities
                if route.task_ids:
                    assert route.cost <= veh.endurance * (1 + 1e-9)


def test_check_allocation_detects_violations() -> None:
    v = Vehicle("a", (0, 0), 10.0, {"camera"}, endurance=50.0)
    tasks = [Task("far", (1000, 0)), Task("ir", (10, 0), {"ir"})]
    bad = Allocation(
        (VehicleRoute("a", ("far", "ir"), 0.0, 0.0),),
        (),
        0.0,
        "handmade",
    )
    problems = " | ".join(check_allocation(bad, [v], tasks))
    assert "lacks capabilities ['ir']" in problems
    assert "endurance" in problems
    assert "reported cost" in problems


def _brute_force(vehicles: list[Vehicle], tasks: list[Task]) -> tuple[int, float]:
    """Independent reference: every assignment (or none) of every task, every visiting order."""
    best = (0, 0.0)
    best_key = (1, math.inf)
    nv = len(vehicles)
    for assign in itertools.product(range(-1, nv), repeat=len(tasks)):
        total, count, ok = 0.0, 0, True
        for v in range(nv):
            mine = [t for t, a in zip(tasks, assign, strict=True) if a == v]
            if not all(t.required <= vehicles[v].capabilities for t in mine):
                ok = False
                break
            costs = [evaluate_route(vehicles[v], list(p)) for p in itertools.permutations(mine)]
            feasible = [c.time for c in costs if c.feasible] if mine else [evaluate_route(vehicles[v], []).time]
            if not feasible:
                ok = False
                break
            total += min(feasible)
            count += len(mine)
        if ok and (-count, total) < best_key:
            best_key = (-count, total)
            best = (count, total)
    return best


def test_exact_solver_agrees_with_brute_force() -> None:
    for seed in range(12):
        rng = np.random.default_rng(1000 + seed)
        vehicles, tasks = _instance(1000 + seed)
        vehicles, tasks = vehicles[:2], tasks[: int(rng.integers(3, 6))]
        count, cost = _brute_force(vehicles, tasks)
        exact = solve_exact(vehicles, tasks)
        assert exact.n_assigned == count
        assert exact.total_cost == pytest.approx(cost, rel=1e-9)


def test_bid_is_the_best_insertion_marginal_cost() -> None:
    # one vehicle on the x axis, tasks at 100, 300 and (inserted between them) 200: insertion, not append
    v = Vehicle("a", (0, 0), 10.0)
    tasks = [Task("t1", (100, 0), service_time=5.0), Task("t3", (300, 0)), Task("t2", (200, 50))]
    alloc = sequential_auction([v], tasks, improve=False)
    assert alloc.route("a").task_ids == ("t1", "t2", "t3")
    travel = 100 + math.hypot(100, 50) * 2
    assert alloc.total_cost == pytest.approx(travel / 10.0 + 5.0)
    # a survey task adds its pattern length at the vehicle's speed; a home adds the return leg
    w = Vehicle("w", (0, 0), 20.0, home=(0, 0))
    e = evaluate_route(w, [Task("area", (100, 0), service_time=3.0, service_length=400.0)])
    assert e.time == pytest.approx((100 + 400 + 100) / 20.0 + 3.0)
    assert e.length == pytest.approx(600.0)


def test_lowest_bidder_wins_with_capabilities() -> None:
    near_cam = Vehicle("near_cam", (0, 0), 10.0, {"camera"})
    far_ir = Vehicle("far_ir", (5000, 0), 10.0, {"camera", "ir"})
    # min-sum objective: far_ir would detour 250 m (25 s) for the photo, near_cam needs 10 s
    tasks = [Task("photo", (-100, 0), {"camera"}), Task("thermal", (150, 0), {"ir"})]
    alloc = sequential_auction([near_cam, far_ir], tasks)
    assert alloc.assignment == {"photo": "near_cam", "thermal": "far_ir"}


def _team() -> tuple[list[Vehicle], list[Task]]:
    rng = np.random.default_rng(42)
    vehicles = [
        Vehicle("uav1", (0, 0), 20.0, {"camera", "fixed_wing"}, endurance=1500.0, home=(0, 0)),
        Vehicle("uav2", (2000, 0), 18.0, {"camera", "ir"}, endurance=1500.0, home=(2000, 0)),
        Vehicle("uav3", (0, 2000), 15.0, {"camera", "ir", "multirotor"}, endurance=1200.0),
        Vehicle("uav4", (2000, 2000), 22.0, {"camera", "fixed_wing", "ir"}, endurance=1500.0),
    ]
    reqs = [{"camera"}, {"ir"}, {"camera", "ir"}, set()]
    tasks = [
        Task(f"task{j}", tuple(rng.uniform(0, 2000, 2)), reqs[j % 4], service_time=float(rng.uniform(10, 60)))
        for j in range(14)
    ]
    return vehicles, tasks


def test_reauction_assigns_every_task_of_the_lost_vehicle() -> None:
    vehicles, tasks = _team()
    alloc = sequential_auction(vehicles, tasks)
    assert not alloc.unassigned
    lost = max(alloc.routes, key=lambda r: len(r.task_ids))
    assert lost.task_ids
    survivors = [v for v in vehicles if v.id != lost.vehicle_id]
    new = reauction(alloc, lost.vehicle_id, survivors, tasks)
    assert check_allocation(new, survivors, tasks) == []
    assert not new.unassigned
    assert set(new.assignment) == {t.id for t in tasks}
    assert lost.vehicle_id not in {r.vehicle_id for r in new.routes}
    # without the polish, the survivors' routes are kept as they were (in order) and only extended
    kept = reauction(alloc, lost.vehicle_id, survivors, tasks, improve=False)
    assert check_allocation(kept, survivors, tasks) == []
    for r in kept.routes:
        old = alloc.route(r.vehicle_id).task_ids
        assert [t for t in r.task_ids if t in old] == list(old)
    assert set(kept.assignment) >= set(lost.task_ids)


def test_reauction_reports_why_a_task_cannot_be_reassigned() -> None:
    a = Vehicle("a", (0, 0), 10.0, {"camera", "ir"}, endurance=1000.0)
    b = Vehicle("b", (0, 0), 10.0, {"camera"}, endurance=100.0)
    tasks = [Task("ir_only", (50, 0), {"ir"}), Task("far", (5000, 0), {"camera"}), Task("near", (30, 0))]
    alloc = Allocation(
        (VehicleRoute("a", ("near", "ir_only", "far"), 0.0, 0.0), VehicleRoute("b", (), 0.0, 0.0)),
        (),
        0.0,
        "handmade",
    )
    new = reauction(alloc, "a", [a, b], tasks)
    assert new.assignment == {"near": "b"}
    reasons = {u.task_id: u.reason for u in new.unassigned}
    assert set(reasons) == {"ir_only", "far"}
    assert reasons["ir_only"].startswith("capability")
    assert reasons["far"].startswith("endurance/range")
    # completed tasks are dropped rather than reported
    done = reauction(alloc, "a", [a, b], tasks, completed=["far", "ir_only"])
    assert not done.unassigned and done.assignment == {"near": "b"}


def test_cbba_converges_conflict_free_on_connected_graphs() -> None:
    vehicles, tasks = _team()
    ids = [v.id for v in vehicles]
    for links in (None, list(itertools.pairwise(ids)), [(ids[0], x) for x in ids[1:]]):
        alloc = cbba(vehicles, tasks, links=links)
        assert alloc.converged
        assert check_allocation(alloc, vehicles, tasks) == []
        assert not alloc.unassigned
        counts = {}
        for r in alloc.routes:
            for t in r.task_ids:
                counts[t] = counts.get(t, 0) + 1
        assert set(counts.values()) == {1}
    bundle = cbba(vehicles, tasks, max_bundle=2)
    assert all(len(r.task_ids) <= 2 for r in bundle.routes)


def test_improvement_never_worsens(solved) -> None:
    for (vehicles, tasks), res in zip(INSTANCES[:20], solved, strict=False):
        base = res["cbba"]
        assert res["cbba_line"].converged and base.converged
        better = improve_allocation(base, vehicles, tasks)
        assert check_allocation(better, vehicles, tasks) == []
        assert better.n_assigned >= base.n_assigned
        if better.n_assigned == base.n_assigned:
            assert better.total_cost <= base.total_cost + 1e-9


def test_invalid_inputs_raise_value_errors() -> None:
    ok_v = Vehicle("a", (0, 0), 10.0)
    ok_t = Task("t", (1, 1))
    with pytest.raises(ValueError, match="speed"):
        Vehicle("a", (0, 0), 0.0)
    with pytest.raises(ValueError, match="not the string"):
        Vehicle("a", (0, 0), 1.0, "camera")
    with pytest.raises(ValueError, match="endurance"):
        Vehicle("a", (0, 0), 1.0, endurance=-1.0)
    with pytest.raises(ValueError, match="position"):
        Vehicle("a", (math.nan, 0), 1.0)
    with pytest.raises(ValueError, match="service_time"):
        Task("t", (0, 0), service_time=-1.0)
    with pytest.raises(ValueError, match="non-empty"):
        Task("", (0, 0))
    with pytest.raises(ValueError, match="duplicate task"):
        sequential_auction([ok_v], [ok_t, Task("t", (2, 2))])
    with pytest.raises(ValueError, match="duplicate vehicle"):
        sequential_auction([ok_v, ok_v], [ok_t])
    with pytest.raises(ValueError, match="max_tasks"):
        solve_exact([ok_v], [Task(f"t{i}", (i, 0)) for i in range(12)])
    with pytest.raises(ValueError, match="unknown task"):
        sequential_auction([ok_v], [ok_t], initial={"a": ["nope"]})
    with pytest.raises(ValueError, match="exceeds its limits"):
        sequential_auction([Vehicle("a", (0, 0), 1.0, endurance=1.0)], [Task("far", (100, 0))], initial={"a": ["far"]})
    alloc = sequential_auction([ok_v], [ok_t])
    with pytest.raises(ValueError, match="not in the allocation"):
        reauction(alloc, "ghost", [ok_v], [ok_t])
    with pytest.raises(ValueError, match="not in vehicles"):
        reauction(
            sequential_auction([ok_v, Vehicle("b", (5, 5), 1.0)], [ok_t]),
            "a",
            [],
            [ok_t],
        )
    with pytest.raises(ValueError, match="connected"):
        cbba([ok_v, Vehicle("b", (5, 5), 1.0), Vehicle("c", (9, 9), 1.0)], [ok_t], links=[("a", "b")])
    with pytest.raises(ValueError, match="unknown vehicle"):
        cbba([ok_v], [ok_t], links=[("a", "zz")])
    with pytest.raises(ValueError, match="Vehicle instances"):
        sequential_auction([("a", (0, 0), 1.0)], [ok_t])  # type: ignore[list-item]


def test_leg_lengths_can_come_from_the_route_planner() -> None:
    # a wall between the west vehicle and the task: with A* path lengths the east vehicle wins instead
    from uav_level3_planning.core.astar import Grid, astar, rasterize_polygons

    grid = Grid((0.0, 0.0), 20.0, (40, 40))
    wall = np.array([[390.0, -10.0], [410.0, -10.0], [410.0, 700.0], [390.0, 700.0]])
    blocked = rasterize_polygons(grid, [wall])

    def path_length(a, b) -> float:
        res = astar(grid, a, b, blocked=blocked)
        return res.distance if res.found else math.inf

    west = Vehicle("west", (310.0, 110.0), 10.0)
    east = Vehicle("east", (790.0, 110.0), 10.0)
    task = Task("t", (430.0, 110.0))
    assert sequential_auction([west, east], [task]).assignment == {"t": "west"}
    routed = sequential_auction([west, east], [task], distance=path_length)
    assert routed.assignment == {"t": "east"}
    assert check_allocation(routed, [west, east], [task], distance=path_length) == []
