"""Plane geometry and constants every level uses, defined once.

- Angles are radians; `wrap_pi` maps to (-pi, pi] (pi stays pi, -pi becomes pi),
  NaN stays NaN. `wrap_pi_f` is the same for one float, without numpy's overhead
  (hot per-message paths).
- Polygons are (k, 2) arrays of ENU vertices (x east, y north, m), open or
  closed. `inside_polygon` is the even-odd (crossing) rule vectorised over
  points. Boundary rule: a point on a left or bottom edge counts as inside, on a
  right or top edge as outside (the half-open convention of the crossing test),
  so two polygons that share an edge never both contain a point of it.
- `GRAVITY` is standard gravity (m/s^2, CGPM 1901 / ISO 80000-3).

No rclpy here: cores of every package import this module.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

GRAVITY = 9.80665  # m/s^2
TWO_PI = 2.0 * math.pi


def wrap_pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles (rad) wrapped to (-pi, pi], element-wise; NaN stays NaN."""
    a = np.asarray(angle, dtype=float)
    w = math.pi - np.mod(math.pi - a, TWO_PI)
    return np.where(w <= -math.pi, w + TWO_PI, w)


def wrap_pi_f(angle: float) -> float:
    """One angle (rad) wrapped to (-pi, pi]; NaN stays NaN."""
    w = math.pi - math.fmod(math.pi - angle, TWO_PI)
    if w > math.pi:
        w -= TWO_PI
    elif w <= -math.pi:
        w += TWO_PI
    return w


def inside_polygon(px: ArrayLike, py: ArrayLike, poly: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point (px, py) lies inside the polygon (even-odd rule, boundary rule above)."""
    x_pts = np.asarray(px, dtype=float)
    y_pts = np.asarray(py, dtype=float)
    v = np.asarray(poly, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError(f"a polygon needs at least 3 (x, y) vertices, got shape {v.shape}")
    inside = np.zeros(np.broadcast(x_pts, y_pts).shape, dtype=bool)
    x, y = v[:, 0], v[:, 1]
    for i in range(len(v)):
        j = i - 1
        if y[i] == y[j]:
            continue  # a horizontal edge never crosses the ray
        straddles = (y[i] > y_pts) != (y[j] > y_pts)
        x_cross = (x[j] - x[i]) * (y_pts - y[i]) / (y[j] - y[i]) + x[i]
        inside ^= straddles & (x_pts < x_cross)
    return inside


def inside_polygon_f(x: float, y: float, poly: ArrayLike) -> bool:
    """`inside_polygon` for one point."""
    return bool(inside_polygon(x, y, poly))
