"""The commander CLI runs submit -> review -> approve -> watch -> abort against a running team."""

from __future__ import annotations

import subprocess

from helpers.ros_harness import DATA


def _commander(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["ros2", "run", "uav_level3_planning", "commander", "--timeout", "20", *args],
        capture_output=True, text=True, timeout=timeout, start_new_session=True,
    )  # fmt: skip


def test_submit_review_approve_watch_abort(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import TaskAssignment, TeamPlan

    sim_time = ("-p", "use_sim_time:=true")
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")
    launcher.run("uav_level1_vehicle", "level1_stack", *sim_time, args=("--vehicles", "uav1,uav2"), name="level1_stack")
    launcher.run("uav_level2_formation", "level2_stack", *sim_time, args=("--vehicles", "uav1,uav2"), name="l2")
    launcher.run("uav_level3_planning", "mission_planning_agent", *sim_time, "-p", "auto_approve:=false", name="l3")
    plans = probe.subscribe(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
    tasks = probe.subscribe(TaskAssignment, names.vehicle_topic("uav1", names.MISSION_TASK), names.LATCHED_QOS)

    bad = _commander("submit", str(DATA / "pair.yaml"))  # a scenario, not a mission
    assert bad.returncode == 1 and "refused" in bad.stdout and "mission_id" in bad.stdout, bad.stdout + bad.stderr

    sub = _commander("submit", str(DATA / "pair_replan_mission.yaml"))
    assert sub.returncode == 0, sub.stdout + sub.stderr
    assert "awaits approval" in sub.stdout and "[proposed]" in sub.stdout, sub.stdout
    rows = [line.split() for line in sub.stdout.splitlines()]
    assert ["uav1", "orbit_t1", "track_target"] in [r[:3] for r in rows], sub.stdout
    assert ["uav2", "watch_w1", "orbit_point"] in [r[:3] for r in rows], sub.stdout
    probe.spin_for(1.0)
    assert not tasks, "tasks were sent before the commander approved"

    app = _commander("approve", "--comment", "go")
    assert app.returncode == 0 and "approved; tasks sent" in app.stdout, app.stdout + app.stderr
    probe.spin_until(lambda: any(t.tasks and t.tasks[0].task_id == "orbit_t1" for t in tasks), 20.0, "uav1's task")
    again = _commander("approve")
    assert again.returncode == 1 and "not awaiting approval" in again.stdout, again.stdout

    watch = _commander("watch", "--duration", "6")
    assert watch.returncode == 0, watch.stdout + watch.stderr
    assert "uav1: task 'orbit_t1' active (follow_guidance)" in watch.stdout, watch.stdout
    assert "PLAN" in watch.stdout and "[approved]" in watch.stdout, watch.stdout

    ab = _commander("abort")
    assert ab.returncode == 0 and "aborted" in ab.stdout, ab.stdout + ab.stderr
    probe.spin_until(lambda: any(p.state == TeamPlan.STATE_ABORTED for p in plans), 10.0, "the aborted plan")
    # cancel = stop and hold (docs/console.md): uav1's last assignment has no task, which level 2 flies as hold
    probe.spin_until(lambda: tasks and not tasks[-1].tasks, 10.0, "uav1's assignment without tasks (hold)")
