"""fdi_agent: fault detection and identification, reconfiguration, re-plan requests.

Subscribes  state (VehicleState), autopilot/status (AutopilotStatus),
            autopilot/setpoint (AutopilotSetpoint: what the heading loop is asked to fly),
            comm/neighbors (NeighborTable: who is heard)
Publishes   fdi/faults (FaultReport: each detection and each clearing, with the
            residual, its threshold, the onset and the action taken; reliable,
            transient local), /diagnostics (DiagnosticArray, 1 Hz: one status per
            detector, <ns>/fdi_agent/<fault>, with its residual and threshold)
Calls       vehicle_control/command to reconfigure (leave_formation = hold,
            return = rtl, land = land; degraded = no order: the vehicle flies on
            and the report tells level 3; when every fault that took the vehicle
            out of formation has cleared, follow_guidance again)

Detectors: engine out, stuck control surface, GPS loss, GPS bias, comm loss,
autopilot heartbeat loss; each has its `action_<fault>` parameter.

Residuals and thresholds: uav_level2_formation/fdi/detectors.py. Trust: a fault is
only confirmed while the inputs are fresh and this node's check loop is on time (in
ROS and in wall time); otherwise /diagnostics (<ns>/fdi_agent/timing) says the
detector is degraded and why. A retracted engine-out alarm (the energy balance
normal again for `engine_retract_time`) is reported as a clearing with
replan_requested = true: level 3 re-admits the vehicle.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level1_vehicle.core.envelope import VehicleType, vehicle_type_for_model
from uav_level2_formation import names
from uav_level2_formation.fdi.detectors import FAULT_NAMES, Detection, FaultDetector, FdiConfig
from uav_team_common.names import AUTOPILOT_SETPOINT
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import AutopilotSetpoint, AutopilotStatus, FaultReport, NeighborTable, VehicleState
from uav_team_msgs.srv import VehicleCommand

ACTIONS = {
    "none": FaultReport.ACTION_NONE,
    "degraded": FaultReport.ACTION_DEGRADED,
    "leave_formation": FaultReport.ACTION_LEAVE_FORMATION,
    "return": FaultReport.ACTION_RETURN,
    "land": FaultReport.ACTION_LAND,
}
ORDERS = {
    "leave_formation": VehicleCommand.Request.ORDER_HOLD,
    "return": VehicleCommand.Request.ORDER_RTL,
    "land": VehicleCommand.Request.ORDER_LAND,
}
NAMES = FAULT_NAMES

_D = FdiConfig()  # the core's defaults are the parameters' defaults
PARAMS = (
    Param("rate", 10.0, "Rate of the residual checks", "Hz", 0.5, 200.0),
    Param("thrust_power", _D.thrust_power, "Energy model a: thrust power per throttle^2 per m/s", "W/kg", 1e-3, 1e4),
    Param("speed_power", _D.speed_power, "Energy model b: power per (m/s)^3 (parasitic drag)", "W/kg", -10.0, 10.0),
    Param("load_power", _D.load_power, "Energy model c: power per load factor^2 per 1/(m/s)", "W/kg", -1e5, 1e5),
    Param("energy_tau", _D.energy_tau, "Low-pass time constant of the energy residual", "s", 0.01, 10.0),
    Param(
        "engine_residual", _D.engine_residual, "Energy-residual threshold of an engine failure", "W/kg", -1e4, -0.001
    ),
    Param("engine_confirm", _D.engine_confirm, "Time the engine residual must persist", "s", 0.01, 60.0),
    Param(
        "heartbeat_timeout", _D.heartbeat_timeout, "Autopilot status silence that is a heartbeat loss", "s", 0.1, 60.0
    ),
    Param("gps_timeout", _D.gps_timeout, "State-estimate silence that is a GPS loss", "s", 0.05, 60.0),
    Param("max_bank_deg", math.degrees(_D.max_bank), "Bank limit of the baseline autopilot", "deg", 1.0, 89.0),
    Param(
        "heading_gain", _D.heading_gain, "Heading loop: bank per heading error (reference model)", "rad/rad", 0.01, 10.0
    ),
    Param("surface_lag", _D.surface_lag, "Lag of the bank behind the heading loop's command", "s", 0.01, 10.0),
    Param("surface_tau", _D.surface_tau, "Low-pass time constant of the bank residual", "s", 0.01, 10.0),
    Param(
        "surface_residual_deg",
        math.degrees(_D.surface_residual),
        "Bank-residual threshold of a stuck surface",
        "deg",
        0.5,
        90.0,
    ),
    Param(
        "surface_bank_margin_deg",
        math.degrees(_D.surface_bank_margin),
        "Bank beyond the limit that no command explains (a stuck surface at once)",
        "deg",
        1.0,
        90.0,
    ),
    Param("surface_confirm", _D.surface_confirm, "Time the bank residual must persist", "s", 0.01, 60.0),
    Param(
        "surface_altitude_band",
        _D.surface_altitude_band,
        "Stuck-surface check only this close to the commanded altitude (elevons not busy climbing)",
        "m",
        0.1,
        1e4,
    ),
    Param(
        "gps_bias_threshold", _D.gps_bias_threshold, "Horizontal step of the GPS error that is a bias", "m", 0.1, 1e4
    ),
    Param("gps_bias_tau", _D.gps_bias_tau, "Short-term mean of GPS minus dead reckoning", "s", 0.01, 60.0),
    Param(
        "gps_bias_baseline_tau",
        _D.gps_bias_baseline_tau,
        "Long-term mean of GPS minus dead reckoning",
        "s",
        0.1,
        1e4,
    ),
    Param("gps_bias_confirm", _D.gps_bias_confirm, "Time the GPS-error step must persist", "s", 0.01, 60.0),
    Param("comm_timeout", _D.comm_timeout, "Time without hearing any neighbour that is a comm loss", "s", 0.1, 600.0),
    Param(
        "input_max_age", _D.input_max_age, "A fault is confirmed only with a state at most this old", "s", 0.01, 60.0
    ),
    Param(
        "status_max_age",
        _D.status_max_age,
        "A fault is confirmed only with an autopilot status at most this old",
        "s",
        0.01,
        60.0,
    ),
    Param(
        "max_input_gap", _D.max_input_gap, "A gap between states longer than this restarts the filters", "s", 0.01, 60.0
    ),
    Param(
        "loop_late_factor",
        _D.loop_late_factor,
        "A check later than this many periods after the previous one: evidence not trusted",
        "",
        1.1,
        100.0,
    ),
    Param("loop_wall_late", _D.loop_wall_late, "Wall time between checks that is a stalled process", "s", 0.05, 60.0),
    Param("settle", _D.settle, "Evidence ignored for this long after stale inputs or a late loop", "s", 0.01, 60.0),
    Param("min_state_rate", _D.min_state_rate, "States per second a confirmation window needs", "Hz", 0.0, 1000.0),
    Param(
        "engine_retract_time",
        _D.engine_retract_time,
        "A normal energy balance for this long retracts an engine-out alarm (the vehicle is re-admitted)",
        "s",
        0.1,
        600.0,
    ),
    Param(
        "action_engine_out",
        "leave_formation",
        "Reconfiguration on engine out: none, degraded, leave_formation, return, land",
    ),
    Param("action_surface_stuck", "return", "Reconfiguration on a stuck control surface"),
    Param("action_gps_loss", "leave_formation", "Reconfiguration on GPS loss"),
    Param("action_gps_bias", "leave_formation", "Reconfiguration on a GPS bias (position no longer trusted)"),
    Param(
        "action_comm_loss", "degraded", "Reconfiguration on comm loss (bearing-only formation flies on its own sensors)"
    ),
    Param(
        "action_heartbeat_loss",
        "none",
        "Reconfiguration on autopilot heartbeat loss (the autopilot's own failsafe acts)",
    ),
)


def _roll(q) -> float:
    """Roll of the FLU body w.r.t. ENU, rad, from a quaternion (intrinsic ZYX)."""
    return math.atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y))


class FdiAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("fdi_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        cfg = FdiConfig(
            thrust_power=p["thrust_power"],
            speed_power=p["speed_power"],
            load_power=p["load_power"],
            energy_tau=p["energy_tau"],
            engine_residual=p["engine_residual"],
            engine_confirm=p["engine_confirm"],
            heartbeat_timeout=p["heartbeat_timeout"],
            gps_timeout=p["gps_timeout"],
            max_bank=math.radians(p["max_bank_deg"]),
            heading_gain=p["heading_gain"],
            surface_lag=p["surface_lag"],
            surface_tau=p["surface_tau"],
            surface_residual=math.radians(p["surface_residual_deg"]),
            surface_bank_margin=math.radians(p["surface_bank_margin_deg"]),
            surface_confirm=p["surface_confirm"],
            surface_altitude_band=p["surface_altitude_band"],
            gps_bias_threshold=p["gps_bias_threshold"],
            gps_bias_tau=p["gps_bias_tau"],
            gps_bias_baseline_tau=p["gps_bias_baseline_tau"],
            gps_bias_confirm=p["gps_bias_confirm"],
            comm_timeout=p["comm_timeout"],
            input_max_age=p["input_max_age"],
            status_max_age=p["status_max_age"],
            max_input_gap=p["max_input_gap"],
            loop_period=1.0 / p["rate"],
            loop_late_factor=p["loop_late_factor"],
            loop_wall_late=p["loop_wall_late"],
            settle=p["settle"],
            min_state_rate=p["min_state_rate"],
            engine_retract_time=p["engine_retract_time"],
        )
        self.detector = FaultDetector(cfg)
        self.actions = {}
        for code, name in NAMES.items():
            a = p[f"action_{name}"]
            if a not in ACTIONS:
                raise ValueError(f"parameter 'action_{name}': expected one of {', '.join(ACTIONS)}, got {a!r}")
            self.actions[code] = a
        self._left_formation: set[int] = set()  # faults whose reconfiguration took the vehicle out of formation
        self.pub = self.create_publisher(FaultReport, names.FDI_FAULTS, names.EVENT_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.create_subscription(AutopilotStatus, names.AUTOPILOT_STATUS, self._on_status, names.COMMAND_QOS)
        self.create_subscription(AutopilotSetpoint, AUTOPILOT_SETPOINT, self._on_setpoint, names.COMMAND_QOS)
        self.create_subscription(NeighborTable, names.COMM_NEIGHBORS, self._on_neighbors, names.SENSOR_QOS)
        self.cli = self.create_client(VehicleCommand, names.VEHICLE_COMMAND_SRV)
        self.create_timer(1.0 / p["rate"], self._check)
        self.create_timer(1.0, self._diagnostics)

    def _rejected(self, why: str) -> None:
        if why:
            n = sum(self.detector.rejected.values())
            self.get_logger().warn(f"rejected input: {why} ({n} so far)", throttle_duration_sec=5.0)

    def _on_state(self, m: VehicleState) -> None:
        p, v = m.pose.position, m.twist.linear
        self._rejected(
            self.detector.on_state(
                stamp_to_s(m.header.stamp),
                m.airspeed if math.isfinite(m.airspeed) else m.groundspeed,
                v.z,
                m.gps_valid,
                roll=_roll(m.pose.orientation),
                yaw=m.yaw,
                position=(p.x, p.y, p.z),
                velocity=(v.x, v.y, v.z),
            )
        )

    def _on_status(self, m: AutopilotStatus) -> None:
        vtype = vehicle_type_for_model(m.vehicle_model)
        fixed_wing = None if vtype is None else vtype is VehicleType.FIXED_WING
        self._rejected(self.detector.on_status(stamp_to_s(m.header.stamp), m.throttle, fixed_wing))

    def _on_setpoint(self, m: AutopilotSetpoint) -> None:
        self._rejected(self.detector.on_setpoint(stamp_to_s(m.header.stamp), m.mode, m.yaw, m.yaw_rate, m.altitude))

    def _on_neighbors(self, m: NeighborTable) -> None:
        self._rejected(self.detector.on_neighbors(stamp_to_s(m.header.stamp), [n.age for n in m.neighbors]))

    def _check(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        for d in self.detector.check(now, time.monotonic()):
            self._report(d)
        if self.detector.degraded(now):
            self.get_logger().warn(
                f"evidence not trusted (no fault is confirmed meanwhile): {self.detector.degraded_reason} "
                f"({self.detector.degraded_events} times so far)",
                throttle_duration_sec=10.0,
            )

    def _report(self, d: Detection) -> None:
        action = self.actions.get(d.fault, "none") if d.active else "none"
        m = FaultReport(
            vehicle_id=self.vehicle_id, fault=d.fault, active=d.active, residual=float(d.residual),
            threshold=float(d.threshold), onset_time=float(d.onset), action=ACTIONS[action],
            severity=FaultReport.SEVERITY_CRITICAL if d.active else FaultReport.SEVERITY_INFO,
            replan_requested=(d.active and action in ("leave_formation", "return", "land")) or d.retracted,
            description=d.description,
        )  # fmt: skip
        m.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(m)
        text = (
            f"{NAMES.get(d.fault, d.fault)} {'detected' if d.active else 'cleared'} ({d.description}); action: {action}"
        )
        if d.active:  # one call site per severity: rclpy refuses a site whose severity changes
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)
        order = ORDERS.get(action)
        if not d.active and d.fault in self._left_formation:
            self._left_formation.discard(d.fault)
            if not self._left_formation:  # every fault that took the vehicle out has cleared: re-join
                order = VehicleCommand.Request.ORDER_FOLLOW_GUIDANCE
        elif d.active and action == "leave_formation":
            self._left_formation.add(d.fault)
        if order:
            if self.cli.service_is_ready():
                fut = self.cli.call_async(VehicleCommand.Request(order=order))
                fut.add_done_callback(lambda f, o=order: self._on_ack(o, f))
            else:
                self.get_logger().error(f"cannot reconfigure: vehicle_control/command is not available for '{order}'")

    def _on_ack(self, order: str, fut) -> None:
        res = fut.result()
        if res is not None:
            if res.accepted:
                self.get_logger().info(f"reconfiguration '{order}': accepted: {res.message}")
            else:
                self.get_logger().error(f"reconfiguration '{order}': refused: {res.message}")

    def _diagnostics(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        base = f"{self.get_namespace().strip('/')}/fdi_agent"
        statuses = []
        for code, (residual, threshold, evaluated, unit) in self.detector.residuals(now).items():
            name = NAMES[code]
            st = DiagnosticStatus(name=f"{base}/{name}", hardware_id=self.vehicle_id)
            d = self.detector.active.get(code)
            if d is not None:
                st.level, st.message = DiagnosticStatus.ERROR, f"{name}: {d.description}"
            elif not evaluated:
                st.level, st.message = DiagnosticStatus.OK, "no data yet / not monitored in this mode"
            else:
                st.level, st.message = DiagnosticStatus.OK, "ok"
            st.values = [
                KeyValue(key="residual", value=f"{residual:.4g}"),
                KeyValue(key="threshold", value=f"{threshold:.4g}"),
                KeyValue(key="unit", value=unit),
                KeyValue(key="evaluated", value=str(bool(evaluated)).lower()),
                KeyValue(key="action", value=self.actions.get(code, "none")),
            ]
            if code == FaultReport.FAULT_ENGINE_OUT:
                st.values.append(KeyValue(key="energy_rate_w_per_kg", value=f"{self.detector.energy_rate:.2f}"))
            statuses.append(st)
        rej = DiagnosticStatus(name=f"{base}/inputs", hardware_id=self.vehicle_id)
        rej.level = DiagnosticStatus.WARN if self.detector.rejected else DiagnosticStatus.OK
        rej.message = self.detector.last_rejection or "every input accepted"
        rej.values = [KeyValue(key=f"rejected_{k}", value=str(n)) for k, n in self.detector.rejected.items()]
        statuses.append(rej)
        tim = DiagnosticStatus(name=f"{base}/timing", hardware_id=self.vehicle_id)
        degraded = self.detector.degraded(now)
        tim.level = DiagnosticStatus.WARN if degraded else DiagnosticStatus.OK
        tim.message = (
            f"degraded (no fault confirmed): {self.detector.degraded_reason}"
            if degraded
            else "inputs fresh, loop on time"
        )
        tim.values = [
            KeyValue(key="degraded_events", value=str(self.detector.degraded_events)),
            KeyValue(key="last_reason", value=self.detector.degraded_reason),
        ]
        statuses.append(tim)
        arr = DiagnosticArray(status=statuses)
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def main(args=None) -> int:
    return run_agent(FdiAgent, args)
