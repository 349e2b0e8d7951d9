"""view_agent (level 3, /team): the team's live view for RViz and Foxglove - TF and /team/markers.

    ros2 run uav_level3_planning view_agent --ros-args -p use_sim_time:=true \
        -p mission_file:=uav_level3_planning/missions/recon5.yaml

Subscribes  /<id>/state (VehicleState) of every vehicle of `vehicles`, of the plan,
            and - with `discover` - of every `/<id>/state` topic in the graph;
            /team/plan (TeamPlan: routes, formation rings), /team/tracks
            (TrackArray: fused tracks), /team/situation (SituationPicture: zones,
            when global situation awareness knows the mission)
Publishes   /tf (tf2_msgs/TFMessage) at `tf_rate`: map -> <id>/base_link for every
            vehicle, from its latest estimate (the state's stamp, the state's pose:
            ENU map, FLU body, REP 103/105);
            /team/markers (visualization_msgs/MarkerArray) at `marker_rate`:
            vehicles, tracks, routes, zones, buildings, targets, the formation ring
            (core/markers.py), with DELETE for markers that are gone
Why TF here and not in each sensing agent: no agent of the stack consumes TF (they
all use VehicleState), so the view is its only user; one rate-limited /tf writer
for the team costs one DDS writer instead of N at 50 Hz each, and a view runs
only where someone looks. The transforms are the vehicles' own estimates (what
sensing publishes), so TF shows what the team believes, as a ground station
does (docs/live_view.md).
"""

from __future__ import annotations

import math
import re

from geometry_msgs.msg import Point, TransformStamped
from rclpy.node import Node
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.markers import (
    MarkerBook,
    Mk,
    RingView,
    RouteView,
    SceneConfig,
    TargetView,
    TrackView,
    VehicleView,
    ZoneView,
    build_scene,
    ring_center,
)
from uav_level3_planning.core.mission import ConfigError, Mission, load_mission
from uav_team_common.names import TEAM_MARKERS
from uav_team_common.params import Param, declare
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.msg import SituationPicture, TeamPlan, TrackArray, VehicleState, Zone

try:  # tf2_msgs: from ROS 2 (apt), or the workspace's vendor/tf2_msgs in the pip-wheel environment
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - the workspace always builds it where ROS has none
    TFMessage = None

TF_TOPIC = "/tf"
PARAMS = (
    Param("vehicles", [""], "Vehicles to show besides those of the plan and those discovered"),
    Param("discover", True, "Also show every vehicle whose /<id>/state topic appears in the graph"),
    Param("mission_file", "", "Mission YAML whose zones, buildings and targets are drawn (optional)"),
    Param("map_frame", "map", "Fixed frame of TF and the markers (ENU, REP 105)"),
    Param("tf_rate", 10.0, "Rate of /tf (map -> <id>/base_link); 0 = no TF", "Hz", 0.0, 100.0),
    Param("marker_rate", 2.0, "Rate of /team/markers", "Hz", 0.1, 20.0),
    Param(
        "stale_after", 2.0, "A vehicle without state for this long is drawn grey (and its TF not sent)", "s", 0.1, 600.0
    ),
    Param(
        "vehicle_size", 6.0, "Length of the vehicle marker (exaggerated to show at district scale)", "m", 0.1, 1000.0
    ),
    Param("line_width", 1.5, "Width of routes, zone outlines and rings", "m", 0.01, 100.0),
)
_STATE_TOPIC = re.compile(r"^/([A-Za-z][A-Za-z0-9_]*)/state$")
_KIND = {Zone.KIND_NO_FLY: "no_fly", Zone.KIND_HAZARD: "hazard", Zone.KIND_BUILDING: "building"}


def zones_of_mission(m: Mission) -> list[ZoneView]:
    return [ZoneView(z.id, z.kind, tuple(z.polygon), tuple(z.center), z.radius, z.floor, min(z.ceiling, 1e3))
            for z in m.zones]  # fmt: skip


