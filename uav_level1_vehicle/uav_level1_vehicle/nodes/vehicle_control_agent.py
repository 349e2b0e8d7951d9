"""vehicle_control_agent: orders + level-2 guidance -> autopilot setpoints, within the envelope.

Subscribes  state (VehicleState), guidance/command (GuidanceCommand, the safe
            command from obstacle avoidance), autopilot/status (AutopilotStatus:
            vehicle_model -> vehicle type, armed)
Publishes   autopilot/setpoint (AutopilotSetpoint) at `setpoint_rate`, stamped
            with the control tick time (the simulator's lockstep key); re-sent
            after `resend_period` of wall time without one
Service     vehicle_control/command (VehicleCommand): takeoff, goto, orbit,
            follow_guidance, hold, land, rtl; an infeasible order is refused with
            the reason (response and log)

Every phase change of the order is logged, with "(complete)" when the order has
done what it was for (arrived, on the orbit, at altitude, landed).
"""

from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from uav_level1_vehicle import names
from uav_level1_vehicle.convert import stamp_to_s, state_is_finite, state_position, state_velocity
from uav_level1_vehicle.core.envelope import FIXED_WING, MULTIROTOR, Envelope, Geofence, VehicleType
from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Guidance,
    Order,
    OrderRequest,
    Setpoint,
    SetpointMode,
    VehicleController,
    VehicleSnapshot,
)
from uav_team_common.params import Param, declare, on_set, replaced, set_timer_rate
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, FaultReport, GuidanceCommand, VehicleState
from uav_team_msgs.srv import VehicleCommand

for _m in SetpointMode:  # the core's mode numbers are the message's
    assert getattr(AutopilotSetpoint, f"MODE_{_m.name}") == _m.value, _m
for _o in Order:
    assert getattr(VehicleCommand.Request, f"ORDER_{_o.name}") == _o.value, _o

MAX_PREDICTION = 0.5  # s, the longest a state is predicted forward to the control tick

