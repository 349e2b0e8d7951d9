"""A plain pymavlink client flies a simulated F450 through its MAVLink endpoint.

Heartbeat with the right system id, GLOBAL_POSITION_INT within 1 m of ground
truth, then arm -> takeoff to 30 m -> goto a point 200 m away -> land, each
phase checked against /sim/ground_truth (ArduCopter GUIDED semantics).
"""

from __future__ import annotations

import math
import os
import socket
import time

import pytest

mavutil = pytest.importorskip("pymavlink.mavutil")

SCENARIO = """
name: mavlink_quad
origin: {{lat: 47.397742, lon: 8.545594, alt: 488.0}}
duration: 0.0
vehicles:
  - {{id: quad1, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0, mavlink_port: {port}}}
"""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_pymavlink_client_flies_arm_takeoff_goto_land(launcher, probe, tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from uav_sim_bridge.frames import geodetic_to_enu
    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray

    os.environ["MAVLINK20"] = "1"
    port = _free_udp_port()
    f = tmp_path / "quad.yaml"
    f.write_text(SCENARIO.format(port=port))
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "real_time_factor:=2.0", name="sim")
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    client = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="ardupilotmega"
    )
    inbox: list = []

    def pump(until, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        last_hb = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() - last_hb > 0.5:  # a GCS heartbeat keeps the link known to the endpoint
                client.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                last_hb = time.monotonic()
            while (m := client.recv_match(blocking=False)) is not None:
                if m.get_type() != "BAD_DATA":
                    inbox.append(m)
            probe.spin_for(0.02)
            got = until()
            if got:
                return got
        raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")

    def latest(kind):
        return next((m for m in reversed(inbox) if m.get_type() == kind), None)

    def quad():
        return next((t for t in truth[-1].tracks if t.track_id == "quad1"), None) if truth else None

    def ack(cmd, *params):
        n = len(inbox)
        client.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0] * (7 - len(params))))
        return pump(
            lambda: next((m for m in inbox[n:] if m.get_type() == "COMMAND_ACK" and m.command == cmd), None),
            10.0,
            f"ACK of {cmd}",
        )

    hb = pump(lambda: latest("HEARTBEAT"), 60.0, "the vehicle's heartbeat")
    assert (
        hb.get_srcSystem() == 1
        and hb.type == mav.MAV_TYPE_QUADROTOR
        and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    )
    client.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_ALL, 10, 1)
    gp = pump(lambda: latest("GLOBAL_POSITION_INT"), 20.0, "GLOBAL_POSITION_INT")
    q = pump(quad, 10.0, "ground truth of quad1")
    enu = geodetic_to_enu(gp.lat * 1e-7, gp.lon * 1e-7, gp.alt * 1e-3, (47.397742, 8.545594, 488.0))
    assert math.dist(enu, (q.position.x, q.position.y, q.position.z)) < 1.0

    client.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)  # ArduCopter GUIDED
    pump(lambda: (h := latest("HEARTBEAT")) is not None and h.custom_mode == 4, 10.0, "GUIDED in the heartbeat")
    assert ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    assert ack(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30).result == mav.MAV_RESULT_ACCEPTED
    pump(lambda: (q := quad()) is not None and q.position.z > 29.0, 60.0, "takeoff to 30 m")

    # goto 200 m east (NED: north 0, east 200, down -30), position only
    pos_only = 0b0000110111111000
    client.mav.set_position_target_local_ned_send(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, pos_only, 0.0, 200.0, -30.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    pump(
        lambda: (
            (q := quad()) is not None
            and math.dist((q.position.x, q.position.y, q.position.z), (200.0, 0.0, 30.0)) < 2.0
        ),
        90.0,
        "arrival 200 m east",
    )

    assert ack(mav.MAV_CMD_NAV_LAND).result == mav.MAV_RESULT_ACCEPTED
    pump(
        lambda: (q := quad()) is not None and q.position.z < 0.5 and abs(q.position.x - 200.0) < 3.0,
        90.0,
        "landing at the goto point",
    )
    pump(
        lambda: (h := latest("HEARTBEAT")) is not None and not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED,
        20.0,
        "disarm after landing",
    )
    client.close()
