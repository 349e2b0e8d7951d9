"""obstacle_avoidance_agent: safety filter between formation control and vehicle control.

Subscribes  formation/command (GuidanceCommand), state (VehicleState),
            comm/neighbors (NeighborTable: the team vehicles' own reports,
            not limited by the detector's range), sensing/detections
            (DetectionArray: other vehicles the detector sees; a vehicle in
            both counts once, by its own report)
Publishes   guidance/command (GuidanceCommand): the formation command unchanged
            while every neighbour is clear, else a turn away from the most
            threatening one (modified=true, reason says who and why)
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level2_formation import names
from uav_level2_formation.avoidance.separation import filter_heading_rate
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Detection, DetectionArray, GuidanceCommand, NeighborTable, VehicleState

G = 9.80665

PARAMS = (
    Param("safety_radius", 40.0, "Keep other vehicles outside this distance", "m", 0.1, 10000.0),
    Param(
        "lookahead", 8.0, "Horizon for predicted closest approach; 0 = react only inside the radius", "s", 0.0, 120.0
    ),
    Param("max_bank_deg", 30.0, "Bank limit that sets the avoidance turn rate", "deg", 1.0, 80.0),
    Param("detection_timeout", 1.0, "Detections older than this are ignored", "s", 0.01, 60.0),
    Param("neighbor_timeout", 1.0, "Neighbour-table entries older than this are ignored", "s", 0.01, 60.0),
)


class ObstacleAvoidanceAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("obstacle_avoidance_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        self.safety_radius = p["safety_radius"]
        self.lookahead = p["lookahead"]
        self.tan_bank = math.tan(math.radians(p["max_bank_deg"]))
        self.detection_timeout = p["detection_timeout"]
        self.neighbor_timeout = p["neighbor_timeout"]
        self.state: VehicleState | None = None
        self.detections: DetectionArray | None = None
        self.neighbor_table: NeighborTable | None = None
        self.interventions = 0

        self.pub = self.create_publisher(GuidanceCommand, names.GUIDANCE_COMMAND, names.COMMAND_QOS)
        self.create_subscription(GuidanceCommand, names.FORMATION_COMMAND, self._on_command, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(DetectionArray, names.DETECTIONS, self._on_detections, names.SENSOR_QOS)
        self.create_subscription(NeighborTable, names.COMM_NEIGHBORS, self._on_neighbor_table, names.SENSOR_QOS)

    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg

    def _on_detections(self, msg: DetectionArray) -> None:
        self.detections = msg

    def _on_neighbor_table(self, msg: NeighborTable) -> None:
        self.neighbor_table = msg

    def _neighbors(self, now: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Other vehicles at `now`: the team's own reports first, then what the detector sees of the rest."""
        pos, vel, ids = [], [], []
        table = self.neighbor_table
        if table is not None:
            t_tab = stamp_to_s(table.header.stamp)
            for n in table.neighbors:
                age = n.age + (now - t_tab)
                if n.vehicle_id == self.vehicle_id or not age <= self.neighbor_timeout:
                    continue
                v = np.array([n.velocity.x, n.velocity.y, n.velocity.z])
                p = np.array([n.position.x, n.position.y, n.position.z]) + v * age
                if np.all(np.isfinite(p)) and np.all(np.isfinite(v)):
                    pos.append(p)
                    vel.append(v)
                    ids.append(n.vehicle_id)
        d = self.detections
        if d is None or now - stamp_to_s(d.header.stamp) > self.detection_timeout:
            return np.array(pos).reshape(-1, 3), np.array(vel).reshape(-1, 3), ids
        dt = now - stamp_to_s(d.header.stamp)
        team = set(ids)
        for x in d.detections:
            if x.object_class != Detection.CLASS_VEHICLE or x.object_id.split("#")[0] in team:
                continue
            v = np.array([x.velocity.x, x.velocity.y, x.velocity.z])
            v = np.where(np.isfinite(v), v, 0.0)
            p = np.array([x.position.x, x.position.y, x.position.z]) + v * dt
            if np.all(np.isfinite(p)):
                pos.append(p)
                vel.append(v)
                ids.append(x.object_id)
        return np.array(pos).reshape(-1, 3), np.array(vel).reshape(-1, 3), ids

    def _on_command(self, cmd: GuidanceCommand) -> None:
        out = cmd
        if cmd.mode != GuidanceCommand.MODE_HEADING_RATE:
            self.get_logger().warn(
                f"mode {cmd.mode} is not filtered by the heading-rate separation filter; forwarded",
                throttle_duration_sec=10.0,
            )
        elif self.state is not None and math.isfinite(cmd.heading_rate):
            s = self.state
            now = self.get_clock().now().nanoseconds * 1e-9
            pos, vel, ids = self._neighbors(now)
            speed = s.airspeed if math.isfinite(s.airspeed) else s.groundspeed
            omega_max = G * self.tan_bank / max(speed, 1.0)
            omega, why = filter_heading_rate(
                state_position(s),
                state_velocity(s),
                s.yaw,
                cmd.heading_rate,
                pos,
                vel,
                self.safety_radius,
                omega_max,
                lookahead=self.lookahead,
            )
            if why is not None:
                self.interventions += 1
                out = GuidanceCommand()
                out.header, out.vehicle_id, out.mode = cmd.header, cmd.vehicle_id, cmd.mode
                out.acceleration, out.velocity, out.heading = cmd.acceleration, cmd.velocity, cmd.heading
                out.altitude, out.airspeed, out.law = cmd.altitude, cmd.airspeed, cmd.law
                out.heading_rate = float(omega)
                out.modified = True
                out.reason = (
                    f"{why.reason}: {ids[why.neighbor_index]} at {why.distance:.1f} m, "
                    f"predicted miss {why.miss_distance:.1f} m in {max(why.time_to_cpa, 0.0):.1f} s"
                )
                self.get_logger().info(
                    f"intervention #{self.interventions}: {out.reason}; omega {cmd.heading_rate:+.3f} -> {omega:+.3f} rad/s",
                    throttle_duration_sec=1.0,
                )
        self.pub.publish(out)


def main(args=None) -> int:
    return run_agent(ObstacleAvoidanceAgent, args)
