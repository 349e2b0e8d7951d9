"""Target and obstacle motions (uav_sim_bridge/motion.py): closed-form positions and velocities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.motion import Motion


def test_constant_and_static():
    m = Motion("constant", (1.0, 2.0, 3.0), velocity=(1.0, -2.0, 0.5))
    p, v = m.at(4.0)
    np.testing.assert_allclose(p, [5.0, -6.0, 5.0])
    np.testing.assert_allclose(v, [1.0, -2.0, 0.5])
    p, v = Motion("constant", (1.0, 2.0, 3.0)).at(100.0)
    np.testing.assert_allclose(p, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(v, 0.0)


def test_waypoints_at_constant_speed_then_stop_or_loop():
    m = Motion("waypoints", (0.0, 0.0, 0.0), waypoints=((100.0, 0.0, 0.0), (100.0, 50.0, 0.0)), speed=10.0)
    p, v = m.at(5.0)
    np.testing.assert_allclose(p, [50.0, 0.0, 0.0])
    np.testing.assert_allclose(v, [10.0, 0.0, 0.0])
    p, v = m.at(12.0)  # 120 m along: 20 m up the second leg
    np.testing.assert_allclose(p, [100.0, 20.0, 0.0])
    np.testing.assert_allclose(v, [0.0, 10.0, 0.0])
    p, v = m.at(60.0)
    np.testing.assert_allclose(p, [100.0, 50.0, 0.0])
    np.testing.assert_allclose(v, 0.0)
    loop = Motion("waypoints", (0.0, 0.0, 0.0), waypoints=((30.0, 0.0, 0.0), (30.0, 40.0, 0.0)), speed=10.0, loop=True)
    # a 30-40-50 triangle: 120 m round; at 13 s (130 m) 10 m along the first leg again
    p, v = loop.at(13.0)
    np.testing.assert_allclose(p, [10.0, 0.0, 0.0], atol=1e-9)
    p, v = loop.at(10.0)  # 100 m: 30 m down the hypotenuse back to the start
    np.testing.assert_allclose(p, [30.0 - 18.0, 40.0 - 24.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v), 10.0)


def test_repeated_waypoints_take_no_time():
    m = Motion("waypoints", (0.0, 0.0, 0.0), waypoints=((0.0, 0.0, 0.0), (10.0, 0.0, 0.0)), speed=5.0)
    p, v = m.at(1.0)
    np.testing.assert_allclose(p, [5.0, 0.0, 0.0])
    np.testing.assert_allclose(v, [5.0, 0.0, 0.0])


@pytest.mark.parametrize("clockwise", [False, True])
def test_circle(clockwise):
    m = Motion("circle", (150.0, 0.0, 40.0), center=(100.0, 0.0, 50.0), radius=50.0, speed=5.0, clockwise=clockwise)
    p, v = m.at(0.0)
    np.testing.assert_allclose(p, [150.0, 0.0, 50.0], atol=1e-9)
    np.testing.assert_allclose(v, [0.0, -5.0 if clockwise else 5.0, 0.0], atol=1e-9)
    quarter = (math.pi / 2) * 50.0 / 5.0
    p, v = m.at(quarter)
    np.testing.assert_allclose(p, [100.0, -50.0 if clockwise else 50.0, 50.0], atol=1e-9)
    for t in np.linspace(0, 100, 7):
        p, v = m.at(t)
        assert math.hypot(p[0] - 100.0, p[1]) == pytest.approx(50.0)
        assert np.linalg.norm(v) == pytest.approx(5.0)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(kind="orbit"), "kind"),
        (dict(kind="waypoints", speed=1.0), "waypoint"),
        (dict(kind="waypoints", waypoints=((1.0, 0.0, 0.0),)), "speed"),
        (dict(kind="circle", speed=1.0), "radius"),
        (dict(kind="circle", speed=float("nan"), radius=3.0), "speed"),
    ],
)
def test_bad_motions_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        Motion(start=(0.0, 0.0, 0.0), **kw)
