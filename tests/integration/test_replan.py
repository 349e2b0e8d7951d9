"""Level 3 re-plans when FDI takes a vehicle out: a new approved plan within 1 s, the lost vehicle's tasks reassigned."""

from __future__ import annotations

from helpers.ros_harness import start_pair_team


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_engine_out_gives_an_approved_replan_within_1_s_with_the_lost_vehicles_tasks_reassigned(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TeamPlan
    from uav_team_msgs.srv import InjectFault

    start_pair_team(launcher, mission="pair_replan_mission.yaml")
    plans = probe.subscribe(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
    faults = probe.subscribe(FaultReport, names.vehicle_topic("uav1", names.FDI_FAULTS), names.EVENT_QOS)
    probe.spin_until(lambda: any(p.state == TeamPlan.STATE_APPROVED for p in plans), 30.0, "the initial approved plan")
    first = next(p for p in plans if p.state == TeamPlan.STATE_APPROVED)
    tasks = {a.vehicle_id: [t.task_id for t in a.tasks] for a in first.assignments}
    assert tasks == {"uav1": ["orbit_t1"], "uav2": ["watch_w1"]}, tasks

    res = probe.call(
        InjectFault, names.INJECT_FAULT_SRV, InjectFault.Request(vehicle_id="uav1", fault=FaultReport.FAULT_ENGINE_OUT)
    )
    assert res.success, res.message
    probe.spin_until(
        lambda: any(f.fault == FaultReport.FAULT_ENGINE_OUT and f.active for f in faults), 15.0, "engine-out report"
    )
    report = next(f for f in faults if f.fault == FaultReport.FAULT_ENGINE_OUT and f.active)
    assert report.replan_requested
    probe.spin_until(
        lambda: any(p.state == TeamPlan.STATE_APPROVED and p.revision > first.revision for p in plans),
        20.0,
        "an approved re-plan after the engine out",
    )
    replan = next(p for p in plans if p.state == TeamPlan.STATE_APPROVED and p.revision > first.revision)
    assert "engine_out uav1" in replan.reason, ([p.reason for p in plans], [f.description for f in faults])
    assert _t(replan.header.stamp) - _t(report.header.stamp) <= 1.0, (_t(report.header.stamp), _t(replan.header.stamp))
    new = {a.vehicle_id: [t.task_id for t in a.tasks] for a in replan.assignments}
    assert new["uav1"] == [] and "orbit_t1" in new["uav2"], new  # every task of the lost vehicle reassigned
    spec = next(t for a in replan.assignments if a.vehicle_id == "uav2" for t in a.tasks if t.task_id == "orbit_t1")
    assert list(spec.formation.members) == ["uav2"]
