"""Dryden turbulence (low altitude, MIL-F-8785C / MIL-HDBK-1797), exact discrete steps; pure numpy.

The intensity is one number, ``sigma_w`` (m/s): the standard deviation of the
vertical gust. From it and the height above ground h (ft, clamped to
[10, 1000] ft) the low-altitude model of MIL-F-8785C (section 3.7.2.3, figures
10 and 11; MIL-HDBK-1797 repeats it) gives

    W20 = 10 sigma_w                                  (wind speed at 20 ft)
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2        (ft; m here)

and the Dryden spectra, as shaping filters of white noise with T = L / V
(V = true airspeed, Taylor's frozen field):

    H_u(s) = sigma_u sqrt(2 T_u / pi) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(T_v / pi) (1 + sqrt(3) T_v s) / (1 + T_v s)^2     (w alike)

Each filter is stepped *exactly* (the sampled process has the continuous one's
distribution whatever dt): its state is scaled to unit stationary covariance,
the transition is e^{A dt} and the driving noise has the covariance
I - e^{A dt} e^{A^T dt}, both in closed form in theta = V dt / L. Only
theta changes from step to step (V and h are the vehicle's own), so a change
of airspeed or height changes the correlation time without a jump in the gust.

Deviations: the gusts are a uniform field over the airframe (no rotational
p/q/r gusts); below `MIN_SPEED` the field is advected at `MIN_SPEED` (hover:
the Dryden model assumes forward flight and would freeze at V = 0). The gust
frame is the vehicle's heading (u along it, v to starboard, w down), rotated
to ENU with the yaw.

Randomness: one numpy Generator per vehicle, seeded from (scenario seed,
crc32 of the vehicle id, `STREAM`) - never Python's hash(), which changes with
PYTHONHASHSEED. Five standard normals are drawn per step while the intensity is
non-zero, none while it is zero.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

FT = 0.3048  # m per ft
MIN_HEIGHT_FT, MAX_HEIGHT_FT = 10.0, 1000.0  # the low-altitude model's range (MIL-F-8785C 3.7.2.3)
MIN_SPEED = 1.0  # m/s, the advection speed floor (hovering vehicles)
#: Largest intensity accepted, m/s of sigma_w: twice MIL-F-8785C's "severe" (W20 = 45 kt -> 2.3 m/s).
MAX_SIGMA_W = 5.0
STREAM = 0x74757262  # "turb": keeps this stream apart from the GPS noise of the same (seed, id)


def check_intensity(sigma_w: float) -> float:
    """The turbulence intensity as a float, or ValueError saying what is wrong."""
    try:
        s = float(sigma_w)
    except (TypeError, ValueError):
        s = math.nan
    if not (math.isfinite(s) and 0.0 <= s <= MAX_SIGMA_W):
        raise ValueError(
            f"turbulence is sigma_w, the standard deviation of the vertical gust, in [0, {MAX_SIGMA_W:g}] m/s "
            f"(0 = none; MIL-F-8785C: light 0.8, moderate 1.5, severe 2.3), got {sigma_w!r}"
        )
    return s


@dataclass(frozen=True)
class DrydenParams:
    """Intensities (m/s) and scale lengths (m) of the low-altitude Dryden model at one height."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    length_u: float
    length_v: float
    length_w: float


def dryden_params(sigma_w: float, height_m: float) -> DrydenParams:
    """MIL-F-8785C low-altitude intensities and scale lengths for sigma_w at height_m above ground."""
    h = min(max(height_m / FT, MIN_HEIGHT_FT), MAX_HEIGHT_FT) if math.isfinite(height_m) else MIN_HEIGHT_FT
    k = 0.177 + 0.000823 * h
    sigma_uv = sigma_w / k**0.4
    l_uv = h / k**1.2 * FT
    return DrydenParams(sigma_uv, sigma_uv, sigma_w, l_uv, l_uv, h * FT)


def _first_order(theta: float) -> tuple[float, float]:
    """Exact step of the unit-variance first-order filter: (transition, noise std)."""
    return math.exp(-theta), math.sqrt(-math.expm1(-2.0 * theta))


