"""mavlink_bridge (the real process) fed frames with valid CRCs and absurd fields, and setpoints far away.

A scripted ArduCopter on a UDP socket (armed, GUIDED, flying at 30 m over the origin) streams
its heartbeat and position; between them it sends ATTITUDE with infinite and NaN angles,
GLOBAL_POSITION_INT at latitude 200 deg, near (0, 0) and at 300 m/s, and STATUSTEXT with a
terminal escape. A sender on another port sends a valid heartbeat with the autopilot's
system id. Then setpoints 10,000 km and 1e30 m away are published to the bridge. Checked: the
bridge lives; every odometry it published is finite and within 100 km of the origin; the
absurd frames, the stranger's datagrams and the far setpoints are counted on /diagnostics;
nothing but telemetry requests reached the autopilot; the escape is not in the log.
"""

from __future__ import annotations

import math
import socket
import time

import pytest

mav_mod = pytest.importorskip("pymavlink.dialects.v20.ardupilotmega")

ORIGIN = (47.397742, 8.545594, 488.0)
PORT = 24620  # this engineer's range
NAN = math.nan


def test_absurd_frames_and_far_setpoints_are_dropped_counted_and_never_fatal(launcher, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry

    from uav_sim_bridge import frames
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint

    mav = mav_mod
    bridge = launcher.run(
        "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=['uav1=udpin://127.0.0.1:{PORT}']",
        "-p", f"origin_lat:={ORIGIN[0]}", "-p", f"origin_lon:={ORIGIN[1]}", "-p", f"origin_alt:={ORIGIN[2]}",
        name="bridge",
    )  # fmt: skip
    odom = probe.subscribe(Odometry, names.vehicle_topic("uav1", names.SIM_ODOM), names.ODOM_QOS, keep=5000)
    diag = probe.subscribe(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS, keep=50)
    pub = probe.node.create_publisher(
        AutopilotSetpoint, names.vehicle_topic("uav1", names.AUTOPILOT_SETPOINT), names.COMMAND_QOS
    )
    ap_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap_sock.bind(("127.0.0.1", 0))
    ap_sock.setblocking(False)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = mav.MAVLink(None)
    rx.robust_parsing = True
    received: list = []
    lat, lon, alt = frames.enu_to_global_int((0.0, 0.0, 30.0), ORIGIN)
    good_gpi = mav.MAVLink_global_position_int_message(0, lat, lon, round(alt * 1000), 30000, 0, 0, 0, 0)
    absurd = [
        mav.MAVLink_attitude_message(0, math.inf, 0.0, 0.0, 0.0, 0.0, 0.0),
        mav.MAVLink_attitude_message(0, 0.0, NAN, 0.0, 0.0, 0.0, 0.0),
        mav.MAVLink_attitude_message(0, 0.0, 0.0, -math.inf, 0.0, 0.0, 0.0),
        mav.MAVLink_global_position_int_message(0, 2_000_000_000, lon, round(alt * 1000), 30000, 0, 0, 0, 0),
        mav.MAVLink_global_position_int_message(0, 1093, -50, -488, 0, 0, 0, 0, 0),  # near (0, 0)
        mav.MAVLink_global_position_int_message(0, lat, lon, round(alt * 1000), 30000, 30000, 0, 0, 0),
        mav.MAVLink_local_position_ned_message(0, 0.0, 0.0, -30.0, 1e9, 0.0, 0.0),
    ]
    escape = mav.MAVLink_statustext_message(4, b"\x1b[2Jpwned")
    state = {"next": 0.0, "k": 0}

    def autopilot() -> None:
        now = time.monotonic()
        if now >= state["next"]:
            state["next"] = now + 0.1
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED
            ap_sock.sendto(mav.MAVLink_heartbeat_message(2, 3, base, 4, 4, 3).pack(ap), ("127.0.0.1", PORT))
            ap_sock.sendto(good_gpi.pack(ap), ("127.0.0.1", PORT))
            if state["k"] > 20:  # after the link is up: the absurd ones, one per period
                ap_sock.sendto(absurd[state["k"] % len(absurd)].pack(ap), ("127.0.0.1", PORT))
                stranger.sendto(mav.MAVLink_heartbeat_message(2, 3, 0, 9, 4, 3).pack(ap), ("127.0.0.1", PORT))
            if state["k"] > 20 and state["k"] % 10 == 0:
                ap_sock.sendto(escape.pack(ap), ("127.0.0.1", PORT))
            state["k"] += 1
        while True:
            try:
                data = ap_sock.recv(65535)
            except BlockingIOError:
                break
            for m in rx.parse_buffer(data) or []:
                received.append(m)
                if m.get_type() == "COMMAND_LONG":
                    ack = mav.MAVLink_command_ack_message(m.command, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent())
                    ap_sock.sendto(ack.pack(ap), ("127.0.0.1", PORT))

    def diag_of() -> dict[str, str]:
        for arr in reversed(diag):
            for st in arr.status:
                if st.name.endswith(": uav1"):
                    return {kv.key: kv.value for kv in st.values}
        return {}

    def spin_until(cond, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            autopilot()
            probe.executor.spin_once(timeout_sec=0.01)

    try:
        spin_until(lambda: diag_of().get("link_ok") == "True" and len(odom) > 5, 60.0, "the link up and odometry")
        far = []
        for x, y, z in ((1e7, 0.0, 30.0), (0.0, 1e30, 30.0), (10.0, 10.0, 1e30)):
            m = AutopilotSetpoint(vehicle_id="uav1", mode=AutopilotSetpoint.MODE_POSITION)
            m.position.x, m.position.y, m.position.z = x, y, z
            m.velocity.x = m.velocity.y = m.velocity.z = NAN
            m.yaw = m.yaw_rate = m.altitude = m.airspeed = NAN
            far.append(m)
        t_end = time.monotonic() + 8.0
        k = 0
        while time.monotonic() < t_end:
            pub.publish(far[k % 3])
            k += 1
            t_next = time.monotonic() + 0.1
            while time.monotonic() < t_next:
                autopilot()
                probe.executor.spin_once(timeout_sec=0.01)
        spin_until(lambda: int(diag_of().get("implausible_frames", "0")) >= 20, 20.0, "the absurd frames counted")
        d = diag_of()
        assert bridge.alive(), "the bridge died"
        print(
            f"\nimplausible_frames {d['implausible_frames']}, foreign_sources_dropped {d['foreign_sources_dropped']}, "
            f"setpoints_rejected {d['setpoints_rejected']}, internal_errors {d['internal_errors']}, odometry {len(odom)}"
        )
        assert int(d["foreign_sources_dropped"]) >= 20 and int(d["setpoints_rejected"]) >= 10
        assert d["internal_errors"] == "0" and d["link_ok"] == "True"
        for o in odom:
            p = o.pose.pose.position
            q = o.pose.pose.orientation
            vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, o.twist.twist.linear.x, o.twist.twist.angular.x)
            assert all(math.isfinite(v) for v in vals), o
            assert math.hypot(p.x, p.y) < 1.0 and abs(p.z - 30.0) < 1.0, (p.x, p.y, p.z)
        commands = {m.command for m in received if m.get_type() in ("COMMAND_LONG", "COMMAND_INT")}
        assert commands <= {mav.MAV_CMD_SET_MESSAGE_INTERVAL}, commands
        assert not [m for m in received if m.get_type().startswith("SET_POSITION_TARGET")]
        log = bridge.output()
        assert "\x1b" not in log and "\\x1b[2Jpwned" in log
        assert "refusing setpoint" in log and "beyond the bridge's fence radius" in log
    finally:
        ap_sock.close()
        stranger.close()
