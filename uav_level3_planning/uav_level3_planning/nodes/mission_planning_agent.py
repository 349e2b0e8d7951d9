"""mission_planning_agent (level 3, /team): mission -> plan -> approval -> tasks.

Parameters  mission_file (mission YAML), auto_approve
Publishes   /team/plan (TeamPlan, latched), /<id>/mission/task (TaskAssignment,
            latched) for every vehicle once the plan is approved
Service     /team/approve_plan (ApprovePlan): the commander approves or rejects
Subscribes  /<id>/mission/status (TaskStatus) for progress logging
"""

from __future__ import annotations

from rclpy.node import Node

from uav_level3_planning import names
from uav_level3_planning.core.mission import VehicleTask, load_mission, plan_formation_task
from uav_team_common.params import Param, declare
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.msg import FormationSpec, Task, TaskAssignment, TaskStatus, TeamPlan
from uav_team_msgs.srv import ApprovePlan

PARAMS = (
    Param("mission_file", "", "Mission YAML to plan at start-up (required for now)"),
    Param("auto_approve", True, "Approve proposed plans without the commander"),
)


def task_msg(vt: VehicleTask) -> Task:
    f = vt.formation
    spec = FormationSpec(
        law=f.law,
        formation_id=f.formation_id,
        members=list(f.members),
        target_id=f.target_id,
        has_center=True,
        gain_names=["k", "rho", "omega_max"],
        gain_values=[f.k, f.rho, f.omega_max],
        altitude=f.altitude,
        airspeed=f.airspeed,
    )
    spec.center.x, spec.center.y, spec.center.z = f.center
    t = Task(task_id=vt.task_id, type=vt.type, target_id=vt.target_id, formation=spec)
    t.point.x, t.point.y, t.point.z = f.center
    t.radius, t.altitude, t.speed = f.radius, f.altitude, f.airspeed
    return t


class MissionPlanningAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("mission_planning_agent", namespace=namespace)
        p = declare(self, PARAMS)
        if not p["mission_file"]:
            raise AgentConfigError("parameter mission_file is required (a mission YAML)")
        self.mission = load_mission(p["mission_file"])
        self.auto_approve = p["auto_approve"]
        self.revision = 0
        self.status: dict[str, TaskStatus] = {}

        self.pub_plan = self.create_publisher(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
        self.pub_task = {
            v: self.create_publisher(TaskAssignment, names.vehicle_topic(v, names.MISSION_TASK), names.LATCHED_QOS)
            for v in self.mission.vehicles
        }
        for v in self.mission.vehicles:
            self.create_subscription(
                TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), self._on_status, names.COMMAND_QOS
            )
        self.create_service(ApprovePlan, names.APPROVE_PLAN_SRV, self._on_approve)
        self.plan = self._propose()
        if self.auto_approve:
            self._approve("auto-approved")

    def _propose(self) -> TeamPlan:
        m = self.mission
        self.revision += 1
        plan = TeamPlan(
            plan_id=m.id, revision=self.revision, mission_id=m.id, state=TeamPlan.STATE_PROPOSED, reason="initial"
        )
        plan.header.stamp = self.get_clock().now().to_msg()
        for task in m.tasks[:1]:
            for vt in plan_formation_task(m, task, m.vehicles):
                a = TaskAssignment(
                    plan_id=plan.plan_id, plan_revision=plan.revision, vehicle_id=vt.vehicle_id, tasks=[task_msg(vt)]
                )
                a.header.stamp = plan.header.stamp
                plan.assignments.append(a)
        self.pub_plan.publish(plan)
        self.get_logger().info(
            f"proposed plan {plan.plan_id} r{plan.revision}: {len(plan.assignments)} vehicles, "
            f"task '{m.tasks[0].id}' ({m.tasks[0].formation.law}, R={m.tasks[0].formation.radius:g} m)"
        )
        return plan

    def _approve(self, why: str) -> None:
        self.plan.state = TeamPlan.STATE_APPROVED
        self.plan.header.stamp = self.get_clock().now().to_msg()
        self.pub_plan.publish(self.plan)
        for a in self.plan.assignments:
            self.pub_task[a.vehicle_id].publish(a)
        self.get_logger().info(
            f"plan {self.plan.plan_id} r{self.plan.revision} {why}: tasks sent to {len(self.plan.assignments)} vehicles"
        )

    def _on_approve(self, req: ApprovePlan.Request, res: ApprovePlan.Response) -> ApprovePlan.Response:
        if req.plan_id != self.plan.plan_id or req.revision != self.plan.revision:
            res.success = False
            res.message = f"no such proposal: current is {self.plan.plan_id} r{self.plan.revision}"
        elif self.plan.state != TeamPlan.STATE_PROPOSED:
            res.success = False
            res.message = (
                f"plan {self.plan.plan_id} r{self.plan.revision} is not awaiting approval (state {self.plan.state})"
            )
        elif req.approve:
            self._approve(f"approved by the commander ({req.comment or 'no comment'})")
            res.success, res.message = True, "approved; tasks sent"
        else:
            self.plan.state = TeamPlan.STATE_REJECTED
            self.pub_plan.publish(self.plan)
            res.success, res.message = True, "rejected"
        return res

    def _on_status(self, msg: TaskStatus) -> None:
        old = self.status.get(msg.vehicle_id)
        self.status[msg.vehicle_id] = msg
        if old is None or old.state != msg.state:
            self.get_logger().info(f"{msg.vehicle_id}: task '{msg.task_id}' state {msg.state} ({msg.current_order})")


def main(args=None) -> int:
    return run_agent(MissionPlanningAgent, args)
