"""sensing_agent: raw vehicle data -> state estimate, bearings, detections.

Subscribes  sim/odom (nav_msgs/Odometry, ground truth), /sim/ground_truth
            (uav_team_msgs/TrackArray: where the other vehicles and targets are)
Publishes   state (VehicleState, one per odom sample), sensing/bearings
            (BearingArray, every `bearing_period`), sensing/detections
            (DetectionArray of vehicles/targets within `sensor_range`)
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node

from uav_level1_vehicle import names
from uav_level1_vehicle.convert import raw_from_odom, s_to_stamp, stamp_to_s, state_msg
from uav_level1_vehicle.core.bearings import bearings_to
from uav_level1_vehicle.core.estimate import NoiseModel, estimate, is_finite_raw, yaw_of
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Bearing, BearingArray, Detection, DetectionArray, TrackArray, VehicleState

CLASS_VEHICLE = 3  # Detection.CLASS_VEHICLE
CLASS_TARGET = 1

PARAMS = (
    Param("bearing_period", 1.0, "Period between bearing samples (seed 002: 1 s)", "s", 0.01, 60.0),
    Param("bearing_sigma_deg", 0.0, "Standard deviation of the Gaussian bearing noise", "deg", 0.0, 90.0),
    Param("bearing_fov_deg", 360.0, "Field of view of the bearing sensor, centred on the nose", "deg", 1.0, 360.0),
    Param("bearing_max_range", 5000.0, "Maximum range of the bearing sensor", "m", 1.0, 1e6),
    Param("sensor_range", 150.0, "Range of the obstacle/vehicle detector", "m", 0.0, 1e5),
    Param("position_sigma", 0.5, "Position noise of the state estimate, per axis", "m", 0.0, 100.0),
    Param("velocity_sigma", 0.1, "Velocity noise of the state estimate, per axis", "m/s", 0.0, 10.0),
    Param("yaw_sigma_deg", 0.5, "Yaw noise of the state estimate", "deg", 0.0, 45.0),
    Param("seed", 0, "Noise seed (combined with the vehicle id)", "", 0, 2**31 - 1),
)


class SensingAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("sensing_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        self.noise = NoiseModel(p["position_sigma"], p["velocity_sigma"], math.radians(p["yaw_sigma_deg"]))
        self.noise.validate()
        self.bearing_sigma = math.radians(p["bearing_sigma_deg"])
        self.fov = math.radians(p["bearing_fov_deg"])
        self.max_range = p["bearing_max_range"]
        self.sensor_range = p["sensor_range"]
        self.bearing_period = p["bearing_period"]
        vid_hash = sum((i + 1) * ord(c) for i, c in enumerate(self.vehicle_id))
        self.rng = np.random.default_rng([p["seed"], vid_hash])
        self.truth = None  # latest own RawState
        self.others: TrackArray | None = None
        self.rejected = 0

        self.pub_state = self.create_publisher(VehicleState, names.STATE, names.SENSOR_QOS)
        self.pub_bearings = self.create_publisher(BearingArray, names.BEARINGS, names.SENSOR_QOS)
        self.pub_detections = self.create_publisher(DetectionArray, names.DETECTIONS, names.SENSOR_QOS)
        self.create_subscription(Odometry, names.SIM_ODOM, self._on_odom, names.ODOM_QOS)
        self.create_subscription(TrackArray, names.SIM_GROUND_TRUTH, self._on_truth, names.SENSOR_QOS)
        self.create_timer(self.bearing_period, self._publish_bearings)
        self.get_logger().info(
            f"sensing for {self.vehicle_id}: bearings every {self.bearing_period:g} s, "
            f"sigma {p['bearing_sigma_deg']:g} deg, fov {p['bearing_fov_deg']:g} deg"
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
        est = estimate(raw, self.noise, self.rng)
        self.pub_state.publish(state_msg(self.vehicle_id, est, msg.header.stamp))

    def _on_truth(self, msg: TrackArray) -> None:
        self.others = msg
        self._publish_detections(msg)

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
            b = bearings_to(me.position, yaw, pos, self.bearing_sigma, self.rng, self.fov, self.max_range)
            for i, ang in zip(ids, b, strict=True):
                if math.isfinite(ang):
                    out.bearings.append(
                        Bearing(source_type=src, source_id=i, bearing=float(ang), elevation=float("nan"))
                    )
        self.pub_bearings.publish(out)

    def _publish_detections(self, msg: TrackArray) -> None:
        if self.truth is None:
            return
        me = self.truth
        yaw = yaw_of(me.quaternion)
        out = DetectionArray()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "map"
        out.vehicle_id = self.vehicle_id
        out.sensor_range = float(self.sensor_range)
        for tr in msg.tracks:
            if tr.track_id == self.vehicle_id:
                continue
            rel = np.array([tr.position.x, tr.position.y, tr.position.z]) - me.position
            rng_ = float(np.linalg.norm(rel))
            if rng_ > self.sensor_range:
                continue
            d = Detection()
            d.object_class = tr.object_class
            d.object_id = tr.track_id
            d.position = tr.position
            d.velocity = tr.velocity
            d.range = rng_
            d.bearing = float((math.atan2(rel[1], rel[0]) - yaw) % (2 * math.pi))
            d.confidence = 1.0
            out.detections.append(d)
        self.pub_detections.publish(out)


def main(args=None) -> int:
    return run_agent(SensingAgent, args)
