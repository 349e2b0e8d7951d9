"""Missions: read and validate a mission YAML, and plan the spine's formation task.

Pure Python. The full task library, auction and A* come with the level-3 issue;
this module already owns the mission file format so that the node, the tests
and the commander share one reader.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from uav_level2_formation.laws.bearing_circular import gain_for_radius, min_turn_radius
from uav_team_common.config_reader import ConfigError, Reader, load_yaml

TASK_TYPES = ("track_target", "orbit_point")
FORMATION_LAWS = ("bearing_circular",)
G = 9.80665  # m/s^2


@dataclass(frozen=True)
class Target:
    id: str
    position: tuple[float, float, float]  # m, ENU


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
    target: str
    formation: FormationRequest


@dataclass(frozen=True)
class Mission:
    id: str
    file: str
    description: str
    vehicles: tuple[str, ...]
    targets: tuple[Target, ...]
    tasks: tuple[TaskRequest, ...]

    def target(self, target_id: str) -> Target:
        return next(t for t in self.targets if t.id == target_id)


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


def load_mission(file: str | Path) -> Mission:
    """Read and validate a mission YAML file. Raises ConfigError."""
    root = load_yaml(file)
    mid = root.str("mission_id")
    desc = root.str("description", "") if root.has("description") else ""
    vehicles = root.str_list("vehicles")
    if not vehicles:
        raise root.error("vehicles", "expected at least one vehicle id")
    if len(set(vehicles)) != len(vehicles):
        raise root.error("vehicles", f"duplicate vehicle ids in {vehicles}")
    targets = []
    for t in root.sections("targets", []):
        targets.append(Target(t.str("id"), t.vector("position", 3, unit="m ENU")))
        t.done()
    target_ids = {t.id for t in targets}
    tasks = []
    for t in root.sections("tasks", min_len=1):
        tid = t.str("id")
        ttype = t.str("type", choices=TASK_TYPES)
        target = t.str("target")
        if target not in target_ids:
            raise t.error("target", f"unknown target {target!r} (mission targets: {sorted(target_ids)})")
        formation = _formation(t.section("formation"))
        t.done()
        tasks.append(TaskRequest(tid, ttype, target, formation))
    root.done()
    return Mission(mid, str(file), desc, tuple(vehicles), tuple(targets), tuple(tasks))


def plan_formation_task(mission: Mission, task: TaskRequest, members: tuple[str, ...]) -> list[VehicleTask]:
    """Assign one formation task to every member (the spine's plan: no auction yet)."""
    f = task.formation
    k = gain_for_radius(f.airspeed, f.radius)
    plan = FormationPlan(
        law=f.law,
        formation_id=f"{mission.id}/{task.id}",
        members=members,
        target_id=task.target,
        center=mission.target(task.target).position,
        k=k,
        rho=f.rho,
        omega_max=G * math.tan(math.radians(f.max_bank_deg)) / f.airspeed,
        altitude=f.altitude,
        airspeed=f.airspeed,
        radius=f.radius,
    )
    return [VehicleTask(v, task.id, task.type, task.target, plan) for v in members]


__all__ = ["ConfigError", "Mission", "VehicleTask", "FormationPlan", "load_mission", "plan_formation_task"]
