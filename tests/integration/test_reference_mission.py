"""The reference reconnaissance mission end to end (issue 6), in lockstep, as scripts/demo.sh flies it.

Five heterogeneous UAVs (two JSBSim zagi_mav fixed wings, three JSBSim f450
multirotors) over an urban district (uav_sim_bridge/scenarios/recon5.yaml,
uav_level3_planning/missions/recon5.yaml): level 3 plans (auction + modified
A*), auto-approves and runs the ExecuteMission action; the fixed wings
localize the moving target t1 (knowledge_fusion_agent's triangulation) and
then orbit it with the bearing-only law; the multirotors survey the district
in two sectors and keep watch on a crossroads. At t = 120 s the simulator
stops uav2's engine; fdi_agent (level2_stack) reports it and level 3
re-plans without it.

Acceptance, from what the nodes publish (ground truth from /sim/ground_truth;
plans, task status, fault reports, fused tracks; the action's result):
survey coverage >= 90 %, target localized within 10 m, no collision
(separation above 10 m, no vehicle inside a building), the mission completes
despite the failure (an approved re-plan within 1 s of the fault report
that takes every task away from the lost vehicle).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from helpers.ros_harness import start_team

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "uav_sim_bridge" / "scenarios" / "recon5.yaml"
MISSION = REPO / "uav_level3_planning" / "missions" / "recon5.yaml"
TEAM = REPO / "uav_team_bringup" / "teams" / "recon5.yaml"
AFTER_COMPLETION = 15.0  # s of simulated time flown after the mission completed (the orbit goes on)


@pytest.mark.scenario
def test_reference_mission_covers_localizes_stays_safe_and_completes_despite_an_engine_out(launcher, probe, tmp_path):
    from rclpy.action import ActionClient

    from uav_level3_planning.core import recon_metrics as rm
    from uav_level3_planning.core.mission import load_mission
    from uav_sim_bridge.scenario import load_scenario
    from uav_team_common import names
    from uav_team_msgs.action import ExecuteMission
    from uav_team_msgs.msg import FaultReport, TaskStatus, TeamPlan, TrackArray

    wall0 = time.monotonic()
    scenario, mission = load_scenario(SCENARIO), load_mission(MISSION)
    ids = scenario.vehicle_ids()
    rec = rm.RunRecord(tuple(ids), tuple(t.id for t in scenario.targets))

    def sub(msg_type, topic, qos, add):
        probe.node.create_subscription(msg_type, topic, lambda m: add(rec, m), qos)

    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, keep=1)
    sub(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, rm.add_ground_truth)
    sub(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS, rm.add_plan)
    sub(TrackArray, names.TEAM_TRACKS, names.COMMAND_QOS, rm.add_tracks)
    sub(FaultReport, names.SIM_FAULTS, names.EVENT_QOS, lambda r, m: rm.add_fault(r, m, injected=True))
    for v in ids:
        sub(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS, rm.add_status)
        sub(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS, rm.add_fault)

    # The team as scripts/demo.sh flies it (uav_team_bringup/teams/recon5.yaml: network emulator, level 1 and 2,
    # every level-3 agent, lockstep); the simulator starts once the team listens.
    team = start_team(launcher, TEAM, "--scenario", str(SCENARIO), "--mission", str(MISSION))

    # Run the approved plan through the ExecuteMission action (progress feedback, result at completion).
    probe.spin_until(
        lambda: any(p.state == rm.PLAN_APPROVED for p in rec.plans), 120.0, "the initial plan, auto-approved"
    )
    feedback: list = []
    client = ActionClient(probe.node, ExecuteMission, names.EXECUTE_MISSION_ACTION)
    probe.spin_until(lambda: client.server_is_ready(), 30.0, "the execute_mission action server")
    goal_fut = client.send_goal_async(ExecuteMission.Goal(plan_id=mission.id), feedback_callback=feedback.append)
    probe.spin_until(goal_fut.done, 30.0, "the execute_mission goal to be answered")
    goal = goal_fut.result()
    assert goal.accepted, "execute_mission refused the approved plan"
    result_fut = goal.get_result_async()

    def sim_t() -> float:
        return rm.stamp_s(truth[-1].header.stamp) if truth else 0.0

    def finished() -> bool:
        done = rm.mission_completed_at(rec)
        return team.proc.poll() is not None or (math.isfinite(done) and sim_t() >= done + AFTER_COMPLETION)

    # Lockstep: as fast as the machine allows (about 200 s of wall time on a quiet 2-core machine, 650 s at a
    # real-time factor of 0.31 on a loaded one). Bounded by progress (simulated time must advance) and by the
    # test's own time-out (pytest --timeout 900 s), not by a wall time that a load can exceed.
    probe.spin_until_progressing(
        finished, sim_t, stall=60.0, cap=840.0 - (time.monotonic() - wall0),
        what=f"mission completion (or the end of the {scenario.duration:g} s run)",
    )  # fmt: skip
    probe.spin_until(result_fut.done, 10.0, "the execute_mission result")
    result = result_fut.result().result
    wall = time.monotonic() - wall0

    ev = rm.evaluate(rec, mission, safety_distance=10.0)
    report = "\n".join(f"{'PASS' if c.passed else 'FAIL'} {c.name}: {c.detail}" for c in ev.criteria)
    report += f"\nsim t = {sim_t():.1f} s in {wall:.0f} s of wall time; action: {result.success} {result.message!r}"
    report += "\n" + "\n".join(f"  {e.t:7.1f} {e.kind}: {e.text}" for e in ev.events)
    print(report)

    # The failure happened and was reported by FDI (not only injected).
    assert [(f.vehicle, f.fault) for f in rec.injected if f.active] == [("uav2", "engine_out")], report
    detected = {(f.vehicle, f.fault) for f in rec.faults if f.active}
    assert detected == {("uav2", "engine_out")}, report  # no false alarm on the other vehicles either
    rp = ev.replans[0]
    assert rp.detected >= 120.0 and rp.latency <= 1.0, report  # approved re-plan within 1 s of the FaultReport
    assert rp.lost_tasks and all(v and "uav2" not in v for v in rp.reassigned.values()), report
    assert all(r.latency <= 1.0 for r in ev.replans), report

    by_name = {c.name: c for c in ev.criteria}
    assert by_name["survey coverage"].passed, report
    assert by_name["target localized"].passed, report
    assert by_name["no collision"].passed, report
    assert by_name["mission completes despite the failure"].passed, report
    assert result.success and result.tasks_completed == result.tasks_total == 4, report
    assert feedback and max(f.feedback.progress for f in feedback) < 1.0, "no progress feedback before the result"
