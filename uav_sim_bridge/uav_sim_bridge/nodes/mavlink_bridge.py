"""mavlink_bridge (/team): vehicle ids <-> PX4 / ArduPilot autopilots over MAVLink (UDP, TCP, serial).

    ros2 run uav_sim_bridge mavlink_bridge --ros-args \
        -p links:="['uav1=udpin://0.0.0.0:14550', 'uav2=tcp://127.0.0.1:5770']" \
        -p origin_lat:=47.397742 -p origin_lon:=8.545594 -p origin_alt:=488.0 [-p signing_key_file:=team.key]

For each vehicle <id> of `links` (or `links_file`):
Subscribes  /<id>/autopilot/setpoint (uav_team_msgs/AutopilotSetpoint, reliable)
Publishes   /<id>/autopilot/status (uav_team_msgs/AutopilotStatus, reliable): at `status_rate` and on
              every change of mode, arming or link state
            /<id>/sim/odom (nav_msgs/Odometry, best effort depth 1): at each GLOBAL_POSITION_INT; pose in the
              ENU map frame about the geodetic origin (origin_*), twist in <id>/base_link (FLU), as the
              simulator publishes it - the raw-state input of the sensing agent
            /<id>/sim/gps (sensor_msgs/NavSatFix, best effort): at each GPS_RAW_INT
            /<id>/fdi/faults (uav_team_msgs/FaultReport, reliable, transient local): FAULT_HEARTBEAT_LOSS when
              no autopilot heartbeat came for `link_timeout` s, and active=false when it comes back
            /diagnostics (diagnostic_msgs/DiagnosticArray): one status per link with its statistics

The MAVLink side - heartbeat, telemetry request, readiness, commands with ACK and retries,
the setpoint mapping, link loss and its failsafe, signing - is
:mod:`uav_sim_bridge.mavlink_link` (pure); the sockets and serial ports are
:mod:`uav_sim_bridge.mavlink_transport`; docs/mavlink.md says how to connect ArduPilot and
PX4 (SITL and real) and how to set up signing.

Namespace: /team. The bridge serves a set of vehicles from one process, like the radio of
a ground station; it is not a simulator (/sim) and not one vehicle's agent (/<id>). Its
topics are the per-vehicle ones of the contract (absolute names from the link ids), so
they are the same wherever it runs; an onboard bridge for one vehicle is the same node
with one link (and may be put in /<id> with __ns).

Links file (`links_file`, YAML)::

    links:
      - uav1=udpin://0.0.0.0:14550                 # the short form, as in the parameter
      - {id: uav2, url: "tcp://127.0.0.1:5770", system_id: 2, link_id: 7}

`system_id` (optional, 0 = the first autopilot heard) pins the autopilot; `link_id` is
the MAVLink 2 signing link id (default: the entry's position + 1). A bad URL, a
duplicate or unknown vehicle id (with `vehicles` set), an unreadable key or a port that
cannot be bound ends the process with status 2 and a message naming the entry.

All link timing (heartbeats, timeouts, retries, setpoint stream) runs on the monotonic
wall clock even with use_sim_time, because the autopilots live in real time; message
stamps use the node clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from uav_sim_bridge import frames
from uav_sim_bridge import mavlink_link as core
from uav_sim_bridge.mavlink_signing import SigningConfig, key_file_warning, key_fingerprint, load_key_file
from uav_sim_bridge.mavlink_transport import Transport, open_transport
from uav_team_common import names
from uav_team_common.config_reader import load_yaml
from uav_team_common.params import Param, declare
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, FaultReport

PARAMS = (
    Param(
        "links",
        [""],
        "Vehicle links 'id=url': udp://[host]:port (listen), udpout://host:port, tcp://host:port, /dev/ttyX:baud",
    ),
    Param("links_file", "", "YAML file with a 'links' list (used in addition to 'links'); see the node doc"),
    Param("vehicles", [""], "If set, the team's vehicle ids: a link for any other id is a startup error"),
    Param(
        "origin_lat",
        47.397742,
        "Latitude of the ENU map origin (must match the mission's / scenario's)",
        "deg",
        -90.0,
        90.0,
    ),
    Param("origin_lon", 8.545594, "Longitude of the ENU map origin", "deg", -180.0, 180.0),
    Param(
        "origin_alt",
        488.0,
        "Altitude of the ENU map origin, in the autopilots' reference (AMSL; the simulator's endpoint: its scenario origin)",
        "m",
        -1000.0,
        10000.0,
    ),
    Param("gcs_system_id", 255, "MAVLink system id of this ground station", "", 1, 255),
    Param("gcs_component_id", 190, "MAVLink component id of this ground station (190 = MISSIONPLANNER)", "", 1, 255),
    Param("heartbeat_rate", 1.0, "Rate of the bridge's own GCS HEARTBEAT on each link", "Hz", 0.2, 10.0),
    Param("link_timeout", 3.0, "No autopilot HEARTBEAT for this long = link lost", "s", 0.5, 60.0),
    Param("link_loss_action", "rtl", "Failsafe the bridge commands on link loss: none, hold, rtl, land"),
    Param("command_timeout", 1.0, "Wait for a COMMAND_ACK this long before sending the command again", "s", 0.05, 30.0),
    Param("command_retries", 3, "Times a command is sent again without an ACK before it is given up", "", 0, 20),
    Param("setpoint_rate", 10.0, "Rate of the setpoint stream to the autopilot (PX4 needs > 2 Hz)", "Hz", 3.0, 50.0),
    Param(
        "setpoint_timeout",
        1.0,
        "A VELOCITY / HEADING_ALT_SPEED stream without new ROS setpoints for this long holds position",
        "s",
        0.1,
        30.0,
    ),
    Param("offboard_warmup", 1.0, "PX4: stream setpoints this long before switching to OFFBOARD", "s", 0.3, 10.0),
    Param("telemetry_rate", 10.0, "Requested rate of position, attitude, velocity and GPS telemetry", "Hz", 1.0, 50.0),
    Param("status_telemetry_rate", 2.0, "Requested rate of system, HUD and EKF telemetry", "Hz", 0.2, 10.0),
    Param(
        "telemetry_timeout", 5.0, "Ask for telemetry again if no position came this long after asking", "s", 1.0, 60.0
    ),
    Param(
        "climb_gain", 0.5, "Multirotor HEADING_ALT_SPEED: vertical speed per metre of altitude error", "1/s", 0.05, 5.0
    ),
    Param("max_climb_rate", 3.0, "Multirotor HEADING_ALT_SPEED: largest commanded vertical speed", "m/s", 0.1, 20.0),
    Param(
        "plane_lookahead", 300.0, "Fixed wing HEADING_ALT_SPEED: distance of the guided point ahead", "m", 50.0, 5000.0
    ),
    Param("reposition_period", 1.0, "ArduPlane: period of DO_REPOSITION updates of the guided point", "s", 0.2, 10.0),
    Param("fence_radius", 20000.0, "Setpoints farther than this from the map origin are refused", "m", 10.0, 1e6),
    Param("fence_min_z", -500.0, "Setpoints below this ENU z are refused", "m", -10000.0, 0.0),
    Param("fence_max_z", 10000.0, "Setpoints above this ENU z are refused", "m", 10.0, 30000.0),
    Param(
        "max_origin_distance",
        100000.0,
        "Autopilot positions farther than this from the map origin are dropped (no position yet, or a wrong origin)",
        "m",
        100.0,
        2e7,
    ),
    Param(
        "heading_latency",
        0.25,
        "ArduPlane HEADING_ALT_SPEED: ground-side latency from the autopilot's state to the heading command; "
        "the command leads the turn by it",
        "s",
        0.0,
        2.0,
    ),
    Param("signing_key_file", "", "MAVLink 2 signing key (32 raw bytes, 64 hex digits or base64); '' = no signing"),
    Param(
        "signing_setup",
        False,
        "Send the key to each autopilot with SETUP_SIGNING (in clear: a trusted link only) and accept its unsigned "
        "frames until it signs",
    ),
    Param("signing_allow_unsigned", [""], "Message names accepted unsigned when signing is on (e.g. RADIO_STATUS)"),
    Param("poll_rate", 50.0, "Rate at which the links are read and served", "Hz", 10.0, 500.0),
    Param("status_rate", 5.0, "Rate of /<id>/autopilot/status", "Hz", 0.5, 50.0),
    Param("diagnostics_rate", 1.0, "Rate of /diagnostics", "Hz", 0.1, 10.0),
    Param("ready_log_period", 10.0, "Period of the 'waiting for EKF/GPS' log line", "s", 1.0, 600.0),
)

# The core's setpoint modes are the message's.
_MODES = (
    (core.HOLD, AutopilotSetpoint.MODE_HOLD),
    (core.HEADING_ALT_SPEED, AutopilotSetpoint.MODE_HEADING_ALT_SPEED),
    (core.POSITION, AutopilotSetpoint.MODE_POSITION),
    (core.VELOCITY, AutopilotSetpoint.MODE_VELOCITY),
    (core.TAKEOFF, AutopilotSetpoint.MODE_TAKEOFF),
    (core.LAND, AutopilotSetpoint.MODE_LAND),
    (core.RETURN, AutopilotSetpoint.MODE_RETURN),
)
assert all(a == b for a, b in _MODES), "mavlink_link setpoint modes differ from AutopilotSetpoint.MODE_*"

_AUTOPILOT_TYPE = {
    core.ARDUPILOT: AutopilotStatus.AUTOPILOT_ARDUPILOT,
    core.PX4: AutopilotStatus.AUTOPILOT_PX4,
    core.OTHER: AutopilotStatus.AUTOPILOT_OTHER,
}
_FAULT_ACTION = {
    "none": FaultReport.ACTION_NONE,
    "hold": FaultReport.ACTION_NONE,
    "rtl": FaultReport.ACTION_RETURN,
    "land": FaultReport.ACTION_LAND,
}
_GPS_STATUS = {
    mavlink.GPS_FIX_TYPE_2D_FIX: NavSatStatus.STATUS_FIX,
    mavlink.GPS_FIX_TYPE_3D_FIX: NavSatStatus.STATUS_FIX,
    mavlink.GPS_FIX_TYPE_DGPS: NavSatStatus.STATUS_SBAS_FIX,
    mavlink.GPS_FIX_TYPE_RTK_FLOAT: NavSatStatus.STATUS_GBAS_FIX,
    mavlink.GPS_FIX_TYPE_RTK_FIXED: NavSatStatus.STATUS_GBAS_FIX,
}


@dataclass
class _Vehicle:
    spec: core.LinkSpec
    link: core.MavlinkLink
    transport: Transport
    pub_status: object
    pub_odom: object
    pub_gps: object
    pub_fault: object
    odom: Odometry
    last_global: int = 0
    last_gps: int = 0
    last_key: tuple = ()
    was_ok: bool = False


def _allowed_ids(entries: list[str]) -> frozenset[int]:
    out = set()
    for e in (x.strip() for x in entries if x.strip()):
        msg_id = int(e) if e.isdigit() else getattr(mavlink, f"MAVLINK_MSG_ID_{e.upper()}", None)
        if msg_id is None:
            raise ValueError(f"parameter 'signing_allow_unsigned': {e!r} is not a MAVLink message name or id")
        out.add(int(msg_id))
    return frozenset(out)


class MavlinkBridge(Node):
    def __init__(self, namespace: str = names.TEAM_NS) -> None:
        super().__init__("mavlink_bridge", namespace=namespace)
        p = declare(self, PARAMS)
        self.p = p
        if p["link_loss_action"] not in core.FAILSAFE_ACTIONS:
            raise AgentConfigError(
                f"parameter 'link_loss_action': {p['link_loss_action']!r} is not one of {', '.join(core.FAILSAFE_ACTIONS)}"
            )
        known = [v for v in p["vehicles"] if v.strip()]
        specs = core.parse_link_list(p["links"], known)
        if p["links_file"]:
            specs += core.links_from_reader(load_yaml(p["links_file"]), known)
            core.check_links(specs, known)
        if not specs:
            raise AgentConfigError(
                "no links: set 'links' (e.g. -p links:=\"['uav1=udpin://0.0.0.0:14550']\") or 'links_file'"
            )
        key = None
        if p["signing_key_file"]:
            key = load_key_file(p["signing_key_file"])
            warning = key_file_warning(p["signing_key_file"])
            if warning:
                self.get_logger().warn(warning)
        allowed = _allowed_ids(p["signing_allow_unsigned"])
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.errors = 0
        now = time.monotonic()
        self.vehicles: dict[str, _Vehicle] = {}
        try:
            for spec in specs:
                self.vehicles[spec.vehicle_id] = self._make_vehicle(spec, key, allowed, now)
        except OSError as exc:
            self._close_transports()
            raise AgentConfigError(f"links: {exc.strerror or exc}") from None
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS)
        self.create_timer(1.0 / p["poll_rate"], self._poll, clock=self.steady)
        self.create_timer(1.0 / p["status_rate"], self._publish_status, clock=self.steady)
        self.create_timer(1.0 / p["diagnostics_rate"], self._publish_diagnostics, clock=self.steady)
        signing = f"signing on (key {key_fingerprint(key)})" if key is not None else "signing off"
        self.get_logger().info(
            f"{len(specs)} link(s): {', '.join(f'{s.vehicle_id}={s.url}' for s in specs)}; "
            f"origin ({p['origin_lat']:.6f}, {p['origin_lon']:.6f}, {p['origin_alt']:.1f} m); "
            f"link_timeout {p['link_timeout']:g} s, link_loss_action {p['link_loss_action']}; {signing}"
        )

    def _make_vehicle(self, spec: core.LinkSpec, key: bytes | None, allowed: frozenset[int], now: float) -> _Vehicle:
        p = self.p
        signing = SigningConfig(key, link_id=spec.link_id, allow_unsigned=allowed) if key is not None else None
        cfg = core.LinkConfig(
            origin=(p["origin_lat"], p["origin_lon"], p["origin_alt"]),
            system_id=spec.system_id,
            gcs_system_id=p["gcs_system_id"],
            gcs_component_id=p["gcs_component_id"],
            heartbeat_period=1.0 / p["heartbeat_rate"],
            link_timeout=p["link_timeout"],
            command_timeout=p["command_timeout"],
            command_retries=p["command_retries"],
            setpoint_rate=p["setpoint_rate"],
            setpoint_timeout=p["setpoint_timeout"],
            offboard_warmup=p["offboard_warmup"],
            telemetry_rate=p["telemetry_rate"],
            status_telemetry_rate=p["status_telemetry_rate"],
            telemetry_timeout=p["telemetry_timeout"],
            link_loss_action=p["link_loss_action"],
            climb_gain=p["climb_gain"],
            max_climb_rate=p["max_climb_rate"],
            plane_lookahead=p["plane_lookahead"],
            reposition_period=p["reposition_period"],
            heading_latency=p["heading_latency"],
            ready_log_period=p["ready_log_period"],
            datagram=spec.url.datagram,
            signing=signing,
            fence=core.Fence(p["fence_radius"], p["fence_min_z"], p["fence_max_z"]),
            max_origin_distance=p["max_origin_distance"],
            signing_setup=bool(p["signing_setup"]) and key is not None,
        )
        transport = open_transport(spec.url, now)
        link = core.MavlinkLink(spec.vehicle_id, cfg, transport.send)
        vid = spec.vehicle_id
        odom = Odometry()
        odom.header.frame_id = "map"
        odom.child_frame_id = f"{vid}/base_link"
        v = _Vehicle(
            spec=spec,
            link=link,
            transport=transport,
            pub_status=self.create_publisher(
                AutopilotStatus, names.vehicle_topic(vid, names.AUTOPILOT_STATUS), names.COMMAND_QOS
            ),
            pub_odom=self.create_publisher(Odometry, names.vehicle_topic(vid, names.SIM_ODOM), names.ODOM_QOS),
            pub_gps=self.create_publisher(NavSatFix, names.vehicle_topic(vid, names.SIM_GPS), names.SENSOR_QOS),
            pub_fault=self.create_publisher(FaultReport, names.vehicle_topic(vid, names.FDI_FAULTS), names.EVENT_QOS),
            odom=odom,
        )
        self.create_subscription(
            AutopilotSetpoint,
            names.vehicle_topic(vid, names.AUTOPILOT_SETPOINT),
            lambda m, v=v: self._on_setpoint(v, m),
            names.COMMAND_QOS,
        )
        return v

    # -- inputs -----------------------------------------------------------------------
    def _on_setpoint(self, v: _Vehicle, m: AutopilotSetpoint) -> None:
        vid = v.spec.vehicle_id
        if m.vehicle_id and m.vehicle_id != vid:
            v.link.stats.setpoints_rejected += 1
            self.get_logger().warn(
                f"{vid}: refusing a setpoint for vehicle {m.vehicle_id!r} on /{vid}/{names.AUTOPILOT_SETPOINT}",
                throttle_duration_sec=5.0,
            )
            return
        sp = core.Setpoint(
            mode=int(m.mode),
            position=(m.position.x, m.position.y, m.position.z),
            velocity=(m.velocity.x, m.velocity.y, m.velocity.z),
            yaw=m.yaw,
            yaw_rate=m.yaw_rate,
            altitude=m.altitude,
            airspeed=m.airspeed,
        )
        v.link.set_setpoint(sp, time.monotonic())
        self._drain(v)

    # -- the loop -----------------------------------------------------------------------
    def _poll(self) -> None:
        now = time.monotonic()
        for v in self.vehicles.values():
            try:
                self._serve(v, now)
            except Exception as exc:  # one link's fault never takes the others (or the process) down
                self.errors += 1
                self.get_logger().error(
                    f"{v.spec.vehicle_id}: internal error serving the link ({self.errors} so far): {exc!r}",
                    throttle_duration_sec=5.0,
                )

    def _serve(self, v: _Vehicle, now: float) -> None:
        tr, link = v.transport, v.link
        tr.poll(now)
        for data, source in tr.receive():
            if not tr.accepts(source, link.link_ok):
                continue
            if link.feed(data, now):
                tr.learn(source)
        link.tick(now)
        if v.was_ok and not link.link_ok:
            tr.reset("no autopilot heartbeat", now)
        v.was_ok = link.link_ok
        self._drain(v)
        self._publish_telemetry(v)
        key = (link.mode_name(), link.telemetry.armed, link.link_ok)
        if key != v.last_key:
            v.last_key = key
            v.pub_status.publish(self._status(v))

    def _drain(self, v: _Vehicle) -> None:
        log = self.get_logger()
        for text in v.transport.drain_log():
            log.info(f"{v.spec.vehicle_id}: {text}")
        for ev in v.link.drain_events():
            if isinstance(ev, core.FaultEvent):
                self._publish_fault(v, ev)
            elif ev.level == "error":  # one call site per severity: rclpy refuses a site that changes it
                log.error(ev.text)
            elif ev.level == "warn":
                log.warn(ev.text)
            elif ev.level == "debug":
                log.debug(ev.text)
            else:
                log.info(ev.text)

    # -- outputs ------------------------------------------------------------------------
    def _publish_fault(self, v: _Vehicle, ev: core.FaultEvent) -> None:
        m = FaultReport(vehicle_id=v.spec.vehicle_id, fault=FaultReport.FAULT_HEARTBEAT_LOSS, active=ev.active)
        now = self.get_clock().now()
        m.header.stamp = now.to_msg()
        m.severity = FaultReport.SEVERITY_CRITICAL if ev.active else FaultReport.SEVERITY_INFO
        m.residual = float(ev.residual)
        m.threshold = float(ev.threshold)
        m.onset_time = now.nanoseconds * 1e-9 - float(ev.residual)
        m.action = _FAULT_ACTION[ev.action] if ev.active else FaultReport.ACTION_NONE
        m.replan_requested = False
        m.description = ev.description
        v.pub_fault.publish(m)

    def _status(self, v: _Vehicle) -> AutopilotStatus:
        s = v.link.status()
        m = AutopilotStatus(vehicle_id=s.vehicle_id)
        m.header.stamp = self.get_clock().now().to_msg()
        m.autopilot_type = _AUTOPILOT_TYPE.get(s.flavour, AutopilotStatus.AUTOPILOT_OTHER)
        m.vehicle_model = s.vehicle_model
        m.mode = s.mode
        m.setpoint_mode = s.setpoint_mode
        m.armed = s.armed
        m.link_ok = s.link_ok
        m.last_setpoint_age = float(s.last_setpoint_age)
        m.battery_fraction = float(s.battery_fraction)
        m.fuel_fraction = math.nan
        m.throttle = float(s.throttle)
        m.active_faults = [FaultReport.FAULT_HEARTBEAT_LOSS] if s.heartbeat_loss else []
        m.airspeed = float(s.airspeed)  # VFR_HUD.airspeed
        return m

    def _publish_status(self) -> None:
        for v in self.vehicles.values():
            v.pub_status.publish(self._status(v))

    def _publish_telemetry(self, v: _Vehicle) -> None:
        t = v.link.telemetry
        if t.global_count != v.last_global:
            v.last_global = t.global_count
            pos = v.link.position_enu()
            if pos is not None:
                v.pub_odom.publish(self._odom(v, pos))
        if t.gps_count != v.last_gps:
            v.last_gps = t.gps_count
            if t.fix_type >= mavlink.GPS_FIX_TYPE_2D_FIX:  # without a fix its lat/lon are 0, 0: not a position
                v.pub_gps.publish(self._gps(v))

    def _odom(self, v: _Vehicle, pos: np.ndarray) -> Odometry:
        t, m = v.link.telemetry, v.odom
        m.header.stamp = self.get_clock().now().to_msg()
        pp = m.pose.pose
        pp.position.x, pp.position.y, pp.position.z = (float(c) for c in pos)
        _, q = frames.attitude_to_enu_flu(*t.attitude) if math.isfinite(t.attitude_time) else (None, (0, 0, 0, 1.0))
        pp.orientation.x, pp.orientation.y, pp.orientation.z, pp.orientation.w = (float(c) for c in q)
        v_body = frames.quaternion_rotate_inverse(np.asarray(q, dtype=float), v.link.velocity_enu())
        tw = m.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = (float(c) for c in v_body)
        tw.angular.x, tw.angular.y, tw.angular.z = (float(c) for c in frames.frd_to_flu(np.array(t.rates)))
        return m

    def _gps(self, v: _Vehicle) -> NavSatFix:
        t = v.link.telemetry
        m = NavSatFix()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = f"{v.spec.vehicle_id}/gps"
        m.status.status = _GPS_STATUS.get(t.fix_type, NavSatStatus.STATUS_NO_FIX)
        m.status.service = NavSatStatus.SERVICE_GPS
        m.latitude, m.longitude, m.altitude = t.gps_lat_e7 * 1e-7, t.gps_lon_e7 * 1e-7, t.gps_alt_mm * 1e-3
        if t.h_acc_mm > 0 and t.v_acc_mm > 0:  # MAVLink 2 accuracy fields (1 sigma)
            h, vv = (t.h_acc_mm * 1e-3) ** 2, (t.v_acc_mm * 1e-3) ** 2
            m.position_covariance = [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, vv]
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        elif t.eph not in (0, 0xFFFF):  # from the dilution of precision, 1 m user range error assumed
            h = (t.eph * 1e-2) ** 2
            vv = (t.epv * 1e-2) ** 2 if t.epv not in (0, 0xFFFF) else 4.0 * h
            m.position_covariance = [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, vv]
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
        else:
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        return m

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        out = DiagnosticArray()
        out.header.stamp = self.get_clock().now().to_msg()
        for vid, v in self.vehicles.items():
            values = v.link.diagnostics(now)
            values["transport_errors"] = str(v.transport.errors)
            values["transport_reconnects"] = str(v.transport.reconnects)
            values["internal_errors"] = str(self.errors)
            values["foreign_sources_dropped"] = str(v.transport.foreign_dropped)
            st = DiagnosticStatus(name=f"{self.get_name()}: {vid}", hardware_id=str(v.spec.url))
            link = v.link
            if link.target is None:
                st.level, st.message = DiagnosticStatus.WARN, "no autopilot heard yet"
            elif not link.link_ok:
                st.level, st.message = DiagnosticStatus.ERROR, "link lost (no heartbeat)"
            else:
                ready, why = link.readiness()
                st.level = DiagnosticStatus.OK if ready else DiagnosticStatus.WARN
                st.message = f"{link.flavour} {values['vehicle']} {values['mode']}" + (
                    "" if ready else f"; not ready: {why}"
                )
            st.values = [KeyValue(key=k, value=val) for k, val in values.items()]
            out.status.append(st)
        self.pub_diag.publish(out)

    # -- shutdown -------------------------------------------------------------------------
    def _close_transports(self) -> None:
        for v in getattr(self, "vehicles", {}).values():
            v.transport.close()

    def destroy_node(self) -> None:
        self._close_transports()
        super().destroy_node()


def main(args=None) -> int:
    return run_agent(MavlinkBridge, args)
