"""Kinematic vehicles for fast studies, flown through the same setpoints as the 6-DOF ones.

`UnicycleVehicle` is seed 002's unicycle (constant speed, bounded turn rate,
exact arc integration from `models.unicycle`) behind the baseline-autopilot
interface the simulator uses for every vehicle: `set_command(HeadingAltSpeedCommand)`,
`step()`, `state()`, `set_wind()`, `throttle`. Its "autopilot" is the ideal one
the seed assumes: turn rate = feed-forward + k_psi * heading error, clipped to
the bank-limited rate g*tan(bank)/V; airspeed follows the command at once;
altitude follows it at a bounded climb rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models.types import AircraftState, HeadingAltSpeedCommand
from uav_sim_bridge.models.unicycle import arc_step

G = 9.80665


@dataclass(frozen=True)
class UnicycleLimits:
    max_bank_deg: float = 30.0  # sets omega_max = g tan(bank) / V
    heading_gain: float = 1.0  # 1/s, k_psi
    max_climb_rate: float = 2.5  # m/s
    min_airspeed: float = 1.0  # m/s
    max_airspeed: float = 40.0  # m/s


class UnicycleVehicle:
    """One unicycle (seed 002) with an ideal heading / altitude / speed autopilot."""

    def __init__(
        self,
        origin: frames.Origin,
        position: tuple[float, float, float],
        yaw: float,
        airspeed: float,
        dt: float,
        wind_enu: tuple[float, float, float] = (0.0, 0.0, 0.0),
        limits: UnicycleLimits = UnicycleLimits(),
    ) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if not airspeed > 0:
            raise ValueError(f"airspeed must be > 0 m/s, got {airspeed}")
        self.origin = origin
        self.dt = float(dt)
        self.limits = limits
        self._pos = np.array(position, dtype=float)
        self._yaw = float(yaw)
        self._speed = float(airspeed)
        self._omega = 0.0
        self._climb = 0.0
        self._wind = np.array(wind_enu, dtype=float)
        self._t = 0.0
        self._command = HeadingAltSpeedCommand(yaw=yaw, yaw_rate=0.0, altitude=float(position[2]), airspeed=airspeed)

    @property
    def command(self) -> HeadingAltSpeedCommand:
        return self._command

    @property
    def sim_time(self) -> float:
        return self._t

    @property
    def throttle(self) -> float:
        return float("nan")  # no engine in a kinematic model

    def set_command(self, cmd: HeadingAltSpeedCommand) -> None:
        self._command = cmd

    def set_wind(self, wind_enu: tuple[float, float, float]) -> None:
        self._wind = np.array(wind_enu, dtype=float)

    def step(self) -> None:
        c, lim = self._command, self.limits
        self._speed = min(max(c.airspeed, lim.min_airspeed), lim.max_airspeed)
        w_max = G * math.tan(math.radians(lim.max_bank_deg)) / self._speed
        err = frames.wrap_pi(c.yaw - self._yaw)
        self._omega = min(max(c.yaw_rate + lim.heading_gain * err, -w_max), w_max)
        p, th = arc_step(self._pos[None, :2], np.array([self._yaw]), self._omega, self._speed, self.dt, self._wind[:2])
        self._climb = min(
            max((c.altitude - self._pos[2]) / max(self.dt, 1e-9), -lim.max_climb_rate), lim.max_climb_rate
        )
        self._pos = np.array([p[0, 0], p[0, 1], self._pos[2] + (self._climb + self._wind[2]) * self.dt])
        self._yaw = float(th[0])
        self._t += self.dt

    def state(self) -> AircraftState:
        v_air = self._speed * np.array([math.cos(self._yaw), math.sin(self._yaw), 0.0])
        vel = v_air + self._wind + np.array([0.0, 0.0, self._climb])
        bank = math.atan(self._speed * self._omega / G)  # the coordinated turn that flies omega
        lat, lon, alt = frames.enu_to_geodetic(*(float(x) for x in self._pos), self.origin)
        return AircraftState(
            t=self._t,
            position=self._pos.copy(),
            velocity=vel,
            rpy=np.array([bank, 0.0, self._yaw]),
            body_rates=np.array([0.0, 0.0, self._omega]),
            airspeed=self._speed,
            lat=lat,
            lon=lon,
            alt_msl=alt,
        )
