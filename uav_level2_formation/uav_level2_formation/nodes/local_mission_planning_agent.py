"""local_mission_planning_agent: the assigned task -> formation spec and level-1 orders.

Subscribes  mission/task (TaskAssignment, latched; from level 3)
Publishes   formation/spec (FormationSpec, latched), mission/status (TaskStatus, 1 Hz)
Calls       vehicle_control/command (VehicleCommand): follow_guidance for a
            formation task, hold when the assignment has no task
"""

from __future__ import annotations

from rclpy.node import Node

from uav_level2_formation import names
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent, vehicle_id_of
from uav_team_msgs.msg import FormationSpec, Task, TaskAssignment, TaskStatus
from uav_team_msgs.srv import VehicleCommand

PARAMS = (
    Param("status_rate", 1.0, "Rate of mission/status reports", "Hz", 0.01, 50.0),
    Param("order_retry", 1.0, "Retry period for an order level 1 has not acknowledged", "s", 0.05, 60.0),
)


class LocalMissionPlanningAgent(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("local_mission_planning_agent", namespace=namespace)
        self.vehicle_id = vehicle_id_of(self)
        p = declare(self, PARAMS)
        self.assignment: TaskAssignment | None = None
        self.task: Task | None = None
        self.state = TaskStatus.STATE_PENDING
        self.order = ""  # order to get acknowledged by vehicle control
        self.order_acked = True
        self.order_pending = False
        self.started_at: float | None = None

        self.pub_spec = self.create_publisher(FormationSpec, names.FORMATION_SPEC, names.LATCHED_QOS)
        self.pub_status = self.create_publisher(TaskStatus, names.MISSION_STATUS, names.COMMAND_QOS)
        self.create_subscription(TaskAssignment, names.MISSION_TASK, self._on_assignment, names.LATCHED_QOS)
        self.cli = self.create_client(VehicleCommand, names.VEHICLE_COMMAND_SRV)
        self.create_timer(1.0 / p["status_rate"], self._report)
        self.create_timer(p["order_retry"], self._send_order)

    def _on_assignment(self, msg: TaskAssignment) -> None:
        if msg.vehicle_id and msg.vehicle_id != self.vehicle_id:
            self.get_logger().error(f"rejected assignment for '{msg.vehicle_id}' received by {self.vehicle_id}")
            return
        self.assignment = msg
        self.task = msg.tasks[0] if msg.tasks else None
        self.started_at = self.get_clock().now().nanoseconds * 1e-9
        if self.task is None:
            self.pub_spec.publish(FormationSpec(formation_id=f"{msg.plan_id}/none"))
            self._order(VehicleCommand.Request.ORDER_HOLD)
            self.get_logger().info(f"plan {msg.plan_id} r{msg.plan_revision}: no task, holding")
            return
        t = self.task
        self.state = TaskStatus.STATE_ACTIVE
        if t.formation.law:
            self.pub_spec.publish(t.formation)
            self._order(VehicleCommand.Request.ORDER_FOLLOW_GUIDANCE)
        else:
            self.pub_spec.publish(FormationSpec(formation_id=f"{msg.plan_id}/{t.task_id}"))
            self._order(VehicleCommand.Request.ORDER_HOLD)
        self.get_logger().info(
            f"plan {msg.plan_id} r{msg.plan_revision}: task '{t.task_id}' ({t.type}) "
            f"law '{t.formation.law or 'none'}' target '{t.target_id}'"
        )

    def _order(self, order: str) -> None:
        self.order, self.order_acked = order, False
        self._send_order()

    def _send_order(self) -> None:
        if self.order_acked or self.order_pending or not self.order:
            return
        if not self.cli.service_is_ready():
            self.get_logger().info("waiting for vehicle_control/command", throttle_duration_sec=10.0)
            return
        order = self.order
        self.order_pending = True
        fut = self.cli.call_async(VehicleCommand.Request(order=order))
        fut.add_done_callback(lambda f, o=order: self._on_ack(o, f))

    def _on_ack(self, order: str, fut) -> None:
        self.order_pending = False
        res = fut.result()
        if res is None:
            return
        if order == self.order:
            self.order_acked = res.accepted
        log = self.get_logger().info if res.accepted else self.get_logger().error
        log(f"vehicle control {'accepted' if res.accepted else 'refused'} '{order}': {res.message}")

    def _report(self) -> None:
        if self.assignment is None:
            return
        m = TaskStatus()
        m.header.stamp = self.get_clock().now().to_msg()
        m.vehicle_id = self.vehicle_id
        m.plan_id = self.assignment.plan_id
        m.task_id = self.task.task_id if self.task else ""
        m.state = self.state
        m.current_order = self.order if self.order_acked else f"{self.order} (pending)"
        if self.task is not None and self.task.duration > 0 and self.started_at is not None:
            m.progress = min(1.0, (self.get_clock().now().nanoseconds * 1e-9 - self.started_at) / self.task.duration)
        self.pub_status.publish(m)


def main(args=None) -> int:
    return run_agent(LocalMissionPlanningAgent, args)
