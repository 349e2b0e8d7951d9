"""knowledge_fusion_agent (/team): bearings from every vehicle -> fused target tracks.

Subscribes  /<id>/sensing/bearings (BearingArray), /<id>/state (VehicleState) for
            every vehicle of `vehicles`
Publishes   /team/tracks (TrackArray: triangulated targets with covariance and the
            contributing vehicles) at `rate`
"""

from __future__ import annotations

import math

from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.fusion import BearingPool, BearingReport
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.msg import Bearing, BearingArray, Track, TrackArray, VehicleState

CLASS_TARGET = 1

PARAMS = (
    Param("vehicles", [""], "Vehicles whose bearings are fused"),
    Param("rate", 1.0, "Rate of /team/tracks", "Hz", 0.05, 50.0),
    Param("window", 3.0, "Bearings older than this are not fused (> the bearing period, with margin)", "s", 0.05, 60.0),
    Param("min_observers", 2, "Vehicles that must see a target to triangulate it", "", 2, 100),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "window", "min_observers")


class KnowledgeFusionAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("knowledge_fusion_agent", namespace=namespace)
        p = declare(self, PARAMS, live=LIVE)
        self.vehicles = [v for v in p["vehicles"] if v]
        if not self.vehicles:
            raise AgentConfigError("parameter vehicles is required, e.g. -p vehicles:=\\[uav1,uav2\\]")
        self.pool = BearingPool(p["window"], p["min_observers"])
        self.positions: dict[str, tuple[float, float]] = {}
        self.pub = self.create_publisher(TrackArray, names.TEAM_TRACKS, names.COMMAND_QOS)
        for v in self.vehicles:
            self.create_subscription(
                BearingArray, names.vehicle_topic(v, names.BEARINGS), self._on_bearings, names.SENSOR_QOS
            )
            self.create_subscription(
                VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
            )
        self._rate_timer = self.create_timer(1.0 / p["rate"], self._publish)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._rate_timer, v),
                "window": lambda v: setattr(self.pool, "window", v),
                "min_observers": lambda v: setattr(self.pool, "min_observers", v),
            },
        )
        self._skipped: dict[str, str] = {}

    def _on_state(self, m: VehicleState) -> None:
        p = m.pose.position
        if math.isfinite(p.x) and math.isfinite(p.y):
            self.positions[m.vehicle_id] = (p.x, p.y)

    def _on_bearings(self, m: BearingArray) -> None:
        obs = self.positions.get(m.vehicle_id)
        if obs is None or not math.isfinite(m.own_yaw):
            return
        t = stamp_to_s(m.header.stamp)
        for b in m.bearings:
            if b.source_type != Bearing.SOURCE_TARGET:
                continue
            world = math.atan2(math.sin(m.own_yaw + b.bearing), math.cos(m.own_yaw + b.bearing))
            try:
                self.pool.add(BearingReport(m.vehicle_id, b.source_id, t, obs, world, m.sigma))
            except ValueError as exc:
                self.get_logger().warn(f"rejected: {exc}", throttle_duration_sec=5.0)

    def _publish(self) -> None:
        now = self.get_clock().now()
        tracks, skipped = self.pool.fuse(now.nanoseconds * 1e-9)
        for tid, why in skipped.items():
            if self._skipped.get(tid) != why:
                self.get_logger().info(f"target '{tid}' not triangulated: {why}")
        self._skipped = skipped
        out = TrackArray()
        out.header.stamp = now.to_msg()
        out.header.frame_id = "map"
        for f in tracks:
            tr = Track(
                track_id=f.target_id, object_class=CLASS_TARGET, sources=list(f.sources), n_updates=len(f.sources)
            )
            tr.header = out.header
            tr.position.x, tr.position.y = float(f.position[0]), float(f.position[1])
            tr.position.z = 0.0
            c = f.covariance
            tr.position_covariance = [
                float(c[0, 0]),
                float(c[0, 1]),
                0.0,
                float(c[1, 0]),
                float(c[1, 1]),
                0.0,
                0.0,
                0.0,
                0.0,
            ]
            nan = float("nan")
            tr.velocity.x = tr.velocity.y = tr.velocity.z = nan
            out.tracks.append(tr)
        self.pub.publish(out)


def main(args=None) -> int:
    return run_agent(KnowledgeFusionAgent, args)
