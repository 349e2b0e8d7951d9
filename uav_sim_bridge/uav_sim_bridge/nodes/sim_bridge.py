"""sim_bridge (/sim): JSBSim 6-DOF team simulator with baseline autopilots and /clock.

    ros2 run uav_sim_bridge sim_bridge --ros-args -p scenario_file:=circle5.yaml [-p lockstep:=true]

Publishes   /clock, /<id>/sim/odom (nav_msgs/Odometry, ground truth: pose ENU,
            twist in base_link FLU), /<id>/sim/gps (sensor_msgs/NavSatFix: the
            vehicle's GPS receiver, noise and GPS faults; NO_FIX with NaN position
            while the GPS is lost), /<id>/autopilot/status (AutopilotStatus),
            /sim/ground_truth (TrackArray: every vehicle, target and obstacle; obstacles with their radius),
            /sim/faults (FaultReport: ground truth of injected faults)
Subscribes  /<id>/autopilot/setpoint (AutopilotSetpoint: every mode, for every
            vehicle model - semantics in uav_sim_bridge/models/setpoint_modes.py)

Time: real time at `real_time_factor`, or lockstep: at every control tick
(`lockstep_rate`) the simulator waits until every vehicle's setpoint stamped
with that tick has arrived, so a run goes as fast as the stack can answer.
In lockstep a setpoint is never applied when it happens to arrive: it is taken
in, and every setpoint taken in is applied at the end of the next tick's wait,
in arrival order per vehicle - so the step at which it acts does not depend on
process timing (what this guarantees: uav_sim_bridge/README.md, "Time").
The scenario is validated before anything is published; a bad file ends the
process with status 2 and a message naming the file and the key.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix, NavSatStatus

from uav_sim_bridge import names
from uav_sim_bridge.frames import quaternion_tuple_from_euler
from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint
from uav_sim_bridge.mavlink_signing import SigningConfig, load_key_file
from uav_sim_bridge.models.gps import GpsFix, GpsParams
from uav_sim_bridge.models.setpoint_modes import LOITER_RADIUS, MODE_NAMES, Setpoint
from uav_sim_bridge.models.types import AircraftState
from uav_sim_bridge.scenario import HOVERING_MODELS, ConfigError, VehicleSpec, check_vehicle_id, load_scenario
from uav_sim_bridge.sim_core import FAULTS, Periodic, TeamSimulator, mavlink_command
from uav_sim_bridge.truth_log import TruthLog
from uav_team_common.names import SIM_GPS  # not re-exported by uav_sim_bridge.names (yet)
from uav_team_common.params import Param, declare
from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, FaultReport, Track, TrackArray
from uav_team_msgs.srv import InjectFault, RemoveVehicle, SetWind, SpawnVehicle

CLASS_TARGET, CLASS_OBSTACLE, CLASS_VEHICLE = 1, 2, 3  # Detection.CLASS_*
FAULT_CODES = {
    "engine_out": FaultReport.FAULT_ENGINE_OUT,
    "surface_stuck": FaultReport.FAULT_SURFACE_STUCK,
    "heartbeat_loss": FaultReport.FAULT_HEARTBEAT_LOSS,
    "gps_loss": FaultReport.FAULT_GPS_LOSS,
    "gps_bias": FaultReport.FAULT_GPS_BIAS,
    "sensor_noise": FaultReport.FAULT_SENSOR_NOISE,
    "comm_loss": FaultReport.FAULT_COMM_LOSS,
}
assert set(FAULT_CODES) == set(FAULTS)
assert all(getattr(AutopilotSetpoint, f"MODE_{name}") == code for code, name in MODE_NAMES.items())
FAULT_NAMES = {code: name for name, code in FAULT_CODES.items()}

PARAMS = (
    Param("scenario_file", "", "Scenario YAML (absolute, or relative to share/uav_sim_bridge/scenarios)"),
    Param("real_time_factor", 1.0, "Simulated seconds per wall second when not in lockstep", "", 0.01, 1000.0),
    Param("lockstep", False, "Advance only when every vehicle's setpoint for the tick has arrived"),
    Param("lockstep_rate", 20.0, "Control tick rate the lockstep waits on (= vehicle_control rate)", "Hz", 1.0, 120.0),
    Param(
        "lockstep_timeout",
        10.0,
        "Wall time to wait for a tick's setpoints before going on without them",
        "s",
        0.1,
        3600.0,
    ),
    Param(
        "start_timeout", 120.0, "Lockstep: wall time to wait for every vehicle's controller at start", "s", 0.0, 3600.0
    ),
    Param("physics_rate", 120.0, "JSBSim integration rate", "Hz", 10.0, 2000.0),
    Param("autopilot_rate", 50.0, "Baseline autopilot loop rate", "Hz", 1.0, 500.0),
    Param("odom_rate", 50.0, "Rate of /<id>/sim/odom", "Hz", 1.0, 500.0),
    Param("status_rate", 5.0, "Rate of /<id>/autopilot/status", "Hz", 0.1, 100.0),
    Param("ground_truth_rate", 10.0, "Rate of /sim/ground_truth", "Hz", 0.1, 500.0),
    Param("clock_rate", 50.0, "Rate of /clock (also published at every lockstep tick)", "Hz", 1.0, 2000.0),
    Param(
        "setpoint_timeout", 1.0, "A vehicle whose setpoints are older than this holds its last command", "s", 0.05, 60.0
    ),
    Param(
        "loiter_radius",
        LOITER_RADIUS,
        "Fixed-wing loiter radius of HOLD, POSITION, RETURN, LAND (raised to 1.25 x the minimum turn radius)",
        "m",
        1.0,
        10000.0,
    ),
    Param("gps_rate", 10.0, "Rate of /<id>/sim/gps", "Hz", 0.1, 100.0),
    Param("gps_noise_horizontal", 1.0, "GPS noise, 1-sigma, per horizontal axis (white)", "m", 0.0, 1000.0),
    Param("gps_noise_vertical", 2.0, "GPS noise, 1-sigma, vertical (white)", "m", 0.0, 1000.0),
    Param("duration", -1.0, "Stop after this much simulated time; -1 = the scenario's, 0 = never", "s", -1.0, 1e7),
    Param(
        "record_dir",
        "",
        "If set, write the ground-truth time series there (trajectories.csv, and ground_truth.npz at full precision)",
    ),
    Param("mavlink_signing_key_file", "", "MAVLink 2 signing key of the vehicles' MAVLink endpoints ('' = no signing)"),
)


def _resolve(path: str) -> Path:
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    return Path(get_package_share_directory("uav_sim_bridge")) / "scenarios" / path


def _stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


#: The simulator's publishers and setpoint subscriptions go without rclpy's default QoS/type-
#: incompatibility event handlers: each adds two waitables that every spin of the executor rebuilds
#: into its wait set (4 endpoints per vehicle: 8 N waitables, most of the executor's cost per spin). A
#: mismatch is still reported, by the peer node's own handlers (rclpy's default on its endpoint).
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
_NO_SUB_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)


def _rotate_inverse(q: tuple, v: tuple) -> tuple[float, float, float]:
    """Rotate v by the inverse of unit quaternion q = (x, y, z, w) (map -> body); plain floats, it is hot."""
    x, y, z, w = -q[0], -q[1], -q[2], q[3]
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


class SimBridge(Node):
    def __init__(self) -> None:
        super().__init__("sim_bridge", namespace="/sim")
        p = declare(self, PARAMS)
        if not p["scenario_file"]:
            raise ConfigError("<parameter>", "scenario_file", "required: the scenario YAML to simulate")
        self.p = p
        self.scenario = load_scenario(_resolve(p["scenario_file"]))
        gps = GpsParams(p["gps_noise_horizontal"], p["gps_noise_vertical"])
        self.sim = TeamSimulator(
            self.scenario, p["physics_rate"], p["autopilot_rate"], loiter_radius=p["loiter_radius"], gps=gps
        )
        self.ids = self.scenario.vehicle_ids()
        self.duration = self.scenario.duration if p["duration"] < 0 else p["duration"]
        pr = p["physics_rate"]
        self.sched = {
            "odom": Periodic(p["odom_rate"], pr),
            "status": Periodic(p["status_rate"], pr),
            "truth": Periodic(p["ground_truth_rate"], pr),
            "gps": Periodic(p["gps_rate"], pr),
            "clock": Periodic(p["clock_rate"], pr),
            "tick": Periodic(p["lockstep_rate"], pr),
            "intake": Periodic(p["lockstep_rate"], pr),
        }
        self.last_setpoint: dict[str, float] = {}  # sim time of the newest setpoint received
        self.answered: dict[str, float] = {}  # stamp of the newest setpoint
        self.rejected: dict[str, int] = {}
        self.lockstep_members: set[str] = set(self.ids)  # spawned vehicles join at their first setpoint
        self.lockstep_misses = 0
        self.records: list[tuple] = []
        self.truth_log = TruthLog()
        self.inbox: list[tuple[str, AutopilotSetpoint]] = []  # lockstep: setpoints taken in, applied at the next tick
        self.pub_odom: dict = {}
        self._odom_msgs: dict[str, Odometry] = {}  # one message object per vehicle and topic, refilled (hot path)
        self._gps_msgs: dict[str, NavSatFix] = {}
        self._status_msgs: dict[str, AutopilotStatus] = {}
        self._tracks: dict[tuple[int, str], Track] = {}  # (object class, id)
        self._truth_msg = TrackArray()
        self.collisions = 0  # vehicles that entered a building or the ground (logged as errors)
        self._truth_msg.header.frame_id = "map"
        self.pub_gps: dict = {}
        self.pub_status: dict = {}
        self.sub_setpoint: dict = {}

        self.pub_clock = self.create_publisher(Clock, names.CLOCK, names.CLOCK_QOS, event_callbacks=_NO_EVENTS)
        self.pub_truth = self.create_publisher(
            TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, event_callbacks=_NO_EVENTS
        )
        for v in self.ids:
            self._wire(v)
        self.create_service(SpawnVehicle, names.SPAWN_VEHICLE_SRV, self._on_spawn)
        self.create_service(RemoveVehicle, names.REMOVE_VEHICLE_SRV, self._on_remove)
        self.create_service(SetWind, names.SET_WIND_SRV, self._on_set_wind)
        self.create_service(InjectFault, names.INJECT_FAULT_SRV, self._on_inject_fault)
        self.mavlink: dict[str, MavlinkVehicleEndpoint] = {}
        o = self.scenario.origin
        key_file = p["mavlink_signing_key_file"]
        signing = SigningConfig(load_key_file(key_file)) if key_file else None  # a bad key: ValueError, exit 2
        for i, v in enumerate(self.scenario.vehicles):
            if v.mavlink_port:
                self.mavlink[v.id] = MavlinkVehicleEndpoint(
                    system_id=i + 1,
                    port=v.mavlink_port,
                    vehicle_type="multirotor",
                    origin=(o.lat, o.lon, o.alt),
                    signing=signing,
                )
                self.lockstep_members.discard(v.id)  # flown by its MAVLink client, not by ROS setpoints
                self.get_logger().info(f"{v.id}: MAVLink endpoint on udp 127.0.0.1:{v.mavlink_port}, system id {i + 1}")
        self.pub_faults = self.create_publisher(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
        mode = "lockstep" if p["lockstep"] else f"real time x{p['real_time_factor']:g}"
        self.get_logger().info(
            f"scenario '{self.scenario.name}' ({self.scenario.file}): {len(self.ids)} vehicles {self.ids}, "
            f"{len(self.scenario.targets)} targets, {mode}, duration {self.duration:g} s"
        )

    def _wire(self, v: str) -> None:
        """Publishers and the setpoint subscription of one vehicle."""
        self.last_setpoint[v] = -math.inf
        self.answered[v] = -math.inf
        self.rejected[v] = 0
        pub = self.create_publisher
        self.pub_odom[v] = pub(
            Odometry, names.vehicle_topic(v, names.SIM_ODOM), names.ODOM_QOS, event_callbacks=_NO_EVENTS
        )
        self.pub_gps[v] = pub(NavSatFix, names.vehicle_topic(v, SIM_GPS), names.SENSOR_QOS, event_callbacks=_NO_EVENTS)
        self.pub_status[v] = pub(
            AutopilotStatus,
            names.vehicle_topic(v, names.AUTOPILOT_STATUS),
            names.COMMAND_QOS,
            event_callbacks=_NO_EVENTS,
        )
        self.sub_setpoint[v] = self.create_subscription(
            AutopilotSetpoint,
            names.vehicle_topic(v, names.AUTOPILOT_SETPOINT),
            lambda m, v=v: self._on_setpoint(v, m),
            names.COMMAND_QOS,
            event_callbacks=_NO_SUB_EVENTS,
        )

    def _unwire(self, v: str) -> None:
        for d in (self._odom_msgs, self._gps_msgs, self._status_msgs):
            d.pop(v, None)
        self._tracks.pop((CLASS_VEHICLE, v), None)
        self.destroy_publisher(self.pub_odom.pop(v))
        self.destroy_publisher(self.pub_gps.pop(v))
        self.destroy_publisher(self.pub_status.pop(v))
        self.destroy_subscription(self.sub_setpoint.pop(v))
        for d in (self.last_setpoint, self.answered, self.rejected):
            d.pop(v, None)
        self.lockstep_members.discard(v)

    # -- run-time control -----------------------------------------------------------
    def _on_spawn(self, req: SpawnVehicle.Request, res: SpawnVehicle.Response) -> SpawnVehicle.Response:
        spec = VehicleSpec(
            req.vehicle_id,
            req.model or "zagi_mav",
            (req.position.x, req.position.y, req.position.z),
            req.yaw,
            req.speed,
        )
        try:
            check_vehicle_id(spec.id)
            if spec.airspeed <= 0 and spec.model not in HOVERING_MODELS:
                raise ValueError(f"speed must be > 0 m/s for a fixed-wing start, got {spec.airspeed}")
            self.sim.add_vehicle(spec)
        except ValueError as exc:
            res.success, res.message = False, f"spawn refused: {exc}"
            self.get_logger().warn(res.message)
            return res
        self.ids.append(spec.id)
        self._wire(spec.id)
        res.success = True
        res.message = f"spawned {spec.id} ({spec.model}) at t={self.sim.t:.2f} s"
        self.get_logger().info(res.message + "; it joins the lockstep at its first setpoint")
        return res

    def _on_remove(self, req: RemoveVehicle.Request, res: RemoveVehicle.Response) -> RemoveVehicle.Response:
        try:
            self.sim.remove_vehicle(req.vehicle_id)
        except ValueError as exc:
            res.success, res.message = False, f"remove refused: {exc}"
            self.get_logger().warn(res.message)
            return res
        self.ids.remove(req.vehicle_id)
        self._unwire(req.vehicle_id)
        res.success, res.message = True, f"removed {req.vehicle_id} at t={self.sim.t:.2f} s"
        self.get_logger().info(res.message)
        return res

    def _on_set_wind(self, req: SetWind.Request, res: SetWind.Response) -> SetWind.Response:
        w = (req.wind.x, req.wind.y, req.wind.z)
        try:
            self.sim.set_wind(w, turbulence=req.turbulence)  # the request sets both; turbulence 0 = none
        except ValueError as exc:
            res.success, res.message = False, f"wind refused: {exc}"
            self.get_logger().warn(res.message)
            return res
        res.success, res.message = (
            True,
            (
                f"wind set to ({w[0]:g}, {w[1]:g}, {w[2]:g}) m/s ENU, turbulence sigma_w {self.sim.turbulence:g} m/s"
                f" at t={self.sim.t:.2f} s"
            ),
        )
        self.get_logger().info(res.message)
        return res

    def _start_fault(self, vid: str, fault: str, magnitude: float, duration: float) -> str:
        f = self.sim.inject_fault(vid, fault, magnitude, duration)
        self._report_fault(f, active=True)
        until = "permanent" if math.isinf(f.end) else f"until t={f.end:.2f} s"
        msg = f"{fault} on {vid} from t={f.onset:.4f} s ({until}, magnitude {magnitude:g})"
        self.get_logger().warn(f"fault injected: {msg}")
        return msg

    def _report_fault(self, f, active: bool) -> None:
        """Ground truth of an injected fault on /sim/faults (not a detection: FDI's job)."""
        m = FaultReport(
            vehicle_id=f.vehicle_id, fault=FAULT_CODES[f.fault], severity=FaultReport.SEVERITY_CRITICAL, active=active
        )
        m.header.stamp = _stamp(self.sim.t)
        m.onset_time = float(f.onset)
        m.residual = float(f.magnitude)
        m.description = f"injected by the simulator ({'started' if active else 'ended'})"
        self.pub_faults.publish(m)

    def _on_inject_fault(self, req: InjectFault.Request, res: InjectFault.Response) -> InjectFault.Response:
        name = FAULT_NAMES.get(req.fault)
        try:
            if name is None:
                raise ValueError(
                    f"fault code {req.fault} is not simulated yet (simulated: "
                    + ", ".join(f"{c}={n}" for c, n in sorted(FAULT_NAMES.items()))
                    + ")"
                )
            res.message = self._start_fault(req.vehicle_id, name, req.magnitude, req.duration)
            res.success = True
        except ValueError as exc:
            res.success, res.message = False, f"fault refused: {exc}"
            self.get_logger().warn(res.message)
        return res

    def _serve_mavlink(self) -> None:
        for vid, ep in self.mavlink.items():
            v = self.sim.vehicles.get(vid)
            if v is None:
                continue
            ep.update_state(v.state(), throttle=v.throttle)
            if ep.poll(self.sim.t):
                intent = ep.intent()
                self.sim.set_command(vid, mavlink_command(intent))
                self.get_logger().info(
                    f"{vid}: MAVLink {intent.mode} {'armed' if intent.armed else 'disarmed'}: {intent.kind}"
                )

    def _heartbeat_lost(self, vid: str) -> bool:
        return any(f.fault == "heartbeat_loss" for f in self.sim.active_faults(vid))

    def _run_events(self) -> None:
        for f in self.sim.start_due_events():
            self._report_fault(f, active=True)
            until = "permanent" if math.isinf(f.end) else f"until t={f.end:.2f} s"
            self.get_logger().warn(
                f"fault injected (scheduled): {f.fault} on {f.vehicle_id} from t={f.onset:.4f} s "
                f"({until}, magnitude {f.magnitude:g})"
            )

    # -- inputs -------------------------------------------------------------------
    def _on_setpoint(self, vid: str, m: AutopilotSetpoint) -> None:
        if vid not in self.sim.vehicles:
            return  # removed while the message was in flight
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        self.answered[vid] = max(self.answered[vid], t)
        self.lockstep_members.add(vid)
        if self.p["lockstep"]:
            self.inbox.append((vid, m))  # applied at the end of the next tick's wait (_apply_inbox)
            return
        self._apply_setpoint(vid, m)

    def _apply_inbox(self) -> None:
        """Lockstep: apply every setpoint taken in since the last tick, now (at the tick's physics step)."""
        inbox, self.inbox = self.inbox, []
        for vid, m in inbox:
            if vid in self.sim.vehicles:
                self._apply_setpoint(vid, m)

    def _apply_setpoint(self, vid: str, m: AutopilotSetpoint) -> None:
        if self._heartbeat_lost(vid):
            return  # the link to this autopilot is down: nothing arrives
        if vid in self.mavlink:
            self._reject(vid, "this vehicle is flown by its MAVLink client")
            return
        sp = Setpoint(
            mode=m.mode,
            yaw=m.yaw,
            yaw_rate=m.yaw_rate,
            altitude=m.altitude,
            airspeed=m.airspeed,
            position=(m.position.x, m.position.y, m.position.z),
            velocity=(m.velocity.x, m.velocity.y, m.velocity.z),
        )
        why = self.sim.set_setpoint(vid, sp)
        if why:
            self._reject(vid, why)
            return
        self.last_setpoint[vid] = self.sim.t

    def _reject(self, vid: str, why: str) -> None:
        self.rejected[vid] += 1
        self.get_logger().warn(
            f"{vid}: rejected setpoint ({why}); {self.rejected[vid]} so far", throttle_duration_sec=5.0
        )

    # -- outputs ------------------------------------------------------------------
    def _odom(self, vid: str, s: AircraftState, stamp) -> Odometry:
        # One message object per vehicle, refilled: publish() serializes it at once (hot path).
        m = self._odom_msgs.get(vid)
        if m is None:
            m = self._odom_msgs[vid] = Odometry()
            m.header.frame_id = "map"
            m.child_frame_id = f"{vid}/base_link"
        m.header.stamp = stamp
        pp = m.pose.pose
        p, o = pp.position, pp.orientation
        p.x, p.y, p.z = s.position.tolist()
        q = quaternion_tuple_from_euler(*s.rpy.tolist())
        o.x, o.y, o.z, o.w = q
        # REP 105 / nav_msgs: twist in the child frame (base_link, FLU).
        tw = m.twist.twist
        lin, ang = tw.linear, tw.angular
        lin.x, lin.y, lin.z = _rotate_inverse(q, s.velocity.tolist())
        ang.x, ang.y, ang.z = s.body_rates.tolist()
        return m

    def _publish(self, force_clock: bool = False) -> bool:
        """Publish whatever is due at this step; True if anything was."""
        k, t = self.sim.k, self.sim.t
        due = {name: self.sched[name].due(k) for name in ("clock", "odom", "status", "truth", "gps")}
        if force_clock:
            due["clock"] = True
        if not any(due.values()):
            return False
        stamp = _stamp(t)
        if due["clock"]:
            self.pub_clock.publish(Clock(clock=stamp))
        states = self.sim.states() if (due["odom"] or due["truth"] or due["gps"]) else {}
        if due["odom"]:
            for vid, s in states.items():
                self.pub_odom[vid].publish(self._odom(vid, s, stamp))
        record = bool(self.p["record_dir"])
        if due["gps"]:
            for vid, s in states.items():
                fix = self.sim.gps_fix(vid, s)
                self.pub_gps[vid].publish(self._gps(vid, fix, stamp))
                if record:
                    self.truth_log.add_fix(t, vid, fix)
        if due["status"]:
            for vid in self.ids:
                if not self._heartbeat_lost(vid):
                    self.pub_status[vid].publish(self._status(vid, t, stamp))
        if due["truth"]:
            self.pub_truth.publish(self._truth(states, stamp))
            for vid, what in self.sim.check_collisions(states):
                self.collisions += 1
                self.get_logger().error(
                    f"COLLISION #{self.collisions}: {vid} is in the {what} at t = {t:.2f} s, "
                    f"position {', '.join(f'{x:.1f}' for x in states[vid].position)} m"
                )
            if record:
                self.truth_log.add_states(t, states)
                for vid, s in states.items():
                    self.records.append(
                        (
                            round(t, 6),
                            vid,
                            *(round(float(x), 3) for x in s.position),
                            round(float(s.rpy[2]), 5),
                            round(float(s.airspeed), 3),
                        )
                    )
        return True

    def _gps(self, vid: str, fix: GpsFix, stamp) -> NavSatFix:
        m = self._gps_msgs.get(vid)  # refilled: every field is set below
        if m is None:
            m = self._gps_msgs[vid] = NavSatFix()
            m.header.frame_id = f"{vid}/base_link"
            m.status.service = NavSatStatus.SERVICE_GPS
        m.header.stamp = stamp
        m.status.status = NavSatStatus.STATUS_FIX if fix.fix else NavSatStatus.STATUS_NO_FIX
        m.latitude, m.longitude, m.altitude = float(fix.lat), float(fix.lon), float(fix.alt)
        if fix.fix:  # ENU about the fix (sensor_msgs/NavSatFix)
            h, v = fix.sigma_horizontal**2, fix.sigma_vertical**2
            m.position_covariance = [h, 0.0, 0.0, 0.0, h, 0.0, 0.0, 0.0, v]
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        else:
            m.position_covariance = [0.0] * 9
            m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        return m

    def _status(self, vid: str, t: float, stamp) -> AutopilotStatus:
        age = t - self.last_setpoint[vid]
        ap = self.sim.autopilots[vid]
        m = self._status_msgs.get(vid)  # refilled: every field is set below
        if m is None:
            m = self._status_msgs[vid] = AutopilotStatus(
                vehicle_id=vid, autopilot_type=AutopilotStatus.AUTOPILOT_SIMULATED
            )
        m.header.stamp = stamp
        m.vehicle_model = self.sim.models[vid]
        # The mode being flown (a stale setpoint keeps being flown: see last_setpoint_age).
        m.mode = self.mavlink[vid].mode if vid in self.mavlink else ap.mode_name
        m.setpoint_mode = ap.mode
        m.armed, m.link_ok = ap.armed, True
        m.last_setpoint_age = float(age) if math.isfinite(age) else -1.0
        m.battery_fraction = float("nan")
        m.fuel_fraction = float("nan")
        m.throttle = float(ap.throttle)
        m.active_faults = [FAULT_CODES[f.fault] for f in self.sim.active_faults(vid)]
        m.airspeed = float(ap.state().airspeed)  # the model's true airspeed (JSBSim vt-fps; kinematic |v - wind|)
        return m

    def _track(
        self, tid: str, object_class: int, stamp, position: np.ndarray, velocity: np.ndarray, radius: float = 0.0
    ) -> Track:
        tr = self._tracks.get((object_class, tid))  # one Track per object, refilled
        if tr is None:
            tr = self._tracks[(object_class, tid)] = Track(track_id=tid, object_class=object_class, sources=["sim"])
            tr.header.frame_id = "map"
        tr.header.stamp = stamp
        p, v = tr.position, tr.velocity
        p.x, p.y, p.z = position.tolist()
        v.x, v.y, v.z = velocity.tolist()
        tr.radius = float(radius)
        return tr

    def _truth(self, states: dict[str, AircraftState], stamp) -> TrackArray:
        out = self._truth_msg
        out.header.stamp = stamp
        tracks = [self._track(vid, CLASS_VEHICLE, stamp, s.position, s.velocity) for vid, s in states.items()]
        tracks += [self._track(tg.id, CLASS_TARGET, stamp, tg.position, tg.velocity) for tg in self.sim.targets()]
        tracks += [
            self._track(ob.id, CLASS_OBSTACLE, stamp, ob.position, ob.velocity, ob.radius)
            for ob in self.sim.obstacles()
        ]
        out.tracks = tracks
        return out

    def write_record(self) -> None:
        d = self.p["record_dir"]
        if not d:
            return
        Path(d).mkdir(parents=True, exist_ok=True)
        f = Path(d) / "trajectories.csv"
        with f.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "vehicle_id", "x", "y", "z", "yaw", "airspeed"])
            w.writerows(self.records)
        npz = self.truth_log.save(Path(d) / "ground_truth.npz")
        self.get_logger().info(f"wrote {len(self.records)} samples to {f} (full precision: {npz})")

    # -- the loop -----------------------------------------------------------------
    def _all_answered(self, t: float) -> list[str]:
        """Lockstep members that have not answered tick t yet."""
        return [v for v in self.ids if v in self.lockstep_members and self.answered[v] < t - 1e-6]

    def _wait(self, ex: SingleThreadedExecutor, ready, timeout: float, what: str) -> bool:
        """Spin until ready() is true or `timeout` wall seconds passed; re-publish time meanwhile."""
        t0 = time.monotonic()
        last_pub = t0
        while rclpy.ok():
            if ready():
                return True
            now = time.monotonic()
            if now - t0 > timeout:
                return False
            if now - last_pub > 0.5:  # late joiners (volatile QoS) need the current time and state
                last_pub = now
                stamp = _stamp(self.sim.t)
                self.pub_clock.publish(Clock(clock=stamp))
                states = self.sim.states()
                for vid, s in states.items():
                    self.pub_odom[vid].publish(self._odom(vid, s, stamp))
                self.pub_truth.publish(self._truth(states, stamp))
                self.get_logger().info(f"waiting for {what}", throttle_duration_sec=10.0)
            # Blocks until a callback is ready (an answer returns at once): a short timeout here only burns
            # the CPU the controllers need (500 empty wake-ups per second at 2 ms).
            ex.spin_once(timeout_sec=0.05)
        return False

    def run(self, ex: SingleThreadedExecutor) -> None:
        p = self.p
        lockstep = p["lockstep"]
        self._publish(force_clock=True)
        self.sched["tick"].due(0)  # ticks are answered from t = 1/lockstep_rate on
        if lockstep:

            def controllers_up() -> bool:
                return all(
                    self.count_publishers(names.vehicle_topic(v, names.AUTOPILOT_SETPOINT)) > 0
                    and self.count_subscribers(names.vehicle_topic(v, names.SIM_ODOM)) > 0
                    for v in self.ids
                )

            if not self._wait(ex, controllers_up, p["start_timeout"], "every vehicle's sensing and vehicle control"):
                missing = [
                    v for v in self.ids if self.count_publishers(names.vehicle_topic(v, names.AUTOPILOT_SETPOINT)) == 0
                ]
                self.get_logger().warn(f"starting without controllers for {missing} after {p['start_timeout']:g} s")
        wall0 = time.monotonic()
        cpu0 = time.process_time()  # this process's CPU (all its threads, DDS included)
        t_wall_report = wall0
        rtf = p["real_time_factor"]
        while rclpy.ok():
            if self.duration > 0 and self.sim.t >= self.duration - 1e-9:
                wall = time.monotonic() - wall0
                cpu = time.process_time() - cpu0
                self.get_logger().info(
                    f"duration {self.duration:g} s reached: {self.sim.t:.1f} s simulated in {wall:.1f} s of wall time "
                    f"(real-time factor {self.sim.t / max(wall, 1e-9):.2f}); {self.lockstep_misses} lockstep ticks timed out; "
                    f"CPU {cpu:.1f} s ({self.sim.t / max(cpu, 1e-9):.2f} simulated s per CPU s)"
                )
                return
            for f in self.sim.step():
                self._report_fault(f, active=False)
            if self.sim.pending_events:
                self._run_events()
            tick = lockstep and self.sched["tick"].due(self.sim.k)
            self._publish(force_clock=tick)
            if tick:
                t = self.sim.t
                ok = self._wait(
                    ex, lambda t=t: not self._all_answered(t), p["lockstep_timeout"], f"setpoints for t={t:.2f}"
                )
                self._apply_inbox()  # at this physics step, whenever within the wait they arrived
                if not ok and rclpy.ok():
                    self.lockstep_misses += 1
                    self.get_logger().warn(
                        f"lockstep: no setpoint for t={t:.2f} s from {self._all_answered(t)} within {p['lockstep_timeout']:g} s; going on",
                        throttle_duration_sec=5.0,
                    )
            elif not lockstep:
                target = wall0 + self.sim.t / rtf
                while rclpy.ok():
                    left = target - time.monotonic()
                    if left <= 0:
                        break
                    ex.spin_once(timeout_sec=left)
            if self.sched["intake"].due(self.sim.k):  # take in setpoints at the control rate, not every step
                ex.spin_once(timeout_sec=0)
                if self.mavlink:
                    self._serve_mavlink()
            now = time.monotonic()
            if now - t_wall_report > 10.0:
                self.get_logger().info(f"t = {self.sim.t:.1f} s, real-time factor {self.sim.t / (now - wall0):.2f}")
                t_wall_report = now


def main(args=None) -> int:
    rclpy.init(args=args)
    try:
        node = SimBridge()
    except (ConfigError, ValueError, RuntimeError) as exc:
        print(f"[sim_bridge] refusing to start: {exc}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        node.run(ex)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.write_record()
        for ep in node.mavlink.values():
            ep.close()
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown()
    return 0
