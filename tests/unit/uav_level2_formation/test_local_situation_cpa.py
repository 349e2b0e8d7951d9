"""Closest point of approach (local situation awareness core)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.situation.cpa import assess, closest_approach, closest_approach_sigma


def test_head_on_crossing_diverging_and_parallel_geometries():
    r = np.array([[100.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 10.0, 0.0], [0.0, 30.0, 0.0]])
    w = np.array([[-20.0, 0.0, 0.0], [-20.0, 20.0, 0.0], [20.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-10.0, 0.0, 0.0]])
    t, d = closest_approach(r, w)
    assert t[0] == pytest.approx(5.0) and d[0] == pytest.approx(0.0, abs=1e-12)  # head-on collision
    assert t[1] == pytest.approx(2.5) and d[1] == pytest.approx(math.hypot(50.0, 50.0))
    assert t[2] == 0.0 and d[2] == pytest.approx(100.0)  # diverging: closest now
    assert t[3] == 0.0 and d[3] == pytest.approx(math.hypot(100.0, 10.0))  # same velocity
    assert t[4] == 0.0 and d[4] == pytest.approx(30.0)  # perpendicular passing at its closest now


def test_horizontal_mode_ignores_the_vertical():
    t3, d3 = closest_approach([[100.0, 0.0, 50.0]], [[-10.0, 0.0, 0.0]])
    th, dh = closest_approach([[100.0, 0.0, 50.0]], [[-10.0, 0.0, 0.0]], horizontal=True)
    assert t3[0] == th[0] == pytest.approx(10.0)
    assert d3[0] == pytest.approx(50.0) and dh[0] == pytest.approx(0.0)


def test_random_geometries_match_a_brute_force_minimum():
    rng = np.random.default_rng(0)
    r, w = rng.normal(0, 200, (200, 3)), rng.normal(0, 20, (200, 3))
    t, d = closest_approach(r, w)
    ts = np.linspace(0.0, 200.0, 200001)
    for i in range(0, 200, 20):
        dist = np.linalg.norm(r[i][None] + w[i][None] * ts[:, None], axis=1)
        assert d[i] == pytest.approx(dist.min(), abs=1e-3) and abs(t[i] - ts[dist.argmin()]) < 2e-3


def test_the_most_critical_object_is_the_smallest_miss_within_the_horizon():
    own_p, own_v = np.zeros(3), np.array([10.0, 0.0, 0.0])
    pos = np.array([[500.0, 5.0, 0.0], [200.0, 40.0, 0.0], [-50.0, 20.0, 0.0]])
    vel = np.array([[-10.0, 0.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    a = assess(own_p, own_v, pos, vel, horizon=30.0)
    # 0: head-on, miss 5 m at 25 s; 1: static, 40 m at 20 s; 2: same velocity, 53.9 m now.
    assert a.times == pytest.approx([25.0, 20.0, 0.0]) and a.distances[0] == pytest.approx(5.0)
    assert a.most_critical == 0 and a.min_distance == pytest.approx(5.0) and a.min_time == pytest.approx(20.0)
    late = assess(own_p, own_v, pos, vel, horizon=22.0)  # the head-on one is too far off yet
    assert late.most_critical == 1 and late.min_distance == pytest.approx(40.0) and late.min_time == 20.0
    none = assess(own_p, own_v, np.zeros((0, 3)), np.zeros((0, 3)))
    assert none.most_critical == -1 and math.isinf(none.min_time) and math.isinf(none.min_distance)


def test_the_propagated_uncertainty_matches_a_monte_carlo_spread():
    r, w = np.array([300.0, 40.0, 0.0]), np.array([-20.0, 0.0, 0.0])
    cov = np.diag([1.0, 1.0, 1.0, 0.25, 0.25, 0.25])
    st, sd = closest_approach_sigma(r, w, cov)
    x = np.random.default_rng(0).multivariate_normal(np.r_[r, w], cov, 20000)
    t, d = closest_approach(x[:, :3], x[:, 3:])
    assert st == pytest.approx(np.std(t), rel=0.05) and sd == pytest.approx(np.std(d), rel=0.05)
