"""core/console_model.py: proposed vs current plan, the timeline, alerts once, JSON-safe snapshots."""

from __future__ import annotations

import json
import math
import random

import pytest

from uav_level3_planning.core.console_model import ConsoleModel, PlanView, TaskRow, VehicleLive


def _plan(rev: int, state: str, plan_id: str = "m1", tasks=(("uav1", "survey_a"),)) -> PlanView:
    return PlanView(plan_id, rev, state, "initial" if rev == 1 else f"re-plan {rev}", 10.0,
                    tuple(TaskRow(v, t, "goto", "(0, 0)", "", ((0.0, 0.0), (1.0, 1.0))) for v, t in tasks))  # fmt: skip


def test_proposal_sits_beside_the_current_plan_until_decided():
    m = ConsoleModel()
    m.on_plan(_plan(1, "proposed"), 1.0, 0.0)
    assert m.snapshot()["proposed"]["revision"] == 1 and m.snapshot()["current"] is None
    m.on_plan(_plan(1, "approved"), 2.0, 0.0)
    m.on_plan(_plan(1, "executing"), 2.1, 0.0)
    s = m.snapshot()
    assert s["proposed"] is None and s["current"]["state"] == "executing"
    m.on_plan(_plan(2, "proposed", tasks=(("uav2", "survey_a"),)), 5.0, 0.0)  # a re-plan offered
    s = m.snapshot()
    assert s["proposed"]["revision"] == 2 and s["current"]["revision"] == 1  # both shown
    m.on_plan(_plan(2, "rejected"), 6.0, 0.0)
    s = m.snapshot()
    assert s["proposed"] is None and s["current"]["revision"] == 1  # a rejection leaves the plan in force
    kinds = [e["text"] for e in s["events"] if e["kind"] == "plan"]
    assert [k.split(":")[0] for k in kinds] == [
        "plan m1 r1 proposed (initial)", "plan m1 r1 approved (initial)", "plan m1 r1 executing (initial)",
        "plan m1 r2 proposed (re-plan 2)", "plan m1 r2 rejected (re-plan 2)",
    ]  # fmt: skip


def test_a_redelivered_plan_is_not_a_new_event_and_a_new_mission_drops_the_old_proposal():
    m = ConsoleModel()
    m.on_plan(_plan(1, "proposed"), 1.0, 0.0)
    m.on_plan(_plan(1, "proposed"), 1.5, 0.0)  # latched again
    assert len(m.snapshot()["events"]) == 1
    m.on_plan(_plan(1, "approved", plan_id="m2"), 2.0, 0.0)
    assert m.snapshot()["proposed"] is None and m.snapshot()["current"]["plan_id"] == "m2"


def test_task_fault_alert_and_advice_events_come_once_per_change():
    m = ConsoleModel()
    for t in (1.0, 2.0):
        m.on_task_status("uav1", "survey_a", "active", 0.2 * t, "goto", "", t, 0.0)
    m.on_task_status("uav1", "survey_a", "completed", 1.0, "goto", "", 3.0, 0.0)
    for t in (4.0, 5.0):
        m.on_fault("uav2", "engine_out", True, "critical", "no thrust", t, 0.0)
    m.on_fault("uav2", "engine_out", False, "critical", "", 6.0, 0.0)
    m.on_fault("uav2", "engine_out", False, "critical", "", 6.5, 0.0)  # a clear without a fault: nothing
    for t in (7.0, 8.0):
        m.on_alerts(["link uav1-uav2 loss 40 %"], t, 0.0)
        m.on_advice(["replan: coverage stalled"], t, 0.0)
    m.on_alerts([], 9.0, 0.0)
    s = m.snapshot()
    texts = [e["text"] for e in s["events"]]
    assert texts == [
        "uav1: task 'survey_a' active (goto)",
        "uav1: task 'survey_a' completed (goto)",
        "FAULT uav2: engine_out (critical) - no thrust",
        "uav2: engine_out cleared",
        "QoS alert: link uav1-uav2 loss 40 %",
        "advice: replan: coverage stalled",
    ]
    assert s["tasks"]["uav1"]["progress"] == 1.0 and s["faults"] == [] and s["alerts"] == []
    assert s["advice"] == ["replan: coverage stalled"]


def test_vehicles_stale_and_non_finite_ignored():
    m = ConsoleModel(stale_after=3.0)
    assert m.on_state(VehicleLive("uav1", 1, 2, 3, 0.1, 15.0, 10.0))
    assert not m.on_state(VehicleLive("uav2", math.nan, 2, 3, 0.1, 15.0, 10.0))
    assert not m.on_state(VehicleLive("", 0, 0, 0, 0, 0, 10.0))
    assert m.on_state(VehicleLive("uav3", 0, 0, 0, 0, 0, 14.0))
    v = {x["vehicle_id"]: x for x in m.snapshot()["vehicles"]}
    assert set(v) == {"uav1", "uav3"} and v["uav1"]["stale"] and not v["uav3"]["stale"]


def test_snapshot_is_strict_json_and_the_timeline_is_bounded():
    m = ConsoleModel(max_events=50)
    rng = random.Random(3)
    for i in range(400):
        m.note(float(i), 0.0, f"n{i}")
        m.on_progress(progress=rng.choice([math.nan, math.inf, 0.5]), done=False)
        m.on_task_status("uav1", f"t{i % 7}", "active", rng.choice([math.nan, 0.3]), "goto", "", float(i), 0.0)
    s = m.snapshot()
    json.dumps(s, allow_nan=False)  # NaN / inf would make the page's JSON.parse fail
    assert len(s["events"]) == 50 and s["events"][-1]["t"] == 399.0


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="max_events"):
        ConsoleModel(max_events=0)
    with pytest.raises(ValueError, match="plan state"):
        ConsoleModel().on_plan(_plan(1, "flying"), 0.0, 0.0)
