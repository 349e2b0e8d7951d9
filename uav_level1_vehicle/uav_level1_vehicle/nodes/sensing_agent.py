"""sensing_agent: raw vehicle data -> state estimate, bearings, detections.

    ros2 run uav_level1_vehicle sensing_agent --ros-args -r __ns:=/uav1 -p use_sim_time:=true

Subscribes  sim/odom (nav_msgs/Odometry: simulator ground truth, or autopilot
            telemetry through the same topic), sim/gps (sensor_msgs/NavSatFix:
            the GPS receiver, optional), /sim/ground_truth (uav_team_msgs/TrackArray:
            where the other vehicles, targets and obstacles are), autopilot/status
            (AutopilotStatus: the measured true airspeed)
Publishes   state (VehicleState, one per odom sample unless dropped out),
            sensing/bearings (BearingArray, every `bearing_period` of odom time),
            sensing/detections (DetectionArray, one scan per ground-truth message)

Estimate (core/estimate.py): without any sim/gps message the raw state plus
noise and bias, gps_valid true; once the receiver is heard, the position comes
from its fixes (propagated with the INS velocity) and on NO_FIX or `gps_timeout`
s of silence it is dead-reckoned with gps_valid false. The geodetic origin
parameters must be the scenario's (the map frame's anchor). Airspeed: the
autopilot's measurement (plus `airspeed_sigma` noise) through a wind estimate,
|v - w| at the state rate; NaN without a measurement for `airspeed_timeout` s.
Bearings (core/bearings.py): seed 002's bearings, CCW from the heading, with
noise, field of view and range. Detections (core/detections.py): within
`sensor_range`, with miss and false-alarm probabilities and position noise.
The bearing and detector parameters can be changed at run time
(`ros2 param set /uav1/sensing_agent sensor_range 400.0`).
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import NavSatFix, NavSatStatus

from uav_level1_vehicle import names
from uav_level1_vehicle.convert import raw_from_odom, s_to_stamp, stamp_to_s, state_msg
from uav_level1_vehicle.core.bearings import SampleClock, bearings_to
from uav_level1_vehicle.core.detections import DetectorModel, WorldObjects, detect
from uav_level1_vehicle.core.estimate import (
    EstimatorConfig,
    NoiseModel,
    RawState,
    StateEstimator,
    gps_fix,
    is_finite_raw,
    yaw_of,
)
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import (
    AutopilotStatus,
    Bearing,
    BearingArray,
    Detection,
    DetectionArray,
    TrackArray,
    VehicleState,
)

CLASS_VEHICLE = Detection.CLASS_VEHICLE
CLASS_TARGET = Detection.CLASS_TARGET

PARAMS = (
    Param("bearing_period", 1.0, "Period between bearing samples, in odometry time (seed 002: 1 s)", "s", 0.01, 60.0),
    Param("bearing_sigma_deg", 0.0, "Standard deviation of the Gaussian bearing noise", "deg", 0.0, 90.0),
    Param("bearing_fov_deg", 360.0, "Field of view of the bearing sensor, centred on the nose", "deg", 1.0, 360.0),
    Param("bearing_max_range", 5000.0, "Maximum range of the bearing sensor", "m", 1.0, 1e6),
    Param("sensor_range", 150.0, "Range of the obstacle/target/vehicle detector (3-D)", "m", 0.0, 1e5),
    Param("detection_miss_probability", 0.0, "Probability that an object in range is missed in a scan", "", 0.0, 1.0),
    Param(
        "detection_false_alarm_probability",
        0.0,
        "Probability that a scan holds a false alarm (class UNKNOWN, uniform in the sensor's sphere)",
        "",
        0.0,
        1.0,
    ),
    Param("detection_position_sigma", 1.0, "Detector noise on the relative position, per axis", "m", 0.0, 1000.0),
    Param("detection_velocity_sigma", 0.3, "Detector noise on the object's velocity, per axis", "m/s", 0.0, 100.0),
    Param("position_sigma", 0.5, "Position noise of the estimate without a GPS receiver, per axis", "m", 0.0, 100.0),
    Param("position_bias_x", 0.0, "Position bias (east) of the estimate without a GPS receiver", "m", -1e4, 1e4),
    Param("position_bias_y", 0.0, "Position bias (north) of the estimate without a GPS receiver", "m", -1e4, 1e4),
    Param("position_bias_z", 0.0, "Position bias (up) of the estimate without a GPS receiver", "m", -1e4, 1e4),
    Param("velocity_sigma", 0.1, "Velocity (INS) noise of the estimate, per axis", "m/s", 0.0, 10.0),
    Param("velocity_bias_x", 0.0, "Velocity (INS) bias, east: what dead reckoning drifts with", "m/s", -100.0, 100.0),
    Param("velocity_bias_y", 0.0, "Velocity (INS) bias, north", "m/s", -100.0, 100.0),
    Param("velocity_bias_z", 0.0, "Velocity (INS) bias, up", "m/s", -100.0, 100.0),
    Param("yaw_sigma_deg", 0.5, "Yaw noise of the estimate", "deg", 0.0, 45.0),
    Param("yaw_bias_deg", 0.0, "Yaw bias of the estimate", "deg", -180.0, 180.0),
    Param("airspeed_sigma", 0.3, "White noise of the measured airspeed (pitot)", "m/s", 0.0, 10.0),
    Param("airspeed_timeout", 3.0, "Airspeed-measurement silence after which the airspeed is unknown", "s", 0.05, 60.0),
    Param("dropout_probability", 0.0, "Probability that a state estimate is not published", "", 0.0, 0.99),
    Param(
        "gps_timeout",
        2.0,
        "GPS silence (after a first message) that is a GPS loss (NO_FIX is at once)",
        "s",
        0.01,
        60.0,
    ),
    Param("gps_sigma", 2.5, "GPS position sigma assumed when the receiver reports no covariance", "m", 0.01, 1000.0),
    Param(
        "dead_reckoning_drift",
        0.5,
        "Assumed velocity error: position sigma growth since the last fix",
        "m/s",
        0.0,
        100.0,
    ),
    Param("origin_lat", 47.397742, "Geodetic origin of the map frame (the scenario's): latitude", "deg", -90.0, 90.0),
    Param("origin_lon", 8.545594, "Geodetic origin of the map frame: longitude", "deg", -180.0, 180.0),
    Param("origin_alt", 488.0, "Geodetic origin of the map frame: height above the WGS-84 ellipsoid", "m", -1e4, 1e5),
    Param("seed", 0, "Noise seed (combined with the vehicle id)", "", 0, 2**31 - 1),
)
#: Sensor limits that `ros2 param set` may change while the node runs.
DYNAMIC = (
    "bearing_sigma_deg",
    "bearing_fov_deg",
    "bearing_max_range",
    "sensor_range",
    "detection_miss_probability",
    "detection_false_alarm_probability",
    "detection_position_sigma",
    "detection_velocity_sigma",
)
#: What gen_config.py marks live (the rest is read-only).
LIVE = DYNAMIC


def _detector(p: dict) -> DetectorModel:
    m = DetectorModel(
        max_range=p["sensor_range"],
        miss_probability=p["detection_miss_probability"],
        false_alarm_probability=p["detection_false_alarm_probability"],
        position_sigma=p["detection_position_sigma"],
        velocity_sigma=p["detection_velocity_sigma"],
    )
    m.validate()
    return m


MAX_EXTRAPOLATION = 5.0  # s: ground-truth objects stamped further from now are not used


class SensingAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("sensing_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        noise = NoiseModel(
            p["position_sigma"],
            p["velocity_sigma"],
            math.radians(p["yaw_sigma_deg"]),
            position_bias=(p["position_bias_x"], p["position_bias_y"], p["position_bias_z"]),
            velocity_bias=(p["velocity_bias_x"], p["velocity_bias_y"], p["velocity_bias_z"]),
            yaw_bias=math.radians(p["yaw_bias_deg"]),
            airspeed_sigma=p["airspeed_sigma"],
        )
        config = EstimatorConfig(
            noise, p["dropout_probability"], p["gps_timeout"], p["dead_reckoning_drift"], p["airspeed_timeout"]
        )
        vid_hash = sum((i + 1) * ord(c) for i, c in enumerate(self.vehicle_id))
        # One stream per purpose, so that turning one noise on does not change another's draws.
        rng_est, rng_bearing, rng_detect = (np.random.default_rng([p["seed"], vid_hash, k]) for k in range(3))
        self.estimator = StateEstimator(config, rng_est)
        self.rng_bearing, self.rng_detect = rng_bearing, rng_detect
        self.origin = (p["origin_lat"], p["origin_lon"], p["origin_alt"])
        self.gps_sigma = p["gps_sigma"]
        self._set_sensors(p)
        self.bearing_period = p["bearing_period"]
        self.bearing_clock = SampleClock(self.bearing_period)
        self.truth: RawState | None = None  # latest own raw state
        self.others: TrackArray | None = None
        self.rejected = 0
        self._mode = "no_gps"

        self.pub_state = self.create_publisher(VehicleState, names.STATE, names.SENSOR_QOS)
        self.pub_bearings = self.create_publisher(BearingArray, names.BEARINGS, names.SENSOR_QOS)
        self.pub_detections = self.create_publisher(DetectionArray, names.DETECTIONS, names.SENSOR_QOS)
        # best effort, depth 5 (not ODOM_QOS's 1): a lockstep tick sends 2-3 odometry messages at once and a
        # depth-1 reader kept only the newest (state at 20 of its 50 Hz); one state per odometry (ARCHITECTURE 3.3)
        self.create_subscription(Odometry, names.SIM_ODOM, self._on_odom, names.SENSOR_QOS)
        self.create_subscription(NavSatFix, names.SIM_GPS, self._on_gps, names.SENSOR_QOS)
        self.create_subscription(TrackArray, names.SIM_GROUND_TRUTH, self._on_truth, names.SENSOR_QOS)
        self.create_subscription(AutopilotStatus, names.AUTOPILOT_STATUS, self._on_status, names.COMMAND_QOS)
        self.rejected_airspeed = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"sensing for {self.vehicle_id}: bearings every {self.bearing_period:g} s, "
            f"sigma {p['bearing_sigma_deg']:g} deg, fov {p['bearing_fov_deg']:g} deg; detector range "
            f"{self.detector.max_range:g} m, P(miss) {self.detector.miss_probability:g}, "
            f"P(false alarm) {self.detector.false_alarm_probability:g}"
        )

    # -- parameters -------------------------------------------------------------------
    def _set_sensors(self, p: dict) -> None:
        self.detector = _detector(p)
        self.bearing_sigma = math.radians(p["bearing_sigma_deg"])
        self.fov = math.radians(p["bearing_fov_deg"])
        self.max_range = p["bearing_max_range"]

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        ours = {q.name for q in PARAMS}
        changed = {q.name: q.value for q in params if q.name in ours}
        fixed = sorted(set(changed) - set(DYNAMIC))
        if fixed:
            return SetParametersResult(successful=False, reason=f"{fixed} take effect only at start")
        if not changed:
            return SetParametersResult(successful=True)
        current = {k: self.get_parameter(k).value for k in DYNAMIC}
        current.update({k: float(v) for k, v in changed.items()})
        try:
            self._set_sensors(current)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info(f"sensor limits changed: {changed}")
        return SetParametersResult(successful=True)

    # -- own state ----------------------------------------------------------------------
    def _on_gps(self, msg: NavSatFix) -> None:
        cov = None
        if msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN:
            c = msg.position_covariance
            cov = (c[0], c[4], c[8])
        fix = gps_fix(
            stamp_to_s(msg.header.stamp),
            msg.latitude,
            msg.longitude,
            msg.altitude,
            msg.status.status > NavSatStatus.STATUS_NO_FIX,
            self.origin,
            cov,
            self.gps_sigma,
        )
        self.estimator.on_gps(fix, received_at=self.truth.t if self.truth is not None else -math.inf)

    def _on_status(self, msg: AutopilotStatus) -> None:
        if math.isnan(msg.airspeed):
            return  # the autopilot does not know it (NaN is the message's "unknown")
        why = self.estimator.on_airspeed(stamp_to_s(msg.header.stamp), msg.airspeed)
        if why:
            self.rejected_airspeed += 1
            self.get_logger().warn(
                f"rejected airspeed measurement: {why} ({self.rejected_airspeed} so far)", throttle_duration_sec=5.0
            )

    def _on_odom(self, msg: Odometry) -> None:
        raw = raw_from_odom(msg)
        if not is_finite_raw(raw):
            self.rejected += 1
            self.get_logger().warn(
                f"rejected non-finite odometry sample ({self.rejected} so far)", throttle_duration_sec=5.0
            )
            return
        self.truth = raw
        est = self.estimator.on_raw(raw)
        mode = self.estimator.mode
        if mode != self._mode and self._mode == "no_gps" and self.estimator.last_fix_jump > 100.0:
            self.get_logger().warn(
                f"the first GPS fix is {self.estimator.last_fix_jump:.0f} m from the raw position: "
                f"is the origin ({self.origin[0]:g}, {self.origin[1]:g}, {self.origin[2]:g}) the scenario's?"
            )
        if mode != self._mode:
            text = f"estimate mode {self._mode} -> {mode} at t={raw.t:.2f} s"
            if mode == "dead_reckoning":  # (rclpy fixes one severity per call site)
                self.get_logger().warn(text)
            else:
                self.get_logger().info(text)
            self._mode = mode
        if est is not None:
            out = state_msg(self.vehicle_id, est, msg.header.stamp, gps_valid=est.gps_valid)
            if est.position_variances is not None:
                vx, vy, vz = (float(v) for v in est.position_variances)
                out.position_covariance = [vx, 0.0, 0.0, 0.0, vy, 0.0, 0.0, 0.0, vz]
            self.pub_state.publish(out)
        if self.bearing_clock.due(raw.t):
            self._publish_bearings()

    # -- bearings -----------------------------------------------------------------------
    def _others_at(self, t: float, object_class: int) -> tuple[list[str], np.ndarray]:
        """Ids and positions of other objects of a class, extrapolated to time t."""
        ids, pos = [], []
        if self.others is None:
            return ids, np.zeros((0, 3))
        for tr in self.others.tracks:
            if tr.object_class != object_class or tr.track_id == self.vehicle_id:
                continue
            dt = t - stamp_to_s(tr.header.stamp)
            p, v = tr.position, tr.velocity
            ids.append(tr.track_id)
            pos.append((p.x + v.x * dt, p.y + v.y * dt, p.z + v.z * dt))
        return ids, np.array(pos).reshape(-1, 3)

    def _publish_bearings(self) -> None:
        if self.truth is None or self.others is None:
            return
        me = self.truth
        yaw = yaw_of(me.quaternion)
        out = BearingArray()
        out.header.stamp = s_to_stamp(me.t)
        out.header.frame_id = f"{self.vehicle_id}/base_link"
        out.vehicle_id = self.vehicle_id
        out.own_yaw = yaw
        out.sigma = self.bearing_sigma
        out.sampling_period = float(self.bearing_period)
        for cls, src in ((CLASS_VEHICLE, Bearing.SOURCE_VEHICLE), (CLASS_TARGET, Bearing.SOURCE_TARGET)):
            ids, pos = self._others_at(me.t, cls)
            if not ids:
                continue
            b = bearings_to(me.position, yaw, pos, self.bearing_sigma, self.rng_bearing, self.fov, self.max_range)
            for i, ang in zip(ids, b, strict=True):
                if math.isfinite(ang):
                    out.bearings.append(
                        Bearing(source_type=src, source_id=i, bearing=float(ang), elevation=float("nan"))
                    )
        self.pub_bearings.publish(out)

    # -- detections ---------------------------------------------------------------------
    def _on_truth(self, msg: TrackArray) -> None:
        self.others = msg
        self._publish_detections(msg)

    def _world(self, msg: TrackArray, t: float) -> WorldObjects:
        """Every object but this vehicle, extrapolated to time t."""
        trs = [tr for tr in msg.tracks if tr.track_id != self.vehicle_id]
        if not trs:
            return WorldObjects.empty()
        pos = np.array([(tr.position.x, tr.position.y, tr.position.z) for tr in trs])
        vel = np.array([(tr.velocity.x, tr.velocity.y, tr.velocity.z) for tr in trs])
        dt = np.array([t - stamp_to_s(tr.header.stamp) for tr in trs])[:, None]
        vel_ok = np.where(np.isfinite(vel), vel, 0.0)
        # an object stamped far from now is not extrapolated (a stamp of 2^31 s put detections 4e7 m away)
        ok = np.all(np.isfinite(pos), axis=1) & (np.abs(dt[:, 0]) <= MAX_EXTRAPOLATION)
        return WorldObjects(
            ids=tuple(tr.track_id for tr, k in zip(trs, ok, strict=True) if k),
            classes=np.array([tr.object_class for tr in trs], dtype=int)[ok],
            positions=(pos + vel_ok * dt)[ok],
            velocities=vel[ok],
            radii=np.array([max(tr.radius, 0.0) if math.isfinite(tr.radius) else 0.0 for tr in trs])[ok],
        )

    def _publish_detections(self, msg: TrackArray) -> None:
        if self.truth is None:
            return
        me = self.truth
        t = stamp_to_s(msg.header.stamp)
        own_true = me.position + me.velocity * (t - me.t)
        own_est = self.estimator.position_at(t)
        if own_est is None or not np.all(np.isfinite(own_est)):
            return
        scan = detect(own_true, yaw_of(me.quaternion), own_est, self._world(msg, t), self.detector, self.rng_detect)
        out = DetectionArray()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "map"
        out.vehicle_id = self.vehicle_id
        out.sensor_range = float(self.detector.max_range)
        # The map position goes through the own estimate: its covariance is the sensor's plus the estimate's.
        var = float(scan.position_variance) + self.estimator.position_variance_at(t)
        cov = [float(var[0]), 0.0, 0.0, 0.0, float(var[1]), 0.0, 0.0, 0.0, float(var[2])]
        for k in range(len(scan)):
            d = Detection()
            d.object_class = int(scan.classes[k])
            d.object_id = scan.ids[k]
            d.position.x, d.position.y, d.position.z = (float(x) for x in scan.positions[k])
            d.velocity.x, d.velocity.y, d.velocity.z = (float(x) for x in scan.velocities[k])
            d.position_covariance = cov
            d.range = float(scan.ranges[k])
            d.bearing = float(scan.bearings[k])
            d.radius = float(scan.radii[k])
            d.confidence = 1.0
            out.detections.append(d)
        self.pub_detections.publish(out)


def main(args=None) -> int:
    return run_agent(SensingAgent, args)
