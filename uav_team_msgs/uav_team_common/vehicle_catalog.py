"""The vehicle catalog: every vehicle model, its facts stated once, read by the simulator, level 1 and level 3.

Pure Python, no ROS and no import of the simulator or of a level (they import this). One frozen
`VehicleModel` per model name (the ``model`` of a scenario vehicle, of a mission vehicle and of
``AutopilotStatus.vehicle_model``):

- its class (`vehicle_class`: a 6-DOF ``fixed_wing`` or ``multirotor``, or a ``kinematic`` model);
- level 1: the vehicle type it flies as (`flies_as`: the order and setpoint semantics, fixed wing or
  multirotor; None = level 1 does not fly orders for it) and its `envelope` (the limits level 1 checks
  orders against, `EnvelopeLimits`);
- level 3: its `planning` defaults (cruise speed and sensors; `VehicleModel.capabilities` and
  `VehicleModel.planning_bank_deg` derive the rest from the flight type and envelope; None = level 3
  does not plan for it);
- the simulator: whether it `hovering` (multirotor setpoint semantics, may start on the ground with
  airspeed 0), whether the steady `wind` and the turbulence act on it, whether a simulated `mavlink`
  endpoint serves it (ArduCopter semantics for a multirotor, ArduPlane for a fixed wing), and its
  `factory`: a lazy ``"module:callable"`` string that only the simulator resolves (this package never
  imports it), called with the simulator's spawn request (``uav_sim_bridge.vehicle_factories.Spawn``).

`register_vehicle_model` adds a model (a new model is one entry, here or in the module that
defines it); `vehicle_model` looks one up (ValueError naming the known models); `vehicle_models`
lists them in registration order. Consumers ask at the time they need an answer, so a model
registered at run time is seen everywhere.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Literal

VehicleClass = Literal["fixed_wing", "multirotor", "kinematic"]
FlightType = Literal["fixed_wing", "multirotor"]
VEHICLE_CLASSES: tuple[VehicleClass, ...] = ("fixed_wing", "multirotor", "kinematic")
FLIGHT_TYPES: tuple[FlightType, ...] = ("fixed_wing", "multirotor")

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
_FACTORY = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


@dataclass(frozen=True)
class EnvelopeLimits:
    """What level 1 checks a vehicle's orders against (`uav_level1_vehicle.core.envelope.Envelope`).

    Speeds are airspeed for a fixed wing and horizontal ground speed for a multirotor;
    `max_bank_deg` is the bank limit of a fixed wing and the tilt limit of a multirotor.
    """

    min_speed: float  # m/s
    max_speed: float  # m/s
    cruise_speed: float  # m/s, flown when an order gives no speed
    max_bank_deg: float  # deg
    max_climb_rate: float  # m/s
    max_sink_rate: float  # m/s (positive)
    arrival_tolerance: float  # m: goto / orbit complete within this of the point or circle
    altitude_tolerance: float  # m: an altitude is reached within this

    def __post_init__(self) -> None:
        bad = [f.name for f in fields(self) if not math.isfinite(getattr(self, f.name))]
        if bad:
            raise ValueError(f"envelope: non-finite {', '.join(bad)}")
        if not 0.0 <= self.min_speed < self.max_speed:
            raise ValueError(f"envelope: speed range [{self.min_speed:g}, {self.max_speed:g}] m/s is empty or negative")
        if not self.min_speed <= self.cruise_speed <= self.max_speed:
            raise ValueError(f"envelope: cruise speed {self.cruise_speed:g} m/s outside the speed range")
        if not 0.0 < self.max_bank_deg < 90.0:
            raise ValueError(f"envelope: bank/tilt limit {self.max_bank_deg:g} deg must be in (0, 90) deg")
        for name in ("max_climb_rate", "max_sink_rate", "arrival_tolerance", "altitude_tolerance"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"envelope: {name} must be > 0, got {getattr(self, name):g}")


@dataclass(frozen=True)
class PlanningDefaults:
    """Level 3's defaults for a vehicle of the model (a mission may override each)."""

    speed: float  # m/s, the cruise speed tasks are planned at
    sensors: tuple[str, ...] = ("camera", "bearing_sensor")  # capabilities besides the flight type

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"planning speed must be a finite number > 0 m/s, got {self.speed}")
        if any(not s or s in FLIGHT_TYPES for s in self.sensors):
            raise ValueError(f"planning sensors must be non-empty names other than {FLIGHT_TYPES}: {self.sensors}")


