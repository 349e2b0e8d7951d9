"""fdi_agent: fault detection and identification, reconfiguration, re-plan requests.

Subscribes  state (VehicleState), autopilot/status (AutopilotStatus)
Publishes   fdi/faults (FaultReport: each detection and each clearing, with the
            residual, its threshold, the onset and the action taken; reliable,
            transient local), /diagnostics (DiagnosticArray, 1 Hz)
Calls       vehicle_control/command to reconfigure (leave_formation = hold; when
            every such fault has cleared, follow_guidance again)

Residuals and thresholds: uav_level2_formation/fdi/detectors.py.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level2_formation import names
from uav_level2_formation.fdi.detectors import ENGINE_OUT, GPS_LOSS, HEARTBEAT_LOSS, Detection, FaultDetector, FdiConfig
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import AutopilotStatus, FaultReport, VehicleState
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
NAMES = {ENGINE_OUT: "engine_out", GPS_LOSS: "gps_loss", HEARTBEAT_LOSS: "heartbeat_loss"}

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
    Param(
        "action_engine_out",
        "leave_formation",
        "Reconfiguration on engine out: none, degraded, leave_formation, return, land",
    ),
    Param("action_gps_loss", "leave_formation", "Reconfiguration on GPS loss"),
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
        self.cli = self.create_client(VehicleCommand, names.VEHICLE_COMMAND_SRV)
        self.create_timer(1.0 / p["rate"], self._check)
        self.create_timer(1.0, self._diagnostics)

    def _on_state(self, m: VehicleState) -> None:
        self.detector.on_state(
            stamp_to_s(m.header.stamp),
            m.airspeed if math.isfinite(m.airspeed) else m.groundspeed,
            m.twist.linear.z,
            m.gps_valid,
            roll=_roll(m.pose.orientation),
        )

    def _on_status(self, m: AutopilotStatus) -> None:
        self.detector.on_status(stamp_to_s(m.header.stamp), m.throttle)

    def _check(self) -> None:
        for d in self.detector.check(self.get_clock().now().nanoseconds * 1e-9):
            self._report(d)

    def _report(self, d: Detection) -> None:
        action = self.actions.get(d.fault, "none") if d.active else "none"
        m = FaultReport(
            vehicle_id=self.vehicle_id, fault=d.fault, active=d.active, residual=float(d.residual),
            threshold=float(d.threshold), onset_time=float(d.onset), action=ACTIONS[action],
            severity=FaultReport.SEVERITY_CRITICAL if d.active else FaultReport.SEVERITY_INFO,
            replan_requested=d.active and action in ("leave_formation", "return", "land"),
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
        st = DiagnosticStatus(name=f"{self.get_namespace().strip('/')}/fdi_agent", hardware_id=self.vehicle_id)
        active = [NAMES.get(f, str(f)) for f in self.detector.active]
        st.level = DiagnosticStatus.ERROR if active else DiagnosticStatus.OK
        st.message = "faults: " + ", ".join(active) if active else "no fault"
        st.values = [
            KeyValue(key="energy_rate_w_per_kg", value=f"{self.detector.energy_rate:.2f}"),
            KeyValue(key="energy_residual_w_per_kg", value=f"{self.detector.energy_residual:.2f}"),
        ]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)


def main(args=None) -> int:
    return run_agent(FdiAgent, args)
