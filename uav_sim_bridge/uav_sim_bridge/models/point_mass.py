"""Vectorised point-mass team model with thrust limit and linear drag (seed 000).

Seed 000 ("An Intelligent Approach to Coordinated Control of Multiple UAVs",
section "Two-Vehicle Example", the dynamic equations of the point
"helicopters"; ARCHITECTURE.md §6.1), vehicle i::

    x_i' = v_i
    v_i' = F_i u_i - k_i v_i,        |u_i| = 1 (seed: unit vector of angles phi)

with acceleration limit ``F_i`` and linear drag ``k_i`` ("simply linear drag
terms to ensure that the velocities are bounded").  The terminal speed is
``F_i / k_i``.  This model also accepts throttled commands ``|u_i| <= 1``
(the bounded linear terminal law of the formation law); longer vectors are
scaled back to unit length.

Integration is **exact** for ``a = F u`` held over the step (zero-order
hold of a sampled controller)::

    v(dt) = v0 e^{-k dt} + a phi1,          phi1 = (1 - e^{-k dt}) / k
    x(dt) = x0 + v0 phi1 + a phi2,          phi2 = (dt - phi1) / k

written with ``g1(u) = (1 - e^{-u}) / u`` and ``g2(u) = (u - 1 + e^{-u}) / u^2``
(``u = k dt``, ``phi1 = dt g1``, ``phi2 = dt^2 g2``) and their Taylor series
for small ``u``, so ``k = 0`` (no drag: ``phi1 = dt``, ``phi2 = dt^2 / 2``)
is exact too.  Positions/velocities may be (N, 2) or (N, 3); F and k are
scalars or (N,) per vehicle.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PointMassParams",
    "PointMassState",
    "drag_factors",
    "exact_step",
    "clip_unit",
    "step",
]

_SERIES_BELOW = 1e-3  # |k dt| below which the Taylor series is used (truncation < 1e-15 relative)


def drag_factors(drag: ArrayLike, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(phi1, phi2)`` of the exact step, elementwise over ``drag`` (1/s, >= 0).

    ``phi1 = (1 - e^{-k dt}) / k`` (-> dt) and ``phi2 = (dt - phi1) / k`` (-> dt^2/2).
    """
    k = np.asarray(drag, dtype=float)
    u = k * dt
    small = np.abs(u) < _SERIES_BELOW
    us = np.where(small, 1.0, u)  # avoid 0/0 in the branch not taken
    g1 = np.where(small, 1.0 - u / 2.0 + u * u / 6.0 - u**3 / 24.0, -np.expm1(-us) / us)
    g2 = np.where(small, 0.5 - u / 6.0 + u * u / 24.0 - u**3 / 120.0, (us + np.expm1(-us)) / (us * us))
    return dt * g1, dt * dt * g2


def clip_unit(u: ArrayLike) -> NDArray[np.float64]:
    """Scale rows of ``u`` (..., d) longer than 1 back to unit length (others unchanged)."""
    a = np.asarray(u, dtype=float)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.where(n > 1.0, a / np.where(n > 1.0, n, 1.0), a)


def exact_step(
    positions: ArrayLike,
    velocities: ArrayLike,
    acceleration: ArrayLike,
    drag: ArrayLike,
    dt: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Array form of one exact step of ``x' = v, v' = a - k v`` with ``a`` held.

    Args:
        positions, velocities: (..., N, d) m and m/s.
        acceleration: (..., N, d) applied acceleration ``F u``, m/s^2 (held over dt).
        drag: scalar or (..., N) drag coefficient k, 1/s (>= 0).
        dt: step, s (finite, >= 0).

    Returns:
        (new_positions, new_velocities).
    """
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f"dt must be finite and >= 0 s; got {dt!r}")
    x = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    k = np.asarray(drag, dtype=float)[..., None]
    phi1, phi2 = drag_factors(k, dt)
    decay = np.exp(-k * dt)
    return x + v * phi1 + a * phi2, v * decay + a * phi1


def _per_vehicle(value: float | ArrayLike, name: str, unit: str, allow_zero: bool) -> float | NDArray[np.float64]:
    a = np.asarray(value, dtype=float)
    bad = a < 0.0 if allow_zero else a <= 0.0
    if a.ndim > 1 or not np.all(np.isfinite(a)) or np.any(bad):
        rel = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite scalar or (N,) array, {rel} {unit}; got {value!r}")
    if a.ndim == 0:
        return float(a)
    a = a.copy()
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class PointMassParams:
    """Team parameters of the seed-000 point mass.

    Attributes:
        thrust: acceleration limit F, m/s^2; scalar or (N,) per vehicle (> 0).
        drag: linear drag coefficient k, 1/s; scalar or (N,) per vehicle (>= 0).

    An instance is a team model: :meth:`advance` steps raw arrays (it
    satisfies the ``TeamModel`` protocol of
    ``uav_level2_formation.laws.differential_game_sim``).
    """

    thrust: float | NDArray[np.float64] = 1.0
    drag: float | NDArray[np.float64] = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "thrust", _per_vehicle(self.thrust, "thrust F", "m/s^2", allow_zero=False))
        object.__setattr__(self, "drag", _per_vehicle(self.drag, "drag k", "1/s", allow_zero=True))

    @property
    def terminal_speed(self) -> float | NDArray[np.float64]:
        """Speed reached under constant full thrust, ``F / k`` (inf without drag), m/s."""
        k = np.asarray(self.drag, dtype=float)
        with np.errstate(divide="ignore"):
            s = np.where(k > 0.0, np.asarray(self.thrust) / np.where(k > 0.0, k, 1.0), math.inf)
        return float(s) if s.ndim == 0 else s

    def advance(
        self, positions: ArrayLike, velocities: ArrayLike, u: ArrayLike, dt: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Exact step with throttle vectors ``u`` (N, d), ``|u| <= 1`` (longer ones are clipped)."""
        uc = clip_unit(u)
        f = np.asarray(self.thrust, dtype=float)
        a = uc * (f[..., None] if f.ndim else f)
        return exact_step(positions, velocities, a, self.drag, dt)


@dataclass(frozen=True)
class PointMassState:
    """Team state at time ``t``.

    Attributes:
        positions: (N, 2) or (N, 3), m.
        velocities: same shape, m/s.
        t: time, s.
    """

    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    t: float = 0.0

    def __post_init__(self) -> None:
        p = np.array(self.positions, dtype=float)
        v = np.array(self.velocities, dtype=float)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or v.shape != p.shape:
            raise ValueError(f"positions must be (N, 2|3) and velocities the same shape; got {p.shape} and {v.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise ValueError("positions and velocities must be finite")
        p.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "velocities", v)
        object.__setattr__(self, "t", float(self.t))

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.positions.shape[0])


def step(state: PointMassState, u: ArrayLike, dt: float, params: PointMassParams) -> PointMassState:
    """Advance the team by ``dt`` with throttle vectors ``u`` (N, d) held (exact; see module docstring)."""
    uu = np.broadcast_to(np.asarray(u, dtype=float), state.positions.shape)
    p, v = params.advance(state.positions, state.velocities, uu, dt)
    return PointMassState(positions=p, velocities=v, t=state.t + dt)
