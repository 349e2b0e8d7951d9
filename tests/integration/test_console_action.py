"""/team/execute_mission semantics (docs/console.md): replaced -> the goal ends; cancel -> stop and hold.

mission_planning_agent alone (no vehicle: it plans from the mission's homes after position_wait), missions
auto-approved; an action client plays the console / CLI.
"""

from __future__ import annotations

from helpers.ros_harness import DATA


def _goal(probe, client, plan_id: str):
    from uav_team_msgs.action import ExecuteMission

    probe.spin_until(lambda: client.server_is_ready(), 30.0, "the execute_mission server")
    fut = client.send_goal_async(ExecuteMission.Goal(plan_id=plan_id))
    probe.spin_until(fut.done, 20.0, "the goal's acceptance")
    gh = fut.result()
    assert gh.accepted, f"goal for {plan_id} refused"
    return gh, gh.get_result_async()


def test_replacement_ends_the_goal_and_cancel_holds(launcher, probe):
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient

    from uav_team_common import names
    from uav_team_msgs.action import ExecuteMission
    from uav_team_msgs.msg import TaskAssignment, TeamPlan
    from uav_team_msgs.srv import SubmitMission

    launcher.run("uav_level3_planning", "mission_planning_agent", "-p", "auto_approve:=true",
                 "-p", "position_wait:=1.0", name="l3")  # fmt: skip
    plans = probe.subscribe(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
    tasks = probe.subscribe(TaskAssignment, names.vehicle_topic("uav1", names.MISSION_TASK), names.LATCHED_QOS)
    client = ActionClient(probe.node, ExecuteMission, names.EXECUTE_MISSION_ACTION)
    try:
        res = probe.call(SubmitMission, names.SUBMIT_MISSION_SRV, SubmitMission.Request(
            mission_file=str(DATA / "pair_mission.yaml")), timeout=30.0)  # fmt: skip
        assert res.accepted, res.message
        probe.spin_until(lambda: any(p.plan_id == "pair_orbit" and p.state == TeamPlan.STATE_APPROVED for p in plans),
                         30.0, "pair_orbit approved")  # fmt: skip
        gh, result = _goal(probe, client, "pair_orbit")
        probe.spin_for(1.5)
        assert not result.done(), "an orbit without duration ended by itself"

        # replaced: a newly submitted mission ends the running goal
        res = probe.call(SubmitMission, names.SUBMIT_MISSION_SRV, SubmitMission.Request(
            mission_file=str(DATA / "live_view_mission.yaml")), timeout=30.0)  # fmt: skip
        assert res.accepted, res.message
        probe.spin_until(result.done, 20.0, "the replaced goal's result")
        assert result.result().status == GoalStatus.STATUS_ABORTED
        assert "replaced by mission live_view" in result.result().result.message

        # cancel: execution stops, every vehicle gets an assignment without tasks (hold), the plan is ABORTED
        probe.spin_until(lambda: any(p.plan_id == "live_view" and p.state == TeamPlan.STATE_APPROVED for p in plans),
                         30.0, "live_view approved")  # fmt: skip
        probe.spin_until(lambda: tasks and tasks[-1].plan_id == "live_view" and tasks[-1].tasks, 10.0, "uav1's task")
        gh, result = _goal(probe, client, "live_view")
        cancel = gh.cancel_goal_async()
        probe.spin_until(cancel.done, 20.0, "the cancel's answer")
        probe.spin_until(result.done, 20.0, "the cancelled goal's result")
        assert result.result().status == GoalStatus.STATUS_CANCELED
        assert "holds" in result.result().result.message
        probe.spin_until(lambda: plans[-1].state == TeamPlan.STATE_ABORTED, 10.0, "ABORTED on /team/plan")
        assert plans[-1].reason == "cancelled by the commander"
        probe.spin_until(lambda: not tasks[-1].tasks, 10.0, "uav1's assignment without tasks")
        assert all(t.type != "return" for a in tasks for t in a.tasks), "a vehicle was sent home"
    finally:
        client.destroy()