@dataclass(frozen=True)
class VehicleModel:
    """One vehicle model (see the module docstring for who reads which field)."""

    name: str
    vehicle_class: VehicleClass
    factory: str  # "module:callable", resolved by the simulator only
    flies_as: FlightType | None = None  # level 1's vehicle type; None: no orders (level 1 refuses them)
    envelope: EnvelopeLimits | None = None  # level 1's limits; given exactly when flies_as is
    planning: PlanningDefaults | None = None  # level 3's defaults; None: level 3 does not plan for it
    hovering: bool = False  # multirotor setpoint semantics; may start on the ground, airspeed 0
    wind: bool = True  # the steady wind and the turbulence act on it
    mavlink: bool = False  # a simulated MAVLink endpoint can serve it (ArduCopter / ArduPlane semantics)
    description: str = ""

    def __post_init__(self) -> None:
        what = f"vehicle model {self.name!r}"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"{what}: a name is a lowercase id (letters, digits, _; at most 64)")
        if self.vehicle_class not in VEHICLE_CLASSES:
            raise ValueError(f"{what}: vehicle_class must be one of {', '.join(VEHICLE_CLASSES)}")
        if not isinstance(self.factory, str) or not _FACTORY.match(self.factory):
            raise ValueError(f"{what}: factory must be 'package.module:callable', got {self.factory!r}")
        if self.flies_as is not None and self.flies_as not in FLIGHT_TYPES:
            raise ValueError(f"{what}: flies_as must be one of {', '.join(FLIGHT_TYPES)} or None")
        if (self.flies_as is None) != (self.envelope is None):
            raise ValueError(f"{what}: give an envelope exactly when flies_as is given (level 1 flies it by both)")
        if self.vehicle_class != "kinematic" and self.flies_as not in (None, self.vehicle_class):
            raise ValueError(f"{what}: a {self.vehicle_class} model cannot fly as a {self.flies_as}")
        if self.flies_as is not None and self.hovering != (self.flies_as == "multirotor"):
            raise ValueError(f"{what}: it hovers exactly when it flies as a multirotor")
        if self.planning is not None and self.flies_as is None:
            raise ValueError(f"{what}: level 3 plans only for models level 1 flies orders for (give flies_as)")
        if self.mavlink and self.flies_as is None:
            raise ValueError(f"{what}: a MAVLink endpoint needs ArduCopter or ArduPlane semantics (give flies_as)")

    @property
    def capabilities(self) -> tuple[str, ...]:
        """Level 3's default capabilities: the flight type, then the sensors (() without planning defaults)."""
        if self.planning is None or self.flies_as is None:
            return ()
        return (self.flies_as, *self.planning.sensors)

    @property
    def planning_bank_deg(self) -> float:
        """Bank limit level 3 plans turns with: the envelope's for a fixed wing, 0 (turns on the spot) otherwise."""
        if self.flies_as == "fixed_wing" and self.envelope is not None:
            return self.envelope.max_bank_deg
        return 0.0


_REGISTRY: dict[str, VehicleModel] = {}


def register_vehicle_model(model: VehicleModel, *, replace: bool = False) -> VehicleModel:
    """Add `model` to the catalog (ValueError if its name is taken, unless `replace`); returns it."""
    if not isinstance(model, VehicleModel):
        raise TypeError(f"expected a VehicleModel, got {type(model).__name__}")
    if model.name in _REGISTRY and not replace:
        raise ValueError(f"vehicle model {model.name!r} is already registered")
    _REGISTRY[model.name] = model
    return model


def unregister_vehicle_model(name: str) -> None:
    """Remove a model registered at run time (tests); ValueError if it is not registered."""
    vehicle_model(name)
    del _REGISTRY[name]


