"""obstacle_avoidance_agent alone: team vehicles from the neighbour table are avoided, beyond the detector's range.

The test plays the own state, the neighbour table and the formation command (wall-clock time, no simulator)
and asserts on guidance/command: a head-on neighbour 200 m ahead (outside the detector's 150 m default range,
so only the comm neighbour table can show it) makes the agent turn away with a reason naming it; the same
neighbour stale, diverging, or with a NaN position leaves the formation command unchanged.
"""

from __future__ import annotations

import math

NS = "/uav1"


def _state(probe, x: float, y: float, vx: float, vy: float):
    from uav_team_msgs.msg import VehicleState

    s = VehicleState(vehicle_id="uav1")
    s.header.stamp = probe.node.get_clock().now().to_msg()
    s.header.frame_id = "map"
    s.pose.position.x, s.pose.position.y, s.pose.position.z = x, y, 100.0
    yaw = math.atan2(vy, vx)
    s.pose.orientation.z, s.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    s.twist.linear.x, s.twist.linear.y = vx, vy
    s.yaw = s.course = yaw
    s.groundspeed = math.hypot(vx, vy)
    s.airspeed = float("nan")
    s.gps_valid = True
    return s


def _table(probe, entries):
    from uav_team_msgs.msg import Neighbor, NeighborTable

    t = NeighborTable(vehicle_id="uav1")
    t.header.stamp = probe.node.get_clock().now().to_msg()
    t.header.frame_id = "map"
    for vid, (x, y), (vx, vy), age in entries:
        n = Neighbor(vehicle_id=vid, age=age, link_quality=1.0)
        n.position.x, n.position.y, n.position.z = x, y, 100.0
        n.velocity.x, n.velocity.y = vx, vy
        t.neighbors.append(n)
    return t


def _command(probe, rate: float):
    from uav_team_msgs.msg import GuidanceCommand

    c = GuidanceCommand(vehicle_id="uav1", mode=GuidanceCommand.MODE_HEADING_RATE, law="test")
    c.header.stamp = probe.node.get_clock().now().to_msg()
    c.heading_rate, c.altitude, c.airspeed = rate, 100.0, 15.0
    nan = float("nan")
    c.acceleration.x = c.acceleration.y = c.acceleration.z = nan
    c.velocity.x = c.velocity.y = c.velocity.z = nan
    c.heading = nan
    return c


def test_a_neighbour_beyond_detector_range_is_avoided_and_stale_or_nan_entries_are_not(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import GuidanceCommand, NeighborTable, VehicleState

    launcher.run("uav_level2_formation", "obstacle_avoidance_agent", "-r", f"__ns:={NS}", name="avoid")

    def topic(name: str) -> str:
        return names.vehicle_topic("uav1", name)

    pub_state = probe.node.create_publisher(VehicleState, topic(names.STATE), names.SENSOR_QOS)
    pub_table = probe.node.create_publisher(NeighborTable, topic(names.COMM_NEIGHBORS), names.SENSOR_QOS)
    pub_cmd = probe.node.create_publisher(GuidanceCommand, topic(names.FORMATION_COMMAND), names.COMMAND_QOS)
    out = probe.subscribe(GuidanceCommand, topic(names.GUIDANCE_COMMAND), names.COMMAND_QOS)

    def exchange(entries, what: str) -> GuidanceCommand:
        """Publish state, table and a command until three answers came after the new table; the last one."""
        n0 = len(out)

        def step() -> bool:
            pub_state.publish(_state(probe, 0.0, 0.0, 15.0, 0.0))
            pub_table.publish(_table(probe, entries))
            probe.spin_for(0.05)
            pub_cmd.publish(_command(probe, 0.0))
            probe.spin_for(0.05)
            return len(out) >= n0 + 3

        probe.spin_until(step, timeout=30.0, what=what)
        return out[-1]

    head_on = [("uav2", (200.0, 0.0), (-15.0, 0.0), 0.1)]
    c = exchange(head_on, "guidance for a head-on neighbour 200 m ahead")
    assert c.modified, "a head-on team vehicle 200 m ahead (6.7 s to collision) must be avoided"
    assert "uav2" in c.reason, c.reason
    assert c.heading_rate < -0.01, c.heading_rate  # head-on: a right turn (the rules of the air), gently at 6.6 s

    for entries, why in (
        ([("uav2", (200.0, 0.0), (-15.0, 0.0), 5.0)], "stale (5 s old)"),
        ([("uav2", (-200.0, 0.0), (-15.0, 0.0), 0.1)], "behind and flying away"),
        ([("uav2", (float("nan"), 0.0), (-15.0, 0.0), 0.1)], "NaN position"),
        ([("uav1", (200.0, 0.0), (-15.0, 0.0), 0.1)], "the own vehicle's entry"),
    ):
        c = exchange(entries, f"guidance with a neighbour {why}")
        assert not c.modified and c.heading_rate == 0.0, (why, c.reason)
