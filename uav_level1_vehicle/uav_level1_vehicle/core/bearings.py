"""Bearing-only measurement model (sensing agent core).

Implements the measurement assumed by seed 002 ("Fail-safe bearing-only
circular formation of UAVs", Problem formulation, the inputs of eq. (3)):
agent *i* measures, counter-clockwise from its **own heading**, the bearing
``alpha_i`` to the target point and ``alpha_ij`` to every other agent *j* it
sees, each in ``[0, 2*pi)``.  The seed assumes an omnidirectional sensor with
unlimited range; this module adds the usual sensor limits as options:

* ``sigma``     -- additive zero-mean Gaussian noise, radians (seed 002,
  "Effect of measurement noise");
* ``fov``       -- total field of view, radians, centred on the heading;
* ``max_range`` -- sensing range, metres.

Conventions: ENU map frame, yaw CCW from +x (east).  Bearings are computed
in the horizontal plane (x, y); when 3-D positions are given, the range
check uses the 3-D distance (a sensor sees a sphere, not a cylinder).
A point not visible (outside the FOV, beyond range, or coincident with the
observer so that the bearing is undefined) is reported as ``NaN``.

Visibility is decided on the *true* geometry; noise is added afterwards and
the noisy value is wrapped to ``[0, 2*pi)``.

Pure numpy: no rclpy, no global state, no I/O.  If ``sigma > 0`` and no
``rng`` is passed a fresh, unseeded ``numpy.random.default_rng()`` is used
(non-reproducible); pass a seeded ``Generator`` for reproducible runs.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uav_team_common.geometry import wrap_pi

__all__ = [
    "TWO_PI",
    "wrap_2pi",
    "wrap_pi",
    "bearings_to",
    "bearing_matrix",
    "bearings_to_point",
    "SampleClock",
]

TWO_PI: float = 2.0 * math.pi

# Points closer than this (m, horizontally) to the observer have no defined bearing.
_COINCIDENT_M: float = 1e-9


def wrap_2pi(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles (rad) to ``[0, 2*pi)``; NaN stays NaN."""
    a = np.mod(np.asarray(angle, dtype=float), TWO_PI)
    # np.mod can return exactly 2*pi for tiny negative inputs (-1e-17 % 2pi).
    return np.where(a >= TWO_PI, 0.0, a)


def _check_limits(sigma: float, fov: float, max_range: float) -> None:
    if not (np.isfinite(sigma) and sigma >= 0.0):
        raise ValueError(f"bearing noise sigma must be finite and >= 0 rad, got {sigma!r}")
    if not (fov > 0.0):  # also rejects NaN
        raise ValueError(f"field of view fov must be > 0 rad (2*pi = omnidirectional), got {fov!r}")
    if not (max_range > 0.0):  # also rejects NaN; inf allowed
        raise ValueError(f"max_range must be > 0 m (inf = unlimited), got {max_range!r}")


def _finish(
    rel_xy: NDArray[np.float64],
    dist: NDArray[np.float64],
    yaw: NDArray[np.float64],
    sigma: float,
    rng: np.random.Generator | None,
    fov: float,
    max_range: float,
) -> NDArray[np.float64]:
    """Common tail: bearing relative to heading, visibility, noise, wrap.

    ``rel_xy`` has shape (..., 2); ``dist`` and ``yaw`` broadcast to (...).
    """
    horiz = np.hypot(rel_xy[..., 0], rel_xy[..., 1])
    true_rel = wrap_pi(np.arctan2(rel_xy[..., 1], rel_xy[..., 0]) - yaw)  # (-pi, pi]
    visible = horiz > _COINCIDENT_M
    if fov < TWO_PI:
        visible &= np.abs(true_rel) <= 0.5 * fov
    if np.isfinite(max_range):
        visible &= dist <= max_range
    meas = true_rel
    if sigma > 0.0:
        gen = rng if rng is not None else np.random.default_rng()
        meas = meas + gen.normal(0.0, sigma, size=meas.shape)
    # NaN inputs propagate as NaN (comparisons above are False -> not visible).
    return np.where(visible, wrap_2pi(meas), np.nan)


def bearings_to(
    own_pos: ArrayLike,
    own_yaw: float,
    others: ArrayLike,
    sigma: float = 0.0,
    rng: np.random.Generator | None = None,
    fov: float = TWO_PI,
    max_range: float = math.inf,
) -> NDArray[np.float64]:
    """Bearings from one vehicle to M points, CCW from its heading, in [0, 2*pi).

    Seed 002, inputs of eq. (3): ``alpha_ij = wrap_2pi(atan2(dy, dx) - theta_i)``.
    The target bearing ``alpha_i`` uses the same function with the target as
    the single "other" point: ``bearings_to(p, yaw, target[None])[0]``.

    Args:
        own_pos: observer position, (2,) or (3,), m, ENU.
        own_yaw: observer heading, rad, ENU (CCW from +x).
        others: (M, 2) or (M, 3) positions, m, ENU (a single (2,)/(3,) point
            is accepted and treated as M = 1).
        sigma: Gaussian noise standard deviation, rad.
        rng: random generator for the noise.
        fov: total field of view centred on the heading, rad (2*pi = all round).
        max_range: sensing range, m (3-D distance when both sides are 3-D).

    Returns:
        (M,) bearings in [0, 2*pi); NaN where not visible.

    Example: a target directly to the left of a vehicle heading east has
    bearing pi/2; directly behind, pi; directly to the right, 3*pi/2.
    """
    _check_limits(sigma, fov, max_range)
    p = np.asarray(own_pos, dtype=float).reshape(-1)
    q = np.atleast_2d(np.asarray(others, dtype=float))
    if p.shape[0] not in (2, 3) or q.ndim != 2 or q.shape[1] not in (2, 3):
        raise ValueError(f"own_pos must be (2,) or (3,) and others (M,2) or (M,3); got {p.shape} and {q.shape}")
    d = min(p.shape[0], q.shape[1])
    rel = q[:, :d] - p[:d]
    dist = np.linalg.norm(rel, axis=1)
    return _finish(rel[:, :2], dist, np.float64(own_yaw), sigma, rng, fov, max_range)


