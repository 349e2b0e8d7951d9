"""Simulator factories of the vehicle catalog's models (`uav_team_common.vehicle_catalog`).

A catalog entry names its factory as ``"module:callable"``; the simulator (`sim_core.TeamSimulator`)
resolves it with `resolve_factory` and calls it with a `Spawn`: the scenario vehicle and what the
simulator knows at that moment (origin, physics step, steady wind, autopilot rate, JSBSim models
directory). The factory returns the vehicle behind the simulator's interface (`sim_core.SimVehicle`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_sim_bridge.models.jsbsim_aircraft import FixedWingVehicle, JSBSimAircraft
from uav_sim_bridge.models.kinematic_vehicles import Chain4Vehicle, PointMassVehicle, UnicycleVehicle
from uav_sim_bridge.models.multirotor import JSBSimMultirotor, MultirotorVehicle
from uav_sim_bridge.scenario import VehicleSpec
from uav_team_common.vehicle_catalog import VehicleModel


@dataclass(frozen=True)
class Spawn:
    """What a factory builds a vehicle from."""

    spec: VehicleSpec
    origin: tuple[float, float, float]  # lat deg, lon deg, alt m (WGS-84)
    dt: float  # s, the physics step
    wind: tuple[float, float, float]  # m/s, ENU, the steady wind now (a model without wind ignores it)
    autopilot_rate: float  # Hz, the baseline autopilot's rate
    models_dir: Path | None = None  # JSBSim models (None: the package's)


_resolved: dict[str, Callable[[Spawn], Any]] = {}


def resolve_factory(model: VehicleModel) -> Callable[[Spawn], Any]:
    """The callable of `model.factory` (imported on first use); ValueError if it does not resolve."""
    ref = model.factory
    if ref not in _resolved:
        module, _, name = ref.partition(":")
        try:
            fn = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"model {model.name!r}: factory {ref!r} does not resolve ({exc})") from None
        if not callable(fn):
            raise ValueError(f"model {model.name!r}: factory {ref!r} is not callable")
        _resolved[ref] = fn
    return _resolved[ref]


def jsbsim_fixed_wing(s: Spawn) -> FixedWingVehicle:
    """A JSBSim aircraft named like the model (its XML under models/aircraft/) with the baseline autopilot."""
    v = s.spec
    ac = JSBSimAircraft(
        model=v.model,
        models_dir=s.models_dir,
        dt=s.dt,
        origin=s.origin,
        x=v.position[0],
        y=v.position[1],
        z=v.position[2],
        yaw=v.yaw,
        airspeed=v.airspeed,
        wind_enu=s.wind,
    )
    # A spawned aircraft starts its own JSBSim clock at 0; physics is stepped in lockstep from here on.
    return FixedWingVehicle(ac, autopilot_rate_hz=s.autopilot_rate)


def jsbsim_multirotor(s: Spawn) -> MultirotorVehicle:
    """The JSBSim F450 with its cascade (on the ground when it starts at most 0.5 m up)."""
    v = s.spec
    mr = JSBSimMultirotor(
        dt=s.dt, origin=s.origin, x=v.position[0], y=v.position[1], z=v.position[2],
        yaw=v.yaw, on_ground=v.position[2] <= 0.5, wind_enu=s.wind,
    )  # fmt: skip
    return MultirotorVehicle(mr, autopilot_rate_hz=s.autopilot_rate)


def unicycle(s: Spawn) -> UnicycleVehicle:
    v = s.spec
    return UnicycleVehicle(s.origin, v.position, v.yaw, v.airspeed, s.dt, s.wind)


def point_mass(s: Spawn) -> PointMassVehicle:
    v = s.spec
    return PointMassVehicle(s.origin, v.position, v.yaw, s.dt, s.wind)


def chain4(s: Spawn) -> Chain4Vehicle:
    v = s.spec
    return Chain4Vehicle(s.origin, v.position, v.yaw, s.dt)  # no wind: see Chain4Vehicle
