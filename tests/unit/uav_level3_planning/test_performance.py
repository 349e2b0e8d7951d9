"""Online performance measurement: formation error and convergence, separation and collisions, coverage."""

import math

import numpy as np
import pytest

from uav_level3_planning.core.performance import PerformanceConfig, PerformanceTracker


def _circle(n, r, phase=0.0, z=100.0):
    return {
        f"uav{i + 1}": (r * math.cos(phase + 2 * math.pi * i / n), r * math.sin(phase + 2 * math.pi * i / n), z)
        for i in range(n)
    }


def test_a_converging_circle_reports_its_error_and_the_start_of_the_held_convergence():
    tr = PerformanceTracker(PerformanceConfig(hold=30.0))
    tr.set_formation("f", [f"uav{i + 1}" for i in range(5)], (0.0, 0.0), 100.0, t=0.0)
    for t in range(0, 200):
        r = 100.0 + 50.0 * math.exp(-t / 20.0)  # 10 % reached at t = 20 ln 5 = 32.2 s
        s = tr.update(float(t), _circle(5, r, phase=0.01 * t))
        if t == 10:
            assert not s.converged and s.formation_error == pytest.approx(50 * math.exp(-0.5), rel=1e-9)
    assert s.converged and s.convergence_time == pytest.approx(33.0)  # first sample within 10 %, held 30 s
    assert s.max_gap_error == pytest.approx(0.0, abs=1e-9) and s.radius_mean == pytest.approx(100.0, abs=0.01)


def test_a_bad_gap_prevents_convergence_and_a_late_formation_is_reported():
    tr = PerformanceTracker(PerformanceConfig(hold=5.0, converge_deadline=50.0))
    tr.set_formation("f", ["uav1", "uav2", "uav3"], (0.0, 0.0), 100.0, t=0.0)
    pos = {"uav1": (100.0, 0.0, 0.0), "uav2": (0.0, 100.0, 0.0), "uav3": (-100.0, 0.0, 0.0)}  # gaps 90, 90, 180
    for t in range(60):
        s = tr.update(float(t), pos)
    assert not s.converged and s.max_gap_error == pytest.approx(60.0)
    assert any("not converged" in r for r in s.recommendations)


def test_separation_minimum_and_collision_events_are_counted_once_per_approach():
    tr = PerformanceTracker(PerformanceConfig(collision_distance=3.0, safety_distance=20.0))
    xs = list(np.linspace(50, 1, 50)) + list(np.linspace(1, 50, 50)) + list(np.linspace(50, 2, 50))
    for k, x in enumerate(xs):
        s = tr.update(float(k), {"a": (0.0, 0.0, 100.0), "b": (x, 0.0, 100.0), "c": (500.0, 0.0, 100.0)})
    assert s.collisions == 2 and s.min_separation == pytest.approx(1.0) and s.min_separation_pair == ("a", "b")
    assert any("below 20 m" in r for r in s.recommendations)


def test_coverage_of_a_lawnmower_flight_and_a_stall_warning():
    from uav_level3_planning.core.planner import lawnmower

    area = [(0.0, 0.0), (200.0, 0.0), (200.0, 100.0), (0.0, 100.0)]
    tr = PerformanceTracker(PerformanceConfig(cell=5.0, coverage_stall=20.0))
    tr.set_survey("s", "uav1", area, swath=25.0)
    path = np.array(lawnmower(area, 25.0))
    t = 0.0
    for a, b in zip(path[:3], path[1:4], strict=True):  # the first half of the pattern
        for u in np.linspace(0, 1, 100):
            t += 1.0
            s = tr.update(t, {"uav1": (*(a + u * (b - a)), 50.0)})
    assert 0.4 < s.coverage < 0.6
    for a, b in zip(path[3:], path[4:], strict=False):
        for u in np.linspace(0, 1, 100):
            t += 1.0
            s = tr.update(t, {"uav1": (*(a + u * (b - a)), 50.0)})
    assert s.coverage >= 0.99
    for _ in range(30):
        t += 1.0
        s = tr.update(t, {"uav1": (1000.0, 1000.0, 50.0)})
    assert s.recommendations == ()  # complete surveys do not stall
