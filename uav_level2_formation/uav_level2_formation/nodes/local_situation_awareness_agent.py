"""local_situation_awareness_agent: tracks of the obstacles, threats and vehicles around one vehicle.

    ros2 run uav_level2_formation local_situation_awareness_agent --ros-args -r __ns:=/uav1 -p use_sim_time:=true

Subscribes  sensing/detections (DetectionArray: the detector's scans), state
            (VehicleState: the own estimate), comm/neighbors (NeighborTable: the
            cooperative vehicles' own reports, if `use_neighbors`)
Publishes   local/situation (LocalSituation, reliable) at `rate`: every confirmed
            track predicted to the publication time, with its time and distance
            of closest approach to the own vehicle; the most critical track.

Tracking (situation/tracker.py): constant-velocity Kalman filters, gating and
global-nearest-neighbour assignment (scipy linear_sum_assignment), M-of-N
confirmation, deletion after consecutive misses or a coast timeout. Closest
approach (situation/cpa.py): straight-line extrapolation of both states.
LocalSituation's summary fields: most_critical_id and
min_distance_at_closest_approach are those of the track with the smallest
distance at closest approach among those whose approach lies within
`cpa_horizon`; min_time_to_closest_approach is the earliest closest approach of
a *closing* track within the horizon (inf if none).
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level2_formation import names
from uav_level2_formation.situation.cpa import assess
from uav_level2_formation.situation.tracker import MultiTargetTracker, Scan, TrackerConfig, TrackView
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Detection, DetectionArray, LocalSituation, NeighborTable, ObstacleTrack, VehicleState

_D = TrackerConfig()  # the core's defaults are the parameters' defaults
PARAMS = (
    Param("rate", 10.0, "Rate of local/situation", "Hz", 0.5, 100.0),
    Param(
        "accel_psd", _D.accel_psd, "Process noise: white-acceleration spectral density per axis", "m^2/s^3", 1e-4, 1e4
    ),
    Param("gate_probability", _D.gate_probability, "Probability mass of the association gate", "", 0.5, 0.999999),
    Param("init_velocity_sigma", _D.init_velocity_sigma, "Velocity sigma of a new track", "m/s", 0.01, 1000.0),
    Param("confirm_hits", _D.confirm_hits, "M of the M-of-N track confirmation", "", 1, 100),
    Param("confirm_window", _D.confirm_window, "N of the M-of-N track confirmation (visible scans)", "", 1, 100),
    Param("delete_misses", _D.delete_misses, "Consecutive visible scans without a hit that end a track", "", 1, 1000),
    Param("max_coast", _D.max_coast, "A track not updated for this long is deleted", "s", 0.01, 600.0),
    Param("max_lag", _D.max_lag, "Scans older than the filter time by more than this are dropped", "s", 0.0, 60.0),
    Param("min_position_sigma", _D.min_position_sigma, "Floor on a measurement's position sigma", "m", 0.001, 100.0),
    Param("use_neighbors", True, "Also track the cooperative vehicles of comm/neighbors"),
    Param("neighbor_position_sigma", 2.0, "Position sigma of a neighbour's own report", "m", 0.01, 1000.0),
    Param("neighbor_velocity_sigma", 0.5, "Velocity sigma of a neighbour's own report", "m/s", 0.01, 100.0),
    Param("vehicle_radius", 1.0, "Radius of a vehicle whose detection gives none", "m", 0.0, 100.0),
    Param("radius_margin", 0.0, "Margin added to every track's radius", "m", 0.0, 1000.0),
    Param("cpa_horizon", 60.0, "Closest approaches later than this are not a threat yet", "s", 0.1, 3600.0),
    Param("cpa_horizontal", False, "Closest approach in the horizontal plane only (else 3-D)"),
    Param("state_timeout", 1.0, "Own state older than this: no situation is published", "s", 0.01, 60.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = (
    "rate",
    "state_timeout",
    "vehicle_radius",
    "neighbor_position_sigma",
    "neighbor_velocity_sigma",
    "cpa_horizon",
    "cpa_horizontal",
    "radius_margin",
)


def _cov4(p6: np.ndarray) -> list[float]:
    """Row-major 4x4 covariance of [x, y, vx, vy] from the 6x6 of [p, v]."""
    idx = [0, 1, 3, 4]
    return [float(x) for x in p6[np.ix_(idx, idx)].reshape(-1)]


class LocalSituationAwarenessAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("local_situation_awareness_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        self.config = TrackerConfig(
            accel_psd=p["accel_psd"],
            gate_probability=p["gate_probability"],
            init_velocity_sigma=p["init_velocity_sigma"],
            confirm_hits=p["confirm_hits"],
            confirm_window=p["confirm_window"],
            delete_misses=p["delete_misses"],
            max_coast=p["max_coast"],
            max_lag=p["max_lag"],
            min_position_sigma=p["min_position_sigma"],
        )
        self.tracker = MultiTargetTracker(self.config)  # validates: a bad combination refuses to start
        self.p = p
        self.state: VehicleState | None = None
        self._neighbor_seen: dict[str, float] = {}  # neighbour id -> time of the report last used
        self.pub = self.create_publisher(LocalSituation, names.LOCAL_SITUATION, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(DetectionArray, names.DETECTIONS, self._on_detections, names.SENSOR_QOS)
        if p["use_neighbors"]:
            self.create_subscription(NeighborTable, names.COMM_NEIGHBORS, self._on_neighbors, names.SENSOR_QOS)
        self._rate_timer = self.create_timer(1.0 / p["rate"], self._publish)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._rate_timer, v),
                "state_timeout": lambda v: self.p.__setitem__("state_timeout", v),
                "vehicle_radius": lambda v: self.p.__setitem__("vehicle_radius", v),
                "neighbor_position_sigma": lambda v: self.p.__setitem__("neighbor_position_sigma", v),
                "neighbor_velocity_sigma": lambda v: self.p.__setitem__("neighbor_velocity_sigma", v),
                "cpa_horizon": lambda v: self.p.__setitem__("cpa_horizon", v),
                "cpa_horizontal": lambda v: self.p.__setitem__("cpa_horizontal", v),
                "radius_margin": lambda v: self.p.__setitem__("radius_margin", v),
            },
        )

    # -- inputs -------------------------------------------------------------------------
    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg

    def _own_at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        s = self.state
        if s is None:
            return None
        dt = t - stamp_to_s(s.header.stamp)
        if abs(dt) > self.p["state_timeout"]:
            return None
        v = state_velocity(s)
        return state_position(s) + v * dt, v

    def _on_detections(self, msg: DetectionArray) -> None:
        t = stamp_to_s(msg.header.stamp)
        ds = [
            d
            for d in msg.detections
            if all(math.isfinite(x) for x in (d.position.x, d.position.y, d.position.z))
            and all(math.isfinite(x) for x in d.position_covariance)
        ]
        own = self._own_at(t)
        vradius = self.p["vehicle_radius"]
        scan = Scan(
            t=t,
            positions=np.array([(d.position.x, d.position.y, d.position.z) for d in ds]).reshape(-1, 3),
            position_covariances=np.array([d.position_covariance for d in ds], dtype=float).reshape(-1, 3, 3),
            classes=np.array([d.object_class for d in ds], dtype=int),
            labels=tuple(d.object_id for d in ds),
            radii=np.array(
                [d.radius if d.radius > 0 or d.object_class != Detection.CLASS_VEHICLE else vradius for d in ds]
            ),
            origin=None if own is None else own[0],  # no own position: no misses counted
            max_range=float(msg.sensor_range),
        )
        self._refused(self.tracker.update(scan))

    def _on_neighbors(self, msg: NeighborTable) -> None:
        t = stamp_to_s(msg.header.stamp)
        sp, sv = self.p["neighbor_position_sigma"], self.p["neighbor_velocity_sigma"]
        fresh = []
        for n in msg.neighbors:
            vals = (n.position.x, n.position.y, n.position.z, n.velocity.x, n.velocity.y, n.velocity.z, n.age)
            if n.vehicle_id == self.vehicle_id or not all(math.isfinite(x) for x in vals):
                continue
            t_report = t - n.age
            if self._neighbor_seen.get(n.vehicle_id, -math.inf) >= t_report - 1e-6:
                continue  # the same report again: not a new measurement
            self._neighbor_seen[n.vehicle_id] = t_report
            fresh.append(n)
        if not fresh:
            return
        age = np.array([max(0.0, n.age) for n in fresh])
        vel = np.array([(n.velocity.x, n.velocity.y, n.velocity.z) for n in fresh])
        pos = np.array([(n.position.x, n.position.y, n.position.z) for n in fresh]) + vel * age[:, None]
        var_p = sp**2 + (sv * age) ** 2
        eye = np.eye(3)[None]
        scan = Scan(
            t=t,
            positions=pos,
            position_covariances=var_p[:, None, None] * eye,
            classes=np.full(len(fresh), Detection.CLASS_VEHICLE, dtype=int),
            labels=tuple(n.vehicle_id for n in fresh),
            radii=np.full(len(fresh), self.p["vehicle_radius"]),
            velocities=vel,
            velocity_covariances=np.repeat(sv**2 * eye, len(fresh), axis=0),
            identified=True,
        )
        self._refused(self.tracker.update(scan))

    def _refused(self, why: list[str]) -> None:
        """Measurements the tracker refused (non-physical position, velocity or covariance): said, counted."""
        if why:
            self.get_logger().warning(
                f"{len(why)} measurement(s) refused: {why[0]} ({self.tracker.rejected_measurements} so far)",
                throttle_duration_sec=5.0,
            )

    # -- output -------------------------------------------------------------------------
    def _names(self, tracks: list[TrackView]) -> list[str]:
        labels = [t.label for t in tracks]
        return [
            (t.label if labels.count(t.label) == 1 else f"{t.label}#{t.number}") if t.label else f"track{t.number}"
            for t in tracks
        ]

    def _publish(self) -> None:
        now = self.get_clock().now()
        t = now.nanoseconds * 1e-9
        own = self._own_at(t)
        if own is None:
            self.get_logger().info("waiting for a fresh own state", throttle_duration_sec=10.0)
            return
        tracks = self.tracker.tracks(t)
        a = assess(
            own[0],
            own[1],
            np.array([tr.state[:3] for tr in tracks]).reshape(-1, 3),
            np.array([tr.state[3:] for tr in tracks]).reshape(-1, 3),
            self.p["cpa_horizon"],
            self.p["cpa_horizontal"],
        )
        ids = self._names(tracks)
        out = LocalSituation()
        out.header.stamp = now.to_msg()
        out.header.frame_id = "map"
        out.vehicle_id = self.vehicle_id
        for k, tr in enumerate(tracks):
            m = ObstacleTrack(track_id=ids[k], object_class=tr.object_class)
            m.position.x, m.position.y, m.position.z = (float(x) for x in tr.state[:3])
            m.velocity.x, m.velocity.y, m.velocity.z = (float(x) for x in tr.state[3:])
            m.covariance = _cov4(tr.covariance)
            m.radius = float(tr.radius + self.p["radius_margin"])
            m.time_to_closest_approach = float(a.times[k])
            m.distance_at_closest_approach = float(a.distances[k])
            m.age = float(tr.age)
            out.tracks.append(m)
        out.most_critical_id = ids[a.most_critical] if a.most_critical >= 0 else ""
        out.min_time_to_closest_approach = float(a.min_time)
        out.min_distance_at_closest_approach = float(a.min_distance)
        self.pub.publish(out)


def main(args=None) -> int:
    return run_agent(LocalSituationAwarenessAgent, args)
