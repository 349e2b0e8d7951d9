"""Sensing core: raw vehicle data -> the vehicle's state estimate.

Pure numpy. The raw data is simulator ground truth (or autopilot telemetry);
the estimate adds GPS/INS-like Gaussian noise so that the rest of the stack
never flies on perfect data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RawState:
    t: float  # s
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU
    quaternion: np.ndarray  # (4,) x, y, z, w: map <- base_link (FLU)
    body_rates: np.ndarray  # (3,) rad/s, FLU
    airspeed: float  # m/s (NaN if unknown)


@dataclass(frozen=True)
class NoiseModel:
    position_sigma: float = 0.5  # m, per axis
    velocity_sigma: float = 0.1  # m/s, per axis
    yaw_sigma: float = math.radians(0.5)  # rad

    def validate(self) -> None:
        for name in ("position_sigma", "velocity_sigma", "yaw_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")


@dataclass(frozen=True)
class Estimate:
    t: float
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU
    quaternion: np.ndarray  # (4,) x, y, z, w
    body_rates: np.ndarray  # (3,)
    yaw: float  # rad, ENU
    course: float  # rad, ENU
    groundspeed: float  # m/s
    airspeed: float  # m/s
    position_variance: float  # m^2 per axis


def yaw_of(q: np.ndarray) -> float:
    """ENU yaw of a quaternion (x, y, z, w) map <- base_link."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector v by the unit quaternion q = (x, y, z, w): q v q*."""
    u = np.asarray(q[:3], dtype=float)
    w = float(q[3])
    v = np.asarray(v, dtype=float)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def is_finite_raw(r: RawState) -> bool:
    """False if any field carries NaN/inf (such a sample is rejected, not used)."""
    arrays = (r.position, r.velocity, r.quaternion, r.body_rates)
    return all(bool(np.all(np.isfinite(a))) for a in arrays) and math.isfinite(r.t)


def estimate(raw: RawState, noise: NoiseModel, rng: np.random.Generator) -> Estimate:
    """One noisy estimate from one raw sample."""
    pos = raw.position + rng.normal(0.0, noise.position_sigma, 3) if noise.position_sigma else raw.position.copy()
    vel = raw.velocity + rng.normal(0.0, noise.velocity_sigma, 3) if noise.velocity_sigma else raw.velocity.copy()
    yaw = yaw_of(raw.quaternion)
    if noise.yaw_sigma:
        dyaw = float(rng.normal(0.0, noise.yaw_sigma))
        yaw = math.pi - (math.pi - (yaw + dyaw)) % (2 * math.pi)
        half = dyaw / 2.0
        dq = np.array([0.0, 0.0, math.sin(half), math.cos(half)])
        q = _qmul(dq, raw.quaternion)
    else:
        q = raw.quaternion.copy()
    gs = float(math.hypot(vel[0], vel[1]))
    course = math.atan2(vel[1], vel[0]) if gs > 0.1 else yaw
    return Estimate(raw.t, pos, vel, q, raw.body_rates.copy(), yaw, course, gs, raw.airspeed, noise.position_sigma**2)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )
