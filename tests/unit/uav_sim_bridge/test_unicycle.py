"""Unicycle team model (seed 002 kinematics) with exact arc integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.models.unicycle import (
    UnicycleParams,
    UnicycleState,
    arc_step,
    ground_velocity,
    step,
)


def test_zero_turn_rate_flies_a_straight_line() -> None:
    s = UnicycleState(positions=[[0.0, 0.0], [10.0, 5.0]], headings=[0.0, math.pi / 3])
    out = step(s, np.zeros(2), 4.0, UnicycleParams(speed=15.0))
    np.testing.assert_allclose(out.positions, [[60.0, 0.0], [10.0 + 30.0, 5.0 + 60.0 * math.sin(math.pi / 3)]])
    assert out.t == 4.0


def test_constant_turn_rate_flies_a_circle_of_radius_v_over_omega() -> None:
    V, w = 15.0, 0.2
    s = UnicycleState(positions=[[0.0, 0.0]], headings=[0.0])
    centre = np.array([0.0, V / w])  # CCW turn: centre to the left
    p = UnicycleParams(speed=V)
    for k in range(1, 40):
        s = step(s, [w], 0.7, p)
        t = 0.7 * k
        expect = centre + (V / w) * np.array([math.sin(w * t), -math.cos(w * t)])
        np.testing.assert_allclose(s.positions[0], expect, atol=1e-9)
        assert s.headings[0] == pytest.approx(math.remainder(w * t, 2 * math.pi), abs=1e-12)


def test_one_big_step_equals_many_small_steps() -> None:
    pos, hdg = np.array([[1.0, 2.0, 50.0]]), np.array([0.4])
    big = arc_step(pos, hdg, -0.3, 12.0, 10.0)
    p, h = pos, hdg
    for _ in range(1000):
        p, h = arc_step(p, h, -0.3, 12.0, 0.01)
    np.testing.assert_allclose(big[0], p, atol=1e-8)
    np.testing.assert_allclose(big[1], h, atol=1e-12)
    assert big[0][0, 2] == 50.0  # altitude held


def test_tiny_turn_rate_is_continuous_with_the_straight_line() -> None:
    a = arc_step(np.zeros((1, 2)), np.array([1.0]), 1e-12, 15.0, 1.0)[0]
    b = arc_step(np.zeros((1, 2)), np.array([1.0]), 0.0, 15.0, 1.0)[0]
    np.testing.assert_allclose(a, b, atol=1e-10)


def test_turn_rate_limit_clips_the_command() -> None:
    s = UnicycleState(positions=[[0.0, 0.0], [0.0, 0.0]], headings=[0.0, 0.0])
    out = step(s, [2.0, -2.0], 1.0, UnicycleParams(speed=10.0, omega_max=0.5))
    np.testing.assert_allclose(out.headings, [0.5, -0.5])


def test_constant_wind_adds_to_ground_velocity() -> None:
    p = UnicycleParams(speed=15.0, wind=[3.0, -1.0])
    s = UnicycleState(positions=[[0.0, 0.0]], headings=[math.pi / 2])
    out = step(s, [0.0], 10.0, p)
    np.testing.assert_allclose(out.positions, [[30.0, 140.0]], atol=1e-12)
    np.testing.assert_allclose(ground_velocity(s, p), [[3.0, 14.0]], atol=1e-12)
    # a full circle in wind drifts by exactly wind * period
    w = 0.25
    T = 2 * math.pi / w
    out = step(s, [w], T, p)
    np.testing.assert_allclose(out.positions, [[3.0 * T, -T]], atol=1e-9)


def test_per_vehicle_speeds_and_validation() -> None:
    s = UnicycleState(positions=np.zeros((2, 2)), headings=np.zeros(2))
    out = step(s, 0.0, 1.0, UnicycleParams(speed=np.array([10.0, 20.0])))
    np.testing.assert_allclose(out.positions[:, 0], [10.0, 20.0])
    with pytest.raises(ValueError, match="speed must be"):
        UnicycleParams(speed=0.0)
    with pytest.raises(ValueError, match="omega_max must be > 0"):
        UnicycleParams(omega_max=0.0)
    with pytest.raises(ValueError, match="positions must be"):
        UnicycleState(positions=np.zeros((2, 4)), headings=np.zeros(2))
