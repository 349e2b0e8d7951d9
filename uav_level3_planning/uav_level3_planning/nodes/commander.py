"""commander: the commander's command line (decision support, level 3).

    ros2 run uav_level3_planning commander submit MISSION.yaml   # submit; prints the proposed plan
    ros2 run uav_level3_planning commander plan                  # the current plan as a table
    ros2 run uav_level3_planning commander approve [--comment C] # approve the proposal on the table
    ros2 run uav_level3_planning commander reject [--comment C]
    ros2 run uav_level3_planning commander watch [--duration S]  # plans, task status, faults, alerts
    ros2 run uav_level3_planning commander abort                 # abort: cancel execution, every vehicle holds

Each call is a short-lived ROS node (name commander_<pid>) in the same domain
as the team. Exit code 0 on success, 1 when the team refused or did not
answer within --timeout, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import rclpy
from rclpy.node import Node

from uav_level3_planning import names
from uav_team_common import cli
from uav_team_msgs.msg import FaultReport, TaskStatus, TeamPlan
from uav_team_msgs.srv import ApprovePlan, SubmitMission

STATES = {v: k[6:].lower() for k, v in vars(TeamPlan).items() if k.startswith("STATE_") and isinstance(v, int)}
TASK_STATES = {v: k[6:].lower() for k, v in vars(TaskStatus).items() if k.startswith("STATE_") and isinstance(v, int)}
FAULTS = {v: k[6:].lower() for k, v in vars(FaultReport).items() if k.startswith("FAULT_") and isinstance(v, int)}


def plan_table(plan: TeamPlan) -> str:
    """A readable table of a plan: one row per vehicle task."""
    lines = [
        f"plan {plan.plan_id} r{plan.revision} [{STATES.get(plan.state, plan.state)}] reason: {plan.reason or '-'}"
        f"  cost {plan.total_cost:.0f} s",
        f"{'vehicle':<10} {'task':<16} {'type':<13} {'where':<22} {'detail'}",
    ]
    for a in plan.assignments:
        if not a.tasks:
            lines.append(f"{a.vehicle_id:<10} {'-':<16} {'(no task)':<13}")
        for t in a.tasks:
            where = f"({t.point.x:.0f}, {t.point.y:.0f})"
            detail = []
            if t.formation.law:
                detail.append(f"{t.formation.law} with {','.join(t.formation.members)} R={t.radius:g} m")
            if t.target_id:
                detail.append(f"target {t.target_id}")
            if t.type == "survey_area":
                detail.append(f"{len(t.area)}-gon, {len(t.route)} route points")
            elif t.route:
                length = sum(math.dist((p.x, p.y), (q.x, q.y)) for p, q in zip(t.route, t.route[1:], strict=False))
                detail.append(f"route {length:.0f} m")
            if t.duration > 0:
                detail.append(f"{t.duration:g} s")
            lines.append(f"{a.vehicle_id:<10} {t.task_id:<16} {t.type:<13} {where:<22} {'; '.join(detail)}")
    return "\n".join(lines)


class Commander:
    def __init__(self, timeout: float) -> None:
        cli.init()  # rclpy.init(); a bad --ros-args argument is one line, not a traceback
        self.node: Node = rclpy.create_node(f"commander_{os.getpid()}")
        self.timeout = timeout
        self.plan: TeamPlan | None = None
        self.node.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown()

    def _on_plan(self, m: TeamPlan) -> None:
        self.plan = m

    def spin_until(self, cond, timeout: float | None = None) -> bool:
        end = time.monotonic() + (self.timeout if timeout is None else timeout)
        while time.monotonic() < end:
            if cond():
                return True
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return cond()

    def call(self, srv_type, name: str, req):
        cli = self.node.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=self.timeout):
            raise TimeoutError(f"{name} is not available (is mission_planning_agent running in this ROS domain?)")
        fut = cli.call_async(req)
        if not self.spin_until(fut.done):
            raise TimeoutError(f"{name} did not answer within {self.timeout:g} s")
        return fut.result()

    def current_plan(self) -> TeamPlan:
        if not self.spin_until(lambda: self.plan is not None):
            raise TimeoutError(f"no plan on {names.TEAM_PLAN} within {self.timeout:g} s")
        return self.plan


def _cmd_submit(c: Commander, a) -> int:
    before = c.plan.revision if c.spin_until(lambda: c.plan is not None, 1.0) else 0
    res = c.call(SubmitMission, names.SUBMIT_MISSION_SRV, SubmitMission.Request(mission_file=os.path.abspath(a.file)))
    if not res.accepted:
        print(f"refused: {res.message}")
        return 1
    print(res.message)
    if c.spin_until(lambda: c.plan is not None and c.plan.revision > before):
        print(plan_table(c.plan))
    return 0


def _cmd_plan(c: Commander, a) -> int:
    print(plan_table(c.current_plan()))
    return 0


def _cmd_decide(c: Commander, a, approve: bool) -> int:
    p = c.current_plan()
    if a.revision:
        p.revision = a.revision
    res = c.call(
        ApprovePlan,
        names.APPROVE_PLAN_SRV,
        ApprovePlan.Request(plan_id=p.plan_id, revision=p.revision, approve=approve, comment=a.comment),
    )
    print(f"{'approve' if approve else 'reject'} {p.plan_id} r{p.revision}: {res.message}")
    return 0 if res.success else 1


def _cmd_watch(c: Commander, a) -> int:
    from uav_team_msgs.msg import LinkQualityArray, TeamPerformance

    t0 = time.monotonic()

    def stamp() -> str:
        return f"[{time.monotonic() - t0:6.1f} s]"

    seen: dict[str, tuple] = {}
    last_plan = [None]

    def on_status(m: TaskStatus) -> None:
        key = (m.task_id, m.state, m.current_order)
        if seen.get(m.vehicle_id) != key:
            seen[m.vehicle_id] = key
            print(f"{stamp()} {m.vehicle_id}: task '{m.task_id or '-'}' {TASK_STATES.get(m.state, m.state)}"
                  f" ({m.current_order}) {m.progress:.0%} {m.message}", flush=True)  # fmt: skip

    def on_fault(m: FaultReport) -> None:
        what = FAULTS.get(m.fault, m.fault)
        print(
            f"{stamp()} FAULT {m.vehicle_id}: {what} {'ACTIVE' if m.active else 'cleared'} - {m.description}",
            flush=True,
        )

    def on_qos(m: LinkQualityArray) -> None:
        for alert in m.alerts:
            print(f"{stamp()} QOS ALERT: {alert}", flush=True)

    def on_perf(m: TeamPerformance) -> None:
        for r in m.recommendations:
            print(f"{stamp()} RECOMMENDATION: {r}", flush=True)

    watched: set[str] = set()

    def watch(vehicles) -> None:  # vehicles of every plan that arrives, and those asked for
        for v in set(vehicles) - watched:
            watched.add(v)
            c.node.create_subscription(
                TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), on_status, names.COMMAND_QOS
            )
            c.node.create_subscription(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), on_fault, names.EVENT_QOS)

    watch(a.vehicles or [])
    c.node.create_subscription(LinkQualityArray, names.TEAM_QOS, on_qos, names.COMMAND_QOS)
    c.node.create_subscription(TeamPerformance, names.TEAM_PERFORMANCE, on_perf, names.COMMAND_QOS)
    end = time.monotonic() + a.duration if a.duration > 0 else math.inf
    try:
        while time.monotonic() < end:
            rclpy.spin_once(c.node, timeout_sec=0.1)
            if c.plan is not None and (c.plan.revision, c.plan.state) != last_plan[0]:
                last_plan[0] = (c.plan.revision, c.plan.state)
                watch(x.vehicle_id for x in c.plan.assignments)
                print(f"{stamp()} PLAN\n{plan_table(c.plan)}", flush=True)
    except KeyboardInterrupt:
        pass
    return 0


def _cmd_abort(c: Commander, a) -> int:
    from rclpy.action import ActionClient

    from uav_team_msgs.action import ExecuteMission

    p = c.current_plan()
    ac = ActionClient(c.node, ExecuteMission, names.EXECUTE_MISSION_ACTION)
    if not ac.wait_for_server(timeout_sec=c.timeout):
        print(f"{names.EXECUTE_MISSION_ACTION} is not available")
        return 1
    fut = ac.send_goal_async(ExecuteMission.Goal(plan_id=p.plan_id))
    if not c.spin_until(fut.done) or not fut.result().accepted:
        print("the mission executor refused the abort handle (no approved plan?)")
        return 1
    cancel = fut.result().cancel_goal_async()
    if not c.spin_until(cancel.done):
        print("no answer to the abort")
        return 1
    ok = c.spin_until(lambda: c.plan is not None and c.plan.state == TeamPlan.STATE_ABORTED)
    print(f"abort {p.plan_id}: {'aborted: every vehicle holds' if ok else 'not confirmed on /team/plan'}")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        argv = argv[: argv.index("--ros-args")]
    ap = argparse.ArgumentParser(
        prog="commander",
        description="Commander's decision-support command line",
        epilog="example: ros2 run uav_level3_planning commander submit "
        "install/uav_level3_planning/share/uav_level3_planning/missions/recon5.yaml",
    )
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the team (default 10)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("submit", help="submit a mission YAML and show the proposed plan")
    s.add_argument("file")
    sub.add_parser("plan", help="show the current plan")
    for name in ("approve", "reject"):
        s = sub.add_parser(name, help=f"{name} the plan on the table")
        s.add_argument("--revision", type=int, default=0, help="revision (default: the latest)")
        s.add_argument("--comment", default="")
    s = sub.add_parser("watch", help="print plan changes, task status, faults and alerts")
    s.add_argument("--duration", type=float, default=0.0, help="seconds (0 = until Ctrl-C)")
    s.add_argument("--vehicles", nargs="*", help="vehicles to watch besides those of the plan")
    sub.add_parser("abort", help="abort the mission: execution stops, every vehicle holds where it is")
    a = ap.parse_args(argv)
    if a.timeout <= 0 or not math.isfinite(a.timeout):
        ap.error("--timeout must be > 0")
    if a.cmd == "submit" and not os.path.isfile(a.file):
        ap.error(f"no such mission file: {a.file}")
    c = Commander(a.timeout)
    try:
        run = {
            "submit": _cmd_submit,
            "plan": _cmd_plan,
            "approve": lambda c, a: _cmd_decide(c, a, True),
            "reject": lambda c, a: _cmd_decide(c, a, False),
            "watch": _cmd_watch,
            "abort": _cmd_abort,
        }[a.cmd]
        return run(c, a)
    except TimeoutError as e:
        print(f"commander: {e}", file=sys.stderr)
        return 1
    finally:
        c.close()


if __name__ == "__main__":
    sys.exit(main())
