"""mission_planning_agent (level 3, /team): mission -> plan -> approval -> tasks, and re-planning.

Parameters  mission_file (mission YAML planned at start-up; "" = wait for
            /team/submit_mission), auto_approve, replan_on_fault
Publishes   /team/plan (TeamPlan, latched: every proposal, approval, rejection),
            /<id>/mission/task (TaskAssignment, latched) for every vehicle once a
            plan is approved
Services    /team/submit_mission (SubmitMission: a mission YAML path),
            /team/approve_plan (ApprovePlan: the commander approves or rejects)
Subscribes  /<id>/state (positions for bids and routes), /<id>/mission/status
            (progress; completed tasks are not planned again), /<id>/fdi/faults
            (a fault whose report requests a re-plan takes the vehicle out: its
            tasks are re-auctioned among the others; when it clears, the vehicle
            is planned in again once it has stayed cleared `readmit_delay` s;
            never for a fault of `sticky_faults`, e.g. an engine out),
            /team/tracks (knowledge fusion: a target to localize is localized
            after `localize_fixes` good fixes, which completes its localize task
            and re-plans the formation about it)
Mission completion: when every finite task (core/mission.finite_task_ids) is
            completed the plan is published as COMPLETED (and an ExecuteMission
            goal, if one runs, succeeds)
Action      /team/execute_mission (ExecuteMission, docs/console.md "Action semantics"):
            the goal follows the approved plan through its re-plans (feedback at
            1 Hz) and ends when the plan completes (succeeded), when a newly
            submitted mission replaces it (aborted), or when it is cancelled:
            cancel = stop executing and hold, as PX4's Hold / Aerostack2's
            behaviour cancel: every vehicle gets an assignment without tasks
            (level 2 holds it where it is), the plan is published ABORTED.
            Returning home is a separate decision (a return mission, or rtl).

The planning itself is core/planner.py (task library, auction, A*).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.localization import LocalizationMonitor
from uav_level3_planning.core.mission import (
    ConfigError,
    Mission,
    allowed_mission_file,
    finite_task_ids,
    load_mission,
    localize_task_id,
    needs_localization,
)
from uav_level3_planning.core.planner import Plan, PlannedTask, plan_mission
from uav_level3_planning.core.readmission import FaultLedger
from uav_team_common.params import Param, declare, on_set
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.action import ExecuteMission
from uav_team_msgs.msg import (
    FaultReport,
    FormationSpec,
    Task,
    TaskAssignment,
    TaskStatus,
    TeamPlan,
    TrackArray,
    VehicleState,
)
from uav_team_msgs.srv import ApprovePlan, SubmitMission

PARAMS = (
    Param("mission_file", "", "Mission YAML planned at start-up (empty: wait for /team/submit_mission)"),
    Param("auto_approve", True, "Approve proposed plans (initial and re-plans) without the commander"),
    Param("replan_on_fault", True, "Re-plan when a FaultReport requests it (vehicle lost) or clears"),
    Param("position_wait", 3.0, "Wall time to wait for every vehicle's position before the first plan", "s", 0.0, 60.0),
    Param(
        "readmit_delay",
        10.0,
        "A vehicle taken out by a fault is planned in again once it stayed cleared this long",
        "s",
        0.0,
        3600.0,
    ),  # fmt: skip
    Param(
        "sticky_faults",
        ["engine_out"],
        "Faults whose vehicle stays out of the plan for the rest of the mission, even if FDI later clears them",
    ),  # fmt: skip
    Param(
        "mission_dirs",
        "",
        "Comma-separated directories /team/submit_mission reads missions from ('': the installed missions and"
        " the working directory); a path elsewhere is refused",
    ),
    Param("localize_fixes", 3, "Consecutive fused fixes within localize_sigma that localize a target", "", 1, 1000),
    Param("localize_sources", 2, "Vehicles a fused fix must come from to count for localization", "", 2, 100),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("auto_approve", "replan_on_fault", "position_wait")

FAULT_NAMES = {
    FaultReport.FAULT_ENGINE_OUT: "engine_out",
    FaultReport.FAULT_SURFACE_STUCK: "surface_stuck",
    FaultReport.FAULT_GPS_LOSS: "gps_loss",
    FaultReport.FAULT_GPS_BIAS: "gps_bias",
    FaultReport.FAULT_SENSOR_NOISE: "sensor_noise",
    FaultReport.FAULT_COMM_LOSS: "comm_loss",
    FaultReport.FAULT_HEARTBEAT_LOSS: "heartbeat_loss",
    FaultReport.FAULT_BATTERY_LOW: "battery_low",
}


def _pt(x: float, y: float, z: float = 0.0):
    from geometry_msgs.msg import Point

    return Point(x=float(x), y=float(y), z=float(z))


def task_msg(pt: PlannedTask, cruise: float = math.nan) -> Task:
    """One planned task as the Task message local mission planning executes.

    `cruise`: the vehicle's planning speed (m/s), flown when the task gives none, so that the vehicle
    flies at the speed its bids and route durations assumed.
    """
    r = pt.task
    t = Task(task_id=r.id, type=r.type, target_id=r.target, priority=float(r.priority))
    t.required_capabilities = sorted(r.required)
    t.altitude = float(r.altitude)
    t.speed = float(r.speed if math.isfinite(r.speed) else cruise)
    t.duration = float(r.duration)
    t.radius = float(r.radius)
    alt = r.altitude if math.isfinite(r.altitude) else 0.0
    t.route = [_pt(x, y, alt) for x, y in pt.route]
    if r.type == "survey_area":
        t.area = [_pt(x, y, alt) for x, y in r.area]
    if r.point is not None:
        t.point = _pt(r.point[0], r.point[1], alt)
    f = pt.formation
    if f is not None:
        spec = FormationSpec(
            law=f.law, formation_id=f.formation_id, members=list(f.members), target_id=f.target_id, has_center=True,
            gain_names=["k", "rho", "omega_max"], gain_values=[f.k, f.rho, f.omega_max],
            altitude=f.altitude, airspeed=f.airspeed,
        )  # fmt: skip
        spec.center.x, spec.center.y, spec.center.z = f.center
        t.formation = spec
        t.point = _pt(*f.center)
        t.radius, t.altitude, t.speed = f.radius, f.altitude, f.airspeed
    return t


class MissionPlanningAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("mission_planning_agent", namespace=namespace)
        p = declare(self, PARAMS, live=LIVE)
        self.p_mission_dirs = p["mission_dirs"]
        self.auto_approve = p["auto_approve"]
        self.replan_on_fault = p["replan_on_fault"]
        self.position_wait = p["position_wait"]

        on_set(
            self,
            PARAMS,
            {
                "auto_approve": lambda v: setattr(self, "auto_approve", v),
                "replan_on_fault": lambda v: setattr(self, "replan_on_fault", v),
                "position_wait": lambda v: setattr(self, "position_wait", v),
            },
        )
        self.localize_fixes = p["localize_fixes"]
        self.localize_sources = p["localize_sources"]
        self.localizer = LocalizationMonitor({})
        self.estimates: dict[str, tuple[float, float]] = {}  # localized targets: latest fused (x, y)
        self.mission_complete = False
        self._planned = True
        self.mission: Mission | None = None
        self.revision = 0
        self.plan: TeamPlan | None = None  # the latest proposal / decision
        self.core_plan: Plan | None = None  # planner result behind self.plan
        self.in_force: Plan | None = None  # the approved plan being flown
        self.status: dict[str, TaskStatus] = {}
        self.positions: dict[str, tuple[float, float]] = {}
        sticky = frozenset(f for f in p["sticky_faults"] if f)
        unknown = sticky - set(FAULT_NAMES.values())
        if unknown:
            raise AgentConfigError(
                f"parameter sticky_faults: unknown fault(s) {sorted(unknown)} (known: {', '.join(FAULT_NAMES.values())})"
            )
        self.ledger = FaultLedger(p["readmit_delay"], sticky)  # vehicles out of the plan, and when they may come back
        self.lost = self.ledger.lost  # vehicle -> why it is out of the plan
        self.returning = self.ledger.returning
        self.completed: set[str] = set()
        self._subs: list = []
        self.pub_task: dict = {}

        self.pub_plan = self.create_publisher(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
        self.create_service(ApprovePlan, names.APPROVE_PLAN_SRV, self._on_approve)
        self.create_service(SubmitMission, names.SUBMIT_MISSION_SRV, self._on_submit)
        self.create_subscription(TrackArray, names.TEAM_TRACKS, self._on_tracks, names.COMMAND_QOS)
        self.homes: dict[str, tuple[float, float]] = {}  # first position seen (the vehicle's home)
        self._goal = None  # the ExecuteMission goal being run
        self._goal_done: Future | None = None
        ActionServer(
            self, ExecuteMission, names.EXECUTE_MISSION_ACTION, execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _gh: CancelResponse.ACCEPT,
        )  # fmt: skip
        self.create_timer(1.0, self._progress)
        self.create_timer(0.1, self._try_initial, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if p["mission_file"]:
            try:
                mission = load_mission(p["mission_file"])
            except (ConfigError, OSError) as e:
                raise AgentConfigError(str(e)) from e
            self._start(mission)

    # -- mission intake ---------------------------------------------------------------------------------------------
    def _start(self, mission: Mission) -> None:
        if self._goal is not None and self._goal_done is not None:  # the running goal's plan is replaced
            gh, done, self._goal = self._goal, self._goal_done, None
            gh.abort()
            why = f"replaced by mission {mission.id}"
            done.set_result(ExecuteMission.Result(success=False, message=why))
            self.get_logger().warn(f"execute_mission goal for plan {self.plan.plan_id}: {why}")
        for s in self._subs:
            self.destroy_subscription(s)
        self._subs.clear()
        self.mission = mission
        self.ledger.clear()
        self.completed.clear()
        self.in_force = None
        self.estimates.clear()
        self.mission_complete = False
        self.localizer = LocalizationMonitor(
            {t.target: t.localize_sigma for t in mission.tasks if needs_localization(t)},
            fixes=self.localize_fixes, min_sources=self.localize_sources,
        )  # fmt: skip
        for v in mission.vehicles:
            if v not in self.pub_task:
                self.pub_task[v] = self.create_publisher(
                    TaskAssignment, names.vehicle_topic(v, names.MISSION_TASK), names.LATCHED_QOS
                )
            self._subs += [
                self.create_subscription(
                    TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), self._on_status, names.COMMAND_QOS
                ),
                self.create_subscription(
                    VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
                ),
                self.create_subscription(
                    FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), self._on_fault, names.EVENT_QOS
                ),
            ]
        # plan once every vehicle's position is known (bids and routes start there), or after `position_wait`
        self._planned = False
        self._wait_until = time.monotonic() + self.position_wait
        self._try_initial()

    def _try_initial(self) -> None:
        if self._planned or self.mission is None:
            return
        missing = [v for v in self.mission.vehicles if v not in self.positions]
        if missing and time.monotonic() < self._wait_until:
            return
        if missing:
            self.get_logger().warn(
                f"planning without positions of {', '.join(missing)} (no state within {self.position_wait:g} s):"
                " their homes from the mission, else the origin, are used"
            )
        self._planned = True
        self._propose("initial")

    def _on_submit(self, req: SubmitMission.Request, res: SubmitMission.Response) -> SubmitMission.Response:
        if not req.mission_file:
            res.accepted = False
            res.message = "give the mission as a YAML file (mission_file); the message form is not supported yet"
            return res
        try:
            mission = load_mission(allowed_mission_file(req.mission_file, self._mission_dirs()))
        except (ConfigError, OSError) as e:
            res.accepted, res.message = False, str(e)
            self.get_logger().error(f"mission refused: {e}")
            return res
        self._start(mission)
        res.accepted = True
        res.plan_id = mission.id
        res.message = f"mission {mission.id} accepted: the plan is proposed on {names.TEAM_PLAN} " + (
            "and auto-approved" if self.auto_approve else "and awaits approval on /team/approve_plan"
        )
        return res

    # -- planning -----------------------------------------------------------------------------------------------------
    def _propose(self, reason: str) -> None:
        m = self.mission
        available = [v for v in m.vehicles if v not in self.lost]
        core = plan_mission(
            m, self.positions, available=available, returning=self.returning, completed=self.completed,
            previous=self.in_force, estimates=self.estimates,
        )  # fmt: skip
        self.revision += 1
        plan = TeamPlan(
            plan_id=m.id, revision=self.revision, mission_id=m.id, state=TeamPlan.STATE_PROPOSED, reason=reason,
            total_cost=float(core.total_cost),
        )  # fmt: skip
        plan.header.stamp = self.get_clock().now().to_msg()
        for v in m.vehicles:
            a = TaskAssignment(plan_id=plan.plan_id, plan_revision=plan.revision, vehicle_id=v)
            a.tasks = [task_msg(pt, m.info(v).speed) for pt in core.assignments.get(v, ())]
            a.header.stamp = plan.header.stamp
            plan.assignments.append(a)
        self.plan, self.core_plan = plan, core
        self.pub_plan.publish(plan)
        tasks = ", ".join(f"{v}: {'+'.join(core.tasks_of(v)) or '-'}" for v in m.vehicles)
        self.get_logger().info(f"proposed plan {plan.plan_id} r{plan.revision} ({reason}): {tasks}")
        for tid, why in core.unassigned:
            self.get_logger().warn(f"plan r{plan.revision}: task '{tid}' not (fully) assigned: {why}")
        if self.auto_approve:
            self._approve("auto-approved")

    def _approve(self, why: str) -> None:
        self.plan.state = TeamPlan.STATE_APPROVED
        self.plan.header.stamp = self.get_clock().now().to_msg()
        self.pub_plan.publish(self.plan)
        self.in_force = self.core_plan
        for a in self.plan.assignments:
            self.pub_task[a.vehicle_id].publish(a)
        self.get_logger().info(
            f"plan {self.plan.plan_id} r{self.plan.revision} {why}: tasks sent to {len(self.plan.assignments)} vehicles"
        )

    def _on_approve(self, req: ApprovePlan.Request, res: ApprovePlan.Response) -> ApprovePlan.Response:
        if self.plan is None:
            res.success, res.message = False, "no plan: submit a mission first"
        elif req.plan_id != self.plan.plan_id or req.revision != self.plan.revision:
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
            self.get_logger().info(f"plan r{self.plan.revision} rejected by the commander ({req.comment or '-'})")
            res.success, res.message = True, "rejected"
        return res

    # -- execution (action /team/execute_mission; cancelling it stops the mission: every vehicle holds) -----------------
    def _on_goal(self, goal: ExecuteMission.Goal) -> GoalResponse:
        ok = (
            self.plan is not None
            and self.plan.state in (TeamPlan.STATE_APPROVED, TeamPlan.STATE_EXECUTING)
            and goal.plan_id in ("", self.plan.plan_id)
            and self._goal is None
        )
        if not ok:
            self.get_logger().warn(
                f"execute_mission '{goal.plan_id}' refused: no approved plan of that id, or one running"
            )
        return GoalResponse.ACCEPT if ok else GoalResponse.REJECT

    async def _execute(self, gh) -> ExecuteMission.Result:
        self._goal, self._goal_done = gh, Future()
        self.plan.state = TeamPlan.STATE_EXECUTING
        self.pub_plan.publish(self.plan)
        self.get_logger().info(f"executing plan {self.plan.plan_id} r{self.plan.revision}")
        return await self._goal_done

    def _finite_tasks(self) -> list[str]:
        return finite_task_ids(self.mission)

    def _check_complete(self) -> None:
        """Publish the plan as COMPLETED once every finite task is done (with or without an ExecuteMission goal)."""
        if self.mission is None or self.plan is None or self.mission_complete:
            return
        finite = self._finite_tasks()
        if not finite or any(t not in self.completed for t in finite):
            return
        if self.plan.state not in (TeamPlan.STATE_APPROVED, TeamPlan.STATE_EXECUTING):
            return
        self.mission_complete = True
        self.plan.state = TeamPlan.STATE_COMPLETED
        self.plan.header.stamp = self.get_clock().now().to_msg()
        self.pub_plan.publish(self.plan)
        self.get_logger().info(
            f"mission {self.mission.id} complete: all {len(finite)} tasks completed ({', '.join(finite)})"
        )

    def _progress(self) -> None:
        self._readmit()
        self._check_complete()
        gh = self._goal
        if gh is None or self._goal_done is None:
            return
        finite = self._finite_tasks()
        done = [t for t in finite if t in self.completed]
        res = ExecuteMission.Result(tasks_completed=len(done), tasks_total=len(finite))
        if gh.is_cancel_requested:
            self._hold("cancelled by the commander")
            gh.canceled()
            res.success, res.message = False, "cancelled: every vehicle holds its position"
        elif self.mission_complete:
            gh.succeed()
            res.success, res.message = True, f"all {len(finite)} tasks completed"
        else:
            fb = ExecuteMission.Feedback(plan_id=self.plan.plan_id, revision=self.plan.revision)
            fb.tasks_completed, fb.tasks_total = len(done), len(finite)
            fb.progress = len(done) / len(finite) if finite else 0.0
            fb.last_event = self.plan.reason
            gh.publish_feedback(fb)
            return
        self.get_logger().info(f"plan {self.plan.plan_id}: {res.message}")
        self._goal = None
        self._goal_done.set_result(res)

    def _hold(self, why: str) -> None:
        """Stop executing: every vehicle gets an assignment without tasks, which level 2 flies as hold."""
        self.plan.state = TeamPlan.STATE_ABORTED
        self.plan.reason = why
        self.plan.header.stamp = self.get_clock().now().to_msg()
        for a in self.plan.assignments:
            a.tasks = []
            a.plan_revision = self.plan.revision
            a.header.stamp = self.plan.header.stamp
            self.pub_task[a.vehicle_id].publish(a)
        self.pub_plan.publish(self.plan)
        self.get_logger().warn(f"plan {self.plan.plan_id} r{self.plan.revision} {why}: every vehicle holds")

    # -- inputs -------------------------------------------------------------------------------------------------------
    def _on_state(self, msg: VehicleState) -> None:
        x, y = msg.pose.position.x, msg.pose.position.y
        if math.isfinite(x) and math.isfinite(y):
            self.positions[msg.vehicle_id] = (x, y)
            self.homes.setdefault(msg.vehicle_id, (x, y))

    def _on_status(self, msg: TaskStatus) -> None:
        old = self.status.get(msg.vehicle_id)
        self.status[msg.vehicle_id] = msg
        if msg.state == TaskStatus.STATE_COMPLETED and msg.task_id:
            self.completed.add(msg.task_id)
        if old is None or old.state != msg.state or old.task_id != msg.task_id:
            self.get_logger().info(f"{msg.vehicle_id}: task '{msg.task_id}' state {msg.state} ({msg.current_order})")

    def _on_tracks(self, msg: TrackArray) -> None:
        if self.mission is None or self.plan is None:
            return
        t = stamp_to_s(msg.header.stamp)
        for tr in msg.tracks:
            p = tr.position
            c = tr.position_covariance
            if tr.track_id in self.estimates and math.isfinite(p.x) and math.isfinite(p.y):
                self.estimates[tr.track_id] = (p.x, p.y)
            fix = self.localizer.update(tr.track_id, t, (p.x, p.y), [[c[0], c[1]], [c[3], c[4]]], len(tr.sources))
            if fix is None:
                continue
            self.estimates[fix.target_id] = fix.position
            self.completed.add(localize_task_id(fix.target_id))
            self._propose(
                f"{fix.target_id} localized at ({fix.position[0]:.0f}, {fix.position[1]:.0f}) m, "
                f"1-sigma {fix.sigma:.1f} m from {len(tr.sources)} vehicles"
            )

    def _on_fault(self, msg: FaultReport) -> None:
        v = msg.vehicle_id
        if self.mission is None or v not in self.mission.vehicles or not self.replan_on_fault:
            return
        name = FAULT_NAMES.get(msg.fault, f"fault {msg.fault}")
        if msg.active and msg.replan_requested:
            if self.ledger.detected(v, name, returning=msg.action == FaultReport.ACTION_RETURN):
                self._propose(f"{name} {v}")
        elif not msg.active:
            if self.ledger.cleared(v, name, self._now(), retracted=msg.replan_requested):  # FDI: a false alarm
                self._propose(f"{name} {'retracted' if msg.replan_requested else 'cleared'} {v}")
            elif self.lost.get(v) == name and name in self.ledger.sticky:
                self.get_logger().info(f"{name} of {v} reported cleared: {v} stays out ({name} is a sticky fault)")
            elif self.lost.get(v) == name:
                self.get_logger().info(
                    f"{name} of {v} cleared: {v} is planned in again if it stays cleared for {self.ledger.delay:g} s"
                )

    def _readmit(self) -> None:
        for v in self.ledger.due(self._now()):
            self._propose(f"fault cleared {v} (for {self.ledger.delay:g} s)")

    def _mission_dirs(self) -> list[str]:
        dirs = [d.strip() for d in self.p_mission_dirs.split(",") if d.strip()]
        if not dirs:
            from ament_index_python.packages import get_package_share_directory

            dirs = [str(Path(get_package_share_directory("uav_level3_planning")) / "missions"), str(Path.cwd())]
        return dirs

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9


def main(args=None) -> int:
    return run_agent(MissionPlanningAgent, args)