def to_marker(m: Mk, frame: str, stamp) -> Marker:
    out = Marker(ns=m.ns, id=m.id, type=m.type, action=Marker.ADD, text=m.text)
    out.header.frame_id, out.header.stamp = frame, stamp
    out.pose.position.x, out.pose.position.y, out.pose.position.z = (float(c) for c in m.position)
    out.pose.orientation.z, out.pose.orientation.w = math.sin(m.yaw / 2), math.cos(m.yaw / 2)
    out.scale.x, out.scale.y, out.scale.z = (float(c) for c in m.scale)
    out.color = ColorRGBA(r=m.color[0], g=m.color[1], b=m.color[2], a=m.color[3])
    out.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in m.points]
    out.frame_locked = False
    return out


class ViewAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("view_agent", namespace=namespace)
        p = declare(self, PARAMS)
        self.frame = p["map_frame"].strip()
        if not self.frame:
            raise AgentConfigError("parameter map_frame: must not be empty")
        self.cfg = SceneConfig(vehicle_size=p["vehicle_size"], stale_after=p["stale_after"], line_width=p["line_width"])
        self.cfg.validate()
        self.discover = p["discover"]
        self.mission_zones: list[ZoneView] = []
        self.mission_targets: list[TargetView] = []
        if p["mission_file"]:
            try:
                mission = load_mission(p["mission_file"])
            except (ConfigError, OSError) as e:
                raise AgentConfigError(str(e)) from e
            self.mission_zones = zones_of_mission(mission)
            self.mission_targets = [TargetView(t.id, t.position[0], t.position[1]) for t in mission.targets]
        self.states: dict[str, VehicleState] = {}
        self.plan: TeamPlan | None = None
        self.tracks: list[TrackView] = []
        self.situation_zones: list[ZoneView] = []
        self.colors: dict[str, int] = {}
        self.book = MarkerBook()
        self.watched: set[str] = set()
        self.rejected = 0
        self.pub_markers = self.create_publisher(MarkerArray, TEAM_MARKERS, names.COMMAND_QOS)
        self.pub_tf = None
        if p["tf_rate"] > 0:
            if TFMessage is None:
                raise AgentConfigError(
                    "tf_rate > 0 but tf2_msgs is not installed (see docs/live_view.md); set tf_rate:=0.0"
                )
            self.pub_tf = self.create_publisher(TFMessage, TF_TOPIC, 100)
            self.create_timer(1.0 / p["tf_rate"], self._publish_tf)
        self.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)
        self.create_subscription(TrackArray, names.TEAM_TRACKS, self._on_tracks, names.COMMAND_QOS)
        self.create_subscription(SituationPicture, names.TEAM_SITUATION, self._on_situation, names.COMMAND_QOS)
        self._watch(v for v in p["vehicles"] if v)
        self.create_timer(1.0 / p["marker_rate"], self._publish_markers)
        if self.discover:
            self.create_timer(2.0, self._discover)
            self._discover()
        self.get_logger().info(
            f"view: /tf at {p['tf_rate']:g} Hz, {TEAM_MARKERS} at {p['marker_rate']:g} Hz in frame '{self.frame}'"
            f"{', discovering vehicles' if self.discover else ''}"
        )

    # -- inputs ---------------------------------------------------------------------------------------
    def _watch(self, vehicles) -> None:
        for v in set(vehicles) - self.watched:
            self.watched.add(v)
            self.create_subscription(
                VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
            )
            self.get_logger().info(f"showing vehicle {v}")

    def _discover(self) -> None:
        found = []
        for topic, types in self.get_topic_names_and_types():
            m = _STATE_TOPIC.match(topic)
            if m and "uav_team_msgs/msg/VehicleState" in types:
                found.append(m.group(1))
        self._watch(found)

    def _on_state(self, m: VehicleState) -> None:
        p = m.pose.position
        q = m.pose.orientation
        if not all(math.isfinite(c) for c in (p.x, p.y, p.z, q.x, q.y, q.z, q.w)) or not m.vehicle_id:
            self.rejected += 1
            self.get_logger().warn(f"ignored a state without a finite pose or id ({self.rejected} so far)",
                                   throttle_duration_sec=5.0)  # fmt: skip
            return
        self.states[m.vehicle_id] = m

    def _on_plan(self, m: TeamPlan) -> None:
        self.plan = m
        self._watch(a.vehicle_id for a in m.assignments if a.vehicle_id)

    def _on_tracks(self, m: TrackArray) -> None:
        out = []
        for t in m.tracks:
            c = t.position_covariance
            sigma = math.sqrt(max(c[0] + c[4], 0.0) / 2) if math.isfinite(c[0] + c[4]) else math.nan
            out.append(TrackView(t.track_id, t.position.x, t.position.y, t.position.z, sigma, len(t.sources)))
        self.tracks = out

    def _on_situation(self, m: SituationPicture) -> None:
        self.situation_zones = [
            ZoneView(z.zone_id, _KIND.get(z.kind, "hazard"), tuple((q.x, q.y) for q in z.polygon),
                     (z.center.x, z.center.y), z.radius, z.floor, min(z.ceiling, 1e3))
            for z in m.zones
        ]  # fmt: skip

    # -- outputs --------------------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_tf(self) -> None:
        now = self._now()
        tf = TFMessage()
        for vid, s in sorted(self.states.items()):
            if now - stamp_to_s(s.header.stamp) > self.cfg.stale_after:
                continue  # a stale estimate is not re-sent as if it were current
            t = TransformStamped()
            t.header.stamp = s.header.stamp
            t.header.frame_id = self.frame
            t.child_frame_id = f"{vid}/base_link"
            p = s.pose.position
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = p.x, p.y, p.z
            t.transform.rotation = s.pose.orientation
            tf.transforms.append(t)
        if tf.transforms:
            self.pub_tf.publish(tf)

    def _scene_inputs(self):
        routes, rings, targets = [], [], list(self.mission_targets)
        plan = self.plan
        if plan is not None and plan.state in (
            TeamPlan.STATE_PROPOSED,
            TeamPlan.STATE_APPROVED,
            TeamPlan.STATE_EXECUTING,
        ):
            seen_rings = set()
            for a in plan.assignments:
                for t in a.tasks:
                    pts = tuple((q.x, q.y, q.z) for q in t.route)
                    if len(pts) >= 2:
                        routes.append(RouteView(a.vehicle_id, t.task_id, pts))
                    f = t.formation
                    if f.law == "bearing_circular" and t.radius > 0 and t.task_id not in seen_rings:
                        seen_rings.add(t.task_id)
                        planned = (f.center.x, f.center.y) if f.has_center else (t.point.x, t.point.y)
                        center = ring_center(planned, t.target_id, self.tracks)
                        alt = f.altitude if math.isfinite(f.altitude) else 0.0
                        rings.append(RingView(f.formation_id or t.task_id, t.target_id, center, t.radius, alt))
        zones = {z.zone_id: z for z in self.mission_zones}
        zones.update({z.zone_id: z for z in self.situation_zones})
        return routes, list(zones.values()), targets, rings

    def _publish_markers(self) -> None:
        now = self._now()
        vehicles = []
        for vid, s in sorted(self.states.items()):
            p = s.pose.position
            vehicles.append(
                VehicleView(vid, p.x, p.y, p.z, s.yaw, s.groundspeed, s.gps_valid, stamp_to_s(s.header.stamp))
            )
        routes, zones, targets, rings = self._scene_inputs()
        scene = build_scene(now, vehicles, self.tracks, routes, zones, targets, rings, self.colors, self.cfg)
        marks, gone = self.book.assign(scene)
        stamp = self.get_clock().now().to_msg()
        out = MarkerArray()
        for ns, mid in gone:
            d = Marker(ns=ns, id=mid, action=Marker.DELETE)
            d.header.frame_id, d.header.stamp = self.frame, stamp
            out.markers.append(d)
        out.markers += [to_marker(m, self.frame, stamp) for m in marks]
        self.pub_markers.publish(out)


def main(args=None) -> int:
    return run_agent(ViewAgent, args)
