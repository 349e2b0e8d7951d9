"""Formation-slot trajectories of the seed-000 experiments (the game's "evaders").

Seed 000, "Simulation Results": the slots are "parameterized circular
trajectories" -- radius 3 for the two-vehicle runs (Figs. 5-10), radius 6 for
the ten-vehicle run (Figs. 11-12) -- and, for Figs. 9-10 and 13, several
vehicles "attempting to reach the same trajectory".  The seed does not give
the angular rate, direction, plane or phases; here a circle lies in a
horizontal plane (constant z = the centre's z, if 3-D) and is flown CCW for
``omega > 0``::

    p(t) = c + r (cos th, sin th),   th = omega t + phase
    v(t) = r omega (-sin th, cos th)
    a(t) = -r omega^2 (cos th, sin th)

:class:`CircularSlots` holds N circles (one per vehicle); :class:`TrailingSlots`
puts N slots on one trajectory with time offsets (slot i is where the base
slot was ``offset_i`` seconds earlier: a positive offset trails).  Zero
offsets give the seed's "same trajectory" case (all slots coincide).

Pure numpy: no rclpy, no global state, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SlotState", "SlotTrajectory", "CircularSlots", "TrailingSlots", "one_trajectory"]


def _ro(a: ArrayLike) -> NDArray[np.float64]:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class SlotState:
    """Slots at one instant: position (N, d) m, velocity (N, d) m/s, acceleration (N, d) m/s^2."""

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration"):
            object.__setattr__(self, name, _ro(getattr(self, name)))
        if not (self.position.ndim == 2 and self.velocity.shape == self.position.shape == self.acceleration.shape):
            raise ValueError(
                "slot position, velocity and acceleration must share one (N, d) shape; got "
                f"{self.position.shape}, {self.velocity.shape}, {self.acceleration.shape}"
            )


@runtime_checkable
class SlotTrajectory(Protocol):
    """N slots as a function of time."""

    @property
    def n(self) -> int:
        """Number of slots."""
        ...

    def at(self, t: float | ArrayLike) -> SlotState:
        """Slots at time ``t`` (scalar, or (N,) one time per slot)."""
        ...


def _per_slot(value: float | ArrayLike, name: str, positive: bool = False) -> NDArray[np.float64]:
    a = np.array(value, dtype=float).reshape(-1)
    if not np.all(np.isfinite(a)) or (positive and np.any(a <= 0.0)):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}; got {value!r}")
    return a


@dataclass(frozen=True)
class CircularSlots:
    """N horizontal circles, one slot each.

    Attributes:
        centers: (N, 2|3) circle centres, m (a (d,) vector means one circle).
        radius: scalar or (N,), m (> 0).
        omega: angular rate, rad/s, scalar or (N,) (CCW for > 0; 0 = a fixed point).
        phase: angle at t = 0, rad, scalar or (N,).
    """

    centers: NDArray[np.float64]
    radius: float | NDArray[np.float64] = 3.0
    omega: float | NDArray[np.float64] = 0.5
    phase: float | NDArray[np.float64] = 0.0

    def __post_init__(self) -> None:
        c = np.array(self.centers, dtype=float)
        if c.ndim == 1:
            c = c[None, :]
        if c.ndim != 2 or c.shape[1] not in (2, 3) or not np.all(np.isfinite(c)):
            raise ValueError(f"centers must be a finite (N, 2|3) array; got shape {c.shape}")
        n = c.shape[0]
        arrays = {
            "radius": _per_slot(self.radius, "radius", positive=True),
            "omega": _per_slot(self.omega, "omega"),
            "phase": _per_slot(self.phase, "phase"),
        }
        for name, a in arrays.items():
            if a.shape[0] not in (1, n):
                raise ValueError(f"{name} must be a scalar or have {n} entries; got {a.shape[0]}")
            object.__setattr__(self, name, _ro(np.broadcast_to(a, (n,))))
        object.__setattr__(self, "centers", _ro(c))

    @property
    def n(self) -> int:
        """Number of slots."""
        return int(self.centers.shape[0])

    @property
    def speed(self) -> NDArray[np.float64]:
        """Slot speeds r |omega|, (N,) m/s."""
        return np.asarray(self.radius) * np.abs(np.asarray(self.omega))

    def at(self, t: float | ArrayLike) -> SlotState:
        """Position, velocity, acceleration at ``t`` (scalar or (N,) per-slot times)."""
        tt = np.broadcast_to(np.asarray(t, dtype=float), (self.n,))
        return _circle_state(self.centers, self.radius, self.omega, self.phase, tt)


def _circle_state(
    centers: ArrayLike, radius: ArrayLike, omega: ArrayLike, phase: ArrayLike, t: NDArray[np.float64]
) -> SlotState:
    """Circle kinematics (module docstring), broadcast over (N,) times."""
    r, w = np.asarray(radius, dtype=float), np.asarray(omega, dtype=float)
    th = w * t + np.asarray(phase, dtype=float)
    c, s = np.cos(th), np.sin(th)
    pos = np.array(np.broadcast_to(np.asarray(centers, dtype=float), (t.shape[0], np.shape(centers)[-1])))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    pos[:, 0] += r * c
    pos[:, 1] += r * s
    vel[:, 0] = -r * w * s
    vel[:, 1] = r * w * c
    acc[:, 0] = -r * w * w * c
    acc[:, 1] = -r * w * w * s
    return SlotState(pos, vel, acc)


@dataclass(frozen=True)
class TrailingSlots:
    """N slots on one trajectory: slot i is ``base`` at ``t - time_offsets[i]``.

    Attributes:
        base: the trajectory, a :class:`CircularSlots` with one circle.
        time_offsets: (N,) s; 0 everywhere = all slots coincide (seed 000,
            Figs. 9-10 and 13); ``i * T`` = slot i trails slot 0 by i*T seconds.
    """

    base: CircularSlots
    time_offsets: NDArray[np.float64]

    def __post_init__(self) -> None:
        if self.base.n != 1:
            raise ValueError(f"base must be a single-slot trajectory; got {self.base.n} slots")
        off = _per_slot(self.time_offsets, "time_offsets")
        if off.shape[0] < 1:
            raise ValueError("time_offsets needs at least one entry")
        object.__setattr__(self, "time_offsets", _ro(off))

    @property
    def n(self) -> int:
        """Number of slots."""
        return int(np.asarray(self.time_offsets).shape[0])

    def at(self, t: float | ArrayLike) -> SlotState:
        """Slots at ``t``: the base trajectory at ``t - time_offsets``."""
        tt = np.broadcast_to(np.asarray(t, dtype=float), (self.n,)) - np.asarray(self.time_offsets)
        b = self.base
        return _circle_state(b.centers[0], b.radius[0], b.omega[0], b.phase[0], tt)


def one_trajectory(
    center: ArrayLike,
    radius: float,
    omega: float,
    n: int,
    phase: float = 0.0,
    time_offsets: ArrayLike | None = None,
    spacing: float | None = None,
) -> TrailingSlots:
    """N slots on one circle ("all on one trajectory", seed 000 Figs. 9-10, 13).

    Args:
        center: (2|3,) circle centre, m.  radius: m.  omega: rad/s.  phase: rad at t = 0.
        n: number of slots (>= 1).
        time_offsets: (n,) s, slot i trails by ``time_offsets[i]``; default zeros
            (all slots coincide) unless ``spacing`` is given.
        spacing: instead of ``time_offsets``, an along-track arc length between
            consecutive slots, m: offsets ``i * spacing / (r |omega|)``.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1; got {n}")
    if time_offsets is not None and spacing is not None:
        raise ValueError("give time_offsets or spacing, not both")
    if spacing is not None:
        speed = float(radius) * abs(float(omega))
        if not (math.isfinite(spacing) and spacing >= 0.0) or speed <= 0.0:
            raise ValueError(f"spacing needs finite spacing >= 0 m and a moving slot; got {spacing!r}, omega={omega!r}")
        offs = np.arange(n) * (spacing / speed)
    elif time_offsets is None:
        offs = np.zeros(n)
    else:
        offs = np.asarray(time_offsets, dtype=float).reshape(-1)
        if offs.shape[0] != n:
            raise ValueError(f"time_offsets must have {n} entries; got {offs.shape[0]}")
    return TrailingSlots(CircularSlots(np.asarray(center, dtype=float), radius, omega, phase), offs)
