"""Plain data types exchanged between the flight model, its autopilot and the
rest of the stack.

Frames follow ROS REP 103/105: ENU map frame (x east, y north, z up) and FLU
body frame (x forward, y left, z up).  Note the REP 103 sign consequences:
a positive FLU pitch is nose **down**, a positive FLU yaw rate is a turn to
the **left** (counter-clockwise seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s^2, standard gravity


def _vec3(value: object) -> np.ndarray:
    """Return a read-only float copy of a length-3 vector."""
    arr = np.array(value, dtype=float).reshape(3)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class AircraftState:
    """Aircraft state in the map/body frames of REP 103/105.

    Attributes:
        t: Simulation time, s.
        position: (3,) ENU position in the map frame, m, relative to the
            geodetic origin (z up = altitude above the origin).
        velocity: (3,) ENU ground velocity, m/s.
        rpy: (3,) roll, pitch, yaw of the FLU body w.r.t. ENU, rad, intrinsic
            ZYX.  ``roll`` > 0 right wing down; ``pitch`` > 0 nose DOWN
            (REP 103; equals minus the aerospace theta); ``yaw`` CCW from east.
        body_rates: (3,) angular rate in the FLU body frame, rad/s
            (``[p, -q, -r]`` of the aerospace FRD rates).
        airspeed: True airspeed, m/s.
        lat: Geodetic latitude, deg (WGS-84).
        lon: Longitude, deg.
        alt_msl: Height, m.  JSBSim has no geoid model: this is the height
            above the WGS-84 ellipsoid, which JSBSim calls "sea level".
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    rpy: np.ndarray
    body_rates: np.ndarray
    airspeed: float
    lat: float
    lon: float
    alt_msl: float

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "rpy", "body_rates"):
            object.__setattr__(self, name, _vec3(getattr(self, name)))

    @property
    def theta(self) -> float:
        """Aerospace pitch angle (nose-up positive), rad: ``-rpy[1]``."""
        return -float(self.rpy[1])


@dataclass(frozen=True)
class HeadingAltSpeedCommand:
    """Set-points of the decoupled heading / altitude / airspeed autopilot.

    Attributes:
        yaw: Commanded yaw, rad, ENU (CCW from east).
        yaw_rate: Feed-forward yaw rate, rad/s, ENU sense (> 0 turns left);
            0 if none.  Used for the coordinated-turn bank feed-forward.
        altitude: Commanded altitude, m, ENU z above the map origin.
        airspeed: Commanded true airspeed, m/s.
        climb_rate: Commanded climb rate, m/s (> 0 up), or NaN (default):
            hold ``altitude``.  When finite it replaces the altitude loop
            (``altitude`` may then be NaN); the autopilot still clips it to
            its climb / sink envelope.
    """

    yaw: float
    yaw_rate: float
    altitude: float
    airspeed: float
    climb_rate: float = math.nan


@dataclass(frozen=True)
class Envelope:
    """Flight envelope of a vehicle, from its model's limits (what the setpoint modes plan with).

    Attributes:
        min_speed: Lowest commandable (air)speed, m/s (0 for a multirotor).
        max_speed: Highest commandable (air)speed, m/s (horizontal ground speed for a multirotor).
        cruise_speed: Speed flown when a setpoint leaves it open (NaN airspeed), m/s.
        max_bank: Bank (tilt for a multirotor) limit, rad.
        max_climb_rate: m/s.
        max_sink_rate: m/s (positive number).
        can_hover: True for a multirotor (holds a point), False for a fixed wing (loiters).
    """

    min_speed: float
    max_speed: float
    cruise_speed: float
    max_bank: float
    max_climb_rate: float
    max_sink_rate: float
    can_hover: bool = False

    def clip_speed(self, v: float) -> float:
        """``v`` clipped to [min_speed, max_speed]; NaN -> cruise_speed."""
        if not math.isfinite(v):
            v = self.cruise_speed
        return min(max(float(v), self.min_speed), self.max_speed)

    def min_turn_radius(self, speed: float) -> float:
        """Radius of the coordinated turn at the bank limit, ``V^2 / (g tan(bank))``, m (0 if it hovers)."""
        if self.can_hover:
            return 0.0
        return float(speed) ** 2 / (G * math.tan(self.max_bank))

    def max_turn_rate(self, speed: float) -> float:
        """Turn rate at the bank limit, ``g tan(bank) / V``, rad/s."""
        return G * math.tan(self.max_bank) / max(float(speed), 0.1)


@dataclass(frozen=True)
class SurfaceCommand:
    """Normalised control-surface and throttle command.

    Sign conventions are JSBSim/FlightGear's (the aircraft files use them):

    Attributes:
        aileron: [-1, 1]; > 0 rolls right (right wing down).
        elevator: [-1, 1]; > 0 trailing edge down, i.e. nose DOWN.
        rudder: [-1, 1]; > 0 yaws right.  The Zagi model has no rudder and
            ignores it.
        throttle: [0, 1].
    """

    aileron: float
    elevator: float
    rudder: float
    throttle: float

    def clipped(self) -> SurfaceCommand:
        """Return a copy with every channel clipped to its valid range."""
        return SurfaceCommand(
            aileron=min(1.0, max(-1.0, float(self.aileron))),
            elevator=min(1.0, max(-1.0, float(self.elevator))),
            rudder=min(1.0, max(-1.0, float(self.rudder))),
            throttle=min(1.0, max(0.0, float(self.throttle))),
        )
