"""vehicle_control_agent: orders + level-2 guidance -> autopilot setpoints.

Subscribes  state (VehicleState), guidance/command (GuidanceCommand, the safe
            command from obstacle avoidance)
Publishes   autopilot/setpoint (AutopilotSetpoint) at `rate`, stamped with the
            control tick time (the simulator's lockstep key)
Service     vehicle_control/command (VehicleCommand): follow_guidance, hold, orbit
"""

from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from uav_level1_vehicle import names
from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Envelope,
    Guidance,
    OrbitOrder,
    Order,
    VehicleController,
    VehicleSnapshot,
)
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import AutopilotSetpoint, GuidanceCommand, VehicleState
from uav_team_msgs.srv import VehicleCommand

PARAMS = (
    Param("rate", 20.0, "Setpoint rate (the simulator's lockstep rate must match)", "Hz", 1.0, 200.0),
    Param("guidance_timeout", 1.0, "Guidance older than this is stale: the vehicle holds", "s", 0.05, 60.0),
    Param("initial_order", "hold", "Order at start-up: hold or follow_guidance"),
    Param("min_airspeed", 10.0, "Envelope: minimum airspeed", "m/s", 0.0, 100.0),
    Param("max_airspeed", 22.0, "Envelope: maximum airspeed", "m/s", 0.0, 100.0),
    Param("max_bank_deg", 30.0, "Envelope: maximum bank angle", "deg", 1.0, 80.0),
    Param("min_altitude", 20.0, "Envelope/geofence: minimum altitude (ENU z)", "m", -1000.0, 10000.0),
    Param("max_altitude", 400.0, "Envelope/geofence: maximum altitude (ENU z)", "m", -1000.0, 10000.0),
    Param("hold_radius", 0.0, "Loiter radius when holding; 0 = 1.5 x minimum turn radius", "m", 0.0, 10000.0),
    Param(
        "resend_period",
        0.5,
        "Wall time without a published setpoint after which one is sent anyway "
        "(covers a lockstep simulator waiting on a tick whose message was lost)",
        "s",
        0.05,
        60.0,
    ),
)


class VehicleControlAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("vehicle_control_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        if p["min_airspeed"] >= p["max_airspeed"]:
            raise ValueError(f"min_airspeed {p['min_airspeed']} must be below max_airspeed {p['max_airspeed']}")
        if p["initial_order"] not in (Order.HOLD.value, Order.FOLLOW_GUIDANCE.value):
            raise ValueError(f"initial_order must be 'hold' or 'follow_guidance', got {p['initial_order']!r}")
        env = Envelope(p["min_airspeed"], p["max_airspeed"], p["max_bank_deg"], p["min_altitude"], p["max_altitude"])
        self.ctrl = VehicleController(
            ControllerConfig(envelope=env, guidance_timeout=p["guidance_timeout"], hold_radius=p["hold_radius"])
        )
        if p["initial_order"] == Order.FOLLOW_GUIDANCE.value:
            self.ctrl.command_follow_guidance()
        self.snapshot: VehicleSnapshot | None = None
        self.guidance: Guidance | None = None
        self.rejected = 0
        self._last_source = ""

        self.pub = self.create_publisher(AutopilotSetpoint, names.AUTOPILOT_SETPOINT, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(GuidanceCommand, names.GUIDANCE_COMMAND, self._on_guidance, names.COMMAND_QOS)
        self.create_service(VehicleCommand, names.VEHICLE_COMMAND_SRV, self._on_command)
        self.create_timer(1.0 / p["rate"], self._tick)
        self.resend_period = p["resend_period"]
        self._last_pub_wall = time.monotonic()
        self.create_timer(p["resend_period"], self._resend, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_state(self, msg: VehicleState) -> None:
        if not state_is_finite(msg):
            self.rejected += 1
            self.get_logger().warn(f"rejected non-finite state ({self.rejected} so far)", throttle_duration_sec=5.0)
            return
        self.snapshot = VehicleSnapshot(
            t=stamp_to_s(msg.header.stamp),
            position=state_position(msg),
            yaw=msg.yaw,
            course=msg.course,
            airspeed=msg.airspeed if math.isfinite(msg.airspeed) else msg.groundspeed,
            velocity=state_velocity(msg),
        )

    def _on_guidance(self, msg: GuidanceCommand) -> None:
        t = stamp_to_s(msg.header.stamp)
        if msg.mode == GuidanceCommand.MODE_HEADING_RATE:
            need = {"heading_rate": msg.heading_rate}
            g = Guidance(t, msg.heading_rate, msg.altitude, msg.airspeed)
        elif msg.mode == GuidanceCommand.MODE_ACCELERATION:
            a = (msg.acceleration.x, msg.acceleration.y, msg.acceleration.z)
            need = {"acceleration.x": a[0], "acceleration.y": a[1]}
            g = Guidance(
                t,
                float("nan"),
                msg.altitude,
                msg.airspeed,
                acceleration=(a[0], a[1], a[2] if math.isfinite(a[2]) else 0.0),
            )
        else:
            self.get_logger().warn(
                f"guidance mode {msg.mode} from law '{msg.law}' is not flown by this fixed-wing controller "
                "(heading-rate and acceleration are); ignored",
                throttle_duration_sec=5.0,
            )
            return
        bad = [k for k, v in need.items() if not math.isfinite(v)]
        if bad:
            self.rejected += 1
            self.get_logger().warn(
                f"rejected guidance from law '{msg.law}': non-finite {', '.join(bad)}", throttle_duration_sec=5.0
            )
            return
        self.guidance = g

    def _on_command(self, req: VehicleCommand.Request, res: VehicleCommand.Response) -> VehicleCommand.Response:
        order = req.order
        if order == VehicleCommand.Request.ORDER_FOLLOW_GUIDANCE:
            self.ctrl.command_follow_guidance()
            res.accepted, res.message = True, "following level-2 guidance"
        elif order == VehicleCommand.Request.ORDER_HOLD:
            self.ctrl.command_hold()
            res.accepted, res.message = True, "holding (loiter about the current position)"
        elif order == VehicleCommand.Request.ORDER_ORBIT:
            o = OrbitOrder((req.position.x, req.position.y), req.radius, req.clockwise, req.altitude, req.speed)
            why = self.ctrl.check_orbit(o)
            if why:
                res.accepted, res.message = False, f"orbit refused: {why}"
            else:
                self.ctrl.command_orbit(o)
                res.accepted, res.message = True, f"orbiting ({o.center[0]:.0f}, {o.center[1]:.0f}) at {o.radius:g} m"
        else:
            res.accepted, res.message = (
                False,
                f"order {order!r} is not supported by this vehicle control yet (supported: follow_guidance, hold, orbit)",
            )
        log = self.get_logger().info if res.accepted else self.get_logger().warn
        log(f"order {order!r}: {res.message}")
        return res

    def _resend(self) -> None:
        if time.monotonic() - self._last_pub_wall >= self.resend_period:
            self._tick()

    def _tick(self) -> None:
        self._last_pub_wall = time.monotonic()
        now = self.get_clock().now()
        if self.snapshot is None:  # no state yet: ask the autopilot to keep its current command
            self.pub.publish(self._setpoint(now, AutopilotSetpoint.MODE_HOLD, None))
            return
        # Guidance ages are judged on the control clock (sim time under the simulator).
        snap = self.snapshot
        snap = VehicleSnapshot(
            now.nanoseconds * 1e-9, snap.position, snap.yaw, snap.course, snap.airspeed, snap.velocity
        )
        sp = self.ctrl.update(snap, self.guidance)
        if sp.source != self._last_source:
            self.get_logger().info(f"setpoints now from {sp.source}")
            self._last_source = sp.source
        self.pub.publish(self._setpoint(now, AutopilotSetpoint.MODE_HEADING_ALT_SPEED, sp))

    def _setpoint(self, now, mode: int, sp) -> AutopilotSetpoint:
        nan = float("nan")
        m = AutopilotSetpoint(vehicle_id=self.vehicle_id, mode=mode, yaw=nan, yaw_rate=nan, altitude=nan, airspeed=nan)
        m.header.stamp = now.to_msg()
        m.header.frame_id = "map"
        if sp is not None:
            m.yaw, m.yaw_rate, m.altitude, m.airspeed = sp.yaw, sp.yaw_rate, sp.altitude, sp.airspeed
        m.position.x = m.position.y = m.position.z = nan
        m.velocity.x = m.velocity.y = m.velocity.z = nan
        return m


def main(args=None) -> int:
    return run_agent(VehicleControlAgent, args)
