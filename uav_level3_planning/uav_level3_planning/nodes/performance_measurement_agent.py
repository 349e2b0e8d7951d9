"""performance_measurement_agent (/team): formation error, convergence, separation, collisions, coverage, tasks.

Subscribes  /team/plan (TeamPlan: the approved plan says which formation and surveys
            are flown), /<id>/state (VehicleState) and /<id>/mission/status
            (TaskStatus) of every vehicle of `vehicles` (and of every plan),
            /team/tracks (TrackArray: a formation about a tracked target follows
            its fused position)
Publishes   /team/performance (TeamPerformance) at `rate`, with recommendations
            for the commander

Measurement core: uav_level3_planning/core/performance.py.
"""

from __future__ import annotations

import math

from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.performance import PerformanceConfig, PerformanceTracker
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import run_agent
from uav_team_msgs.msg import TaskStatus, TeamPerformance, TeamPlan, TrackArray, VehicleState

_D = PerformanceConfig()
PARAMS = (
    Param("vehicles", [""], "Vehicles to measure besides those of the plan"),
    Param("rate", 1.0, "Rate of /team/performance", "Hz", 0.05, 50.0),
    Param("radius_tol", _D.radius_tol, "Relative radius tolerance of a converged circular formation", "", 1e-4, 1.0),
    Param("gap_tol_deg", _D.gap_tol_deg, "Gap tolerance of a converged circular formation", "deg", 0.01, 180.0),
    Param("hold", _D.hold, "Time the tolerances must hold to call a formation converged", "s", 0.0, 3600.0),
    Param("collision_distance", _D.collision_distance, "Separation that counts as a collision", "m", 0.01, 100.0),
    Param("safety_distance", _D.safety_distance, "Separation below which the commander is warned", "m", 0.01, 1e4),
    Param("converge_deadline", _D.converge_deadline, "Warn if a formation has not converged by then", "s", 1.0, 1e5),
    Param("coverage_stall", _D.coverage_stall, "Warn if a flown survey gains no coverage for this long", "s", 1.0, 1e5),
    Param("swath", 40.0, "Sensor swath of a surveying vehicle", "m", 0.1, 1e4),
    Param("state_timeout", 3.0, "A vehicle whose state is older than this is left out", "s", 0.1, 600.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "swath", "state_timeout")


class PerformanceMeasurementAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("performance_measurement_agent", namespace=namespace)
        p = declare(self, PARAMS, live=LIVE)
        cfg = PerformanceConfig(
            radius_tol=p["radius_tol"], gap_tol_deg=p["gap_tol_deg"], hold=max(p["hold"], 1e-9),
            collision_distance=p["collision_distance"], safety_distance=p["safety_distance"],
            converge_deadline=p["converge_deadline"], coverage_stall=p["coverage_stall"],
        )  # fmt: skip
        self.tracker = PerformanceTracker(cfg)
        self.swath = p["swath"]
        self.state_timeout = p["state_timeout"]
        self.positions: dict[str, tuple[float, float, float, float]] = {}  # id -> (t, x, y, z)
        self.status: dict[str, TaskStatus] = {}
        self.tasks: set[str] = set()
        self.tracks: dict[str, tuple[float, float]] = {}
        self.target_of_formation = ""
        self.watched: set[str] = set()
        self.pub = self.create_publisher(TeamPerformance, names.TEAM_PERFORMANCE, names.COMMAND_QOS)
        self.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)
        self.create_subscription(TrackArray, names.TEAM_TRACKS, self._on_tracks, names.COMMAND_QOS)
        self._watch(v for v in p["vehicles"] if v)
        self._rate_timer = self.create_timer(1.0 / p["rate"], self._publish)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._rate_timer, v),
                "swath": lambda v: setattr(self, "swath", v),
                "state_timeout": lambda v: setattr(self, "state_timeout", v),
            },
        )

    def _watch(self, vehicles) -> None:
        for v in set(vehicles) - self.watched:
            self.watched.add(v)
            self.create_subscription(
                VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
            )
            self.create_subscription(
                TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), self._on_status, names.COMMAND_QOS
            )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_plan(self, plan: TeamPlan) -> None:
        if plan.state not in (TeamPlan.STATE_APPROVED, TeamPlan.STATE_EXECUTING):
            return
        self._watch(a.vehicle_id for a in plan.assignments)
        self.tasks = {t.task_id for a in plan.assignments for t in a.tasks}
        formation = next((t for a in plan.assignments for t in a.tasks if t.formation.law == "bearing_circular"), None)
        if formation is None:
            self.tracker.clear_formation()
        else:
            f = formation.formation
            radius = formation.radius if formation.radius > 0 else math.nan
            self.target_of_formation = f.target_id
            self.tracker.set_formation(f.formation_id, list(f.members), (f.center.x, f.center.y), radius, self._now())
        for a in plan.assignments:
            for t in a.tasks:
                if t.type == "survey_area" and len(t.area) >= 3:
                    self.tracker.set_survey(t.task_id, a.vehicle_id, [(q.x, q.y) for q in t.area], self.swath)

    def _on_tracks(self, m: TrackArray) -> None:
        for tr in m.tracks:
            p = tr.position
            if math.isfinite(p.x) and math.isfinite(p.y):
                self.tracks[tr.track_id] = (p.x, p.y)

    def _on_state(self, m: VehicleState) -> None:
        q = m.pose.position
        if all(math.isfinite(c) for c in (q.x, q.y, q.z)):
            self.positions[m.vehicle_id] = (stamp_to_s(m.header.stamp), q.x, q.y, q.z)

    def _on_status(self, m: TaskStatus) -> None:
        self.status[m.vehicle_id] = m

    def _publish(self) -> None:
        now = self._now()
        fresh = {v: (x, y, z) for v, (t, x, y, z) in self.positions.items() if now - t <= self.state_timeout}
        f = self.tracker.formation
        if f is not None and self.target_of_formation in self.tracks:
            f.center = self.tracks[self.target_of_formation]
        s = self.tracker.update(now, fresh)
        m = TeamPerformance(
            formation_id=s.formation_id, formation_error=s.formation_error, radius_mean=s.radius_mean,
            radius_predicted=s.radius_predicted, max_gap_error=s.max_gap_error, convergence_time=s.convergence_time,
            converged=s.converged, min_separation=s.min_separation if math.isfinite(s.min_separation) else math.nan,
            current_min_separation=s.current_min_separation if math.isfinite(s.current_min_separation) else math.nan,
            min_separation_pair=list(s.min_separation_pair), collisions=s.collisions,
            coverage=s.coverage, recommendations=list(s.recommendations),
        )  # fmt: skip
        m.header.stamp = self.get_clock().now().to_msg()
        done = {st.task_id for st in self.status.values() if st.state == TaskStatus.STATE_COMPLETED}
        m.tasks_total = len(self.tasks)
        m.tasks_completed = len(done & self.tasks)
        self.pub.publish(m)
        for r in s.recommendations:
            self.get_logger().warn(r, throttle_duration_sec=30.0)


def main(args=None) -> int:
    return run_agent(PerformanceMeasurementAgent, args)
