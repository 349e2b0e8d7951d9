"""Differential game (seed 000) over its claim space (issue 13, deliverable 3).

* The circular-slot reachability report is true for the closed loop: on a
  random campaign of thrust / radius / rate / start combinations (vehicles
  from rest, avoidance off, as the report assumes) it agrees with the
  simulated loop on >= 95 % and never says "reachable" when the loop does
  not settle (conservative).
* A ring of 2...15 vehicles at the defaults settles with at most one collision.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from uav_level2_formation.laws import differential_game_sim as sim
from uav_level2_formation.laws.differential_game import reachability_circle
from uav_level2_formation.laws.slots import CircularSlots
from uav_sim_bridge.models.point_mass import PointMassParams

DRAG = sim.DEFAULTS["drag"]
SETTLE = 0.1  # m over the last 20 s
DURATION = 120.0


def _campaign(seed: int, batches: int = 10, per_batch: int = 12):
    """Random (F, r, omega, start) combinations; one batch shares F (the law's F is per team)."""
    rng = np.random.default_rng(seed)
    rows = []
    for b in range(batches):
        f = float(rng.uniform(0.5, 5.0))
        r = rng.uniform(1.0, 15.0, per_batch)
        w = rng.uniform(0.05, 1.0, per_batch) * rng.choice([-1.0, 1.0], per_batch)
        params = sim.default_params(f, avoidance_weight=0.0)
        ang = rng.uniform(0, 2 * math.pi, per_batch)
        dist = r * rng.uniform(0.0, 2.0, per_batch)
        # one circle centre per vehicle, far apart (no interaction anyway: avoidance off)
        centres = np.column_stack([100.0 * np.arange(per_batch), np.zeros(per_batch), np.zeros(per_batch)])
        x0 = centres + np.column_stack([dist * np.cos(ang), dist * np.sin(ang), np.zeros(per_batch)])
        slots = CircularSlots(centres, r, w, rng.uniform(0, 2 * math.pi, per_batch))
        res = sim.simulate(x0, np.zeros_like(x0), slots, params, PointMassParams(thrust=f, drag=DRAG), 0.05, DURATION)
        late = res.t >= DURATION - 20.0
        settled = res.errors[late].max(axis=0) < SETTLE
        for i in range(per_batch):
            rep = reachability_circle(f, DRAG, float(r[i]), float(w[i]), miss_factor=params.miss_factor)
            rows.append((b, i, f, float(r[i]), float(w[i]), rep, bool(settled[i]), float(res.errors[late, i].mean())))
    return rows


def test_reachability_report_agrees_with_the_closed_loop_on_random_combinations() -> None:
    rows = _campaign(13)
    agree = [row for row in rows if row[5].reachable == row[6]]
    false_yes = [row[:5] for row in rows if row[5].reachable and not row[6]]
    rate = len(agree) / len(rows)
    disagree = [
        (b, i, round(f, 3), round(r, 3), round(w, 3), rep.reachable, s)
        for b, i, f, r, w, rep, s, _ in rows
        if rep.reachable != s
    ]
    assert rate >= 0.95, (
        f"agreement {rate:.3f} on {len(rows)} runs; disagreements (batch, idx, F, r, w, report, settled): {disagree}"
    )
    assert not false_yes, f"report says reachable, loop does not settle: {false_yes}"
    # both verdicts occur in the campaign, and the unreachable steady error is predicted
    assert any(row[6] for row in rows) and not all(row[6] for row in rows)
    for *_, rep, settled, late_err in rows:
        if not rep.reachable and not settled and rep.steady_error > 1.0:
            assert abs(late_err / rep.steady_error - 1.0) < 0.25, (rep.reason, late_err)


def test_the_issue_case_radius_8_at_half_a_radian_per_second_is_reported_unreachable() -> None:
    p = sim.default_params(3.0)
    rep = p.reachability_circle(8.0, 0.5)
    assert rep.required_acceleration < 3.0  # the thrust alone would suffice ...
    assert not rep.reachable and rep.limit_cycle  # ... but the loop has an outer limit cycle
    assert 4.5 < rep.steady_error < 6.0 and "limit cycle" in rep.reason
    slots = CircularSlots(np.zeros((1, 3)), 8.0, 0.5, 0.0)
    res = sim.simulate(np.zeros((1, 3)), np.zeros((1, 3)), slots, p, PointMassParams(thrust=3.0, drag=DRAG), 0.05, 80.0)
    assert res.errors[-200:].min() > 4.0  # the closed loop keeps the lag
    assert p.reachability_circle(8.0, sim.DEFAULTS["ring_omega"]).reachable


def test_rings_up_to_15_vehicles_settle_at_the_defaults_with_at_most_one_collision() -> None:
    bad = []
    for n in range(2, 16):
        sc = sim.ring_scenario(n, seed=100 + n)
        assert sc.params.reachability_circle(sim.ring_radius(n), sim.DEFAULTS["ring_omega"]).reachable, n
        r = sim.run(sc, PointMassParams)
        c = sim.collision_stats(r.positions, sc.params.collision_radius)
        late = r.t >= sc.duration - 10.0
        if c.events > 1 or r.errors[late].max() >= SETTLE:
            bad.append((n, c.events, float(r.errors[late].max())))
    assert not bad, f"(n, collisions, late max error m): {bad}"


def test_ring_at_the_old_rate_does_not_settle() -> None:
    sc = sim.ring_scenario(15, seed=1, duration=60.0, omega=0.5)
    assert not sc.params.reachability_circle(sim.ring_radius(15), 0.5).reachable
    r = sim.run(replace(sc, params=replace(sc.params, avoidance_weight=2.0)), PointMassParams)
    assert r.errors[r.t >= 50.0].max() > 1.0
