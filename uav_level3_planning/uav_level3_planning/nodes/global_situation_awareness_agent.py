"""global_situation_awareness_agent (/team): the world model - team status, targets, threats, zones.

Subscribes  /team/plan (who flies what), /team/tracks (TrackArray: fused targets),
            and for every vehicle of `vehicles` and of the plan: /<id>/state,
            /<id>/autopilot/status (model, armed, link), /<id>/mission/status,
            /<id>/fdi/faults (a vehicle with an active fault that took it out is
            not available), /<id>/local/situation (LocalSituation: obstacles and
            threats tracked on board)
Publishes   /team/situation (SituationPicture) at `rate`: every vehicle's summary,
            the targets with their position predicted `prediction_horizon` s ahead
            (constant velocity), the threats, and the mission's zones
            (`mission_file`, optional)
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Point
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.mission import ConfigError, load_mission
from uav_team_common import validate as V
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.msg import (
    AutopilotStatus,
    FaultReport,
    LocalSituation,
    SituationPicture,
    TaskStatus,
    TeamPlan,
    Track,
    TrackArray,
    VehicleState,
    VehicleSummary,
    Zone,
)

PARAMS = (
    Param("vehicles", [""], "Vehicles to follow besides those of the plan"),
    Param("mission_file", "", "Mission YAML whose zones and vehicle capabilities enter the picture (optional)"),
    Param("rate", 1.0, "Rate of /team/situation", "Hz", 0.05, 50.0),
    Param("prediction_horizon", 10.0, "Target motion prediction horizon", "s", 0.0, 3600.0),
    Param("stale_after", 3.0, "A vehicle without state for this long is reported STALE", "s", 0.1, 600.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "prediction_horizon", "stale_after")
# diagnostic_msgs/DiagnosticStatus levels (VehicleSummary.health is a uint8; rclpy gives the constants as bytes)
OK, WARN, ERROR, STALE = 0, 1, 2, 3
KINDS = {"no_fly": Zone.KIND_NO_FLY, "hazard": Zone.KIND_HAZARD, "building": Zone.KIND_BUILDING}


def predict(track: Track, t_now: float, horizon: float) -> Point:
    """Constant-velocity prediction of a track to t_now + horizon."""
    dt = max(0.0, t_now - stamp_to_s(track.header.stamp)) + horizon
    p, v = track.position, track.velocity
    vx, vy, vz = (c if math.isfinite(c) else 0.0 for c in (v.x, v.y, v.z))
    return Point(x=p.x + vx * dt, y=p.y + vy * dt, z=p.z + vz * dt)


class GlobalSituationAwarenessAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("global_situation_awareness_agent", namespace=namespace)
        p = declare(self, PARAMS, live=LIVE)
        self.horizon, self.stale_after = p["prediction_horizon"], p["stale_after"]
        self.mission = None
        if p["mission_file"]:
            try:
                self.mission = load_mission(p["mission_file"])
            except (ConfigError, OSError) as e:
                raise AgentConfigError(str(e)) from e
        self.states: dict[str, VehicleState] = {}
        self.ap: dict[str, AutopilotStatus] = {}
        self.tasks: dict[str, str] = {}
        self.faults: dict[str, dict[int, FaultReport]] = {}
        self.threats: dict[str, Track] = {}
        self.targets: list[Track] = []
        self.watched: set[str] = set()
        self.pub = self.create_publisher(SituationPicture, names.TEAM_SITUATION, names.COMMAND_QOS)
        self.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)
        self.create_subscription(TrackArray, names.TEAM_TRACKS, self._on_tracks, names.COMMAND_QOS)
        self._watch([v for v in p["vehicles"] if v] + (list(self.mission.vehicles) if self.mission else []))
        self._rate_timer = self.create_timer(1.0 / p["rate"], self._publish)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._rate_timer, v),
                "prediction_horizon": lambda v: setattr(self, "horizon", v),
                "stale_after": lambda v: setattr(self, "stale_after", v),
            },
        )

    def _watch(self, vehicles) -> None:
        subs = (
            (VehicleState, names.STATE, self._on_state, names.SENSOR_QOS),
            (AutopilotStatus, names.AUTOPILOT_STATUS, self._on_ap, names.COMMAND_QOS),
            (TaskStatus, names.MISSION_STATUS, self._on_task, names.COMMAND_QOS),
            (FaultReport, names.FDI_FAULTS, self._on_fault, names.EVENT_QOS),
            (LocalSituation, names.LOCAL_SITUATION, self._on_local, names.COMMAND_QOS),
        )
        for v in set(V.valid_ids(vehicles)) - self.watched:  # an empty or hostile id from a plan: left out
            self.watched.add(v)
            for typ, topic, cb, qos in subs:
                self.create_subscription(typ, names.vehicle_topic(v, topic), cb, qos)
        V.guard_node(self)  # the new subscriptions behind the input checks too

    def _on_plan(self, plan: TeamPlan) -> None:
        self._watch(a.vehicle_id for a in plan.assignments)
        if plan.state in (TeamPlan.STATE_APPROVED, TeamPlan.STATE_EXECUTING):
            self.tasks = {a.vehicle_id: (a.tasks[0].task_id if a.tasks else "") for a in plan.assignments}

    def _on_tracks(self, m: TrackArray) -> None:
        self.targets = list(m.tracks)

    def _on_state(self, m: VehicleState) -> None:
        self.states[m.vehicle_id] = m

    def _on_ap(self, m: AutopilotStatus) -> None:
        self.ap[m.vehicle_id] = m

    def _on_task(self, m: TaskStatus) -> None:
        self.tasks[m.vehicle_id] = m.task_id

    def _on_fault(self, m: FaultReport) -> None:
        f = self.faults.setdefault(m.vehicle_id, {})
        if m.active:
            f[m.fault] = m
        else:
            f.pop(m.fault, None)

    def _on_local(self, m: LocalSituation) -> None:
        for ob in m.tracks:
            if not ob.track_id:
                continue
            t = Track(track_id=f"{m.vehicle_id}/{ob.track_id}", object_class=ob.object_class, sources=[m.vehicle_id])
            t.header = m.header
            t.position, t.velocity = ob.position, ob.velocity
            t.position_covariance[0], t.position_covariance[1] = ob.covariance[0], ob.covariance[1]
            t.position_covariance[3], t.position_covariance[4] = ob.covariance[4], ob.covariance[5]
            self.threats[t.track_id] = t

    def _summary(self, v: str, now: float) -> VehicleSummary:
        s = VehicleSummary(vehicle_id=v, task_id=self.tasks.get(v, ""), endurance_remaining=math.nan)
        info = self.mission.info(v) if self.mission and v in self.mission.vehicles else None
        if info is not None:
            s.capabilities = sorted(info.capabilities)
            s.vehicle_model = info.model
        ap = self.ap.get(v)
        if ap is not None:
            s.vehicle_model = ap.vehicle_model or s.vehicle_model
        st = self.states.get(v)
        faults = self.faults.get(v, {})
        out = any(f.replan_requested for f in faults.values())
        if st is None or now - stamp_to_s(st.header.stamp) > self.stale_after:
            s.health = STALE
        elif out:
            s.health = ERROR
        elif faults or (ap is not None and not ap.link_ok):
            s.health = WARN
        else:
            s.health = OK
        s.available = s.health in (OK, WARN) and not out
        if st is not None:
            s.position, s.yaw = st.pose.position, st.yaw
            s.velocity = st.twist.linear
        return s

    def _publish(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        m = SituationPicture(prediction_horizon=float(self.horizon))
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = "map"
        m.vehicles = [self._summary(v, now) for v in sorted(self.watched)]
        m.targets = self.targets
        m.predicted_target_positions = [predict(t, now, self.horizon) for t in self.targets]
        m.threats = [t for t in self.threats.values() if now - stamp_to_s(t.header.stamp) <= self.stale_after]
        if self.mission is not None:
            for z in self.mission.zones:
                zone = Zone(zone_id=z.id, kind=KINDS[z.kind], radius=float(z.radius), floor=z.floor, ceiling=z.ceiling)
                zone.hazard_cost = z.hazard_cost
                zone.polygon = [Point(x=x, y=y, z=z.floor) for x, y in z.polygon]
                zone.center = Point(x=z.center[0], y=z.center[1], z=z.floor)
                m.zones.append(zone)
        self.pub.publish(m)


def main(args=None) -> int:
    return run_agent(GlobalSituationAwarenessAgent, args)
