"""A pymavlink client playing MAVProxy flies the simulated fixed wing (zagi_mav) on its MAVLink endpoint.

ArduPlane semantics, as MAVProxy drives them: heartbeat (MAV_TYPE_FIXED_WING, ArduPilot), streams
asked with REQUEST_DATA_STREAM, FTP refused with a NAK at once (MAVProxy's param fetch falls back),
then arm -> NAV_TAKEOFF (mode TAKEOFF, climb 40 m) -> DO_REPOSITION 400 m north (GUIDED, loiter
about the point) -> LOITER -> RTL (loiter about home). Every phase is checked against
/sim/ground_truth, and MAVProxy's fence check never fires: every SYS_STATUS reports the geofence
healthy (MAVProxy says "fence breach" when that bit is clear).
"""

from __future__ import annotations

import math
import os
import time

import pytest

mavutil = pytest.importorskip("pymavlink.mavutil")

PORT = 26210  # this engineer's range
SCENARIO = f"""
name: mavlink_plane
origin: {{lat: 47.397742, lon: 8.545594, alt: 488.0}}
duration: 0.0
vehicles:
  - {{id: wing1, model: zagi_mav, position: [0.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0, mavlink_port: {PORT}}}
"""
PLANE_MODES = {"MANUAL": 0, "LOITER": 12, "RTL": 11, "GUIDED": 15, "TAKEOFF": 13}


def test_mavproxy_like_client_flies_the_fixed_wing_takeoff_reposition_loiter_rtl(launcher, probe, tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray

    os.environ["MAVLINK20"] = "1"
    f = tmp_path / "plane.yaml"
    f.write_text(SCENARIO)
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "real_time_factor:=3.0", name="sim")
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    client = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{PORT}", source_system=255, source_component=190, dialect="ardupilotmega"
    )
    inbox: list = []
    breaches: list = []

    def pump(until, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        last_hb = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() - last_hb > 0.5:
                client.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                last_hb = time.monotonic()
            while (m := client.recv_match(blocking=False)) is not None:
                if m.get_type() == "BAD_DATA":
                    continue
                inbox.append(m)
                if m.get_type() == "SYS_STATUS" and not m.onboard_control_sensors_health & mav.MAV_SYS_STATUS_GEOFENCE:
                    breaches.append(m)  # MAVProxy's fence module: "fence breach"
            probe.spin_for(0.02)
            got = until()
            if got:
                return got
        raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")

    def latest(kind):
        return next((m for m in reversed(inbox) if m.get_type() == kind), None)

    def wing():
        return next((t for t in truth[-1].tracks if t.track_id == "wing1"), None) if truth else None

    def at(x, y, within):
        return lambda: (w := wing()) is not None and math.hypot(w.position.x - x, w.position.y - y) < within

    def ack(cmd, *params):
        n = len(inbox)
        client.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0] * (7 - len(params))))
        return pump(
            lambda: next((m for m in inbox[n:] if m.get_type() == "COMMAND_ACK" and m.command == cmd), None),
            15.0,
            f"ACK of {cmd}",
        )

    def mode(name):
        return lambda: (h := latest("HEARTBEAT")) is not None and h.custom_mode == PLANE_MODES[name]

    hb = pump(lambda: latest("HEARTBEAT"), 90.0, "the plane's heartbeat")
    assert hb.type == mav.MAV_TYPE_FIXED_WING and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    client.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_ALL, 4, 1)  # MAVProxy's default streams
    pump(lambda: latest("SYS_STATUS") and latest("GLOBAL_POSITION_INT"), 20.0, "SYS_STATUS and position")

    # MAVProxy's parameter fetch over FTP: refused at once, not after a timeout.
    n = len(inbox)
    req = (1).to_bytes(2, "little") + bytes([0, 4, 0, 0, 0, 0]) + bytes(4) + b"@PARAM/param.pck"
    client.mav.file_transfer_protocol_send(0, 1, 1, req.ljust(251, b"\0"))
    nak = pump(lambda: next((m for m in inbox[n:] if m.get_type() == "FILE_TRANSFER_PROTOCOL"), None), 5.0, "FTP NAK")
    assert bytes(nak.payload)[3] == 129  # NAK

    home = pump(wing, 60.0, "the wing in /sim/ground_truth")  # the probe may discover the topic after MAVLink
    assert ack(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mav.MAV_RESULT_ACCEPTED
    z0 = home.position.z
    assert ack(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 40.0).result == mav.MAV_RESULT_ACCEPTED
    pump(mode("TAKEOFF"), 10.0, "TAKEOFF mode")
    pump(lambda: (w := wing()) is not None and w.position.z > z0 + 35.0, 120.0, "the climb of the takeoff")

    # DO_REPOSITION (as MAVProxy's "guided LAT LON ALT"), 400 m north of home, with CHANGE_MODE.
    from uav_sim_bridge.frames import enu_to_geodetic

    lat, lon, _ = enu_to_geodetic(home.position.x, home.position.y + 400.0, 0.0, (47.397742, 8.545594, 488.0))
    n = len(inbox)
    client.mav.command_int_send(
        1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION, 0, 0,
        -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan, int(lat * 1e7), int(lon * 1e7), 40.0,
    )  # fmt: skip
    got = pump(lambda: next((m for m in inbox[n:] if m.get_type() == "COMMAND_ACK"), None), 15.0, "reposition ACK")
    assert got.result == mav.MAV_RESULT_ACCEPTED, got
    pump(mode("GUIDED"), 10.0, "GUIDED mode")
    target = (home.position.x, home.position.y + 400.0)
    pump(at(*target, 150.0), 180.0, "arrival at the reposition point (loiter about it)")

    client.mav.set_mode_send(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PLANE_MODES["LOITER"])
    pump(mode("LOITER"), 10.0, "LOITER mode")
    t_end = time.monotonic() + 5.0
    pump(lambda: time.monotonic() > t_end and at(*target, 250.0)(), 30.0, "loitering near the point")

    assert ack(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == mav.MAV_RESULT_ACCEPTED
    pump(mode("RTL"), 10.0, "RTL mode")
    pump(at(home.position.x, home.position.y, 150.0), 180.0, "the return home (loiter about it)")
    client.close()
    assert not breaches, f"{len(breaches)} SYS_STATUS with the geofence unhealthy (MAVProxy: fence breach)"
