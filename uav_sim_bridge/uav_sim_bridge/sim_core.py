"""The team simulator core: N vehicles, targets, one clock (no ROS).

`TeamSimulator` steps every vehicle's physics at `physics_rate` (each
fixed-wing runs its own 50 Hz baseline autopilot inside `FixedWingVehicle`);
time is the integer step count divided by the physics rate, so it never
drifts. `Periodic` schedules the multirate outputs (odometry, status, ground
truth, /clock, lockstep ticks) on physics steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_sim_bridge.models.jsbsim_aircraft import FixedWingVehicle, JSBSimAircraft
from uav_sim_bridge.models.types import AircraftState, HeadingAltSpeedCommand
from uav_sim_bridge.scenario import Scenario


class Periodic:
    """Fires on the physics steps k where k >= n * physics_rate / rate (n = 0, 1, ...).

    Mean rate is exact; each firing is late by less than one physics step.
    """

    def __init__(self, rate: float, physics_rate: float) -> None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be a finite number > 0 Hz, got {rate}")
        if rate > physics_rate:
            raise ValueError(f"rate {rate} Hz exceeds the physics rate {physics_rate} Hz")
        self.every = physics_rate / rate
        self.n = 0

    def due(self, k: int) -> bool:
        if k + 1e-9 >= self.n * self.every:
            while k + 1e-9 >= self.n * self.every:
                self.n += 1
            return True
        return False


@dataclass(frozen=True)
class TargetState:
    id: str
    position: np.ndarray  # (3,) m, ENU
    velocity: np.ndarray  # (3,) m/s, ENU


class TeamSimulator:
    """All simulated vehicles and targets of one scenario."""

    def __init__(
        self,
        scenario: Scenario,
        physics_rate: float = 120.0,
        autopilot_rate: float = 50.0,
        models_dir: Path | None = None,
    ) -> None:
        if not (physics_rate > 0 and math.isfinite(physics_rate)):
            raise ValueError(f"physics_rate must be > 0 Hz, got {physics_rate}")
        self.scenario = scenario
        self.physics_rate = float(physics_rate)
        self.k = 0
        o = scenario.origin
        self.vehicles: dict[str, FixedWingVehicle] = {}
        for v in scenario.vehicles:
            ac = JSBSimAircraft(
                model=v.model,
                models_dir=models_dir,
                dt=1.0 / self.physics_rate,
                origin=(o.lat, o.lon, o.alt),
                x=v.position[0],
                y=v.position[1],
                z=v.position[2],
                yaw=v.yaw,
                airspeed=v.airspeed,
                wind_enu=scenario.wind,
            )
            self.vehicles[v.id] = FixedWingVehicle(ac, autopilot_rate_hz=autopilot_rate)
        self._targets0 = {t.id: (np.array(t.position), np.array(t.velocity)) for t in scenario.targets}

    @property
    def t(self) -> float:
        """Simulation time, s (exact multiple of the physics step)."""
        return self.k / self.physics_rate

    def set_command(self, vehicle_id: str, cmd: HeadingAltSpeedCommand) -> None:
        self.vehicles[vehicle_id].set_command(cmd)

    def command(self, vehicle_id: str) -> HeadingAltSpeedCommand:
        return self.vehicles[vehicle_id].command

    def step(self) -> None:
        for v in self.vehicles.values():
            v.step()
        self.k += 1

    def states(self) -> dict[str, AircraftState]:
        return {vid: v.state() for vid, v in self.vehicles.items()}

    def targets(self) -> list[TargetState]:
        t = self.t
        return [TargetState(tid, p + v * t, v.copy()) for tid, (p, v) in self._targets0.items()]


def setpoint_is_valid(cmd: HeadingAltSpeedCommand) -> str:
    """'' if a heading/altitude/airspeed setpoint can be flown, else why not."""
    vals = {"yaw": cmd.yaw, "yaw_rate": cmd.yaw_rate, "altitude": cmd.altitude, "airspeed": cmd.airspeed}
    bad = [k for k, v in vals.items() if not math.isfinite(v)]
    if bad:
        return f"non-finite {', '.join(bad)}"
    if cmd.airspeed <= 0:
        return f"airspeed {cmd.airspeed} m/s is not positive"
    return ""