def vehicle_model(name: str) -> VehicleModel:
    """The catalog entry of `name`; ValueError naming the known models if there is none."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown model {name!r} (known: {', '.join(_REGISTRY)})") from None


def vehicle_models() -> Mapping[str, VehicleModel]:
    """Every registered model by name, in registration order (a read-only view)."""
    return MappingProxyType(_REGISTRY)


#: The models whose envelopes are level 1's defaults for a vehicle type (and for a type-only vehicle).
DEFAULT_AIRFRAMES: Mapping[FlightType, str] = MappingProxyType({"fixed_wing": "zagi_mav", "multirotor": "f450"})


def default_envelope(flight_type: FlightType) -> EnvelopeLimits:
    """Level 1's default envelope of a vehicle type: that of its default airframe (DEFAULT_AIRFRAMES)."""
    env = vehicle_model(DEFAULT_AIRFRAMES[flight_type]).envelope
    assert env is not None  # a default airframe flies as its type (checked below)
    return env


# -- the models -----------------------------------------------------------------------------
# The zagi_mav's baseline autopilot clips airspeed set-points to 14-20 m/s, banks at most 30 deg and
# climbs / sinks at most 2.5 m/s; the F450's flies at most 10 m/s horizontally, tilts at most 30 deg,
# climbs 3 m/s and descends 2 m/s.
_ZAGI_ENVELOPE = EnvelopeLimits(14.0, 20.0, 15.0, 30.0, 2.5, 2.5, 10.0, 5.0)
_F450_ENVELOPE = EnvelopeLimits(0.0, 10.0, 5.0, 30.0, 3.0, 2.0, 2.0, 1.0)
_FACTORIES = "uav_sim_bridge.vehicle_factories"

register_vehicle_model(
    VehicleModel(
        "zagi_mav",
        "fixed_wing",
        f"{_FACTORIES}:jsbsim_fixed_wing",
        flies_as="fixed_wing",
        envelope=_ZAGI_ENVELOPE,
        planning=PlanningDefaults(speed=15.0),
        mavlink=True,
        description="6-DOF JSBSim flying wing (models/aircraft/zagi_mav) with the baseline autopilot",
    )
)
register_vehicle_model(
    VehicleModel(
        "f450",
        "multirotor",
        f"{_FACTORIES}:jsbsim_multirotor",
        flies_as="multirotor",
        envelope=_F450_ENVELOPE,
        planning=PlanningDefaults(speed=8.0),
        hovering=True,
        mavlink=True,
        description="6-DOF JSBSim F450 quadrotor with the ArduCopter-like cascade",
    )
)
register_vehicle_model(
    VehicleModel(
        "unicycle",
        "kinematic",
        f"{_FACTORIES}:unicycle",
        flies_as="fixed_wing",
        envelope=_ZAGI_ENVELOPE,  # level 1 flies it by the fixed-wing defaults (the model itself flies 1-40 m/s)
        planning=PlanningDefaults(speed=15.0),
        description="seed 002's unicycle: constant speed, bounded turn rate",
    )
)
register_vehicle_model(
    VehicleModel(
        "point_mass",
        "kinematic",
        f"{_FACTORIES}:point_mass",
        hovering=True,
        description="seed 000's point mass with drag (flown through guidance only: no orders, not planned)",
    )
)
register_vehicle_model(
    VehicleModel(
        "chain4",
        "kinematic",
        f"{_FACTORIES}:chain4",
        hovering=True,
        wind=False,
        description="seed 001's chain of four integrators, without wind (guidance only: no orders, not planned)",
    )
)

for _t, _name in DEFAULT_AIRFRAMES.items():
    assert vehicle_model(_name).flies_as == _t, (_t, _name)

__all__ = [
    "DEFAULT_AIRFRAMES",
    "FLIGHT_TYPES",
    "VEHICLE_CLASSES",
    "EnvelopeLimits",
    "FlightType",
    "PlanningDefaults",
    "VehicleClass",
    "VehicleModel",
    "default_envelope",
    "register_vehicle_model",
    "unregister_vehicle_model",
    "vehicle_model",
    "vehicle_models",
]
