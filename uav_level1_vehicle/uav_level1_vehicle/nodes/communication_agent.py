"""communication_agent: transmit this vehicle's broadcast, keep its neighbour table.

Subscribes  state (VehicleState), comm/rx (TeamBroadcast: what this vehicle
            actually receives, from the network emulator or a radio bridge;
            remap to /team/comm/broadcast for an ideal network)
Publishes   /team/comm/broadcast (TeamBroadcast) and comm/neighbors
            (NeighborTable: fresh neighbours with age, link quality, latency) at `rate`
"""

from __future__ import annotations

import math

from rclpy.node import Node

from uav_level1_vehicle import names
from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_turn_rate
from uav_level1_vehicle.core.neighbors import NeighborTracker, Report, report_is_valid
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Neighbor, NeighborTable, TeamBroadcast, VehicleState

PARAMS = (
    Param("rate", 10.0, "Broadcast and neighbour-table rate", "Hz", 0.1, 100.0),
    Param("expiry", 2.0, "A neighbour not heard from for this long leaves the table", "s", 0.05, 600.0),
    Param("quality_window", 50, "Broadcasts per neighbour over which link quality is measured", "", 2, 10000),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "expiry")


class CommunicationAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("communication_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        self.tracker = NeighborTracker(self.vehicle_id, p["expiry"], p["quality_window"])
        self.state: VehicleState | None = None
        self.seq = 0
        self.pub_tx = self.create_publisher(TeamBroadcast, names.TEAM_BROADCAST, names.SENSOR_QOS)
        self.pub_table = self.create_publisher(NeighborTable, names.COMM_NEIGHBORS, names.SENSOR_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(TeamBroadcast, names.COMM_RX, self._on_rx, names.SENSOR_QOS)
        self._tick_timer = self.create_timer(1.0 / p["rate"], self._tick)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._tick_timer, v),
                "expiry": lambda v: setattr(self.tracker, "expiry", v),
            },
        )

    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg

    def _on_rx(self, m: TeamBroadcast) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        r = Report(
            m.vehicle_id, m.seq, stamp_to_s(m.header.stamp), now,
            (m.position.x, m.position.y, m.position.z), (m.velocity.x, m.velocity.y, m.velocity.z), m.yaw,
            m.turn_rate,
        )  # fmt: skip
        why = report_is_valid(r)
        if why:
            self.get_logger().warn(f"ignored a broadcast from '{m.vehicle_id}': {why}", throttle_duration_sec=5.0)
        self.tracker.receive(r)

    def _tick(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        if self.state is not None:
            s = self.state
            self.seq += 1
            tx = TeamBroadcast(
                vehicle_id=self.vehicle_id,
                seq=self.seq,
                yaw=s.yaw,
                turn_rate=state_turn_rate(s),
                battery_fraction=math.nan,
            )
            tx.header.stamp = now.to_msg()
            tx.header.frame_id = "map"
            tx.position = s.pose.position
            tx.velocity = s.twist.linear
            self.pub_tx.publish(tx)
        table = NeighborTable(vehicle_id=self.vehicle_id)
        table.header.stamp = now.to_msg()
        table.header.frame_id = "map"
        for e in self.tracker.table(t):
            n = Neighbor(
                vehicle_id=e.vehicle_id,
                yaw=e.yaw,
                turn_rate=e.turn_rate,
                age=e.age,
                link_quality=e.link_quality,
                latency=e.latency,
            )
            n.position.x, n.position.y, n.position.z = e.position
            n.velocity.x, n.velocity.y, n.velocity.z = e.velocity
            table.neighbors.append(n)
        self.pub_table.publish(table)


def main(args=None) -> int:
    return run_agent(CommunicationAgent, args)
