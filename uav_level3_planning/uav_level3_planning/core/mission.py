"""Missions: read and validate a mission YAML into the task library's terms.

Pure Python. The file format (every key checked, unknown keys refused)::

    mission_id: recon1
    description: ...
    vehicles:                    # ids, or mappings with the vehicle's planning data
      - uav1                     # id only: generic vehicle (capabilities camera, bearing_sensor; 15 m/s)
      - {id: quad1, model: f450, capabilities: [camera], speed: 8.0, endurance: 1200.0, home: [0, 0]}
    targets:
      - {id: t1, position: [x, y, z], velocity: [vx, vy, vz]}     # velocity optional (m/s ENU)
    zones:                       # no-fly, hazard, building: polygon [[x, y], ...] or center + radius
      - {id: nfz1, kind: no_fly, polygon: [[0, 0], [100, 0], [100, 100]], floor: 0, ceiling: 1000}
      - {id: hz1, kind: hazard, center: [500, 500], radius: 150, hazard_cost: 4.0}
    planning: {cell: 20.0, w_hazard: 1.0, w_turn: 0.0, margin: 150.0}   # route planner (optional)
    tasks:
      - {id: orbit_t1, type: track_target, target: t1, members: 2, localize_sigma: 5.0,
         formation: {law: bearing_circular, radius: 100, rho: 2, altitude: 100, airspeed: 15}}
      - {id: survey_d1, type: survey_area, area: [[x, y], ...], altitude: 60, lane_spacing: 40,
         swath: 50, required: [camera]}
      - {id: watch_p1, type: orbit_point, point: [x, y], radius: 60, altitude: 80, duration: 300}
      - {id: go1, type: goto, point: [x, y], altitude: 50}
      - {id: esc1, type: escort, vehicle: uav2, duration: 120}
      - {id: home, type: return}

Task types (Task.msg TYPE_*): track_target is a team task (a formation flown
by `members` vehicles, 0 = every capable one); the others are single-vehicle
tasks allocated by auction (core/planner.py).

Localize, then track: a track_target task with ``localize_sigma`` > 0 starts
with a derived finite task ``localize_<target>`` (:func:`localize_task_id`):
its members fly to the target's last reported position (the mission's
``position``) and orbit it there until the knowledge fusion's triangulated
track of the target is better than ``localize_sigma`` (1-sigma, m); then level
3 re-plans and the formation flies about the fused estimate. A survey's
``swath`` is the width of ground its sensor sees (m, default the lane spacing):
what coverage is measured with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from uav_level2_formation.laws.bearing_circular import gain_for_radius, min_turn_radius
from uav_team_common.config_reader import ConfigError, Reader, load_yaml
from uav_team_common.vehicle_catalog import vehicle_models

TASK_TYPES = ("track_target", "orbit_point", "survey_area", "goto", "escort", "return")
TEAM_TASK_TYPES = ("track_target",)
FORMATION_LAWS = ("bearing_circular",)
ZONE_KINDS = ("no_fly", "hazard", "building")
G = 9.80665  # m/s^2

#: Planning data of a vehicle given without a model (a mission may override every field).
GENERIC_DEFAULTS: dict = {"capabilities": ("camera", "bearing_sensor"), "speed": 15.0, "max_bank_deg": 0.0}


def planned_models() -> tuple[str, ...]:
    """The models of the vehicle catalog level 3 plans for (those with planning defaults)."""
    return tuple(name for name, m in vehicle_models().items() if m.planning is not None)


def model_defaults(model: str) -> dict:
    """Planning data of a model (capabilities, speed, max_bank_deg), from its vehicle catalog entry.

    "" = a generic vehicle (GENERIC_DEFAULTS). ValueError naming the planned models for a model the
    catalog does not know or that has no planning defaults (a guidance-only model).
    """
    if model == "":
        return GENERIC_DEFAULTS
    m = vehicle_models().get(model)
    if m is None:
        raise ValueError(f"unknown model {model!r} (known: {', '.join(planned_models())})")
    if m.planning is None:
        raise ValueError(
            f"model {model!r} has no planning defaults in the vehicle catalog (it flies no orders; "
            f"planned models: {', '.join(planned_models())})"
        )
    return {"capabilities": m.capabilities, "speed": m.planning.speed, "max_bank_deg": m.planning_bank_deg}


@dataclass(frozen=True)
class VehicleInfo:
    """What the planner knows of a vehicle before it flies."""

    id: str
    model: str = ""
    capabilities: frozenset[str] = frozenset({"camera", "bearing_sensor"})
    speed: float = 15.0  # m/s, cruise
    endurance: float = math.inf  # s of flight available to the mission
    home: tuple[float, float] | None = None  # m, ENU; None = where it is at the first plan
    min_turn_radius: float = 0.0  # m (0 = hovers / turns in place)


@dataclass(frozen=True)
class Target:
    id: str
    position: tuple[float, float, float]  # m, ENU
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, ENU


@dataclass(frozen=True)
class ZoneSpec:
    id: str
    kind: str  # ZONE_KINDS
    polygon: tuple[tuple[float, float], ...]  # m, ENU; empty = circle about `center`
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0  # m
    floor: float = 0.0  # m, ENU z
    ceiling: float = 1e4  # m, ENU z
    hazard_cost: float = 0.0  # cost weight per metre inside (hazard zones)


@dataclass(frozen=True)
class PlanningConfig:
    cell: float = 20.0  # m, route grid cell
    w_hazard: float = 1.0  # weight of hazard exposure
    w_turn: float = 0.0  # weight of heading changes (per rad)
    margin: float = 150.0  # m of grid around every point of the mission


@dataclass(frozen=True)
class FormationRequest:
    law: str
    radius: float  # m
    rho: float
    altitude: float  # m, ENU z
    airspeed: float  # m/s
    max_bank_deg: float  # deg


@dataclass(frozen=True)
class TaskRequest:
    id: str
    type: str
    target: str = ""  # track_target: target id; escort: the escorted vehicle id
    formation: FormationRequest | None = None
    members: int = 0  # team task: number of vehicles, 0 = every capable one
    point: tuple[float, float] | None = None  # m, ENU (orbit_point, goto)
    area: tuple[tuple[float, float], ...] = ()  # m, ENU polygon (survey_area)
    radius: float = 0.0  # m (orbit_point)
    altitude: float = math.nan  # m, ENU z (NaN = the vehicle's current altitude)
    speed: float = math.nan  # m/s (NaN = the vehicle's cruise speed)
    duration: float = 0.0  # s spent at the task (orbit, escort); 0 = until replaced
    lane_spacing: float = 40.0  # m (survey)
    required: frozenset[str] = frozenset()
    priority: float = 0.0
    localize_sigma: float = 0.0  # m, track_target: 1-sigma fused-track accuracy required before the orbit (0 = none)
    swath: float = math.nan  # m, survey_area: sensor footprint width (NaN = lane_spacing)

    @property
    def sensor_swath(self) -> float:
        """Survey sensor footprint width, m (the lane spacing unless the mission gives one)."""
        return self.swath if math.isfinite(self.swath) else self.lane_spacing


@dataclass(frozen=True)
class Mission:
    id: str
    file: str
    description: str
    vehicles: tuple[str, ...]
    targets: tuple[Target, ...]
    tasks: tuple[TaskRequest, ...]
    vehicle_info: dict[str, VehicleInfo] = field(default_factory=dict)
    zones: tuple[ZoneSpec, ...] = ()
    planning: PlanningConfig = PlanningConfig()

    def target(self, target_id: str) -> Target:
        return next(t for t in self.targets if t.id == target_id)

    def info(self, vehicle_id: str) -> VehicleInfo:
        return self.vehicle_info.get(vehicle_id) or VehicleInfo(vehicle_id)


@dataclass(frozen=True)
class FormationPlan:
    """A bearing-circular formation as level 2 will fly it."""

    law: str
    formation_id: str
    members: tuple[str, ...]
    target_id: str
    center: tuple[float, float, float]
    k: float  # rad/s per rad, law gain
    rho: float
    omega_max: float  # rad/s, turn-rate saturation
    altitude: float
    airspeed: float
    radius: float  # m, predicted 2V/(pi k)


@dataclass(frozen=True)
class VehicleTask:
    vehicle_id: str
    task_id: str
    type: str
    target_id: str
    formation: FormationPlan


def _formation(r: Reader) -> FormationRequest:
    f = FormationRequest(
        law=r.str("law", choices=FORMATION_LAWS),
        radius=r.float("radius", min=1.0, unit="m"),
        rho=r.float("rho", 1.0, min=0.0),
        altitude=r.float("altitude", min=0.0, unit="m"),
        airspeed=r.float("airspeed", min=0.1, unit="m/s"),
        max_bank_deg=r.float("max_bank_deg", 30.0, min=1.0, max=80.0, unit="deg"),
    )
    r.done()
    r_min = min_turn_radius(f.airspeed, f.max_bank_deg)
    if f.radius < r_min:
        raise r.error(
            "radius",
            f"{f.radius:g} m is below the minimum turn radius {r_min:.1f} m "
            f"at {f.max_bank_deg:g} deg bank and {f.airspeed:g} m/s",
        )
    return f


def _vehicle(item: str | Reader) -> VehicleInfo:
    if isinstance(item, str):
        return VehicleInfo(item)
    vid = item.str("id")
    model = item.str("model", "") if item.has("model") else ""
    try:
        d = model_defaults(model)
    except ValueError as e:
        raise item.error("model", str(e)) from None
    caps = frozenset(item.str_list("capabilities", list(d["capabilities"])))
    speed = item.float("speed", d["speed"], min=0.1, unit="m/s")
    endurance = item.float("endurance", 1e9, min=1.0, unit="s")
    home = item.position("home", dim=2) if item.has("home") else None
    bank = item.float("max_bank_deg", d["max_bank_deg"], min=0.0, max=80.0, unit="deg")
    item.done()
    turn = speed**2 / (G * math.tan(math.radians(bank))) if bank > 0 else 0.0
    return VehicleInfo(vid, model, caps, speed, endurance if endurance < 1e9 else math.inf, home, turn)


def _zone(z: Reader) -> ZoneSpec:
    zid = z.str("id")
    kind = z.str("kind", choices=ZONE_KINDS)
    if z.has("polygon"):
        poly = tuple(z.points("polygon", 2, min_len=3, unit="m ENU"))
        center, radius = (0.0, 0.0), 0.0
    else:
        poly = ()
        center = z.position("center", dim=2)
        radius = z.float("radius", min=0.1, max=1e5, unit="m")
    floor = z.float("floor", 0.0, unit="m")
    ceiling = z.float("ceiling", 1e4, unit="m")
    if ceiling <= floor:
        raise z.error("ceiling", f"must be above the floor ({floor:g} m), got {ceiling:g}")
    cost = z.float("hazard_cost", 1.0 if kind == "hazard" else 0.0, min=0.0)
    z.done()
    return ZoneSpec(zid, kind, poly, center, radius, floor, ceiling, cost)


def _task(t: Reader, target_ids: set[str], vehicle_ids: set[str]) -> TaskRequest:
    tid = t.str("id")
    ttype = t.str("type", choices=TASK_TYPES)
    required = frozenset(t.str_list("required", ["camera"] if ttype == "survey_area" else []))
    priority = t.float("priority", 0.0)
    common = {"required": required, "priority": priority}
    if ttype == "track_target":
        target = t.str("target")
        if target not in target_ids:
            raise t.error("target", f"unknown target {target!r} (mission targets: {sorted(target_ids)})")
        req = TaskRequest(
            tid, ttype, target, _formation(t.section("formation")), members=t.int("members", 0, min=0),
            localize_sigma=t.float("localize_sigma", 0.0, min=0.0, unit="m"), **common,
        )  # fmt: skip
    elif ttype == "survey_area":
        req = TaskRequest(
            tid, ttype,
            area=tuple(t.points("area", 2, min_len=3, unit="m ENU")),
            altitude=t.float("altitude", min=1.0, unit="m"),
            speed=t.float("speed", math.nan, min=0.1, unit="m/s") if t.has("speed") else math.nan,
            lane_spacing=t.float("lane_spacing", 40.0, min=1.0, unit="m"),
            swath=t.float("swath", math.nan, min=1.0, unit="m") if t.has("swath") else math.nan,
            **common,
        )  # fmt: skip
    elif ttype in ("orbit_point", "goto"):
        req = TaskRequest(
            tid, ttype,
            point=t.vector("point", 2, unit="m ENU"),
            radius=t.float("radius", 60.0, min=1.0, unit="m") if ttype == "orbit_point" else 0.0,
            altitude=t.float("altitude", min=1.0, unit="m"),
            speed=t.float("speed", math.nan, min=0.1, unit="m/s") if t.has("speed") else math.nan,
            duration=t.float("duration", 0.0, min=0.0, unit="s") if ttype == "orbit_point" else 0.0,
            **common,
        )  # fmt: skip
    elif ttype == "escort":
        escorted = t.str("vehicle")
        if escorted not in vehicle_ids:
            raise t.error("vehicle", f"unknown vehicle {escorted!r} (mission vehicles: {sorted(vehicle_ids)})")
        req = TaskRequest(tid, ttype, escorted, duration=t.float("duration", 0.0, min=0.0, unit="s"), **common)
    else:  # return
        req = TaskRequest(tid, ttype, **common)
    t.done()
    return req


def load_mission(file: str | Path) -> Mission:
    """Read and validate a mission YAML file. Raises ConfigError."""
    root = load_yaml(file)
    mid = root.str("mission_id")
    desc = root.str("description", "") if root.has("description") else ""
    infos = [_vehicle(item) for item in root.entries("vehicles", max_len=MAX_VEHICLES)]
    vehicles = [v.id for v in infos]
    for i, vid in enumerate(vehicles):
        ok = (
            len(vid) <= 64
            and vid[0].isascii()
            and vid[0].isalpha()
            and all(c.isascii() and (c.isalnum() or c == "_") for c in vid)
        )
        if not ok:
            raise root.error(
                f"vehicles[{i}]",
                f"expected a vehicle id like 'uav1' (letters, digits, _; at most 64), got {vid[:64]!r}",
            )
    if not vehicles:
        raise root.error("vehicles", "expected at least one vehicle id")
    if len(set(vehicles)) != len(vehicles):
        raise root.error("vehicles", f"duplicate vehicle ids in {vehicles}")
    targets = []
    for t in root.sections("targets", [], max_len=1000):
        vel = t.vector("velocity", 3, (0.0, 0.0, 0.0), unit="m/s ENU", max_abs=200.0)
        targets.append(Target(t.str("id"), t.position("position"), vel))
        t.done()
    zones = [_zone(z) for z in root.sections("zones", [], max_len=1000)]
    planning = PlanningConfig()
    if root.has("planning"):
        pr = root.section("planning")
        planning = PlanningConfig(
            cell=pr.float("cell", 20.0, min=1.0, unit="m"),
            w_hazard=pr.float("w_hazard", 1.0, min=0.0),
            w_turn=pr.float("w_turn", 0.0, min=0.0),
            margin=pr.float("margin", 150.0, min=0.0, unit="m"),
        )
        pr.done()
    target_ids = {t.id for t in targets}
    tasks = [_task(t, target_ids, set(vehicles)) for t in root.sections("tasks", min_len=1, max_len=1000)]
    ids = [t.id for t in tasks]
    if len(set(ids)) != len(ids):
        raise root.error("tasks", f"duplicate task ids in {ids}")
    derived = {localize_task_id(t.target) for t in tasks if needs_localization(t)}
    if derived & set(ids):
        raise root.error(
            "tasks", f"task id(s) {sorted(derived & set(ids))} are reserved for the localization of a tracked target"
        )
    root.done()
    infeasible = _in_no_fly(tasks, targets, infos, zones)
    if infeasible:
        raise root.error("zones", f"no feasible plan: {infeasible}")
    return Mission(
        mid, str(file), desc, tuple(vehicles), tuple(targets), tuple(tasks),
        {v.id: v for v in infos}, tuple(zones), planning,
    )  # fmt: skip


#: Largest team a mission may plan for (the scenario's limit too).
MAX_VEHICLES = 100


def _inside(zone: ZoneSpec, x: float, y: float) -> bool:
    if not zone.polygon:
        return math.hypot(x - zone.center[0], y - zone.center[1]) <= zone.radius
    inside, pts = False, zone.polygon  # even-odd ray casting
    for (x1, y1), (x2, y2) in zip(pts, pts[1:] + pts[:1], strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _in_no_fly(tasks, targets, infos, zones) -> str:
    """Why the mission cannot be flown because of its no-fly zones ('' if it can): a task's point, a survey
    area's every vertex, a tracked target, or a vehicle's home inside a no-fly zone at the altitude flown
    there (a zone whose floor and ceiling span it; NaN altitude: any)."""
    nfz = [z for z in zones if z.kind == "no_fly"]
    if not nfz:
        return ""

    def blocked(x: float, y: float, alt: float) -> str:
        for z in nfz:
            if (math.isnan(alt) or z.floor <= alt <= z.ceiling) and _inside(z, x, y):
                return z.id
        return ""

    pos = {t.id: t.position for t in targets}
    for t in tasks:
        alt = t.formation.altitude if t.formation is not None else t.altitude
        if t.point is not None and (z := blocked(*t.point, alt)):
            return f"task {t.id!r}: its point ({t.point[0]:g}, {t.point[1]:g}) m is in no-fly zone {z!r}"
        if t.area and all(blocked(x, y, alt) for x, y in t.area):
            return f"task {t.id!r}: its whole survey area is in no-fly zone {blocked(*t.area[0], alt)!r}"
        if t.type == "track_target" and t.target in pos and (z := blocked(*pos[t.target][:2], alt)):
            return f"task {t.id!r}: target {t.target!r} is in no-fly zone {z!r}"
    for v in infos:
        if v.home is not None and (z := blocked(*v.home, math.nan)):
            return f"vehicle {v.id!r}: its home ({v.home[0]:g}, {v.home[1]:g}) m is in no-fly zone {z!r}"
    return ""


def localize_task_id(target_id: str) -> str:
    """Id of the derived task that localizes a target before its track_target formation starts."""
    return f"localize_{target_id}"


def needs_localization(task: TaskRequest) -> bool:
    return task.type == "track_target" and task.localize_sigma > 0


def finite_task_ids(mission: Mission) -> list[str]:
    """Tasks that end (the mission is complete when all of them are): surveys, gotos, timed orbits and
    escorts, and the localization of every target a track_target task must localize first. Formations and
    standing tasks (duration 0) go on until the mission is replaced."""
    out = []
    for t in mission.tasks:
        if needs_localization(t):
            out.append(localize_task_id(t.target))
        if t.type in ("survey_area", "goto") or (t.type in ("orbit_point", "escort") and t.duration > 0):
            out.append(t.id)
    return list(dict.fromkeys(out))


def formation_plan(
    mission: Mission,
    task: TaskRequest,
    members: tuple[str, ...],
    center: tuple[float, float] | None = None,
) -> FormationPlan:
    """The bearing-circular formation of a track_target task flown by `members`.

    `center`: the target's current (x, y) estimate (fused track), m ENU; default the mission's position.
    """
    f = task.formation
    if f is None:
        raise ValueError(f"task {task.id!r} ({task.type}) has no formation")
    z = mission.target(task.target).position
    if center is not None:
        z = (float(center[0]), float(center[1]), z[2])
    return FormationPlan(
        law=f.law,
        formation_id=f"{mission.id}/{task.id}",
        members=members,
        target_id=task.target,
        center=z,
        k=gain_for_radius(f.airspeed, f.radius),
        rho=f.rho,
        omega_max=G * math.tan(math.radians(f.max_bank_deg)) / f.airspeed,
        altitude=f.altitude,
        airspeed=f.airspeed,
        radius=f.radius,
    )


def plan_formation_task(mission: Mission, task: TaskRequest, members: tuple[str, ...]) -> list[VehicleTask]:
    """Assign one formation task to every member."""
    plan = formation_plan(mission, task, members)
    return [VehicleTask(v, task.id, task.type, task.target, plan) for v in members]


__all__ = [
    "ConfigError",
    "FormationPlan",
    "Mission",
    "TaskRequest",
    "VehicleInfo",
    "VehicleTask",
    "ZoneSpec",
    "finite_task_ids",
    "formation_plan",
    "load_mission",
    "localize_task_id",
    "needs_localization",
    "plan_formation_task",
]


def allowed_mission_file(file: str, directories: list[str | Path]) -> Path:
    """The mission file a /team/submit_mission request names, if it lies in one of `directories`.

    Symlinks are resolved first (a link in a mission directory cannot point out of it); the file
    must exist and be a regular file. Raises ConfigError naming the request's path (cut short) and
    the directories, never anything of the file's content (it was a way to read any file).
    """
    shown = file if len(file) <= 120 else file[:117] + "..."
    shown = "".join(c if c.isprintable() else "?" for c in shown)
    if not file or "\0" in file:
        raise ConfigError(shown or "<empty>", "", "expected the path of a mission YAML file")
    dirs = [Path(d).resolve() for d in directories]
    try:
        real = Path(file).resolve(strict=True)
    except (OSError, RuntimeError):
        raise ConfigError(shown, "", "no such file") from None
    if not any(real.is_relative_to(d) for d in dirs):
        raise ConfigError(
            shown, "", f"not in a mission directory ({', '.join(map(str, dirs))}; parameter mission_dirs)"
        )
    if not real.is_file():
        raise ConfigError(shown, "", "not a regular file")
    return real
