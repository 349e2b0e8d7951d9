"""What the commander's web console shows, as plain data (no rclpy, no HTTP).

The console node feeds `ConsoleModel` with what arrives on the team's topics
(converted to plain values) and with the commander's own actions; the page
polls `snapshot()` as JSON. The model decides:

- which plan is the *proposed* one (the latest revision in state PROPOSED,
  until it is approved, rejected or superseded) and which is *current* (the
  latest APPROVED / EXECUTING / COMPLETED / ABORTED revision), so the page
  shows the proposal as a table beside the plan in force;
- the *timeline*: one event per change - plan proposed / approved / rejected /
  executing / completed / aborted, a task started / completed / failed, a
  fault raised or cleared, a QoS alert or a recommendation appearing, the
  commander's submissions, decisions, comments and aborts; newest last,
  bounded to `max_events`;
- the live picture: vehicles (position, heading, speed, age), tracks, zones,
  targets and the execution progress of the ExecuteMission goal.

Times are the team's clock (`t`, s, simulated under a simulator) plus the wall
clock (`wall`, s since the epoch) for the human.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

PLAN_STATES = ("proposed", "approved", "rejected", "executing", "completed", "aborted")
TASK_STATES = ("pending", "active", "completed", "failed", "aborted", "replaced")


@dataclass(frozen=True)
class TaskRow:
    """One row of a plan table."""

    vehicle: str
    task_id: str
    type: str
    where: str
    detail: str
    route: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class PlanView:
    plan_id: str
    revision: int
    state: str  # PLAN_STATES
    reason: str
    total_cost: float
    rows: tuple[TaskRow, ...]


@dataclass
class Event:
    t: float
    wall: float
    kind: str  # plan | task | fault | qos | advice | commander | error
    text: str
    level: str = "info"  # info | warn | error


@dataclass
class VehicleLive:
    vehicle_id: str
    x: float
    y: float
    z: float
    yaw: float
    speed: float
    t: float
    gps_valid: bool = True


@dataclass
class ConsoleModel:
    max_events: int = 500
    stale_after: float = 3.0  # s of team time without a state: the vehicle is shown stale
    events: deque = field(default_factory=deque)
    vehicles: dict[str, VehicleLive] = field(default_factory=dict)
    proposed: PlanView | None = None
    current: PlanView | None = None
    tasks: dict[str, dict[str, Any]] = field(default_factory=dict)  # vehicle -> latest task status
    faults: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)  # (vehicle, fault) -> active fault
    alerts: tuple[str, ...] = ()
    advice: tuple[str, ...] = ()
    zones: list[dict[str, Any]] = field(default_factory=list)
    targets: list[dict[str, Any]] = field(default_factory=list)
    tracks: list[dict[str, Any]] = field(default_factory=list)
    progress: dict[str, Any] = field(default_factory=dict)  # ExecuteMission feedback / result
    mission_file: str = ""
    now: float = 0.0  # latest team time seen

    def __post_init__(self) -> None:
        if self.max_events < 1:
            raise ValueError(f"max_events must be >= 1, got {self.max_events}")
        self._lock = threading.Lock()
        self._plan_seen: set[tuple[str, int, str]] = set()

    # -- events -----------------------------------------------------------------------------------------
    def _event(self, t: float, wall: float, kind: str, text: str, level: str = "info") -> None:
        self.events.append(Event(t, wall, kind, text, level))
        while len(self.events) > self.max_events:
            self.events.popleft()

    def note(self, t: float, wall: float, text: str, kind: str = "commander", level: str = "info") -> None:
        """A commander action or a console message, onto the timeline."""
        with self._lock:
            self._event(t, wall, kind, text, level)

    # -- inputs -----------------------------------------------------------------------------------------
    def on_state(self, v: VehicleLive) -> bool:
        """A vehicle's estimate; False (ignored) when not finite."""
        if not all(math.isfinite(c) for c in (v.x, v.y, v.z, v.yaw, v.t)) or not v.vehicle_id:
            return False
        with self._lock:
            self.vehicles[v.vehicle_id] = v
            self.now = max(self.now, v.t)
        return True

    def on_plan(self, plan: PlanView, t: float, wall: float) -> None:
        if plan.state not in PLAN_STATES:
            raise ValueError(f"unknown plan state {plan.state!r}")
        with self._lock:
            key = (plan.plan_id, plan.revision, plan.state)
            if key in self._plan_seen:
                return  # the same message again (a latched re-delivery)
            self._plan_seen.add(key)
            if plan.state == "proposed":
                self.proposed = plan
            else:
                if self.proposed and (self.proposed.plan_id, self.proposed.revision) == (plan.plan_id, plan.revision):
                    self.proposed = None  # decided
                elif self.proposed and self.proposed.plan_id != plan.plan_id:
                    self.proposed = None  # another mission
                if plan.state != "rejected":
                    self.current = plan
            who = ", ".join(sorted({f"{r.vehicle}: {r.task_id}" for r in plan.rows})) or "no task"
            level = {"rejected": "warn", "aborted": "warn"}.get(plan.state, "info")
            reason = f" ({plan.reason})" if plan.reason else ""
            self._event(t, wall, "plan", f"plan {plan.plan_id} r{plan.revision} {plan.state}{reason}: {who}", level)

    def on_task_status(self, vehicle: str, task_id: str, state: str, progress: float, order: str, message: str,
                       t: float, wall: float) -> None:  # fmt: skip
        with self._lock:
            old = self.tasks.get(vehicle)
            self.tasks[vehicle] = {"task_id": task_id, "state": state, "progress": progress if math.isfinite(progress) else 0.0,
                                   "order": order, "message": message}  # fmt: skip
            if old is None or (old["task_id"], old["state"]) != (task_id, state):
                if task_id or old is not None:
                    level = "error" if state == "failed" else "info"
                    self._event(t, wall, "task", f"{vehicle}: task '{task_id or '-'}' {state} ({order or '-'})", level)

    def on_fault(self, vehicle: str, fault: str, active: bool, severity: str, description: str,
                 t: float, wall: float) -> None:  # fmt: skip
        with self._lock:
            key = (vehicle, fault)
            was = key in self.faults
            if active:
                self.faults[key] = {"vehicle": vehicle, "fault": fault, "severity": severity, "description": description,
                                    "since": t}  # fmt: skip
                if not was:
                    self._event(t, wall, "fault", f"FAULT {vehicle}: {fault} ({severity}) - {description}", "error")
            elif was:
                del self.faults[key]
                self._event(t, wall, "fault", f"{vehicle}: {fault} cleared", "info")

    def on_alerts(self, alerts: list[str], t: float, wall: float) -> None:
        with self._lock:
            new = tuple(a for a in alerts if a)
            for a in new:
                if a not in self.alerts:
                    self._event(t, wall, "qos", f"QoS alert: {a}", "warn")
            self.alerts = new

    def on_advice(self, recommendations: list[str], t: float, wall: float) -> None:
        with self._lock:
            new = tuple(r for r in recommendations if r)
            for r in new:
                if r not in self.advice:
                    self._event(t, wall, "advice", f"advice: {r}", "warn")
            self.advice = new

    def on_progress(self, **fields: Any) -> None:
        with self._lock:
            self.progress = dict(fields)

    def set_world(self, zones=None, targets=None, tracks=None) -> None:
        with self._lock:
            if zones is not None:
                self.zones = list(zones)
            if targets is not None:
                self.targets = list(targets)
            if tracks is not None:
                self.tracks = list(tracks)

    # -- output -----------------------------------------------------------------------------------------
    def snapshot(self, since: int = 0) -> dict[str, Any]:
        """Everything the page shows, JSON-ready (non-finite numbers as None)."""
        with self._lock:
            events = list(self.events)
            first = max(0, len(events) - self.max_events)
            out = {
                "now": self.now,
                "vehicles": [
                    {**asdict(v), "stale": self.now - v.t > self.stale_after} for _, v in sorted(self.vehicles.items())
                ],
                "proposed": _plan_json(self.proposed),
                "current": _plan_json(self.current),
                "tasks": dict(sorted(self.tasks.items())),
                "faults": [f for _, f in sorted(self.faults.items())],
                "alerts": list(self.alerts),
                "advice": list(self.advice),
                "zones": self.zones,
                "targets": self.targets,
                "tracks": self.tracks,
                "progress": self.progress,
                "mission_file": self.mission_file,
                "events": [asdict(e) for e in events[first:]],
            }
        return _finite_json(out)


def _plan_json(p: PlanView | None) -> dict[str, Any] | None:
    if p is None:
        return None
    d = asdict(p)
    d["rows"] = [asdict(r) for r in p.rows]
    return d


def _finite_json(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_json(v) for v in x]
    return x