PARAMS = (
    Param("setpoint_rate", 20.0, "Setpoint rate (the simulator's lockstep rate must match)", "Hz", 1.0, 200.0),
    Param(
        "resend_period",
        0.5,
        "Wall time without a published setpoint after which one is sent anyway "
        "(covers a lockstep simulator waiting on a tick whose message was lost)",
        "s",
        0.05,
        60.0,
    ),
    Param(
        "vehicle_type",
        "auto",
        "auto (from autopilot/status vehicle_model: a model of the vehicle catalog flies as its entry says, "
        "e.g. f450 = multirotor, zagi_mav / unicycle = fixed wing, with the model's envelope where the envelope "
        "parameters keep their defaults; generic names such as quadrotor: the parameters' envelope), "
        "fixed_wing or multirotor (the parameters' envelope)",
    ),
    Param("initial_order", "hold", "Order at start-up: hold or follow_guidance"),
    Param("guidance_timeout", 1.0, "Guidance older than this is stale: the vehicle holds", "s", 0.05, 60.0),
    Param(
        "lockstep_guidance_lag",
        0.0,
        "Lockstep pacing: while following guidance, hold back a tick's setpoint (the lockstep simulator waits "
        "for it) until the guidance is at most this old, so a lagging level 2 slows the run instead of flying "
        "stale commands; 0 = off. Guidance older than guidance_timeout is not waited for (the vehicle holds)",
        "s",
        0.0,
        10.0,
    ),
    Param("lockstep_wait_max", 2.0, "Longest wall time a tick's setpoint is held back for guidance", "s", 0.01, 60.0),
    Param(
        "guidance_loss_return",
        30.0,
        "Hold time after a loss of guidance (while following it) before returning home; 0 = never",
        "s",
        0.0,
        3600.0,
    ),
    Param(
        "geofence",
        [-5000.0, -5000.0, 5000.0, 5000.0],
        "Geofence in the ENU map frame: 4 numbers = box [x_min, y_min, x_max, y_max], "
        "an even count >= 6 = polygon [x1, y1, x2, y2, ...] (m)",
    ),
    Param("min_altitude", 20.0, "Geofence floor (ENU z) for orders and guidance", "m", -1000.0, 10000.0),
    Param("max_altitude", 400.0, "Geofence ceiling (ENU z) for orders and guidance", "m", -1000.0, 10000.0),
    Param("home_from_first_state", True, "Home = the first state received (else the `home` parameter)"),
    Param("home", [0.0, 0.0, 0.0], "Home [x, y, z] in the ENU map frame, when home_from_first_state is false (m)"),
    Param(
        "return_altitude", 0.0, "Fixed-wing rtl altitude; 0 = the altitude when the return begins", "m", 0.0, 10000.0
    ),
    Param("ground_altitude", 0.0, "ENU z of the ground", "m", -1000.0, 10000.0),
    Param(
        "landed_height",
        1.0,
        "On the ground: below this height above the ground and slower than 0.5 m/s",
        "m",
        0.0,
        100.0,
    ),
    # fixed-wing envelope (defaults: the vehicle catalog's default fixed wing, the zagi_mav's baseline autopilot)
    Param("min_airspeed", FIXED_WING.min_speed, "Fixed-wing envelope: minimum airspeed", "m/s", 0.0, 100.0),
    Param("max_airspeed", FIXED_WING.max_speed, "Fixed-wing envelope: maximum airspeed", "m/s", 0.0, 100.0),
    Param(
        "cruise_airspeed", FIXED_WING.cruise_speed, "Fixed wing: airspeed of orders that give none", "m/s", 0.0, 100.0
    ),
    Param("max_bank_deg", FIXED_WING.max_bank_deg, "Fixed-wing envelope: maximum bank angle", "deg", 1.0, 80.0),
    Param("max_climb_rate", FIXED_WING.max_climb_rate, "Fixed-wing envelope: maximum climb rate", "m/s", 0.1, 50.0),
    Param("max_sink_rate", FIXED_WING.max_sink_rate, "Fixed-wing envelope: maximum sink rate", "m/s", 0.1, 50.0),
    Param(
        "loiter_radius",
        0.0,
        "Fixed-wing loiter radius (hold, end of goto, rtl); 0 = 1.5 x minimum turn radius",
        "m",
        0.0,
        10000.0,
    ),  # fmt: skip
    Param(
        "arrival_tolerance",
        FIXED_WING.arrival_tolerance,
        "Fixed wing: goto/orbit complete within this of the circle",
        "m",
        0.1,
        1000.0,
    ),  # fmt: skip
    Param(
        "altitude_tolerance",
        FIXED_WING.altitude_tolerance,
        "Fixed wing: an altitude is reached within this",
        "m",
        0.1,
        1000.0,
    ),  # fmt: skip
    # multirotor envelope (defaults: the vehicle catalog's default multirotor, the F450's baseline autopilot)
    Param(
        "multirotor_max_speed", MULTIROTOR.max_speed, "Multirotor envelope: maximum horizontal speed", "m/s", 0.1, 100.0
    ),
    Param(
        "multirotor_cruise_speed",
        MULTIROTOR.cruise_speed,
        "Multirotor: horizontal speed of orders that give none",
        "m/s",
        0.1,
        100.0,
    ),  # fmt: skip
    Param(
        "multirotor_max_tilt_deg",
        MULTIROTOR.max_bank_deg,
        "Multirotor envelope: maximum tilt (sets the tightest orbit)",
        "deg",
        1.0,
        80.0,
    ),  # fmt: skip
    Param(
        "multirotor_max_climb_rate",
        MULTIROTOR.max_climb_rate,
        "Multirotor envelope: maximum climb rate",
        "m/s",
        0.1,
        50.0,
    ),  # fmt: skip
    Param(
        "multirotor_max_descent_rate",
        MULTIROTOR.max_sink_rate,
        "Multirotor envelope: maximum descent rate",
        "m/s",
        0.1,
        50.0,
    ),  # fmt: skip
    Param(
        "multirotor_arrival_radius",
        MULTIROTOR.arrival_tolerance,
        "Multirotor: goto complete within this distance",
        "m",
        0.1,
        1000.0,
    ),  # fmt: skip
    Param(
        "multirotor_altitude_tolerance",
        MULTIROTOR.altitude_tolerance,
        "Multirotor: an altitude is reached within this",
        "m",
        0.1,
        1000.0,
    ),  # fmt: skip
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("guidance_timeout", "lockstep_guidance_lag", "lockstep_wait_max", "resend_period")


def config_from_params(p: dict) -> tuple[ControllerConfig, VehicleType | None]:
    """The controller configuration; ValueError naming the parameter if it is inconsistent."""
    vt = p["vehicle_type"]
    if vt not in ("auto", *VehicleType):
        raise ValueError(f"parameter 'vehicle_type': expected auto, fixed_wing or multirotor, got {vt!r}")
    if p["initial_order"] not in (Order.HOLD, Order.FOLLOW_GUIDANCE):
        raise ValueError(f"parameter 'initial_order': expected hold or follow_guidance, got {p['initial_order']!r}")
    if len(p["home"]) != 3:
        raise ValueError(f"parameter 'home': expected [x, y, z], got {list(p['home'])}")
    try:
        fence = Geofence.from_flat(p["geofence"], p["min_altitude"], p["max_altitude"])
    except ValueError as e:
        raise ValueError(f"parameters 'geofence', 'min_altitude', 'max_altitude': {e}") from None
    try:
        fw = Envelope(
            p["min_airspeed"], p["max_airspeed"], p["cruise_airspeed"], p["max_bank_deg"], p["max_climb_rate"],
            p["max_sink_rate"], p["arrival_tolerance"], p["altitude_tolerance"],
        )  # fmt: skip
    except ValueError as e:
        raise ValueError(f"fixed-wing envelope parameters: {e}") from None
    try:
        mr = Envelope(
            0.0, p["multirotor_max_speed"], p["multirotor_cruise_speed"], p["multirotor_max_tilt_deg"],
            p["multirotor_max_climb_rate"], p["multirotor_max_descent_rate"], p["multirotor_arrival_radius"],
            p["multirotor_altitude_tolerance"],
        )  # fmt: skip
    except ValueError as e:
        raise ValueError(f"multirotor envelope parameters: {e}") from None
    cfg = ControllerConfig(
        fixed_wing=fw,
        multirotor=mr,
        geofence=fence,
        guidance_timeout=p["guidance_timeout"],
        guidance_loss_return=p["guidance_loss_return"],
        loiter_radius=p["loiter_radius"],
        return_altitude=p["return_altitude"] if p["return_altitude"] > 0 else float("nan"),
        ground_altitude=p["ground_altitude"],
        landed_height=p["landed_height"],
    )
    return cfg, (None if vt == "auto" else VehicleType(vt))


def _nan_if_unset(x: float) -> float:
    return x if math.isfinite(x) else float("nan")


class VehicleControlAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("vehicle_control_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        cfg, forced_type = config_from_params(p)
        self.type_from_status = forced_type is None
        self.ctrl = VehicleController(cfg, forced_type)
        if not p["home_from_first_state"]:
            self.ctrl.set_home([float(x) for x in p["home"]], explicit=True)
        if p["initial_order"] == Order.FOLLOW_GUIDANCE:
            self.ctrl.command_follow_guidance()
        self.snapshot: VehicleSnapshot | None = None
        self.guidance: Guidance | None = None
        self.armed: bool | None = None
        self.model = ""
        self.rejected = 0
        self._last_source = ""
        self._log_events()

        self.pub = self.create_publisher(AutopilotSetpoint, names.AUTOPILOT_SETPOINT, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(GuidanceCommand, names.GUIDANCE_COMMAND, self._on_guidance, names.COMMAND_QOS)
        self.create_subscription(AutopilotStatus, names.AUTOPILOT_STATUS, self._on_status, names.COMMAND_QOS)
        self.create_service(VehicleCommand, names.VEHICLE_COMMAND_SRV, self._on_command)
        self.create_timer(1.0 / p["setpoint_rate"], self._tick)
        self.lockstep_lag = p["lockstep_guidance_lag"]
        self.lockstep_wait_max = p["lockstep_wait_max"]
        self.guidance_timeout = p["guidance_timeout"]
        self._held_since: float | None = None  # wall time a tick's setpoint has been held back since
        self.held_ticks = 0
        self.resend_period = p["resend_period"]
        self._last_pub_wall = time.monotonic()
        self._resend_timer = self.create_timer(
            p["resend_period"], self._resend, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

        on_set(
            self,
            PARAMS,
            {
                "guidance_timeout": self._set_guidance_timeout,
                "lockstep_guidance_lag": lambda v: setattr(self, "lockstep_lag", v),
                "lockstep_wait_max": lambda v: setattr(self, "lockstep_wait_max", v),
                "resend_period": self._set_resend_period,
            },
        )
        fence = cfg.geofence
        self.get_logger().info(
            f"vehicle type {forced_type or 'from autopilot/status'}; geofence {fence.describe()}, "
            f"altitude [{fence.min_altitude:g}, {fence.max_altitude:g}] m"
        )

    # -- inputs -------------------------------------------------------------------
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
            armed=self.armed,
        )
        if self.ctrl.home is None:
            self.ctrl.set_home(self.snapshot.position)
            h = self.ctrl.home
            self.get_logger().info(f"home set to the first state: ({h[0]:.1f}, {h[1]:.1f}, {h[2]:.1f}) m")

    def _on_status(self, msg: AutopilotStatus) -> None:
        self.armed = msg.armed
        if msg.link_ok != self.ctrl.link_ok:
            detail = "heartbeat loss" if FaultReport.FAULT_HEARTBEAT_LOSS in msg.active_faults else ""
            self.ctrl.set_link(bool(msg.link_ok), detail)
            self._log_events()
        # ArduPilot and PX4 take a fixed wing off the ground themselves (TAKEOFF); the simulator's cannot.
        self.ctrl.set_ground_takeoff(
            msg.autopilot_type in (AutopilotStatus.AUTOPILOT_ARDUPILOT, AutopilotStatus.AUTOPILOT_PX4)
        )
        if not self.type_from_status or msg.vehicle_model == self.model:
            return
        self.model = msg.vehicle_model
        try:
            vt = self.ctrl.set_vehicle_model(msg.vehicle_model)
        except ValueError as e:  # the type is set, with its configured envelope
            self.get_logger().error(f"{e}; flying the {self.ctrl.vehicle_type} envelope of the parameters")
            vt = self.ctrl.vehicle_type
        if vt is None:
            self.get_logger().error(
                f"autopilot reports vehicle model '{msg.vehicle_model}', which is not known: set the vehicle_type "
                "parameter (orders other than hold and follow_guidance are refused until the type is known)"
            )
            return
        env = self.ctrl.envelope
        self.get_logger().info(
            f"vehicle model '{msg.vehicle_model}': {vt}, speed [{env.min_speed:g}, {env.max_speed:g}] m/s, "
            f"bank/tilt {env.max_bank_deg:g} deg"
        )
        self._log_events()

    def _on_guidance(self, msg: GuidanceCommand) -> None:
        t = stamp_to_s(msg.header.stamp)
        nan = float("nan")
        if msg.mode == GuidanceCommand.MODE_HEADING_RATE:
            need = {"heading_rate": msg.heading_rate}
            g = Guidance(t, msg.heading_rate, msg.altitude, msg.airspeed)
        elif msg.mode == GuidanceCommand.MODE_ACCELERATION:
            a = (msg.acceleration.x, msg.acceleration.y, msg.acceleration.z)
            need = {"acceleration.x": a[0], "acceleration.y": a[1]}
            g = Guidance(
                t, nan, msg.altitude, msg.airspeed, acceleration=(a[0], a[1], a[2] if math.isfinite(a[2]) else 0.0)
            )
        elif msg.mode == GuidanceCommand.MODE_VELOCITY:
            v = (msg.velocity.x, msg.velocity.y, _nan_if_unset(msg.velocity.z))
            need = {"velocity.x": v[0], "velocity.y": v[1]}
            g = Guidance(t, nan, msg.altitude, msg.airspeed, velocity=v)
        elif msg.mode == GuidanceCommand.MODE_HEADING:
            need = {"heading": msg.heading}
            g = Guidance(t, nan, msg.altitude, msg.airspeed, heading=msg.heading)
        else:
            self.get_logger().warn(
                f"guidance mode {msg.mode} from law '{msg.law}' is not a steering mode; ignored",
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
        if self._held_since is not None:  # a tick waits for this guidance
            self._tick()

    def _on_command(self, req: VehicleCommand.Request, res: VehicleCommand.Response) -> VehicleCommand.Response:
        try:
            order = Order(req.order)
        except ValueError:
            res.accepted = False
            res.message = f"unknown order {req.order!r} (orders: {', '.join(o.value for o in Order)})"
            self.get_logger().warn(f"order {req.order!r} refused: {res.message}")
            return res
        r = OrderRequest(
            order,
            (req.position.x, req.position.y, req.position.z),
            req.altitude,
            req.speed,
            req.radius,
            req.clockwise,
        )
        res.accepted, why = self.ctrl.command(r, self._now_snapshot())
        if res.accepted:
            res.message = why
            self.get_logger().info(f"order {order}: accepted: {why}")
        else:
            res.message = f"{order} refused: {why}"
            self.get_logger().warn(f"order {order}: {res.message}")
        self._log_events()
        return res

    # -- loop ---------------------------------------------------------------------
    def _now_snapshot(self) -> VehicleSnapshot | None:
        """The latest state brought to the control clock (sim time under the simulator), with the armed flag.

        The position is predicted forward by the state's age (at most `MAX_PREDICTION`): under a
        lockstep simulator the newest state can be several ticks old, and that delay, not noise,
        is what makes a loiter weave.
        """
        s = self.snapshot
        if s is None:
            return None
        t = self.get_clock().now().nanoseconds * 1e-9
        age = min(max(t - s.t, 0.0), MAX_PREDICTION)
        pos = s.position + s.velocity * age if s.velocity is not None and age > 0 else s.position
        return VehicleSnapshot(t, pos, s.yaw, s.course, s.airspeed, s.velocity, self.armed)

    def _log_events(self) -> None:
        for e in self.ctrl.drain_events():
            self.get_logger().info(f"phase: {e}")

    def _set_guidance_timeout(self, timeout: float) -> None:
        self.guidance_timeout = timeout  # lockstep pacing
        self.ctrl.config = replaced(self.ctrl.config, guidance_timeout=timeout)  # the controller's hold rule

    def _set_resend_period(self, period: float) -> None:
        self.resend_period = period
        set_timer_rate(self._resend_timer, 1.0 / period)

    def _resend(self) -> None:
        if time.monotonic() - self._last_pub_wall >= self.resend_period:
            self._tick()

    def _wait_for_guidance(self, t: float) -> bool:
        """Lockstep pacing: True if this tick's setpoint must wait for fresher guidance (see lockstep_guidance_lag)."""
        g = self.guidance
        if self.lockstep_lag <= 0 or g is None or self.ctrl.order != Order.FOLLOW_GUIDANCE:
            return False
        lag = t - g.t
        if lag <= self.lockstep_lag or lag > self.guidance_timeout:
            self._held_since = None
            return False
        wall = time.monotonic()
        if self._held_since is None:
            self._held_since = wall
            self.held_ticks += 1
        if wall - self._held_since < self.lockstep_wait_max:
            return True
        self.get_logger().warn(
            f"guidance {lag:.2f} s old after {self.lockstep_wait_max:g} s of wall time waiting: flying on",
            throttle_duration_sec=10.0,
        )
        self._held_since = None
        return False

    def _tick(self) -> None:
        now = self.get_clock().now()
        if self._wait_for_guidance(now.nanoseconds * 1e-9):
            return
        self._held_since = None
        self._last_pub_wall = time.monotonic()
        snap = self._now_snapshot()
        if snap is None:  # no state yet: ask the autopilot to keep its current command
            self.pub.publish(self._setpoint(now, Setpoint(*(float("nan"),) * 4, "no state", SetpointMode.HOLD)))
            return
        sp = self.ctrl.update(snap, self.guidance)
        self._log_events()
        if sp.source != self._last_source:
            self.get_logger().info(f"setpoints now from {sp.source} ({sp.mode.name})")
            self._last_source = sp.source
        if self.ctrl.progress:
            self.get_logger().info(
                f"{self.ctrl.order}: {self.ctrl.phase}, {self.ctrl.progress}"
                + (" (complete)" if self.ctrl.complete else ""),
                throttle_duration_sec=10.0,
            )
        self.pub.publish(self._setpoint(now, sp))

    def _setpoint(self, now, sp: Setpoint) -> AutopilotSetpoint:
        m = AutopilotSetpoint(
            vehicle_id=self.vehicle_id,
            mode=int(sp.mode),
            yaw=float(sp.yaw),
            yaw_rate=float(sp.yaw_rate),
            altitude=float(sp.altitude),
            airspeed=float(sp.airspeed),
        )
        m.header.stamp = now.to_msg()
        m.header.frame_id = "map"
        nan = float("nan")
        m.position.x, m.position.y, m.position.z = (float(c) for c in sp.position) if sp.position else (nan,) * 3
        m.velocity.x, m.velocity.y, m.velocity.z = (float(c) for c in sp.velocity) if sp.velocity else (nan,) * 3
        return m


def main(args=None) -> int:
    return run_agent(VehicleControlAgent, args)
