"""sim_bridge flies AutopilotSetpoint modes sent over ROS only (no MAVLink, no vehicle control).

An F450 on the ground: TAKEOFF to 30 m -> POSITION 200 m east -> HOLD -> LAND, each
phase checked against /sim/ground_truth and /<id>/autopilot/status (the setpoints are
streamed at 10 Hz like vehicle control does). Meanwhile a Zagi MAV told to go to a
point flies there and loiters about it.
"""

from __future__ import annotations

import math
import time

SCENARIO = """
name: ros_setpoints
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
vehicles:
  - {id: quad1, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0}
  - {id: mav1, model: zagi_mav, position: [0.0, -500.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
"""
LOITER_RADIUS = 80.0  # m, the sim_bridge default (1.25 x the Zagi's minimum turn radius at 15 m/s is less)
MAV_TARGET = (250.0, -300.0, 120.0)


def test_f450_takeoff_goto_hold_land_and_zagi_position_loiter_through_ros_setpoints(launcher, probe, tmp_path):
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, TrackArray

    f = tmp_path / "setpoints.yaml"
    f.write_text(SCENARIO)
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "real_time_factor:=2.0", name="sim")
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    status = probe.subscribe(
        AutopilotStatus, names.vehicle_topic("quad1", names.AUTOPILOT_STATUS), names.COMMAND_QOS, keep=50
    )
    pubs = {
        v: probe.node.create_publisher(
            AutopilotSetpoint, names.vehicle_topic(v, names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
        )
        for v in ("quad1", "mav1")
    }
    current: dict[str, AutopilotSetpoint] = {}
    last_sent = [0.0]

    def setpoint(vid: str, mode: int, position=(math.nan, math.nan, math.nan)) -> None:
        nan = math.nan
        m = AutopilotSetpoint(vehicle_id=vid, mode=mode, yaw=nan, yaw_rate=nan, altitude=nan, airspeed=nan)
        m.header.frame_id = "map"
        m.position.x, m.position.y, m.position.z = position
        m.velocity.x = m.velocity.y = m.velocity.z = nan
        current[vid] = m
        last_sent[0] = 0.0  # send at once

    def flying(cond):
        """A spin_until condition that also streams the current setpoints at 10 Hz."""

        def check() -> bool:
            if time.monotonic() - last_sent[0] >= 0.1:
                for vid, m in current.items():
                    m.header.stamp = probe.node.get_clock().now().to_msg()
                    pubs[vid].publish(m)
                last_sent[0] = time.monotonic()
            return cond()

        return check

    def track(vid: str):
        return next((t for t in truth[-1].tracks if t.track_id == vid), None) if truth else None

    def quad_at(x: float, y: float, z: float, tol: float) -> bool:
        q = track("quad1")
        return q is not None and math.dist((q.position.x, q.position.y, q.position.z), (x, y, z)) < tol

    def quad_status(mode: int, armed: bool, name: str | None = None) -> bool:
        return bool(status) and (
            status[-1].setpoint_mode == mode and status[-1].armed == armed and name in (None, status[-1].mode)
        )

    probe.spin_until(
        lambda: track("quad1") is not None and track("mav1") is not None and status, 60.0, "ground truth and status"
    )
    assert not status[-1].armed and status[-1].vehicle_model == "f450"
    probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), 20.0, "sim_bridge setpoints")

    setpoint("mav1", AutopilotSetpoint.MODE_POSITION, MAV_TARGET)
    setpoint("quad1", AutopilotSetpoint.MODE_TAKEOFF, (math.nan, math.nan, 30.0))
    climb_xy = []

    def climbed() -> bool:
        q = track("quad1")
        if q is not None:
            climb_xy.append(math.hypot(q.position.x, q.position.y))
        return q is not None and q.position.z > 29.5 and quad_status(AutopilotSetpoint.MODE_TAKEOFF, True)

    probe.spin_until(flying(climbed), 60.0, "TAKEOFF: armed, climbing to 30 m")
    assert max(climb_xy) < 0.5  # vertically

    setpoint("quad1", AutopilotSetpoint.MODE_POSITION, (200.0, 0.0, 30.0))
    probe.spin_until(
        flying(lambda: quad_at(200.0, 0.0, 30.0, 1.0) and quad_status(AutopilotSetpoint.MODE_POSITION, True)),
        90.0,
        "POSITION: within 1 m of the point 200 m east",
    )

    setpoint("quad1", AutopilotSetpoint.MODE_HOLD)
    probe.spin_until(flying(lambda: quad_status(AutopilotSetpoint.MODE_HOLD, True, "HOLD")), 10.0, "HOLD in status")
    n = len(truth)
    probe.spin_until(flying(lambda: len(truth) >= n + 30), 20.0, "3 s of ground truth in HOLD")
    held = [next(t for t in m.tracks if t.track_id == "quad1") for m in truth[n:]]
    assert max(math.dist((q.position.x, q.position.y, q.position.z), (200.0, 0.0, 30.0)) for q in held) < 1.0

    setpoint("quad1", AutopilotSetpoint.MODE_LAND)
    probe.spin_until(
        flying(lambda: quad_at(200.0, 0.0, 0.15, 1.0) and quad_status(AutopilotSetpoint.MODE_LAND, False, "LANDED")),
        90.0,
        "LAND: on the ground below the hold point, disarmed",
    )

    # The Zagi has had about a minute of simulated time: it loiters about its target.
    n = len(truth)
    angles: list[float] = []

    def loitered() -> bool:
        for m in truth[n + len(angles) :]:
            z = next(t for t in m.tracks if t.track_id == "mav1")
            angles.append(math.atan2(z.position.y - MAV_TARGET[1], z.position.x - MAV_TARGET[0]))
        swept = sum(math.remainder(b - a, math.tau) for a, b in zip(angles, angles[1:], strict=False))
        return swept > 1.5 * math.pi

    probe.spin_until(flying(loitered), 60.0, "the Zagi sweeping 270 deg about its POSITION target")
    circle = [next(t for t in m.tracks if t.track_id == "mav1") for m in truth[n:]]
    d = [math.hypot(z.position.x - MAV_TARGET[0], z.position.y - MAV_TARGET[1]) for z in circle]
    print(f"\nZagi loiter: radius {min(d):.1f}..{max(d):.1f} m over {len(d)} samples")
    assert LOITER_RADIUS - 5.0 < min(d) and max(d) < LOITER_RADIUS + 5.0
    assert max(abs(z.position.z - MAV_TARGET[2]) for z in circle) < 3.0
