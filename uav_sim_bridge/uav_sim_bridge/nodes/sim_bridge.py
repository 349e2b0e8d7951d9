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
Checkpoints: with `checkpoint_file`, the state is written there every
`checkpoint_period` s of simulated time (uav_sim_bridge/checkpoint.py); with
`resume`, the simulator starts from it - its state and simulated time - instead
of the scenario's initial conditions (a checkpoint it refuses: status 2, the
reason). The bring-up restarts a killed simulator so (docs/bringup.md).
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
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix, NavSatStatus

from uav_sim_bridge import checkpoint, names
from uav_sim_bridge.frames import quaternion_tuple_from_euler
from uav_sim_bridge.lockstep import HOLD, LockstepMembers, SetpointWatchdog
from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint
from uav_sim_bridge.mavlink_signing import SigningConfig, load_key_file
from uav_sim_bridge.models.gps import GpsFix, GpsParams
from uav_sim_bridge.models.setpoint_modes import (
    LOITER_RADIUS,
    MODE_HEADING_ALT_SPEED,
    MODE_HOLD,
    MODE_NAMES,
    MODE_RETURN,
    MODE_VELOCITY,
    Setpoint,
)
from uav_sim_bridge.models.types import AircraftState
from uav_sim_bridge.scenario import ConfigError, VehicleSpec, check_vehicle_id, load_scenario
from uav_sim_bridge.sim_core import FAULTS, Periodic, TeamSimulator, mavlink_command, mavlink_setpoint
from uav_sim_bridge.truth_log import TruthLog
from uav_team_common import cli
from uav_team_common import validate as V
from uav_team_common.names import SIM_GPS  # not re-exported by uav_sim_bridge.names (yet)
from uav_team_common.params import Param, declare, on_set
from uav_team_common.vehicle_catalog import DEFAULT_AIRFRAMES, vehicle_model, vehicle_models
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
        "lockstep_drop_after",
        4.0,
        "Lockstep: a vehicle whose controller has not answered for this long (wall time) is dropped from the wait"
        " (reported on /diagnostics; taken back at its next setpoint)",
        "s",
        0.1,
        3600.0,
    ),
    Param(
        "setpoint_timeout",
        1.0,
        "A streamed setpoint (HEADING_ALT_SPEED, VELOCITY) older than this (sim time) turns into HOLD",
        "s",
        0.05,
        60.0,
    ),
    Param(
        "setpoint_return_after",
        30.0,
        "After this much more time without a setpoint, a vehicle held by the setpoint timeout returns home",
        "s",
        0.1,
        3600.0,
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
    Param(
        "checkpoint_file",
        "",
        "Write the simulator's state here every checkpoint_period (atomically; '' = no checkpoints); "
        "resume reads it back",
    ),
    Param(
        "checkpoint_period",
        1.0,
        "Simulated time between checkpoints (0 = none); a resume loses at most this much",
        "s",
        0.0,
        3600.0,
    ),
    Param(
        "resume",
        False,
        "Start from checkpoint_file (the state and simulated time of the last checkpoint) instead of the "
        "scenario's initial conditions; without a checkpoint file yet, from the scenario's start",
    ),
)
#: Parameters `ros2 param set` applies while the simulator runs; the rest are read-only.
LIVE = ("real_time_factor", "odom_rate", "status_rate", "ground_truth_rate", "gps_rate", "clock_rate")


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
        p = declare(self, PARAMS, live=LIVE)
        if not p["scenario_file"]:
            raise ConfigError("<parameter>", "scenario_file", "required: the scenario YAML to simulate")
        self.p = p
        self.scenario = load_scenario(_resolve(p["scenario_file"]))
        gps = GpsParams(p["gps_noise_horizontal"], p["gps_noise_vertical"])
        self.sim = TeamSimulator(
            self.scenario, p["physics_rate"], p["autopilot_rate"], loiter_radius=p["loiter_radius"], gps=gps
        )
        self._resumed_from: float | None = None  # sim time resumed at (resume)
        self._checkpoint_setup()
        self.ids = list(self.sim.vehicles)  # the scenario's, or the checkpoint's (spawned / removed at run time)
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
        if self.sim.k:  # resumed: every schedule from the resumed step on (as a rate change does)
            for sched in self.sched.values():
                sched.n = int(self.sim.k / sched.every) + 1
        self._rtf = p["real_time_factor"]
        self._pace0: float | None = None  # wall time of simulated time 0 at the current real-time factor
        rates = {"odom_rate": "odom", "status_rate": "status", "ground_truth_rate": "truth", "gps_rate": "gps"}
        handlers = {k: (lambda v, s=s: self._set_rate(s, v)) for k, s in rates.items()}
        handlers["clock_rate"] = lambda v: self._set_rate("clock", v)
        handlers["real_time_factor"] = self._set_real_time_factor
        on_set(self, PARAMS, handlers)
        self.last_setpoint: dict[str, float] = {}  # sim time of the newest setpoint received
        self.rejected: dict[str, int] = {}
        # Who a lockstep tick waits for: the scenario's vehicles; spawned ones join at their first setpoint;
        # a silent one is dropped after lockstep_drop_after s of wall time (uav_sim_bridge/lockstep.py).
        self.members = LockstepMembers(p["lockstep_drop_after"], time.monotonic)
        for v in self.ids:
            self.members.add(v)
        self.watchdog = SetpointWatchdog(
            p["setpoint_timeout"], p["setpoint_return_after"], frozenset({MODE_HEADING_ALT_SPEED, MODE_VELOCITY})
        )
        self.rejections = V.Rejections(lambda line: self.get_logger().warning(line))
        if self._resumed_from is not None:  # a resumed streamed mode still times out without setpoints
            for vid, ap in self.sim.autopilots.items():
                self.watchdog.accepted(vid, ap.mode, self.sim.t)
        self.checkpoint_failures = 0
        self.lockstep_misses = 0
        self._failed_seen = 0  # vehicles whose model failed (sim.failed), reported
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
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", names.COMMAND_QOS)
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
                    vehicle_type=vehicle_model(v.model).flies_as,  # ArduCopter / ArduPlane semantics
                    origin=(o.lat, o.lon, o.alt),
                    signing=signing,
                )
                self.members.remove(v.id)  # flown by its MAVLink client, not by ROS setpoints
                self.get_logger().info(f"{v.id}: MAVLink endpoint on udp 127.0.0.1:{v.mavlink_port}, system id {i + 1}")
        self.pub_faults = self.create_publisher(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
        mode = "lockstep" if p["lockstep"] else f"real time x{p['real_time_factor']:g}"
        self.get_logger().info(
            f"scenario '{self.scenario.name}' ({self.scenario.file}): {len(self.ids)} vehicles {self.ids}, "
            f"{len(self.scenario.targets)} targets, {mode}, duration {self.duration:g} s"
        )

    def _checkpoint_setup(self) -> None:
        """Resume from the checkpoint file (resume), or clear a stale one; checkpoint every checkpoint_period."""
        p = self.p
        path = Path(p["checkpoint_file"]) if p["checkpoint_file"] else None
        pr = p["physics_rate"]
        self._cp_every = max(1, round(p["checkpoint_period"] * pr)) if path and p["checkpoint_period"] > 0 else 0
        log = self.get_logger()
        if p["resume"] and path is None:
            raise ConfigError("<parameter>", "resume", "needs checkpoint_file (the checkpoint to resume from)")
        if p["resume"] and path.exists():
            cp = checkpoint.read(path, self.scenario, pr)  # CheckpointError (a ValueError): exit 2, the reason
            lines = checkpoint.restore(self.sim, cp)
            self._resumed_from = self.sim.t
            age = time.time() - cp.wall_time
            log.warning(
                f"RESUMED from checkpoint {path} at simulated time {cp.t:.3f} s (step {cp.step}), taken {age:.1f} s "
                f"ago (wall): {len(cp.vehicles)} vehicles, {len(cp.faults)} faults, wind "
                f"({', '.join(f'{w:g}' for w in cp.wind)}) m/s, turbulence {cp.turbulence:g} m/s; what happened "
                f"after it (at most {p['checkpoint_period']:g} s of simulated time) is lost"
            )
            for line in lines:
                log.info(f"resumed {line}")
        elif p["resume"]:
            log.warning(f"resume: no checkpoint {path} yet: starting from the scenario's initial conditions (t = 0)")
        elif path is not None and path.exists():
            path.unlink()  # a previous run's: never resumed by a restart of this one
            log.info(f"removed the previous run's checkpoint {path}")
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            for tmp in path.parent.glob(f".{path.name}.*.tmp"):  # a write cut short by a kill
                tmp.unlink(missing_ok=True)
            if self._cp_every:
                unresumable = [v for v, m in self.sim.models.items() if m not in checkpoint.RESUMABLE_MODELS]
                log.info(
                    f"checkpoint every {self._cp_every / pr:g} s of simulated time to {path}"
                    + (f"; NOT resumable: {unresumable} (model)" if unresumable else "")
                )

    def _write_checkpoint(self) -> None:
        path = self.p["checkpoint_file"]
        try:
            checkpoint.write(path, checkpoint.capture(self.sim, time.time()))
        except (OSError, ValueError) as exc:  # a full disk must not stop the simulation
            self.checkpoint_failures += 1
            self.get_logger().error(
                f"checkpoint {path} not written at t = {self.sim.t:.2f} s ({type(exc).__name__}: {exc}); "
                f"{self.checkpoint_failures} failures so far",
                throttle_duration_sec=10.0,
            )

    def _wire(self, v: str) -> None:
        """Publishers and the setpoint subscription of one vehicle."""
        self.last_setpoint[v] = -math.inf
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
        for d in (self.last_setpoint, self.rejected):
            d.pop(v, None)
        self.members.remove(v)
        self.watchdog.forget(v)

    # -- run-time control -----------------------------------------------------------
    def _refuse(self, what: str, res, exc: Exception):
        """A refused service request: counted, logged with the input and the reason, answered."""
        if isinstance(exc, V.Rejected):
            line = self.rejections.note(exc, what)
        else:  # ValueError from the core, or anything the core did not expect: never the simulator's end
            kind = "" if isinstance(exc, ValueError) else f"{type(exc).__name__}: "
            line = self.rejections.note(V.Rejected(what, kind + V.short(str(exc))))
        res.success, res.message = False, line
        return res

    def _on_spawn(self, req: SpawnVehicle.Request, res: SpawnVehicle.Response) -> SpawnVehicle.Response:
        try:
            try:
                check_vehicle_id(req.vehicle_id)  # the scenario's rule (lowercase ids), with its message
            except ValueError as exc:
                raise V.Rejected("vehicle_id", str(exc)) from None
            vid = V.identifier("vehicle_id", req.vehicle_id)
            V.identifier("model", req.model, allow_empty=True)
            spec = VehicleSpec(
                vid,
                req.model or DEFAULT_AIRFRAMES["fixed_wing"],  # no model: the catalog's default fixed wing
                V.position("position", V.xyz(req.position)),
                V.angle("yaw", req.yaw),
                V.number("speed", req.speed, 0.0, V.MAX_SPEED_MS, "m/s"),
            )
            check_vehicle_id(spec.id)
            entry = vehicle_models().get(spec.model)  # an unknown model: add_vehicle says which are known
            if spec.airspeed <= 0 and entry is not None and not entry.hovering:
                raise ValueError(f"speed must be > 0 m/s for a fixed-wing start, got {spec.airspeed}")
            self.sim.add_vehicle(spec)
        except Exception as exc:  # JSBSim raises RuntimeError for a start it cannot trim (1e30 m, 1e9 m/s)
            return self._refuse(names.SPAWN_VEHICLE_SRV, res, exc)
        self.ids.append(spec.id)
        self._wire(spec.id)
        res.success = True
        res.message = f"spawned {spec.id} ({spec.model}) at t={self.sim.t:.2f} s"
        self.get_logger().info(res.message + "; it joins the lockstep at its first setpoint")
        return res

    def _on_remove(self, req: RemoveVehicle.Request, res: RemoveVehicle.Response) -> RemoveVehicle.Response:
        try:
            V.identifier("vehicle_id", req.vehicle_id)
            self.sim.remove_vehicle(req.vehicle_id)
        except Exception as exc:
            return self._refuse(names.REMOVE_VEHICLE_SRV, res, exc)
        self.ids.remove(req.vehicle_id)
        self._unwire(req.vehicle_id)
        res.success, res.message = True, f"removed {req.vehicle_id} at t={self.sim.t:.2f} s"
        self.get_logger().info(res.message)
        return res

    def _on_set_wind(self, req: SetWind.Request, res: SetWind.Response) -> SetWind.Response:
        try:
            w = V.vector("wind", V.xyz(req.wind), 3, V.MAX_WIND_MS, "m/s")
            sigma = V.number("turbulence", req.turbulence, 0.0, V.MAX_TURBULENCE_MS, "m/s")
            self.sim.set_wind(w, turbulence=sigma)  # the request sets both; turbulence 0 = none
        except Exception as exc:
            return self._refuse(names.SET_WIND_SRV, res, exc)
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
            V.identifier("vehicle_id", req.vehicle_id)
            V.number("magnitude", req.magnitude, -1e4, 1e4)
            V.number("duration", req.duration, 0.0, V.MAX_DURATION_S, "s")
            if name is None:
                raise ValueError(
                    f"fault code {req.fault} is not simulated yet (simulated: "
                    + ", ".join(f"{c}={n}" for c, n in sorted(FAULT_NAMES.items()))
                    + ")"
                )
            res.message = self._start_fault(req.vehicle_id, name, req.magnitude, req.duration)
            res.success = True
        except Exception as exc:
            return self._refuse(names.INJECT_FAULT_SRV, res, exc)
        return res

    def _serve_mavlink(self) -> None:
        for vid, ep in self.mavlink.items():
            v = self.sim.vehicles.get(vid)
            if v is None:
                continue
            ep.update_state(v.state(), throttle=v.throttle)
            if ep.poll(self.sim.t):
                intent = ep.intent()
                if ep.vehicle_type == "fixed_wing":
                    why = self.sim.set_setpoint(vid, mavlink_setpoint(intent))
                    if why:
                        self.get_logger().warn(
                            f"{vid}: MAVLink {intent.mode} {intent.kind}: refused by the autopilot: {why}"
                        )
                else:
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
        try:
            t = self._check_setpoint(m)
        except V.Rejected as err:
            self._reject(vid, f"{err.what}: {err.reason}")
            return
        stale = self.members.stale
        # A setpoint stamped after the simulated time was sent before the simulator resumed from a checkpoint
        # (simulated time went back to it): it proves the controller alive, but answers no tick of this time line.
        back = self.members.answer(vid, t, self.sim.t)
        if self.members.stale > stale and (self.members.stale == 1 or self.members.stale % 100 == 0):
            self.get_logger().info(
                f"{vid}: setpoint stamped {t:.3f} s, after the simulated time {self.sim.t:.3f} s (sent before the "
                f"resume): answers no tick ({self.members.stale} so far)"
            )
        if back:
            self._diagnose(DiagnosticStatus.OK, back, vid)
        if self.p["lockstep"]:
            self.inbox.append((vid, m))  # applied at the end of the next tick's wait (_apply_inbox)
            return
        self._apply_setpoint(vid, m)

    def _check_setpoint(self, m: AutopilotSetpoint) -> float:
        """Physical ranges of a setpoint (NaN = not given); its stamp as seconds. Raises V.Rejected."""
        t = V.stamp("header.stamp", m.header.stamp.sec, m.header.stamp.nanosec)
        if self.p["lockstep"] and t > self.sim.t + 60.0:
            raise V.Rejected("header.stamp", f"{t:.3f} s is ahead of the simulation ({self.sim.t:.3f} s)")
        V.angle("yaw", m.yaw, optional=True)
        V.optional_number("yaw_rate", m.yaw_rate, -V.MAX_RATE_RADS, V.MAX_RATE_RADS, "rad/s")
        V.optional_number("altitude", m.altitude, V.MIN_ALTITUDE_M, V.MAX_ALTITUDE_M, "m")
        V.optional_number("airspeed", m.airspeed, 0.0, V.MAX_SPEED_MS, "m/s")
        lim = (V.MAX_HORIZONTAL_M, V.MAX_HORIZONTAL_M)
        for axis, x, hi in zip("xyz", V.xyz(m.position), (*lim, V.MAX_ALTITUDE_M), strict=True):
            V.optional_number(f"position.{axis}", x, V.MIN_ALTITUDE_M if axis == "z" else -hi, hi, "m")
        for axis, x in zip("xyz", V.xyz(m.velocity), strict=True):
            V.optional_number(f"velocity.{axis}", x, -V.MAX_SPEED_MS, V.MAX_SPEED_MS, "m/s")
        return t

    def _diagnose(self, level: bytes, message: str, vid: str = "") -> None:
        """One status on /diagnostics (lockstep drops and re-admissions, setpoint timeouts) and the log."""
        st = DiagnosticStatus(level=level, name="sim_bridge: liveness", message=message, hardware_id=vid)
        st.values = [
            KeyValue(key="lockstep_drops", value=str(self.members.drops)),
            KeyValue(key="lockstep_readmissions", value=str(self.members.readmissions)),
            KeyValue(key="dropped", value=",".join(sorted(self.members.dropped))),
            KeyValue(key="rejected_inputs", value=str(self.rejections.total + sum(self.rejected.values()))),
        ]
        out = DiagnosticArray(status=[st])
        out.header.stamp = _stamp(self.sim.t)
        self.pub_diag.publish(out)
        if level == DiagnosticStatus.OK:
            self.get_logger().info(message)
        else:
            self.get_logger().warning(message)

    def _watch_setpoints(self) -> None:
        """The simulated autopilots' setpoint timeout: a silent stream holds, then returns home."""
        for vid, action, age in self.watchdog.due(self.sim.t):
            if vid not in self.sim.vehicles or vid in self.mavlink:
                continue
            mode = MODE_HOLD if action == HOLD else MODE_RETURN
            why = self.sim.set_setpoint(vid, Setpoint(mode=mode))
            what = "holds where it is" if action == HOLD else "returns home"
            self._diagnose(
                DiagnosticStatus.WARN,
                f"{vid}: no setpoint for {age:.1f} s (setpoint_timeout {self.p['setpoint_timeout']:g} s): "
                f"{what}{' - refused: ' + why if why else ''}",
                vid,
            )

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
        self.watchdog.accepted(vid, m.mode, self.sim.t)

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
        """Live lockstep members that have not answered tick t yet; drops those silent for too long."""
        for vid, silence in self.members.check(t):
            self._diagnose(
                DiagnosticStatus.ERROR,
                f"lockstep: {vid} has not answered for {silence:.1f} s of wall time (lockstep_drop_after "
                f"{self.p['lockstep_drop_after']:g} s): dropped, the team goes on; it is taken back when it answers",
                vid,
            )
        return [v for v in self.members.waiting_for(t) if v in self.sim.vehicles]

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

    def _set_rate(self, name: str, rate: float) -> None:
        """A publication schedule at a new rate from the current physics step on."""
        sched = Periodic(rate, self.p["physics_rate"])  # ValueError above the physics rate: refused
        sched.n = int(self.sim.k / sched.every) + 1
        self.sched[name] = sched

    def _set_real_time_factor(self, rtf: float) -> None:
        if self._pace0 is not None:  # keep the simulated time now where it is, pace the rest at rtf
            self._pace0 = time.monotonic() - self.sim.t / rtf
        self._rtf = rtf

    def run(self, ex: SingleThreadedExecutor) -> None:
        p = self.p
        lockstep = p["lockstep"]
        self._publish(force_clock=True)
        self.sched["tick"].due(self.sim.k)  # ticks are answered from one tick after the start (or resume) on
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
        self.members.restart_clock()  # silence counts from the first tick, not from the start-up wait
        wall0 = time.monotonic()
        cpu0 = time.process_time()  # this process's CPU (all its threads, DDS included)
        t_wall_report = wall0
        t_start = self.sim.t  # 0, or the resumed time
        self._pace0 = wall0 - t_start / self._rtf
        while rclpy.ok():
            if self.duration > 0 and self.sim.t >= self.duration - 1e-9:
                wall = time.monotonic() - wall0
                cpu = time.process_time() - cpu0
                self.get_logger().info(
                    f"duration {self.duration:g} s reached: {self.sim.t - t_start:.1f} s simulated in {wall:.1f} s of "
                    f"wall time (real-time factor {(self.sim.t - t_start) / max(wall, 1e-9):.2f}); {self.lockstep_misses} lockstep ticks timed out, "
                    f"{self.members.drops} members dropped, {self.members.readmissions} taken back; "
                    f"CPU {cpu:.1f} s ({(self.sim.t - t_start) / max(cpu, 1e-9):.2f} simulated s per CPU s)"
                )
                return
            for f in self.sim.step():
                self._report_fault(f, active=False)
            if len(self.sim.failed) > self._failed_seen:
                self._failed_seen = len(self.sim.failed)
                for vid, why in self.sim.failed.items():
                    self._diagnose(DiagnosticStatus.ERROR, f"{vid}: vehicle model failed ({why}): frozen", vid)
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
                if self.members.all_dropped:  # nobody to wait for: real-time pace until someone answers again
                    end = time.monotonic() + 1.0 / p["lockstep_rate"]
                    while rclpy.ok() and self.members.all_dropped and time.monotonic() < end:
                        ex.spin_once(timeout_sec=max(0.0, end - time.monotonic()))
                if not ok and rclpy.ok():
                    self.lockstep_misses += 1
                    self.get_logger().warn(
                        f"lockstep: no setpoint for t={t:.2f} s from {self._all_answered(t)} within {p['lockstep_timeout']:g} s; going on",
                        throttle_duration_sec=5.0,
                    )
            elif not lockstep:
                target = self._pace0 + self.sim.t / self._rtf
                while rclpy.ok():
                    left = target - time.monotonic()
                    if left <= 0:
                        break
                    ex.spin_once(timeout_sec=left)
            if self.sched["intake"].due(self.sim.k):  # take in setpoints at the control rate, not every step
                ex.spin_once(timeout_sec=0)
                self._watch_setpoints()
                if self.mavlink:
                    self._serve_mavlink()
            if self._cp_every and self.sim.k % self._cp_every == 0:
                self._write_checkpoint()  # at a step boundary, after this step's setpoints were applied
            now = time.monotonic()
            if now - t_wall_report > 10.0:
                rtf = (self.sim.t - t_start) / (now - wall0)
                self.get_logger().info(f"t = {self.sim.t:.1f} s, real-time factor {rtf:.2f}")
                t_wall_report = now


def main(args=None) -> int:
    cli.init(args)  # --help, and bad arguments as one line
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