def bearing_matrix(
    positions: ArrayLike,
    yaws: ArrayLike,
    sigma: float = 0.0,
    rng: np.random.Generator | None = None,
    fov: float = TWO_PI,
    max_range: float = math.inf,
) -> NDArray[np.float64]:
    """Team bearing matrix: ``B[i, j]`` = bearing of vehicle j seen from vehicle i.

    Vectorised form of :func:`bearings_to` for the whole team (seed 002,
    ``alpha_ij`` of eq. (3)).  Leading batch dimensions are allowed:
    positions (..., N, 2|3), yaws (..., N) -> (..., N, N).

    Returns:
        (N, N) bearings in [0, 2*pi), CCW from vehicle i's heading; NaN on the
        diagonal and wherever j is not visible from i.
    """
    _check_limits(sigma, fov, max_range)
    pos = np.asarray(positions, dtype=float)
    psi = np.asarray(yaws, dtype=float)
    if pos.ndim < 2 or pos.shape[-1] not in (2, 3) or psi.shape != pos.shape[:-1]:
        raise ValueError(f"positions must be (N,2|3) and yaws (N,); got {pos.shape} and {psi.shape}")
    rel = pos[..., None, :, :] - pos[..., :, None, :]  # rel[..., i, j] = p_j - p_i
    dist = np.linalg.norm(rel, axis=-1)
    out = _finish(rel[..., :2], dist, psi[..., :, None], sigma, rng, fov, max_range)
    n = pos.shape[-2]
    out[..., np.arange(n), np.arange(n)] = np.nan
    return out


def bearings_to_point(
    positions: ArrayLike,
    yaws: ArrayLike,
    point: ArrayLike,
    sigma: float = 0.0,
    rng: np.random.Generator | None = None,
    fov: float = TWO_PI,
    max_range: float = math.inf,
) -> NDArray[np.float64]:
    """Bearing of one point (the target) from each of N vehicles.

    Team form of the target bearing ``alpha_i`` of seed 002, eq. (3).
    ``positions`` (..., N, 2|3), ``yaws`` (..., N), ``point`` (2,) or (3,)
    (or (..., 1, 2|3) / (..., N, 2|3) for per-batch or per-vehicle points).
    Range uses the common dimensions (2-D if either side is 2-D).

    Returns:
        (..., N) bearings in [0, 2*pi); NaN where not visible.
    """
    _check_limits(sigma, fov, max_range)
    pos = np.asarray(positions, dtype=float)
    psi = np.asarray(yaws, dtype=float)
    tgt = np.asarray(point, dtype=float)
    if pos.ndim < 2 or pos.shape[-1] not in (2, 3) or psi.shape != pos.shape[:-1]:
        raise ValueError(f"positions must be (N,2|3) and yaws (N,); got {pos.shape} and {psi.shape}")
    if tgt.shape[-1] not in (2, 3):
        raise ValueError(f"point must end in dimension 2 or 3, got shape {tgt.shape}")
    d = min(pos.shape[-1], tgt.shape[-1])
    rel = tgt[..., :d] - pos[..., :d]
    dist = np.linalg.norm(rel, axis=-1)
    return _finish(rel[..., :2], dist, psi, sigma, rng, fov, max_range)


class SampleClock:
    """When a periodic sample is due, on a stream of sample times (e.g. the odometry stamps).

    The bearing sensor samples every ``period`` seconds of the raw data's own
    time (simulated time under the simulator), on the grid ``t0 + k * period``
    of the first sample time ``t0``, without drift: a sample is due at the first
    raw time at or after each grid point. A gap in the raw data skips the grid
    points inside it. A period shorter than the raw data's samples every one.
    """

    # Raw stamps are rounded to nanoseconds: a grid point that far ahead is reached.
    _EPS = 1e-6

    def __init__(self, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"sampling period must be a finite number > 0 s, got {period!r}")
        self.period = float(period)
        self._t0: float | None = None
        self._k = 0  # index of the next grid point

    def due(self, t: float) -> bool:
        """True if a sample is due at raw time t (then the next grid point is armed)."""
        if self._t0 is None:
            self._t0, self._k = t, 1
            return True
        nxt = self._t0 + self._k * self.period
        if t + self._EPS < nxt:
            return False
        # Skip every grid point at or before t (one sample per raw time).
        self._k = max(self._k + 1, math.floor((t + self._EPS - self._t0) / self.period) + 1)
        return True
