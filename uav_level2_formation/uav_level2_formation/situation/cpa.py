"""Closest point of approach (CPA) between the own vehicle and tracked objects (pure numpy).

Both move with constant velocity from their current states: with the relative
position r = p_obj - p_own and relative velocity w = v_obj - v_own, the
distance |r + w t| is smallest at

    t* = max(0, -(r . w) / |w|^2)        (t* = 0 if |w| = 0 or they diverge)
    d* = |r + w t*|

`assess` picks the most critical object: the smallest d* among those whose
closest approach lies within `horizon` seconds (objects that close in later,
or never, are not a threat yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

_EPS_W2 = 1e-9  # (m/s)^2: below this the relative velocity is zero


def closest_approach(
    rel_position: ArrayLike, rel_velocity: ArrayLike, horizontal: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Time (s, >= 0) and distance (m) of closest approach for (N, 3) relative states.

    ``horizontal`` uses only x, y (for objects of unbounded height).
    """
    r = np.atleast_2d(np.asarray(rel_position, dtype=float))
    w = np.atleast_2d(np.asarray(rel_velocity, dtype=float))
    if horizontal:
        r, w = r[:, :2], w[:, :2]
    w2 = np.einsum("ij,ij->i", w, w)
    rw = np.einsum("ij,ij->i", r, w)
    t = np.where(w2 > _EPS_W2, np.maximum(0.0, -rw / np.where(w2 > _EPS_W2, w2, 1.0)), 0.0)
    d = np.linalg.norm(r + w * t[:, None], axis=1)
    return t, d


@dataclass(frozen=True)
class Assessment:
    times: NDArray[np.float64]  # (N,) s, time of closest approach of each object
    distances: NDArray[np.float64]  # (N,) m, distance at closest approach
    most_critical: int  # index of the most critical object, -1 if none within the horizon
    min_time: float  # s, earliest closest approach among closing objects within the horizon (inf if none)
    min_distance: float  # m, the most critical object's distance at closest approach (inf if none)


def assess(
    own_position: ArrayLike,
    own_velocity: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike,
    horizon: float = math.inf,
    horizontal: bool = False,
) -> Assessment:
    """CPA of every object w.r.t. the own vehicle, and the most critical one."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    v = np.asarray(velocities, dtype=float).reshape(-1, 3)
    if not len(p):
        return Assessment(np.zeros(0), np.zeros(0), -1, math.inf, math.inf)
    t, d = closest_approach(
        p - np.asarray(own_position, dtype=float), v - np.asarray(own_velocity, dtype=float), horizontal
    )
    within = t <= horizon
    if not within.any():
        return Assessment(t, d, -1, math.inf, math.inf)
    k = int(np.flatnonzero(within)[np.lexsort((t[within], d[within]))[0]])  # smallest d, then earliest
    closing = within & (t > 0.0)
    return Assessment(t, d, k, float(t[closing].min()) if closing.any() else math.inf, float(d[k]))


def closest_approach_sigma(
    rel_position: ArrayLike, rel_velocity: ArrayLike, covariance: ArrayLike, horizontal: bool = False
) -> tuple[float, float]:
    """1-sigma of (t*, d*) for one relative state [r, w] with 6x6 covariance (first-order propagation).

    sigma_t is that of the unclamped -(r . w) / |w|^2 (analytic gradient): the clamp at 0 is
    1-Lipschitz, so it bounds the spread of t* also where t* = 0, where t* itself has no
    derivative. sigma_d comes from a central-difference gradient of d* (continuous everywhere).
    """
    x0 = np.r_[np.asarray(rel_position, dtype=float).reshape(3), np.asarray(rel_velocity, dtype=float).reshape(3)]
    cov = np.asarray(covariance, dtype=float).reshape(6, 6)
    mask = np.array([1.0, 1.0, 0.0 if horizontal else 1.0] * 2)
    r, w = x0[:3] * mask[:3], x0[3:] * mask[3:]
    w2 = float(w @ w)
    g_t = np.zeros(6)
    if w2 > _EPS_W2:
        g_t[:3] = -w / w2
        g_t[3:] = -r / w2 + 2.0 * float(r @ w) * w / w2**2
    g_d = np.zeros(6)
    for i in range(6):
        h = 1e-4 * max(1.0, abs(x0[i]))
        e = np.zeros(6)
        e[i] = h
        dp = closest_approach((x0 + e)[:3], (x0 + e)[3:], horizontal)[1][0]
        dm = closest_approach((x0 - e)[:3], (x0 - e)[3:], horizontal)[1][0]
        g_d[i] = (dp - dm) / (2 * h)
    return math.sqrt(max(float(g_t @ cov @ g_t), 0.0)), math.sqrt(max(float(g_d @ cov @ g_d), 0.0))
