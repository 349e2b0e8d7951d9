"""Mission planner: task library, allocation with capabilities, A* routes around zones, re-planning."""

from pathlib import Path

import numpy as np
import pytest

from uav_level3_planning.core import astar as A
from uav_level3_planning.core.mission import ConfigError, load_mission
from uav_level3_planning.core.planner import lawnmower, plan_mission, polygon_area

MISSION = Path(__file__).parents[2] / "data" / "recon_mission.yaml"


@pytest.fixture(scope="module")
def mission():
    return load_mission(MISSION)


def _homes(m):
    return {v: m.info(v).home for v in m.vehicles}


def test_every_task_is_assigned_to_a_capable_vehicle_and_routes_avoid_blocked_zones(mission):
    plan = plan_mission(mission, _homes(mission))
    assert plan.unassigned == ()
    assert plan.members["orbit_t1"] == ("uav1", "uav2")  # the two fixed wings
    owner = {p.task.id: v for v, ts in plan.assignments.items() for p in ts}
    assert set(owner) == {"orbit_t1", "survey_d1", "watch_p1", "go_p2"}
    for v, ts in plan.assignments.items():
        for p in ts:
            assert p.task.required <= mission.info(v).capabilities, (v, p.task.id)
    rmap = plan.route_map
    legs = 0
    for ts in plan.assignments.values():
        for p in ts:
            for a, b in zip(p.route, p.route[1:], strict=False):
                assert A.segment_clear(rmap.grid, rmap.blocked, a, b), (p.task.id, a, b)
                legs += 1
    assert legs > 10


def test_a_task_nobody_is_capable_of_is_reported_with_the_reason(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(
        MISSION.read_text().replace(
            "type: goto, point: [400.0, 0.0]", "type: goto, required: [thermal], point: [400.0, 0.0]"
        )
    )
    m = load_mission(f)
    plan = plan_mission(m, _homes(m))
    assert [t for t, _ in plan.unassigned] == ["go_p2"]
    assert "thermal" in plan.unassigned[0][1], plan.unassigned
    assert "go_p2" not in {p.task.id for ts in plan.assignments.values() for p in ts}


def test_survey_pattern_covers_the_area():
    area = [(0.0, 0.0), (300.0, 0.0), (300.0, 200.0), (0.0, 200.0)]
    pat = np.array(lawnmower(area, 40.0))
    assert len(pat) == 2 * 5  # 200 m / 40 m = 5 lanes
    assert polygon_area(area) == pytest.approx(60000.0)
    rng = np.random.default_rng(0)
    pts = rng.uniform([0, 0], [300, 200], size=(2000, 2))
    d = np.full(len(pts), np.inf)
    for a, b in zip(pat, pat[1:], strict=False):  # distance of each point to the flown polyline
        ab = b - a
        t = np.clip(((pts - a) @ ab) / (ab @ ab), 0, 1)
        d = np.minimum(d, np.hypot(*(pts - (a + t[:, None] * ab)).T))
    assert np.mean(d <= 20.0 + 1e-9) >= 0.999  # swath = lane spacing
    with pytest.raises(ValueError, match="lane spacing"):
        lawnmower(area, 0.0)


def test_replan_after_losing_a_vehicle_reassigns_its_tasks_and_keeps_the_rest(mission):
    plan = plan_mission(mission, _homes(mission))
    lost = next(v for v, ts in plan.assignments.items() if any(p.task.type != "track_target" for p in ts))
    lost_tasks = set(plan.tasks_of(lost))
    new = plan_mission(mission, _homes(mission), available=[v for v in mission.vehicles if v != lost], previous=plan)
    assert new.tasks_of(lost) == ()
    owner = {p.task.id: v for v, ts in new.assignments.items() for p in ts}
    assert lost_tasks <= set(owner) and all(owner[t] != lost for t in lost_tasks)
    assert new.members["orbit_t1"] == plan.members["orbit_t1"]
    assert new.unassigned == ()


def test_a_lost_formation_member_is_replaced_by_a_free_capable_vehicle_or_reported(mission):
    plan = plan_mission(mission, _homes(mission))
    new = plan_mission(mission, _homes(mission), available=[v for v in mission.vehicles if v != "uav1"], previous=plan)
    assert new.members["orbit_t1"] == ("uav2",)  # no other fixed wing: flies with one, and says so
    assert any(t == "orbit_t1" and "1 of 2" in why for t, why in new.unassigned)
    ret = plan_mission(mission, _homes(mission), returning=["quad1"], previous=plan)
    assert [p.task.type for p in ret.assignments["quad1"]] == ["return"]


def test_completed_tasks_are_not_planned_again(mission):
    plan = plan_mission(mission, _homes(mission), completed=["survey_d1", "go_p2"])
    assert {p.task.id for ts in plan.assignments.values() for p in ts} == {"orbit_t1", "watch_p1"}


@pytest.mark.parametrize(
    ("edit", "where"),
    [
        (("type: goto", "type: teleport"), "tasks[3].type"),
        (("target: t1\n    members", "target: t9\n    members"), "tasks[0].target"),
        (("radius: 30.0, ceiling: 80.0", "radius: 30.0, floor: 90.0, ceiling: 80.0"), "zones[1].ceiling"),
        (("model: f450, capabilities", "model: b52, capabilities"), "vehicles[4].model"),
        (("id: go_p2", "id: watch_p1"), "tasks"),
        (("lane_spacing: 50.0", "lane_spacing: .nan"), "tasks[1].lane_spacing"),
    ],
)
def test_bad_missions_are_refused_naming_the_key(tmp_path, edit, where):
    text = MISSION.read_text()
    assert edit[0] in text
    f = tmp_path / "m.yaml"
    f.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as e:
        load_mission(f)
    assert f"{f}: {where}" in str(e.value)


def test_formation_slots_and_standing_tasks_are_assigned_jointly_and_a_formation_outranks_a_watch():
    m = load_mission(Path(__file__).parents[2] / "data" / "pair_replan_mission.yaml")
    pos = {"uav1": (-300.0, 60.0), "uav2": (300.0, -60.0)}
    plan = plan_mission(m, pos)
    assert plan.tasks_of("uav1") == ("orbit_t1",) and plan.tasks_of("uav2") == ("watch_w1",)  # 600 s-m, not 950
    new = plan_mission(m, pos, available=["uav2"], previous=plan)
    assert new.tasks_of("uav2") == ("orbit_t1",) and new.members["orbit_t1"] == ("uav2",)
    assert [t for t, _ in new.unassigned] == ["watch_w1"]
