"""local_mission_planning_agent: the assigned tasks -> formation spec and level-1 orders, task status.

Subscribes  mission/task (TaskAssignment, latched; from level 3), state (VehicleState:
            waypoint progress)
Publishes   formation/spec (FormationSpec, latched), mission/status (TaskStatus at
            `status_rate`, and at once when a task completes)
Calls       vehicle_control/command (VehicleCommand): the order sequence of each task of
            the task library (uav_level2_formation/task_executor.py): follow_guidance for
            a formation, goto along the planned route for goto / survey, goto then orbit
            for orbit_point, rtl for return; hold when the assignment has no task
A new assignment replaces the old one (a task completed earlier is not flown again).
"""

from __future__ import annotations

import math
import time

from rclpy.node import Node

from uav_level2_formation import names
from uav_level2_formation.task_executor import FOLLOW, Order, TaskExecutor, TaskSpec
from uav_team_common.params import Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import FormationSpec, Task, TaskAssignment, TaskStatus, VehicleState
from uav_team_msgs.srv import VehicleCommand

PARAMS = (
    Param("status_rate", 1.0, "Rate of mission/status reports", "Hz", 0.01, 50.0),
    Param("order_retry", 1.0, "Retry period for an order level 1 has not acknowledged", "s", 0.05, 60.0),
    Param("arrive_radius", 30.0, "A route waypoint counts as reached within this horizontal distance", "m", 0.5, 1e4),
    Param(
        "pass_radius",
        120.0,
        "A route waypoint also counts as reached once passed (across the line square to the leg) within this distance",
        "m",
        0.0,
        1e4,
    ),
    Param("orbit_radius", 60.0, "Orbit radius of an orbit_point task that gives none", "m", 1.0, 1e4),
    Param("step_rate", 2.0, "Rate of the task state machine", "Hz", 0.1, 50.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
#: s of wall time a vehicle_control/command call may stay unanswered before the order is sent again
ACK_TIMEOUT = 5.0
LIVE = ("status_rate", "order_retry", "step_rate")


def task_spec(t: Task) -> TaskSpec:
    return TaskSpec(
        t.task_id, t.type, tuple((p.x, p.y, p.z) for p in t.route), (t.point.x, t.point.y, t.point.z),
        t.radius, t.altitude, t.speed, t.duration, bool(t.formation.law),
    )  # fmt: skip


class LocalMissionPlanningAgent(Node):
    def __init__(self, namespace: str | None = None, **node_options) -> None:
        super().__init__("local_mission_planning_agent", namespace=namespace, **node_options)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS, live=LIVE)
        self.assignment: TaskAssignment | None = None
        self.task: Task | None = None
        self.state = TaskStatus.STATE_PENDING
        self.order = ""  # order to get acknowledged by vehicle control
        self.order_acked = True
        self.order_pending = False
        self._pending_since = 0.0  # time.monotonic() of the call in flight
        self._seq = 0  # number of the current order: an answer acknowledges only its own order
        self.started_at: float | None = None

        self.executor_ = TaskExecutor(
            arrive_radius=p["arrive_radius"], pass_radius=p["pass_radius"], orbit_radius=p["orbit_radius"]
        )
        self.request: Order | None = None  # the order being given (with its fields)
        self.position: tuple[float, float] | None = None
        self.spec_for = ""  # task id whose formation spec is published

        self.pub_spec = self.create_publisher(FormationSpec, names.FORMATION_SPEC, names.LATCHED_QOS)
        self.pub_status = self.create_publisher(TaskStatus, names.MISSION_STATUS, names.COMMAND_QOS)
        self.create_subscription(TaskAssignment, names.MISSION_TASK, self._on_assignment, names.LATCHED_QOS)
        self.create_subscription(VehicleState, names.STATE, self._on_state, names.SENSOR_QOS)
        self.cli = self.create_client(VehicleCommand, names.VEHICLE_COMMAND_SRV)
        self._report_timer = self.create_timer(1.0 / p["status_rate"], self._report)
        self._retry_timer = self.create_timer(p["order_retry"], self._send_order)
        self._step_timer = self.create_timer(1.0 / p["step_rate"], self._step)
        on_set(
            self,
            PARAMS,
            {
                "status_rate": lambda v: set_timer_rate(self._report_timer, v),
                "order_retry": lambda v: set_timer_rate(self._retry_timer, 1.0 / v),
                "step_rate": lambda v: set_timer_rate(self._step_timer, v),
            },
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_state(self, m: VehicleState) -> None:
        x, y = m.pose.position.x, m.pose.position.y
        if math.isfinite(x) and math.isfinite(y):
            self.position = (x, y)

    def _on_assignment(self, msg: TaskAssignment) -> None:
        if msg.vehicle_id and msg.vehicle_id != self.vehicle_id:
            self.get_logger().error(f"rejected assignment for '{msg.vehicle_id}' received by {self.vehicle_id}")
            return
        self.assignment = msg
        self.executor_.assign([task_spec(t) for t in msg.tasks])
        self.spec_for = "?"
        self.started_at = self._now()
        names_ = ", ".join(f"'{t.task_id}' ({t.type})" for t in msg.tasks) or "no task"
        self.get_logger().info(f"plan {msg.plan_id} r{msg.plan_revision}: {names_}")
        self._step()

    def _current_task(self) -> Task | None:
        cur = self.executor_.current
        if cur is None or self.assignment is None:
            return None
        return next((t for t in self.assignment.tasks if t.task_id == cur.task_id), None)

    def _step(self) -> None:
        if self.assignment is None:
            return
        order, done = self.executor_.step(self._now(), self.position)
        for tid in done:
            self.get_logger().info(f"task '{tid}' completed")
            self._publish_status(tid, TaskStatus.STATE_COMPLETED, 1.0, "completed")
        t = self._current_task()
        self.task = t
        if t is not None:
            self.state = TaskStatus.STATE_ACTIVE
        else:  # every task done, or an assignment without tasks (hold)
            self.state = TaskStatus.STATE_COMPLETED if self.assignment.tasks else TaskStatus.STATE_PENDING
        if (t.task_id if t else "") != self.spec_for:
            self.spec_for = t.task_id if t else ""
            if t is not None and t.formation.law:
                self.pub_spec.publish(t.formation)
                self.get_logger().info(f"task '{t.task_id}' ({t.type}): law '{t.formation.law}' target '{t.target_id}'")
            else:
                fid = f"{self.assignment.plan_id}/{t.task_id if t else 'none'}"
                self.pub_spec.publish(FormationSpec(formation_id=fid))
        if order is not None:
            self._order(order)

    def _order(self, order: Order | str) -> None:
        if isinstance(order, str):
            order = Order(order)
        self.request = order
        self.order, self.order_acked = order.order, False
        self._seq += 1
        self._send_order()

    def _send_order(self) -> None:
        """Send the current order unless it is acknowledged; one call in flight at a time. A call
        unanswered for ACK_TIMEOUT s of wall time (a response lost, vehicle control restarted) is given up."""
        if self.order_acked or not self.order:
            return
        if self.order_pending and time.monotonic() - self._pending_since < ACK_TIMEOUT:
            return
        if not self.cli.service_is_ready():
            self.get_logger().info("waiting for vehicle_control/command", throttle_duration_sec=10.0)
            return
        order = self.order
        self.order_pending, self._pending_since = True, time.monotonic()
        req = VehicleCommand.Request(order=order)
        o = self.request
        if o is not None and o.order == order and order != FOLLOW:
            req.position.x, req.position.y, req.position.z = (float(c) for c in o.position)
            if math.isfinite(o.altitude):
                req.position.z = float(o.altitude)
            req.altitude = float(o.altitude)
            req.speed, req.radius, req.clockwise = float(o.speed), float(o.radius), bool(o.clockwise)
        fut = self.cli.call_async(req)
        fut.add_done_callback(lambda f, o=order, n=self._seq: self._on_ack(o, n, f))

    def _on_ack(self, order: str, seq: int, fut) -> None:
        """The answer to order number seq. It acknowledges the current order only if that is the one
        answered: an order given while an earlier one was in flight (the next waypoint, reached
        before vehicle control answered the goto before it) is sent now, not taken as acknowledged."""
        self.order_pending = False
        res = fut.result()
        if res is None:
            return
        current = seq == self._seq
        if current:
            self.order_acked = res.accepted
        gone = "" if current else " (already replaced by a newer order, which is sent now)"
        if res.accepted:  # one call site per severity: rclpy refuses a site whose severity changes
            self.get_logger().info(f"vehicle control accepted '{order}': {res.message}{gone}")
        else:
            self.get_logger().error(f"vehicle control refused '{order}': {res.message}{gone}")
        if not current:
            self._send_order()

    def _publish_status(self, task_id: str, state: int, progress: float, message: str = "") -> None:
        m = TaskStatus(vehicle_id=self.vehicle_id, plan_id=self.assignment.plan_id, task_id=task_id, state=state)
        m.header.stamp = self.get_clock().now().to_msg()
        m.progress = float(progress)
        m.current_order = self.order if self.order_acked else f"{self.order} (pending)"
        m.message = message
        self.pub_status.publish(m)

    def _report(self) -> None:
        if self.assignment is None:
            return
        t = self.task
        self._publish_status(t.task_id if t else "", self.state, self.executor_.progress(self._now()))


def main(args=None) -> int:
    return run_agent(LocalMissionPlanningAgent, args)
