"""obstacle_avoidance_agent: safety filter between formation control and vehicle control.

    ros2 run uav_level2_formation obstacle_avoidance_agent --ros-args -r __ns:=/uav1 -p use_sim_time:=true

Subscribes  formation/command (GuidanceCommand), state (VehicleState),
            comm/neighbors (NeighborTable: the team vehicles' own reports,
            not limited by the detector's range), sensing/detections
            (DetectionArray: other vehicles the detector sees; a vehicle in
            both counts once, by its own report), local/situation
            (LocalSituation: the confirmed tracks of local situation
            awareness; obstacles and unknown objects are kept at their
            radius + `obstacle_clearance`)
Publishes   guidance/command (GuidanceCommand): the formation command unchanged
            while the predicted airspace is clear, else the safe command
            (modified=true, reason says who and why)

Filter (`method`): any name of the safety-filter registry
(avoidance/base.py: `available_filters()`, `get_filter(name)`; a new filter
is one module plus its registration line there, or `register_filter` at run
time). The agent gathers one `FilterInput` per command -- own state and turn
rate (the own attitude's coordinated-turn rate, else estimated from
successive velocities), the command, the other vehicles with their turn rates
(as the team mates report them -- their coordinated-turn rate
-g tan(bank) / V --, else estimated here from successive velocities), the
obstacle tracks, the turn-rate limit, `safety_radius`, `obstacle_clearance`
and its parameters -- and publishes what the filter returns; every
intervention is counted (`interventions`) and logged. Registered today:

* "predictive" (default, avoidance/predictive.py, `PredictiveFilter`): the
  constant turn rate closest to the formation's that keeps every vehicle
  `safety_radius` + `margin` away (every obstacle its radius +
  `obstacle_clearance` + `margin`) over `horizon`, predicting the own turn
  with the vehicle's delay and lag and every other object at its current
  speed and turn rate;
* "blend" (avoidance/separation.py, `BlendFilter`): the straight-line
  closest-approach blend over `lookahead`, other vehicles only, kept for
  comparison.

A `method` that is not registered is refused at start with the list of the
registered names. Heading-rate commands only; other modes are forwarded, with
a warning.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

import numpy as np
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_turn_rate, state_velocity
from uav_level2_formation import names
from uav_level2_formation.avoidance.base import FilterInput, available_filters, get_filter
from uav_level2_formation.avoidance.predictive import PredictiveConfig, TurnRateEstimator
from uav_team_common.params import Param, declare, on_set
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Detection, DetectionArray, GuidanceCommand, LocalSituation, NeighborTable, VehicleState

G = 9.80665
#: The registered safety filters when the module was imported (``method``'s values; the agent checks the
#: registry itself at start, so a filter registered later is accepted too).
METHODS = available_filters()
_P = PredictiveConfig()
OBSTACLE_CLASSES = (Detection.CLASS_OBSTACLE, Detection.CLASS_UNKNOWN)

PARAMS = (
    Param("method", "predictive", f"Safety filter: {' or '.join(METHODS)}"),
    Param("safety_radius", 40.0, "Keep other vehicles outside this distance", "m", 0.1, 10000.0),
    Param("obstacle_clearance", 10.0, "Keep obstacles this far outside their radius (predictive)", "m", 0.0, 1000.0),
    Param("horizon", _P.horizon, "Prediction horizon (predictive)", "s", 1.0, 120.0),
    Param("margin", _P.margin, "Predicted clearance the safe command must keep (predictive)", "m", 0.0, 1000.0),
    Param("turn_delay", _P.delay, "Own turn-rate dead time, the vehicle's (predictive)", "s", 0.0, 10.0),
    Param("turn_tau", _P.tau, "Own turn-rate time constant after the delay (predictive)", "s", 0.05, 20.0),
    Param("n_candidates", _P.n_candidates, "Candidate turn rates over +/- the limit, odd (predictive)", "", 3, 101),
    Param("right_bias", _P.right_bias, "Preference for right turns, fraction of the limit (predictive)", "", 0.0, 1.0),
    Param(
        "lookahead",
        8.0,
        "Horizon for predicted closest approach; 0 = react only inside the radius (blend)",
        "s",
        0.0,
        120.0,
    ),
    Param("max_bank_deg", 30.0, "Bank limit that sets the avoidance turn rate", "deg", 1.0, 80.0),
    Param("detection_timeout", 1.0, "Detections older than this are ignored", "s", 0.01, 60.0),
    Param("neighbor_timeout", 1.0, "Neighbour-table entries older than this are ignored", "s", 0.01, 60.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("safety_radius", "lookahead", "detection_timeout", "neighbor_timeout", "obstacle_clearance")


def _show(value: Any, unit: str) -> str:
    text = f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
    return text + (f" {unit}" if unit else "")


class ObstacleAvoidanceAgent(Node):
    def __init__(self, namespace: str | None = None, **node_options) -> None:
        super().__init__("obstacle_avoidance_agent", namespace=namespace, **node_options)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        self.safety_radius = p["safety_radius"]
        self.lookahead = p["lookahead"]
        self.tan_bank = math.tan(math.radians(p["max_bank_deg"]))
        self.detection_timeout = p["detection_timeout"]
        self.neighbor_timeout = p["neighbor_timeout"]
        self.method = p["method"]
        if self.method not in available_filters():
            raise ValueError(
                f"parameter 'method': expected one of {', '.join(available_filters())}, got {self.method!r}"
            )
        self.safety_filter = get_filter(self.method)
        declared = {q.name: q for q in PARAMS}
        unknown = [k for k in self.safety_filter.parameters if k not in declared]
        if unknown:
            raise ValueError(
                f"safety filter {self.method!r} reads parameter(s) {', '.join(unknown)}, which "
                f"obstacle_avoidance_agent does not declare (add them to its PARAMS)"
            )
        #: the parameters as they are now (live ones updated by `ros2 param set`): FilterInput.params
        self.params: MappingProxyType[str, Any] = MappingProxyType(dict(p))
        # The predictive parameters are checked whatever the method (as they always were).
        if p["n_candidates"] % 2 == 0:
            raise ValueError(f"parameter 'n_candidates': expected an odd number, got {p['n_candidates']}")
        self.config = PredictiveConfig(
            horizon=p["horizon"],
            margin=p["margin"],
            delay=p["turn_delay"],
            tau=p["turn_tau"],
            n_candidates=p["n_candidates"],
            right_bias=p["right_bias"],
        ).validate()
        self.obstacle_clearance = p["obstacle_clearance"]

        on_set(self, PARAMS, {name: self._setter(name) for name in LIVE})
        self.rates = TurnRateEstimator()
        self.situation: LocalSituation | None = None
        self.reported: dict[str, float] = {}
        self.state: VehicleState | None = None
        self.detections: DetectionArray | None = None
        self.neighbor_table: NeighborTable | None = None
        self.interventions = 0

        self.pub = self.create_publisher(GuidanceCommand, names.GUIDANCE_COMMAND, names.COMMAND_QOS)
        self.create_subscription(GuidanceCommand, names.FORMATION_COMMAND, self._on_command, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(DetectionArray, names.DETECTIONS, self._on_detections, names.SENSOR_QOS)
        self.create_subscription(NeighborTable, names.COMM_NEIGHBORS, self._on_neighbor_table, names.SENSOR_QOS)
        self.create_subscription(LocalSituation, names.LOCAL_SITUATION, self._on_situation, names.COMMAND_QOS)
        own = ", ".join(f"{k} {_show(p[k], declared[k].unit)}" for k in self.safety_filter.parameters)
        self.get_logger().info(
            f"{self.method} separation filter: safety radius {self.safety_radius:g} m, obstacles at their radius "
            f"+ {self.obstacle_clearance:g} m" + (f"; {own}" if own else "")
        )

    def _setter(self, name: str):
        """The handler of live parameter `name`: the attribute and FilterInput.params."""

        def apply(value: Any) -> None:
            setattr(self, name, value)
            self.params = MappingProxyType({**self.params, name: value})

        return apply

    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg
            self.rates.update("", stamp_to_s(msg.header.stamp), msg.twist.linear.x, msg.twist.linear.y)

    def _own_turn_rate(self, s: VehicleState) -> float:
        """The coordinated-turn rate of the attitude; the course rate of successive velocities without it."""
        w = state_turn_rate(s)
        return w if math.isfinite(w) else self.rates.rate("")

    def _on_situation(self, msg: LocalSituation) -> None:
        self.situation = msg

    def _on_detections(self, msg: DetectionArray) -> None:
        self.detections = msg
        t = stamp_to_s(msg.header.stamp)
        for x in msg.detections:
            if x.object_class == Detection.CLASS_VEHICLE and x.object_id:
                self.rates.update("d:" + x.object_id, t, x.velocity.x, x.velocity.y)

    def _on_neighbor_table(self, msg: NeighborTable) -> None:
        self.neighbor_table = msg
        t_tab = stamp_to_s(msg.header.stamp)
        for n in msg.neighbors:  # the sample time of each entry: a re-published entry is not a new sample
            self.rates.update("v:" + n.vehicle_id, t_tab - n.age, n.velocity.x, n.velocity.y)
        self.rates.forget({"", *("v:" + n.vehicle_id for n in msg.neighbors)} | self._detected_keys())

    def _detected_keys(self) -> set[str]:
        d = self.detections
        return set() if d is None else {"d:" + x.object_id for x in d.detections if x.object_id}

    def _neighbors(self, now: float) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
        """Other vehicles at `now`: the team's own reports first, then what the detector sees of the rest.

        Returns positions (M, 3), velocities (M, 3), ids and the turn-rate keys of `self.rates`.
        """
        pos, vel, ids, keys = [], [], [], []
        self.reported: dict[str, float] = {}  # turn rates the neighbours reported themselves
        table = self.neighbor_table
        if table is not None:
            t_tab = stamp_to_s(table.header.stamp)
            for n in table.neighbors:
                age = n.age + (now - t_tab)
                if n.vehicle_id == self.vehicle_id or not age <= self.neighbor_timeout:
                    continue
                v = np.array([n.velocity.x, n.velocity.y, n.velocity.z])
                p = np.array([n.position.x, n.position.y, n.position.z]) + v * age
                if np.all(np.isfinite(p)) and np.all(np.isfinite(v)):
                    pos.append(p)
                    vel.append(v)
                    ids.append(n.vehicle_id)
                    keys.append("v:" + n.vehicle_id)
                    if math.isfinite(n.turn_rate):
                        self.reported[keys[-1]] = n.turn_rate
        d = self.detections
        if d is None or now - stamp_to_s(d.header.stamp) > self.detection_timeout:
            return np.array(pos).reshape(-1, 3), np.array(vel).reshape(-1, 3), ids, keys
        dt = now - stamp_to_s(d.header.stamp)
        team = set(ids)
        for x in d.detections:
            if x.object_class != Detection.CLASS_VEHICLE or x.object_id.split("#")[0] in team:
                continue
            v = np.array([x.velocity.x, x.velocity.y, x.velocity.z])
            v = np.where(np.isfinite(v), v, 0.0)
            p = np.array([x.position.x, x.position.y, x.position.z]) + v * dt
            if np.all(np.isfinite(p)):
                pos.append(p)
                vel.append(v)
                ids.append(x.object_id)
                keys.append("d:" + x.object_id)
        return np.array(pos).reshape(-1, 3), np.array(vel).reshape(-1, 3), ids, keys

    def _obstacles(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
        """Confirmed obstacle / unknown tracks of local situation awareness at `now`: positions, velocities, radii, ids."""
        sit = self.situation
        if sit is None or now - stamp_to_s(sit.header.stamp) > self.detection_timeout:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), []
        dt = now - stamp_to_s(sit.header.stamp)
        pos, vel, rad, ids = [], [], [], []
        for tr in sit.tracks:
            if tr.object_class not in OBSTACLE_CLASSES:
                continue
            v = np.array([tr.velocity.x, tr.velocity.y, tr.velocity.z])
            v = np.where(np.isfinite(v), v, 0.0)
            p = np.array([tr.position.x, tr.position.y, tr.position.z]) + v * dt
            if np.all(np.isfinite(p)) and math.isfinite(tr.radius):
                pos.append(p)
                vel.append(v)
                rad.append(max(tr.radius, 0.0))
                ids.append(tr.track_id)
        return np.array(pos).reshape(-1, 3), np.array(vel).reshape(-1, 3), np.array(rad), ids

    def _on_command(self, cmd: GuidanceCommand) -> None:
        out = cmd
        if cmd.mode != GuidanceCommand.MODE_HEADING_RATE:
            self.get_logger().warn(
                f"mode {cmd.mode} is not filtered by the heading-rate separation filter; forwarded",
                throttle_duration_sec=10.0,
            )
        elif self.state is not None and math.isfinite(cmd.heading_rate):
            s = self.state
            now = self.get_clock().now().nanoseconds * 1e-9
            pos, vel, ids, keys = self._neighbors(now)
            opos, ovel, orad, oids = self._obstacles(now)
            speed = s.airspeed if math.isfinite(s.airspeed) else s.groundspeed
            res = self.safety_filter.filter(
                FilterInput(
                    position=state_position(s),
                    velocity=state_velocity(s),
                    yaw=s.yaw,
                    speed=speed,
                    turn_rate=self._own_turn_rate(s),
                    omega_cmd=cmd.heading_rate,
                    omega_max=G * self.tan_bank / max(speed, 1.0),
                    neighbor_ids=tuple(ids),
                    neighbor_positions=pos,
                    neighbor_velocities=vel,
                    neighbor_turn_rates=np.array([self.reported.get(k, self.rates.rate(k)) for k in keys]),
                    obstacle_ids=tuple(oids),
                    obstacle_positions=opos,
                    obstacle_velocities=ovel,
                    obstacle_radii=orad,
                    safety_radius=self.safety_radius,
                    obstacle_clearance=self.obstacle_clearance,
                    params=self.params,
                    t=now,
                )
            )
            if res.intervened:
                self.interventions += 1
                omega = res.heading_rate
                out = GuidanceCommand()
                out.header, out.vehicle_id, out.mode = cmd.header, cmd.vehicle_id, cmd.mode
                out.acceleration, out.velocity, out.heading = cmd.acceleration, cmd.velocity, cmd.heading
                out.altitude, out.airspeed, out.law = cmd.altitude, cmd.airspeed, cmd.law
                out.heading_rate = float(omega)
                out.modified = True
                out.reason = res.reason
                self.get_logger().info(
                    f"intervention #{self.interventions}: {out.reason}; omega {cmd.heading_rate:+.3f} -> {omega:+.3f} rad/s",
                    throttle_duration_sec=1.0,
                )
        self.pub.publish(out)


def main(args=None) -> int:
    return run_agent(ObstacleAvoidanceAgent, args)
