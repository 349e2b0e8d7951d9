"""formation_control_agent: the formation law of the current FormationSpec -> guidance.

Subscribes  formation/spec (FormationSpec, latched; from local mission planning;
            a new spec switches the law at run time), sensing/bearings
            (BearingArray), state (VehicleState), comm/neighbors (NeighborTable),
            local/situation (LocalSituation: the target track's velocity, with
            `target_velocity_from_track`, for the bearing law in the target's frame)
Publishes   formation/command (GuidanceCommand) at `rate` (consensus: at its dt)
            while a spec is active and its inputs are fresh; nothing otherwise
            (vehicle control then holds)

Laws (ARCHITECTURE 6): bearing_circular (seed 002), differential_game (seed 000),
consensus_4th_order (seed 001), and any law registered in laws/base.py (`register_law`)
that a spec names; see formation_setup for each spec's fields. A spec that cannot be
flown is rejected with the reason and the previous one is kept. Bearings are passed to a
law that `uses_bearings` (the bearing law); the others get the neighbour table.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level2_formation import names
from uav_level2_formation.convert import guidance_msg, neighbors_of, spec_view
from uav_level2_formation.formation_setup import Prepared, prepare
from uav_level2_formation.laws.base import LawInput
from uav_level2_formation.laws.bearing_circular import HeldBearings
from uav_level2_formation.situation.target_motion import TargetMotionConfig, TrackView, target_velocity
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import (
    Bearing,
    BearingArray,
    FormationSpec,
    GuidanceCommand,
    LocalSituation,
    NeighborTable,
    VehicleState,
)

PARAMS = (
    Param("rate", 10.0, "Rate of the formation law (consensus runs at its spec's dt)", "Hz", 0.1, 100.0),
    Param("bearing_timeout", 3.0, "Bearings older than this are stale: no command is sent", "s", 0.1, 60.0),
    Param("neighbor_timeout", 1.0, "A neighbour table older than this is stale", "s", 0.05, 60.0),
    Param(
        "target_velocity_from_track",
        False,
        "Bearing law: fly in the target's frame with the velocity of the local situation's target track "
        "(false: the static-target form)",
    ),
    Param("target_track_max_age", 2.0, "A target track updated longer ago than this is not used", "s", 0.1, 30.0),
    Param("target_track_max_angle", 10.0, "The track must lie within this of the target bearing", "deg", 0.5, 45.0),
    Param(
        "target_track_max_sigma", 2.0, "A track velocity with a larger 1-sigma per axis is not used", "m/s", 0.1, 20.0
    ),
    Param("target_max_speed", 30.0, "A target track faster than this is refused as implausible", "m/s", 0.5, 100.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "bearing_timeout", "neighbor_timeout")


class FormationControlAgent(Node):
    def __init__(self, namespace: str | None = None, **node_options) -> None:
        super().__init__("formation_control_agent", namespace=namespace, **node_options)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        self.period = 1.0 / p["rate"]
        self.bearing_timeout = p["bearing_timeout"]
        self.neighbor_timeout = p["neighbor_timeout"]
        self.active: Prepared | None = None
        self.bearings: BearingArray | None = None
        self._held = HeldBearings()  # bearings held between sensor samples: first-order hold (issue 13)
        self.state: VehicleState | None = None
        self.neighbors: NeighborTable | None = None
        self.situation: LocalSituation | None = None
        self.use_target_track = bool(p["target_velocity_from_track"])
        self.target_cfg = TargetMotionConfig(
            max_age=p["target_track_max_age"],
            max_angle=math.radians(p["target_track_max_angle"]),
            max_sigma=p["target_track_max_sigma"],
            max_speed=p["target_max_speed"],
        )
        self._accel = _AccelEstimator()
        self._why_not = ""

        self.pub = self.create_publisher(GuidanceCommand, names.FORMATION_COMMAND, names.COMMAND_QOS)
        self.create_subscription(FormationSpec, names.FORMATION_SPEC, self._on_spec, names.LATCHED_QOS)
        self.create_subscription(BearingArray, names.BEARINGS, self._on_bearings, names.SENSOR_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(NeighborTable, names.COMM_NEIGHBORS, self._on_neighbors, names.SENSOR_QOS)
        if self.use_target_track:
            self.create_subscription(LocalSituation, names.LOCAL_SITUATION, self._on_situation, names.COMMAND_QOS)
        self.timer = self.create_timer(self.period, self._tick)

        on_set(
            self,
            PARAMS,
            {
                "rate": self._set_rate,
                "bearing_timeout": lambda v: setattr(self, "bearing_timeout", v),
                "neighbor_timeout": lambda v: setattr(self, "neighbor_timeout", v),
            },
        )

    def _set_rate(self, rate: float) -> None:
        self.period = 1.0 / rate
        if not (self.active and self.active.period):  # a consensus spec runs at its own dt
            set_timer_rate(self.timer, rate)

    def _on_spec(self, spec: FormationSpec) -> None:
        if spec.law == "":
            self.active = None
            self.get_logger().info(f"formation '{spec.formation_id}' ended: no formation law active")
            return
        try:
            prepared = prepare(spec_view(spec), self.vehicle_id)
        except ValueError as exc:
            self.get_logger().error(
                f"rejected formation spec '{spec.formation_id}' ({spec.law}): {exc}; keeping the previous one"
            )
            return
        old = self.active.spec.law if self.active else "none"
        self.active = prepared
        period = prepared.period or self.period
        if abs(self.timer.timer_period_ns * 1e-9 - period) > 1e-9:
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(period, self._tick)
        self.get_logger().info(
            f"formation '{spec.formation_id}': {old} -> {spec.law} with {len(spec.members)} members, "
            f"{prepared.summary}; running every {period:g} s"
        )

    def _on_bearings(self, msg: BearingArray) -> None:
        if all(math.isfinite(b.bearing) for b in msg.bearings):
            self.bearings = msg
            if self.state is not None:  # the own heading at (about) the sample time
                sample = {f"{x.source_type}:{x.source_id}": x.bearing for x in msg.bearings}
                self._held.sample(stamp_to_s(msg.header.stamp), self.state.yaw, sample)
        else:
            self.get_logger().warn("rejected a bearing array with non-finite bearings", throttle_duration_sec=5.0)

    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg
            self._accel.update(stamp_to_s(msg.header.stamp), state_velocity(msg))

    def _on_neighbors(self, msg: NeighborTable) -> None:
        self.neighbors = msg

    def _on_situation(self, msg: LocalSituation) -> None:
        self.situation = msg

    def _target_velocity(self, now: float, target: float | None, s: VehicleState) -> tuple[float, float] | None:
        sit = self.situation
        if not self.use_target_track or sit is None or target is None:
            return None
        lag = now - stamp_to_s(sit.header.stamp)  # the situation's own age adds to each track's
        tracks = [
            TrackView(
                t.object_class,
                t.position.x,
                t.position.y,
                t.velocity.x,
                t.velocity.y,
                t.covariance[10],
                t.covariance[15],
                t.age + max(0.0, lag),
            )  # fmt: skip
            for t in sit.tracks
        ]
        return target_velocity(tracks, (s.pose.position.x, s.pose.position.y), s.yaw, target, self.target_cfg)

    def _inputs(self, now: float) -> tuple[LawInput, object] | str:
        """The law's input and parameters now, or why there are none."""
        f, s = self.active, self.state
        assert f is not None
        if s is None:
            return "no state yet"
        spec = f.spec
        target = None
        others = []
        values: list[float] = []  # the bearings of `others` at `now`
        if getattr(f.law, "uses_bearings", False):  # the bearing law (and any law that says so)
            b = self.bearings
            if b is None or now - stamp_to_s(b.header.stamp) > self.bearing_timeout:
                return "no fresh bearings"
            listed = set(spec.members)  # no member list: every vehicle in view is in the formation
            members = listed - {self.vehicle_id}  # empty when this vehicle is the only member: it orbits alone
            others = [
                x
                for x in b.bearings
                if x.source_type == Bearing.SOURCE_VEHICLE and (not listed or x.source_id in members)
            ]
            values = [x.bearing for x in others]
            if spec.has_center:
                hits = [
                    x.bearing
                    for x in b.bearings
                    if x.source_type == Bearing.SOURCE_TARGET and x.source_id == spec.target_id
                ]
                if not hits:
                    return f"target '{spec.target_id}' not in view"
                target = hits[0]
            if self._held.sample_time == stamp_to_s(b.header.stamp):  # bring the held sample to now
                cur = self._held.at(now, s.yaw)
                values = [cur.get(f"{x.source_type}:{x.source_id}", x.bearing) for x in others]
                if target is not None:
                    target = cur.get(f"{Bearing.SOURCE_TARGET}:{spec.target_id}", target)
        table = self.neighbors
        fresh = table is not None and now - stamp_to_s(table.header.stamp) <= self.neighbor_timeout
        nb = neighbors_of(table if fresh else None)
        try:
            params = f.params_at(now, nb, self._accel.higher())
        except LookupError as exc:
            return str(exc)
        inp = LawInput(
            position=state_position(s),
            velocity=state_velocity(s),
            yaw=s.yaw,
            speed=s.airspeed if math.isfinite(s.airspeed) else s.groundspeed,
            neighbor_ids=nb.ids,
            neighbor_positions=nb.positions,
            neighbor_velocities=nb.velocities,
            target_bearing=target,
            bearings=np.array(values, dtype=float),
            bearing_ids=tuple(x.source_id for x in others),
            t=now,
            target_velocity=self._target_velocity(now, target, s),
        )
        return inp, params

    def _tick(self) -> None:
        if self.active is None:
            return
        now_t = self.get_clock().now()
        got = self._inputs(now_t.nanoseconds * 1e-9)
        if isinstance(got, str):
            if got != self._why_not:
                self.get_logger().warn(f"no formation command: {got}")
                self._why_not = got
            return
        self._why_not = ""
        inp, params = got
        try:
            out = self.active.law.compute(inp, params)
        except ValueError as exc:
            self.get_logger().error(f"law {self.active.spec.law} refused its inputs: {exc}", throttle_duration_sec=5.0)
            return
        self.pub.publish(guidance_msg(out, self.vehicle_id, now_t.to_msg()))


class _AccelEstimator:
    """Own horizontal acceleration and jerk from successive velocities (for the 4th-order law)."""

    def __init__(self, tau: float = 0.2) -> None:
        self.tau = tau
        self._t: float | None = None
        self._v = np.zeros(2)
        self.acc = np.zeros(2)
        self.jerk = np.zeros(2)

    def update(self, t: float, v: np.ndarray) -> None:
        if self._t is not None and t > self._t:
            dt = t - self._t
            a = (v[:2] - self._v) / dt
            alpha = dt / (self.tau + dt)
            new_acc = self.acc + alpha * (a - self.acc)
            self.jerk += alpha * ((new_acc - self.acc) / dt - self.jerk)
            self.acc = new_acc
        self._t, self._v = t, np.array(v[:2], dtype=float)

    def higher(self) -> np.ndarray:
        """[[r''_x, r'''_x], [r''_y, r'''_y]]"""
        return np.column_stack([self.acc, self.jerk])


def main(args=None) -> int:
    return run_agent(FormationControlAgent, args)
