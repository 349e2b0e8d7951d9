"""Bearing measurement model (seed 002: bearings CCW from own heading, [0, 2pi))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.bearings import (
    bearing_matrix,
    bearings_to,
    bearings_to_point,
    wrap_2pi,
    wrap_pi,
)


def test_known_geometry_gives_exact_bearings() -> None:
    own = np.array([10.0, -5.0])
    others = own + np.array([[100.0, 0.0], [0.0, 100.0], [-100.0, 0.0], [0.0, -100.0], [50.0, 50.0]])
    b = bearings_to(own, 0.0, others)  # heading east
    np.testing.assert_allclose(b, [0.0, math.pi / 2, math.pi, 3 * math.pi / 2, math.pi / 4], atol=1e-15)


def test_target_directly_left_is_half_pi_for_any_heading() -> None:
    for yaw in np.linspace(-math.pi, math.pi, 13):
        left = np.array([math.cos(yaw + math.pi / 2), math.sin(yaw + math.pi / 2)]) * 80.0
        assert bearings_to(np.zeros(2), yaw, left[None])[0] == pytest.approx(math.pi / 2, abs=1e-12)


def test_bearings_are_in_zero_to_two_pi() -> None:
    rng = np.random.default_rng(0)
    b = bearings_to(np.zeros(3), 2.5, rng.normal(size=(500, 3)) * 100, sigma=0.3, rng=rng)
    assert np.all((b >= 0.0) & (b < 2 * math.pi))
    assert wrap_2pi(-1e-18) == 0.0 and wrap_2pi(2 * math.pi) == 0.0
    assert wrap_pi(math.pi) == pytest.approx(math.pi) and wrap_pi(-math.pi) == pytest.approx(math.pi)


def test_field_of_view_and_range_hide_points_as_nan() -> None:
    others = np.array([[100.0, 0.0, 0.0], [0.0, 100.0, 0.0], [-100.0, 0.0, 0.0], [300.0, 0.0, 0.0], [50.0, 0.0, 200.0]])
    b = bearings_to(np.zeros(3), 0.0, others, fov=math.radians(200.0), max_range=150.0)
    assert b[0] == 0.0 and b[1] == pytest.approx(math.pi / 2)
    assert np.isnan(b[2])  # behind, outside the 200 deg FOV
    assert np.isnan(b[3])  # beyond range
    assert np.isnan(b[4])  # 3-D distance > range although horizontally close
    assert np.isnan(bearings_to(np.zeros(2), 0.0, np.zeros((1, 2)))[0])  # coincident: undefined


def test_noise_is_gaussian_with_the_given_sigma_and_reproducible() -> None:
    own, pts = np.zeros(2), np.tile([[100.0, 100.0]], (4000, 1))
    b1 = bearings_to(own, 0.0, pts, sigma=0.05, rng=np.random.default_rng(7))
    b2 = bearings_to(own, 0.0, pts, sigma=0.05, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(b1, b2)
    err = b1 - math.pi / 4
    assert abs(err.mean()) < 0.005 and err.std() == pytest.approx(0.05, rel=0.05)


def test_bearing_matrix_matches_the_single_vehicle_function_and_has_nan_diagonal() -> None:
    rng = np.random.default_rng(1)
    pos, yaw = rng.uniform(-500, 500, (6, 2)), rng.uniform(-math.pi, math.pi, 6)
    bm = bearing_matrix(pos, yaw)
    assert np.all(np.isnan(np.diag(bm)))
    for i in range(6):
        row = bearings_to(pos[i], yaw[i], pos)
        row[i] = np.nan
        np.testing.assert_allclose(bm[i], row, atol=1e-12)
    # batch dimension
    np.testing.assert_allclose(bearing_matrix(np.stack([pos, pos]), np.stack([yaw, yaw]))[1], bm)


def test_team_target_bearing_uses_the_same_model() -> None:
    rng = np.random.default_rng(2)
    pos, yaw, tgt = rng.uniform(-500, 500, (5, 3)), rng.uniform(-math.pi, math.pi, 5), np.array([10.0, 20.0])
    at = bearings_to_point(pos, yaw, tgt)
    expect = [bearings_to(pos[i], yaw[i], tgt[None])[0] for i in range(5)]
    np.testing.assert_allclose(at, expect, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sigma": -0.1}, "sigma must be finite and >= 0"),
        ({"fov": 0.0}, "fov must be > 0"),
        ({"max_range": 0.0}, "max_range must be > 0"),
    ],
)
def test_invalid_sensor_limits_are_rejected(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        bearings_to(np.zeros(2), 0.0, np.ones((1, 2)), **kwargs)
