"""Simulated GPS receiver: ground truth + white Gaussian noise, with the injected GPS faults.

A fix is the true ENU position plus independent zero-mean Gaussian errors
(`sigma_horizontal` on east and north, `sigma_vertical` on up). Its WGS-84
latitude / longitude / ellipsoidal height is the vehicle's true geodetic
position moved by that error along the local east / north / up axes
(`offset_geodetic`: the meridian and prime-vertical radii of curvature; the
error of this first-order step is (d / 6400 km) x d, below 0.2 mm for d = 30 m,
and it costs a few microseconds where a full ENU -> geodetic conversion costs
100). The error is so drawn in the vehicle's own local frame, whose axes turn
away from the map's by the meridian convergence (about 0.02 deg per km from
the origin); `GpsFix.position` (truth + error in map axes) neglects that
rotation (4 cm on a 100 m bias 3.6 km out). The injected faults:

- loss: no fix (the fix is flagged invalid and its position is NaN, so a
  receiver can tell a lost fix from a silent topic);
- bias: a constant horizontal offset of `bias` metres towards the north-east
  (azimuth 45 deg; ENU direction (1, 1, 0)/sqrt(2)); a negative bias points
  south-west;
- noise increase: both sigmas multiplied by `noise_factor`.

The noise is white (no Gauss-Markov drift, no multipath, no latency): the
fix is as old as the state it is drawn from. Every call draws three normals
whatever the faults, so the noise stream of a run depends only on the seed
and the number of fixes taken.

Pure numpy: no rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uav_sim_bridge.models.types import AircraftState

WGS84_A = 6378137.0  # m, semi-major axis
WGS84_E2 = 6.69437999014e-3  # first eccentricity squared

#: Direction of the GPS bias fault, ENU unit vector (north-east, horizontal).
BIAS_DIRECTION = np.array([math.sqrt(0.5), math.sqrt(0.5), 0.0])


def offset_geodetic(lat: float, lon: float, alt: float, east: float, north: float, up: float):
    """(lat deg, lon deg, alt m) moved by (east, north, up) metres along the local axes (first order)."""
    phi = math.radians(lat)
    w2 = 1.0 - WGS84_E2 * math.sin(phi) ** 2
    n = WGS84_A / math.sqrt(w2)  # prime-vertical radius of curvature
    m = n * (1.0 - WGS84_E2) / w2  # meridian radius of curvature
    return (
        lat + math.degrees(north / (m + alt)),
        lon + math.degrees(east / ((n + alt) * math.cos(phi))),
        alt + up,
    )


@dataclass(frozen=True)
class GpsParams:
    sigma_horizontal: float = 1.0  # m, 1-sigma per horizontal axis
    sigma_vertical: float = 2.0  # m, 1-sigma

    def validate(self) -> GpsParams:
        for name in ("sigma_horizontal", "sigma_vertical"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"GPS {name} must be a finite number >= 0 m, got {v}")
        return self


@dataclass(frozen=True)
class GpsFix:
    """One GPS measurement.

    Attributes:
        fix: A position was measured (False: GPS lost; every number below is NaN).
        lat, lon: deg, WGS-84.
        alt: m above the WGS-84 ellipsoid.
        position: (3,) the measured position in the map frame, m ENU.
        sigma_horizontal, sigma_vertical: the 1-sigma noise in effect, m.
    """

    fix: bool
    lat: float
    lon: float
    alt: float
    position: np.ndarray
    sigma_horizontal: float
    sigma_vertical: float


class GpsReceiver:
    """The GPS of one vehicle."""

    def __init__(self, params: GpsParams = GpsParams(), seed: int | Sequence[int] = 0) -> None:
        self.params = params.validate()
        self._rng = np.random.default_rng(seed)

    def measure(self, state: AircraftState, lost: bool = False, bias: float = 0.0, noise_factor: float = 1.0) -> GpsFix:
        """A fix of the vehicle in `state` with the given faults (see the module doc)."""
        n = self._rng.standard_normal(3)
        if lost:
            nan = math.nan
            return GpsFix(False, nan, nan, nan, np.full(3, nan), nan, nan)
        sh = self.params.sigma_horizontal * noise_factor
        sv = self.params.sigma_vertical * noise_factor
        err = n * np.array([sh, sh, sv]) + bias * BIAS_DIRECTION
        lat, lon, alt = offset_geodetic(state.lat, state.lon, state.alt_msl, *(float(x) for x in err))
        return GpsFix(True, lat, lon, alt, np.asarray(state.position, dtype=float) + err, sh, sv)