def _gamma3(u: float) -> float:
    """1 - e^-u (1 + u + u^2/2) (the regularised lower incomplete gamma P(3, u)), without cancellation."""
    if u > 0.5:
        return -math.expm1(-u) - math.exp(-u) * (u + 0.5 * u * u)
    term, total, k = u**3 / 6.0, 0.0, 3
    while term > 1e-18 * max(total, 1e-300):
        total += term
        k += 1
        term *= u / k
    return math.exp(-u) * total


def _second_order(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact step of the Dryden v/w filter in unit-covariance coordinates: (transition, noise Cholesky factor).

    States z with y = sigma (z1 + sqrt(3) z2) / 2; the double pole at -V/L gives
    e^{A dt} = e^-theta [[1 + theta, theta], [-theta, 1 - theta]].
    """
    e = math.exp(-theta)
    ad = e * np.array([[1.0 + theta, theta], [-theta, 1.0 - theta]])
    e2 = e * e
    q11 = _gamma3(2.0 * theta)  # 1 - e^-2theta (1 + 2 theta + 2 theta^2)
    q22 = -math.expm1(-2.0 * theta) + e2 * (2.0 * theta - 2.0 * theta * theta)  # 1 - e^-2theta (1 - 2theta + 2theta^2)
    q12 = 2.0 * e2 * theta * theta
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return ad, np.array([[l11, 0.0], [l21, l22]])


_SQRT3 = math.sqrt(3.0)


class DrydenGusts:
    """One vehicle's gust generator: `step(airspeed, height, yaw, dt)` -> gust velocity, ENU m/s."""

    def __init__(self, seed: int, vehicle_id: str, sigma_w: float = 0.0) -> None:
        self._rng = np.random.default_rng([int(seed), zlib.crc32(vehicle_id.encode()), STREAM])
        self.sigma_w = check_intensity(sigma_w)
        self._zu = 0.0
        self._zv = np.zeros(2)
        self._zw = np.zeros(2)
        self._started = False
        self.gust_body = np.zeros(3)  # u (along the heading), v (starboard), w (down), m/s

    def set_intensity(self, sigma_w: float) -> None:
        """Change sigma_w (m/s); 0 stops the gusts (and the draws). The filter states are kept."""
        self.sigma_w = check_intensity(sigma_w)
        if self.sigma_w == 0.0:
            self.gust_body = np.zeros(3)

    def _start(self) -> None:
        """Draw the first state from the stationary distribution (no start-up transient)."""
        n = self._rng.standard_normal(5)
        self._zu, self._zv, self._zw = float(n[0]), n[1:3].copy(), n[3:5].copy()
        self._started = True

    def step(self, airspeed: float, height: float, yaw: float, dt: float) -> np.ndarray:
        """Advance dt (s) at this airspeed (m/s), height above ground (m) and ENU yaw (rad); the gust, ENU m/s."""
        if self.sigma_w == 0.0:
            return np.zeros(3)
        if not self._started:
            self._start()
        p = dryden_params(self.sigma_w, height)
        v = max(airspeed, MIN_SPEED) if math.isfinite(airspeed) else MIN_SPEED
        n = self._rng.standard_normal(5)
        a, b = _first_order(v * dt / p.length_u)
        self._zu = a * self._zu + b * float(n[0])
        ad, lv = _second_order(v * dt / p.length_v)
        self._zv = ad @ self._zv + lv @ n[1:3]
        ad, lw = _second_order(v * dt / p.length_w)
        self._zw = ad @ self._zw + lw @ n[3:5]
        u = p.sigma_u * self._zu
        vg = 0.5 * p.sigma_v * (self._zv[0] + _SQRT3 * self._zv[1])
        w = 0.5 * p.sigma_w * (self._zw[0] + _SQRT3 * self._zw[1])
        self.gust_body = np.array([u, vg, w])
        return body_to_enu(self.gust_body, yaw)


def body_to_enu(gust_uvw: np.ndarray, yaw: float) -> np.ndarray:
    """(u along the heading, v starboard, w down) -> ENU, for an ENU yaw (CCW from east)."""
    c, s = math.cos(yaw), math.sin(yaw)
    u, v, w = (float(x) for x in gust_uvw)
    return np.array([u * c + v * s, u * s - v * c, -w])


__all__ = [
    "DrydenGusts",
    "DrydenParams",
    "MAX_SIGMA_W",
    "body_to_enu",
    "check_intensity",
    "dryden_params",
]
