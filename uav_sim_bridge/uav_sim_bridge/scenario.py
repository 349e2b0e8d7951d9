"""Scenario files (ARCHITECTURE section 7): read, validate, and describe a run.

Pure Python. Every problem is reported as ``ConfigError`` naming the file, the
key path and what was expected; nothing is guessed or silently defaulted except
the documented optional keys.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from uav_sim_bridge.buildings import Building
from uav_sim_bridge.models.turbulence import MAX_SIGMA_W
from uav_sim_bridge.motion import Motion
from uav_team_common.config_reader import ConfigError, Reader, load_yaml
from uav_team_common.vehicle_catalog import vehicle_models

# The vehicle models the simulator flies, which of them hover (multirotor setpoint semantics; they may
# start on the ground, airspeed 0) and which a simulated MAVLink endpoint serves: the vehicle catalog
# (uav_team_common.vehicle_catalog), asked when a scenario is read (a model registered at run time counts).
_ID = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
#: Strongest steady wind, m/s (validate.MAX_WIND_MS: 59 m/s raised IndexError in the F450 model)
MAX_WIND = 35.0
#: Largest team a scenario may hold (the simulator steps every vehicle at the physics rate in one process).
MAX_VEHICLES = 100
#: Largest number of targets, obstacles, buildings or events of one scenario.
MAX_OBJECTS = 1000


@dataclass(frozen=True)
class GeodeticOrigin:
    lat: float  # deg
    lon: float  # deg
    alt: float  # m above the WGS-84 ellipsoid


@dataclass(frozen=True)
class VehicleSpec:
    id: str
    model: str
    position: tuple[float, float, float]  # m, ENU
    yaw: float  # rad, ENU (CCW from east)
    airspeed: float  # m/s
    mavlink_port: int = 0  # UDP port of the vehicle's simulated MAVLink endpoint (0 = flown through ROS)


@dataclass(frozen=True)
class TargetSpec:
    id: str
    position: tuple[float, float, float]  # m, ENU
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, ENU
    motion: Motion | None = None  # None: constant `velocity`

    def motion_model(self) -> Motion:
        return self.motion or Motion("constant", self.position, velocity=self.velocity)


@dataclass(frozen=True)
class ObstacleSpec:
    """A moving or static obstacle: a sphere of `radius` whose centre moves as its motion says."""

    id: str
    position: tuple[float, float, float]  # m, ENU, at t = 0
    radius: float  # m
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, ENU
    motion: Motion | None = None  # None: constant `velocity`

    def motion_model(self) -> Motion:
        return self.motion or Motion("constant", self.position, velocity=self.velocity)


@dataclass(frozen=True)
class FaultEvent:
    """A fault scheduled in the scenario (the same faults /sim/inject_fault starts)."""

    t: float  # s of simulated time
    vehicle: str
    fault: str  # one of SCHEDULED_FAULTS
    magnitude: float = 0.0  # fault-specific: aileron position, GPS bias m, noise factor
    duration: float = 0.0  # s, 0 = permanent


#: The faults the simulator injects, by /sim/inject_fault or as scenario events (see sim_core.FAULTS).
SCHEDULED_FAULTS = (
    "engine_out",
    "surface_stuck",
    "heartbeat_loss",
    "gps_loss",
    "gps_bias",
    "sensor_noise",
    "comm_loss",
)


@dataclass(frozen=True)
class Scenario:
    name: str
    file: str
    origin: GeodeticOrigin
    seed: int
    duration: float  # s of simulated time; 0 = until stopped
    vehicles: tuple[VehicleSpec, ...]
    targets: tuple[TargetSpec, ...] = ()
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, ENU
    description: str = ""
    events: tuple[FaultEvent, ...] = ()
    extra: dict = field(default_factory=dict)
    #: m/s, sigma_w of the low-altitude Dryden turbulence (MIL-F-8785C; models.turbulence); 0 = none
    turbulence: float = 0.0
    obstacles: tuple[ObstacleSpec, ...] = ()
    buildings: tuple[Building, ...] = ()

    def vehicle_ids(self) -> list[str]:
        return [v.id for v in self.vehicles]


def check_vehicle_id(v: str) -> str:
    """A valid vehicle/target id doubles as a ROS namespace: lowercase letters, digits, _."""
    if not _ID.match(v):
        raise ValueError(f"expected a lowercase id like 'uav1' (letters, digits, _; at most 64), got {_short(v)}")
    return v


def _short(v: object) -> str:
    text = repr(v[:80] if isinstance(v, str) else v)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_id(r: Reader, key: str, seen: set[str]) -> str:
    v = r.str(key)
    if not _ID.match(v):
        raise r.error(key, f"expected a lowercase id like 'uav1' (letters, digits, _; at most 64), got {_short(v)}")
    if v in seen:
        raise r.error(key, f"duplicate id {v!r}")
    seen.add(v)
    return v


def _yaw(r: Reader) -> float:
    if r.has("yaw") and r.has("yaw_deg"):
        raise r.error("yaw", "give either yaw (rad) or yaw_deg, not both")
    if r.has("yaw_deg"):
        return math.radians(r.float("yaw_deg", min=-360.0, max=360.0, unit="deg"))
    return r.float("yaw", min=-2 * math.pi, max=2 * math.pi, unit="rad")


def _motion(r: Reader, pos: tuple[float, float, float]) -> tuple[tuple[float, float, float], Motion | None]:
    """(velocity, motion) of a target or obstacle: `velocity`, or `waypoints` + `speed` [+ `loop`], or `circle`."""
    given = [k for k in ("velocity", "waypoints", "circle") if r.has(k)]
    if len(given) > 1:
        raise r.error(given[1], f"give one of velocity, waypoints or circle, not {' and '.join(given)}")
    if r.has("waypoints"):
        pts = tuple(r.points("waypoints", 3, unit="m ENU", max_abs=1e5))
        speed = r.float("speed", min=0.01, max=1000.0, unit="m/s")
        loop = r.bool("loop", False)
        return (0.0, 0.0, 0.0), Motion("waypoints", pos, waypoints=pts, speed=speed, loop=loop)
    if r.has("circle"):
        c = r.section("circle")
        center = c.position("center")
        radius = c.float("radius", min=0.1, max=1e5, unit="m")
        speed = c.float("speed", min=0.01, max=1000.0, unit="m/s")
        clockwise = c.bool("clockwise", False)
        c.done()
        return (0.0, 0.0, 0.0), Motion("circle", pos, speed=speed, center=center, radius=radius, clockwise=clockwise)
    for k in ("speed", "loop"):
        if r.has(k):
            raise r.error(k, "only a waypoints motion takes it")
    return r.vector("velocity", 3, (0.0, 0.0, 0.0), unit="m/s ENU", max_abs=200.0), None


def load_scenario(file: str | Path) -> Scenario:
    """Read and validate a scenario YAML file. Raises ConfigError."""
    root = load_yaml(file)
    name = root.str("name")
    description = root.str("description", "") if root.has("description") else ""
    o = root.section("origin")
    origin = GeodeticOrigin(
        lat=o.float("lat", min=-90.0, max=90.0, unit="deg"),
        lon=o.float("lon", min=-180.0, max=180.0, unit="deg"),
        alt=o.float("alt", min=-500.0, max=10000.0, unit="m"),
    )
    o.done()
    seed = root.int("seed", 0, min=0, max=2**32 - 1)
    duration = root.float("duration", min=0.0, max=1e7, unit="s")
    wind = root.vector("wind", 3, (0.0, 0.0, 0.0), unit="m/s ENU", max_abs=MAX_WIND)
    if math.hypot(*wind) > MAX_WIND:
        raise root.error("wind", f"|wind| = {math.hypot(*wind):.1f} m/s exceeds {MAX_WIND:g} m/s")
    turbulence = root.float("turbulence", 0.0, min=0.0, max=MAX_SIGMA_W, unit="m/s (sigma_w of the vertical gust)")

    ids: set[str] = set()
    vehicles = []
    for v in root.sections("vehicles", min_len=1, max_len=MAX_VEHICLES):
        vid = _check_id(v, "id", ids)
        catalog = vehicle_models()
        model = v.str("model", choices=tuple(catalog))
        pos = v.position("position")
        yaw = _yaw(v)
        if catalog[model].hovering:  # it may start hovering (or on the ground at z = 0)
            airspeed = v.float("airspeed", 0.0, min=0.0, max=100.0, unit="m/s")
        else:
            airspeed = v.float("airspeed", min=0.1, max=100.0, unit="m/s")
        port = v.int("mavlink_port", 0, min=0)
        if port and not catalog[model].mavlink:
            served = ", ".join(m.name for m in catalog.values() if m.mavlink)
            raise v.error(
                "mavlink_port", f"MAVLink endpoints are simulated for the JSBSim models {served}, not {model}"
            )
        if port and not 1024 <= port <= 65535:
            raise v.error("mavlink_port", f"expected a UDP port in 1024..65535, got {port}")
        v.done()
        vehicles.append(VehicleSpec(vid, model, pos, yaw, airspeed, port))

    targets = []
    for t in root.sections("targets", [], max_len=MAX_OBJECTS):
        tid = _check_id(t, "id", ids)
        pos = t.position("position")
        vel, motion = _motion(t, pos)
        t.done()
        targets.append(TargetSpec(tid, pos, vel, motion))
    obstacles = []
    for ob in root.sections("obstacles", [], max_len=MAX_OBJECTS):
        oid = _check_id(ob, "id", ids)
        pos = ob.position("position")
        radius = ob.float("radius", min=0.01, max=1e5, unit="m")
        vel, motion = _motion(ob, pos)
        ob.done()
        obstacles.append(ObstacleSpec(oid, pos, radius, vel, motion))
    buildings = []
    for b in root.sections("buildings", [], max_len=MAX_OBJECTS):
        bid = _check_id(b, "id", ids)
        center = b.position("center", dim=2)
        size = b.vector("size", 2, unit="m", max_abs=1e5)
        height = b.float("height", min=0.1, max=1000.0, unit="m")
        yaw = math.radians(b.float("yaw_deg", 0.0, min=-360.0, max=360.0, unit="deg"))
        if min(size) <= 0.0:
            raise b.error("size", f"expected two sizes > 0 m, got {list(size)}")
        b.done()
        buildings.append(Building(bid, (center[0], center[1]), (size[0], size[1]), height, yaw))
    vids = {v.id for v in vehicles}
    events = []
    for e in root.sections("events", [], max_len=MAX_OBJECTS):
        ev = FaultEvent(
            t=e.float("t", min=0.0, max=1e7, unit="s"),
            vehicle=e.str("vehicle"),
            fault=e.str("fault", choices=SCHEDULED_FAULTS),
            magnitude=e.float("magnitude", 0.0, min=-1e4, max=1e4),
            duration=e.float("duration", 0.0, min=0.0, max=1e7, unit="s"),
        )
        if ev.vehicle not in vids:
            raise e.error("vehicle", f"unknown vehicle {_short(ev.vehicle)} (scenario vehicles: {sorted(vids)})")
        e.done()
        events.append(ev)
    root.done()
    return Scenario(
        name=name,
        file=str(file),
        origin=origin,
        seed=seed,
        duration=duration,
        vehicles=tuple(vehicles),
        targets=tuple(targets),
        obstacles=tuple(obstacles),
        buildings=tuple(buildings),
        wind=wind,
        description=description,
        events=tuple(sorted(events, key=lambda ev: ev.t)),
        turbulence=turbulence,
    )


__all__ = [
    "ConfigError",
    "FaultEvent",
    "GeodeticOrigin",
    "Scenario",
    "TargetSpec",
    "VehicleSpec",
    "load_scenario",
    "check_vehicle_id",
]
