"""uav_team_common.geometry: the one wrap and point-in-polygon every level uses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_team_common.geometry import GRAVITY, inside_polygon, inside_polygon_f, wrap_pi, wrap_pi_f


def test_wrap_pi_range_and_ends():
    rng = np.random.default_rng(1)
    a = rng.uniform(-1e4, 1e4, 20000)
    w = wrap_pi(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))
    assert wrap_pi(math.pi) == math.pi and wrap_pi(-math.pi) == math.pi
    assert np.isnan(wrap_pi(math.nan))


def test_wrap_pi_f_agrees_with_the_array_form():
    rng = np.random.default_rng(2)
    for a in [*rng.uniform(-50, 50, 2000), math.pi, -math.pi, 0.0, 3 * math.pi, -3 * math.pi]:
        assert wrap_pi_f(float(a)) == pytest.approx(float(wrap_pi(a)), abs=1e-12)
    assert math.isnan(wrap_pi_f(math.nan))


SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])


def test_square_interior_exterior_and_boundary_rule():
    assert inside_polygon_f(5, 5, SQUARE) and not inside_polygon_f(15, 5, SQUARE)
    # half-open: left and bottom edges inside, right and top outside
    assert inside_polygon_f(0, 5, SQUARE) and inside_polygon_f(5, 0, SQUARE)
    assert not inside_polygon_f(10, 5, SQUARE) and not inside_polygon_f(5, 10, SQUARE)


def test_shared_edge_belongs_to_exactly_one_polygon():
    left, right = SQUARE, SQUARE + [10.0, 0.0]
    ys = np.linspace(0.0, 9.99, 50)
    xs = np.full_like(ys, 10.0)
    assert np.all(inside_polygon(xs, ys, left) ^ inside_polygon(xs, ys, right))


def test_random_points_in_a_concave_polygon_match_a_triangle_fan():
    # an L shape = two rectangles; membership by rectangles is the reference
    poly = np.array([[0, 0], [20, 0], [20, 5], [5, 5], [5, 20], [0, 20]], dtype=float)
    rng = np.random.default_rng(3)
    p = rng.uniform(-5, 25, (5000, 2))
    ref = ((p[:, 0] >= 0) & (p[:, 0] < 20) & (p[:, 1] >= 0) & (p[:, 1] < 5)) | (
        (p[:, 0] >= 0) & (p[:, 0] < 5) & (p[:, 1] >= 0) & (p[:, 1] < 20)
    )
    assert np.array_equal(inside_polygon(p[:, 0], p[:, 1], poly), ref)


def test_degenerate_polygon_is_refused():
    with pytest.raises(ValueError, match="at least 3"):
        inside_polygon(0.0, 0.0, [[0, 0], [1, 1]])


def test_gravity_is_standard_gravity():
    assert GRAVITY == 9.80665
