"""formation_control_agent: the formation law of the current FormationSpec -> guidance.

Subscribes  formation/spec (FormationSpec, latched; from local mission planning),
            sensing/bearings (BearingArray), state (VehicleState)
Publishes   formation/command (GuidanceCommand) at `rate` while a spec is active
            and its inputs are fresh; nothing otherwise (vehicle control then holds)
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level2_formation import names
from uav_level2_formation.convert import bearing_params, guidance_msg
from uav_level2_formation.laws.base import LawInput, get_law
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import Bearing, BearingArray, FormationSpec, GuidanceCommand, VehicleState

PARAMS = (
    Param("rate", 10.0, "Rate of the formation law", "Hz", 0.1, 100.0),
    Param("bearing_timeout", 3.0, "Bearings older than this are stale: no command is sent", "s", 0.1, 60.0),
)


class FormationControlAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("formation_control_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        self.bearing_timeout = p["bearing_timeout"]
        self.spec: FormationSpec | None = None
        self.params = None
        self.law = None
        self.bearings: BearingArray | None = None
        self.state: VehicleState | None = None
        self._stale_logged = False

        self.pub = self.create_publisher(GuidanceCommand, names.FORMATION_COMMAND, names.COMMAND_QOS)
        self.create_subscription(FormationSpec, names.FORMATION_SPEC, self._on_spec, names.LATCHED_QOS)
        self.create_subscription(BearingArray, names.BEARINGS, self._on_bearings, names.SENSOR_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_timer(1.0 / p["rate"], self._tick)

    def _on_spec(self, spec: FormationSpec) -> None:
        if spec.law == "":
            self.spec = self.params = self.law = None
            self.get_logger().info(f"formation '{spec.formation_id}' ended: no formation law active")
            return
        try:
            law = get_law(spec.law)
            if spec.law != FormationSpec.LAW_BEARING_CIRCULAR:
                raise ValueError(f"law '{spec.law}' is not wired to this agent yet (available: bearing_circular)")
            params = bearing_params(spec)
        except ValueError as exc:
            self.get_logger().error(f"rejected formation spec '{spec.formation_id}': {exc}; keeping the previous one")
            return
        self.spec, self.params, self.law = spec, params, law
        self.get_logger().info(
            f"formation '{spec.formation_id}': {spec.law} about '{spec.target_id}' with {len(spec.members)} members, "
            f"k={params.k:.4f}, rho={params.rho:g}, predicted R={params.predicted_radius:.1f} m"
        )

    def _on_bearings(self, msg: BearingArray) -> None:
        if all(math.isfinite(b.bearing) for b in msg.bearings):
            self.bearings = msg
        else:
            self.get_logger().warn("rejected a bearing array with non-finite bearings", throttle_duration_sec=5.0)

    def _on_state(self, msg: VehicleState) -> None:
        if state_is_finite(msg):
            self.state = msg

    def _law_input(self) -> LawInput | None:
        spec, b, s = self.spec, self.bearings, self.state
        assert spec is not None and b is not None and s is not None
        members = set(spec.members) - {self.vehicle_id}
        others = [
            x for x in b.bearings if x.source_type == Bearing.SOURCE_VEHICLE and (not members or x.source_id in members)
        ]
        target = None
        if spec.has_center:
            hits = [
                x.bearing
                for x in b.bearings
                if x.source_type == Bearing.SOURCE_TARGET and x.source_id == spec.target_id
            ]
            if not hits:
                return None
            target = hits[0]
        return LawInput(
            position=state_position(s),
            velocity=state_velocity(s),
            yaw=s.yaw,
            speed=s.airspeed if math.isfinite(s.airspeed) else s.groundspeed,
            target_bearing=target,
            bearings=np.array([x.bearing for x in others], dtype=float),
            bearing_ids=tuple(x.source_id for x in others),
            t=stamp_to_s(b.header.stamp),
        )

    def _tick(self) -> None:
        if self.spec is None or self.bearings is None or self.state is None:
            return
        now = self.get_clock().now()
        age = now.nanoseconds * 1e-9 - stamp_to_s(self.bearings.header.stamp)
        inp = self._law_input() if age <= self.bearing_timeout else None
        if inp is None:
            if not self._stale_logged:
                why = (
                    f"bearings {age:.1f} s old"
                    if age > self.bearing_timeout
                    else f"target '{self.spec.target_id}' not in view"
                )
                self.get_logger().warn(f"no formation command: {why}")
                self._stale_logged = True
            return
        self._stale_logged = False
        out = self.law.compute(inp, self.params)
        self.pub.publish(guidance_msg(out, self.vehicle_id, now.to_msg()))


def main(args=None) -> int:
    return run_agent(FormationControlAgent, args)
