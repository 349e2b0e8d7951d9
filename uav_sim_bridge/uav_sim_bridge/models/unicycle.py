"""Vectorised unicycle team model (the kinematics of seed 002).

Seed 002 ("Fail-safe bearing-only circular formation of UAVs", Problem
formulation, the kinematics used in eq. (3) and Theorem 1), vehicle i::

    x_i' = V_i cos(theta_i) + w_x
    y_i' = V_i sin(theta_i) + w_y
    theta_i' = omega_i

with constant airspeed ``V_i`` and an optional constant wind ``w`` added to
the ground velocity (seed 002, "Effect of wind").  ``theta`` is the ENU
heading (CCW from +x) of the air-relative velocity.

Integration is **exact** for ``omega`` held constant over the step (the
zero-order hold of a sampled controller), using the arc solution written
with ``sinc`` so that it is smooth and exact through ``omega -> 0``::

    dx = V dt cos(theta + omega dt / 2) * sinc(omega dt / 2)
    dy = V dt sin(theta + omega dt / 2) * sinc(omega dt / 2)

(``sinc(u) = sin(u) / u``), which equals ``(V/omega)(sin theta' - sin theta)``
etc. for ``omega != 0`` and the straight line ``V dt (cos, sin)`` for
``omega == 0``.  The wind term is added exactly as ``w dt``.

Positions may be (N, 2) or (N, 3); a third coordinate (altitude) is held
constant apart from a vertical wind component, if one is given.

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uav_team_common.geometry import wrap_pi

__all__ = [
    "UnicycleParams",
    "UnicycleState",
    "wrap_pi",
    "arc_step",
    "step",
    "ground_velocity",
]


@dataclass(frozen=True)
class UnicycleParams:
    """Team parameters.

    Attributes:
        speed: airspeed V, m/s; scalar or (N,) per vehicle (> 0).
        omega_max: turn-rate limit, rad/s (> 0); ``None`` = no limit.
            Commands are clipped to ``[-omega_max, omega_max]``.
        wind: constant wind, m/s ENU, (2,) or (3,), added to ground velocity.
    """

    speed: float | NDArray[np.float64] = 15.0
    omega_max: float | None = None
    wind: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        v = np.asarray(self.speed, dtype=float)
        if v.ndim > 1 or not np.all(np.isfinite(v)) or np.any(v <= 0.0):
            raise ValueError(f"speed must be a finite scalar or (N,) array, > 0 m/s; got {self.speed!r}")
        if self.omega_max is not None and not (self.omega_max > 0.0):
            raise ValueError(f"omega_max must be > 0 rad/s or None; got {self.omega_max!r}")
        w = np.asarray(self.wind, dtype=float).reshape(-1)
        if w.shape[0] not in (2, 3) or not np.all(np.isfinite(w)):
            raise ValueError(f"wind must be a finite (2,) or (3,) vector in m/s; got {self.wind!r}")
        w = w.copy()
        w.setflags(write=False)
        object.__setattr__(self, "wind", w)
        if v.ndim == 1:
            v = v.copy()
            v.setflags(write=False)
            object.__setattr__(self, "speed", v)
        else:
            object.__setattr__(self, "speed", float(v))


@dataclass(frozen=True)
class UnicycleState:
    """Team state at time ``t``.

    Attributes:
        positions: (N, 2) or (N, 3), m, ENU.
        headings: (N,), rad, ENU, wrapped to (-pi, pi].
        t: time, s.
    """

    positions: NDArray[np.float64]
    headings: NDArray[np.float64]
    t: float = 0.0

    def __post_init__(self) -> None:
        p = np.array(self.positions, dtype=float)
        h = np.array(self.headings, dtype=float).reshape(-1)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or h.shape != (p.shape[0],):
            raise ValueError(f"positions must be (N,2|3) and headings (N,); got {p.shape} and {h.shape}")
        h = wrap_pi(h)
        p.setflags(write=False)
        h.setflags(write=False)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "headings", h)
        object.__setattr__(self, "t", float(self.t))

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return int(self.headings.shape[0])


def arc_step(
    positions: ArrayLike,
    headings: ArrayLike,
    omega: ArrayLike,
    speed: ArrayLike,
    dt: float,
    wind: ArrayLike | None = None,
    omega_max: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Array form of one exact step; broadcasts over leading batch dims.

    Args:
        positions: (..., N, 2|3) m.  headings: (..., N) rad.
        omega: (..., N) or scalar commanded turn rate, rad/s (held over dt).
        speed: scalar or (..., N) airspeed, m/s.
        dt: step, s (>= 0).
        wind: optional (2,) or (3,) wind, m/s.
        omega_max: optional turn-rate limit, rad/s.

    Returns:
        (new_positions, new_headings), headings wrapped to (-pi, pi].
    """
    if not (dt >= 0.0) or not math.isfinite(dt):
        raise ValueError(f"dt must be finite and >= 0 s; got {dt!r}")
    p = np.asarray(positions, dtype=float)
    th = np.asarray(headings, dtype=float)
    w = np.asarray(omega, dtype=float)
    if omega_max is not None:
        w = np.clip(w, -omega_max, omega_max)
    v = np.asarray(speed, dtype=float)
    half = 0.5 * w * dt
    mid = th + half
    s = v * dt * np.sinc(half / math.pi)  # np.sinc(x) = sin(pi x)/(pi x)
    new_p = p.copy()
    new_p[..., 0] += s * np.cos(mid)
    new_p[..., 1] += s * np.sin(mid)
    if wind is not None:
        wv = np.asarray(wind, dtype=float).reshape(-1)
        d = min(wv.shape[0], p.shape[-1])
        new_p[..., :d] += wv[:d] * dt
    return new_p, wrap_pi(th + w * dt)


def step(
    state: UnicycleState,
    omega: ArrayLike,
    dt: float,
    params: UnicycleParams,
) -> UnicycleState:
    """Advance the team by ``dt`` with ``omega`` (N,) held constant (exact).

    Seed 002 unicycle kinematics; see module docstring for the closed form.
    """
    w = np.broadcast_to(np.asarray(omega, dtype=float), (state.n,))
    p, h = arc_step(
        state.positions,
        state.headings,
        w,
        params.speed,
        dt,
        wind=params.wind,
        omega_max=params.omega_max,
    )
    return UnicycleState(positions=p, headings=h, t=state.t + dt)


def ground_velocity(state: UnicycleState, params: UnicycleParams) -> NDArray[np.float64]:
    """Ground velocity (N, 2|3), m/s ENU: ``V (cos theta, sin theta) + wind``."""
    v = np.asarray(params.speed, dtype=float)
    out = np.zeros_like(state.positions)
    out[:, 0] = v * np.cos(state.headings)
    out[:, 1] = v * np.sin(state.headings)
    d = min(params.wind.shape[0], out.shape[1])
    out[:, :d] += params.wind[:d]
    return out
