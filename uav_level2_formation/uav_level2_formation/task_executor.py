"""Task library execution (local_mission_planning_agent, level 2; pure Python).

Turns the tasks of one vehicle's TaskAssignment, in order, into the order
sequence level 1 flies (VehicleCommand orders) and says when each task is
complete:

| task          | orders                                                     | complete when                      |
|---------------|------------------------------------------------------------|------------------------------------|
| track_target  | follow_guidance (the formation of its FormationSpec)       | never (until replaced)             |
| formation     | follow_guidance                                            | never                              |
| goto          | goto each route waypoint, the last one being the point     | within `arrive_radius` of the point|
| survey_area   | goto each route waypoint (transit, then the lanes)         | the last lane point is reached     |
| orbit_point   | goto along the route, then orbit the point                 | after `duration` s (0 = never)     |
| localize      | goto along the route, then orbit the target's last reported| never here: level 3 ends it when the|
|               | position at the task radius (sensors on the target)        | fused fix is good (a new plan)     |
| escort        | follow_guidance (level 2 formation on the escorted one)    | after `duration` s (0 = never)     |
| return        | rtl                                                        | within `arrive_radius` of home     |

A route waypoint is reached within `arrive_radius`, or once the vehicle has passed it within
`pass_radius`: crossed the line through the waypoint square to the leg (from the previous waypoint, or
from where the vehicle was when the task began), as ArduPilot's waypoint navigation does. A fixed wing's
goto ends on a loiter circle about the point (level 1: 1.5 x its minimum turn radius, about 60 m for a
zagi at 15 m/s), so it never comes within a 30 m `arrive_radius` of the point itself; going round the
circle it crosses that line within half a turn.

An empty assignment means hold. A re-plan that keeps the task in progress
first keeps its progress: the orbit / escort clock, and the route position
(the new route is followed from the waypoint the vehicle was heading for, if
the new route contains it; a route already flown stays flown). The executor is a small state machine fed
with the vehicle's position and the time; `step()` returns the order to give
(only when it changes) so the node re-issues nothing already acknowledged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

FOLLOW, GOTO, ORBIT, HOLD, RTL = "follow_guidance", "goto", "orbit", "hold", "rtl"
ROUTED = ("goto", "survey_area", "orbit_point", "localize")  # task types flown along their planned route
_SAME_POINT = 1.0  # m: two route points this close are the same waypoint (a re-plan resumes there)


@dataclass(frozen=True)
class TaskSpec:
    """The fields of a Task message the executor uses (ENU metres, seconds)."""

    task_id: str
    type: str
    route: tuple[tuple[float, float, float], ...] = ()
    point: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    radius: float = 0.0
    altitude: float = math.nan
    speed: float = math.nan
    duration: float = 0.0
    has_formation: bool = False


@dataclass(frozen=True)
class Order:
    order: str
    position: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    speed: float = math.nan
    radius: float = math.nan
    altitude: float = math.nan
    clockwise: bool = False


@dataclass
class TaskExecutor:
    arrive_radius: float = 30.0  # m: a waypoint counts as reached within this distance (horizontal)
    pass_radius: float = 120.0  # m: ... or once passed (across the line square to the leg) within this distance
    orbit_radius: float = 60.0  # m: orbit radius when the task gives none
    tasks: list[TaskSpec] = field(default_factory=list)
    index: int = 0  # current task
    waypoint: int = 0  # next route waypoint of the current task
    started: float | None = None  # when the current task began (its orbit / escort part)
    completed: list[str] = field(default_factory=list)
    _last: Order | None = None
    _leg_from: tuple[float, float] | None = None  # where the vehicle was when the task's first leg began

    def assign(self, tasks: list[TaskSpec]) -> None:
        """A new assignment replaces the old one; a task already completed is skipped, and the task in
        progress, if it is again the first one (a re-plan that kept it), keeps its progress."""
        cur, wp, started = self.current, self.waypoint, self.started
        self.tasks = [t for t in tasks if t.task_id not in self.completed]
        self.index, self._last = 0, None
        self.waypoint, self.started = 0, None
        self._leg_from = None
        new = self.tasks[0] if self.tasks else None
        if cur is None or new is None or new.task_id != cur.task_id or new.type != cur.type:
            return
        self.started = started
        if new.route == cur.route:
            self.waypoint = wp
        elif wp >= len(cur.route):  # the old route was flown to its end: so is the new one
            self.waypoint = len(new.route)
        else:  # resume at the waypoint the vehicle was heading for, if the new route has it
            nxt = cur.route[wp]
            self.waypoint = next((k for k, q in enumerate(new.route) if math.dist(q[:2], nxt[:2]) <= _SAME_POINT), 0)

    @property
    def current(self) -> TaskSpec | None:
        return self.tasks[self.index] if self.index < len(self.tasks) else None

    def progress(self, now: float) -> float:
        t = self.current
        if t is None:
            return 1.0 if self.tasks else 0.0
        if t.type in ("goto", "survey_area") and t.route:
            return min(1.0, self.waypoint / len(t.route))
        if t.duration > 0 and self.started is not None:
            return min(1.0, (now - self.started) / t.duration)
        return 0.0

    def _target(self, t: TaskSpec) -> Order:
        if t.type in ("track_target", "formation", "escort") or t.has_formation:
            return Order(FOLLOW)
        if t.type == "return":
            return Order(RTL)
        if self.waypoint < len(t.route) and t.type in ROUTED:
            return Order(GOTO, t.route[self.waypoint], t.speed, altitude=t.altitude)
        if t.type in ("orbit_point", "localize"):
            r = t.radius if t.radius > 0 else self.orbit_radius
            return Order(ORBIT, t.point, t.speed, r, t.altitude)
        if t.type == "goto":
            return Order(GOTO, t.point, t.speed, altitude=t.altitude)
        return Order(HOLD)

    def step(self, now: float, position: tuple[float, float] | None) -> tuple[Order | None, list[str]]:
        """(the order to give now if it changed, else None; task ids completed at this step)."""
        done: list[str] = []
        while (t := self.current) is not None:
            if position is not None and t.type in ROUTED:
                if self._leg_from is None:
                    self._leg_from = (position[0], position[1])
                while self.waypoint < len(t.route) and self._reached(position, t, self.waypoint):
                    self.waypoint += 1
            finished = False
            if t.type in ("goto", "survey_area"):
                end = t.route[-1] if t.route else t.point
                finished = self.waypoint >= len(t.route) and (
                    bool(t.route) or (position is not None and _near(position, end, self.arrive_radius))
                )
            elif t.type == "return":
                finished = (
                    position is not None and math.isfinite(t.point[0]) and _near(position, t.point, self.arrive_radius)
                )
            elif t.duration > 0:
                if self.started is None and (t.type != "orbit_point" or self.waypoint >= len(t.route)):
                    self.started = now
                finished = self.started is not None and now - self.started >= t.duration
            if not finished:
                break
            done.append(t.task_id)
            self.completed.append(t.task_id)
            self.index, self.waypoint, self.started = self.index + 1, 0, None
            self._leg_from = None
        order = self._target(self.current) if self.current is not None else Order(HOLD)
        if order == self._last:
            return None, done
        self._last = order
        return order, done

    def _reached(self, p: tuple[float, ...], t: TaskSpec, k: int) -> bool:
        """Waypoint k of t's route reached: within arrive_radius, or passed within pass_radius."""
        w = t.route[k]
        d = math.hypot(p[0] - w[0], p[1] - w[1])
        if d <= self.arrive_radius:
            return True
        if d > self.pass_radius:
            return False
        a = t.route[k - 1] if k > 0 else self._leg_from
        if a is None:
            return False
        ux, uy = w[0] - a[0], w[1] - a[1]
        if math.hypot(ux, uy) < _SAME_POINT:
            return False
        return (p[0] - w[0]) * ux + (p[1] - w[1]) * uy >= 0.0


def _near(p: tuple[float, ...], q: tuple[float, ...], r: float) -> bool:
    return math.hypot(p[0] - q[0], p[1] - q[1]) <= r
