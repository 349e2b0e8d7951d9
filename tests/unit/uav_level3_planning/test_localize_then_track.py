"""Localize, then track: the mission's derived localize task, the planner's two phases, the localization test."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from uav_level3_planning.core import astar as A
from uav_level3_planning.core.localization import LocalizationMonitor, fix_sigma
from uav_level3_planning.core.mission import ConfigError, finite_task_ids, load_mission
from uav_level3_planning.core.planner import plan_mission

REPO = Path(__file__).parents[3]
RECON = REPO / "uav_level3_planning" / "missions" / "recon5.yaml"


@pytest.fixture(scope="module")
def recon():
    return load_mission(RECON)


def test_the_reference_mission_reads_with_its_localization_swath_and_finite_tasks(recon):
    track = next(t for t in recon.tasks if t.type == "track_target")
    assert track.localize_sigma == 5.0 and track.members == 2
    survey = next(t for t in recon.tasks if t.type == "survey_area")
    assert survey.sensor_swath == 60.0 and survey.lane_spacing == 50.0
    assert finite_task_ids(recon) == ["localize_t1", "survey_west", "survey_east", "watch_p1"]
    assert {z.kind for z in recon.zones} == {"building", "hazard", "no_fly"}


def test_before_localization_the_formation_searches_the_last_report_then_orbits_the_estimate(recon):
    homes = {v: recon.info(v).home for v in recon.vehicles}
    plan = plan_mission(recon, homes)
    assert plan.unassigned == ()
    fixed = [v for v in recon.vehicles if "fixed_wing" in recon.info(v).capabilities]
    for v in fixed:
        search, track = plan.assignments[v]
        assert (search.task.id, search.task.type, track.task.id) == ("localize_t1", "localize", "track_t1")
        assert search.route[-1] == (-200.0, -230.0) and search.task.radius == 100.0
        assert search.task.altitude == 100.0 and search.task.speed == 15.0
    owners = {p.task.id: v for v, ts in plan.assignments.items() for p in ts}
    assert {owners["survey_west"], owners["survey_east"], owners["watch_p1"]} == {"uav3", "uav4", "uav5"}
    # every transit leg keeps out of buildings and the no-fly zone
    rmap = plan.route_map
    for ts in plan.assignments.values():
        for p in ts:
            transit = p.route if not p.pattern else p.route[: len(p.route) - len(p.pattern) + 1]
            for a, b in zip(transit, transit[1:], strict=False):
                assert A.segment_clear(rmap.grid, rmap.blocked, a, b), (p.task.id, a, b)
    # localized: the formation alone, about the fused estimate; the others keep their tasks
    after = plan_mission(recon, homes, completed=["localize_t1"], estimates={"t1": (-175.0, -251.0)}, previous=plan)
    for v in fixed:
        (track,) = after.assignments[v]
        assert track.task.id == "track_t1" and track.formation.center[:2] == (-175.0, -251.0)
        assert track.formation.members == tuple(fixed)
    assert {v: after.tasks_of(v) for v in ("uav3", "uav4", "uav5")} == {
        v: plan.tasks_of(v) for v in ("uav3", "uav4", "uav5")
    }


def test_losing_a_fixed_wing_leaves_the_formation_to_the_other_and_keeps_every_other_task(recon):
    homes = {v: recon.info(v).home for v in recon.vehicles}
    plan = plan_mission(recon, homes, completed=["localize_t1"], estimates={"t1": (-150.0, -250.0)})
    re = plan_mission(
        recon, homes, available=[v for v in recon.vehicles if v != "uav2"], completed=["localize_t1"],
        estimates={"t1": (-150.0, -250.0)}, previous=plan,
    )  # fmt: skip
    assert re.assignments["uav2"] == () and re.members["track_t1"] == ("uav1",)
    assert [t for t, _ in re.unassigned] == ["track_t1"]  # flown by 1 of 2: said so
    for v in ("uav3", "uav4", "uav5"):
        assert re.tasks_of(v) == plan.tasks_of(v)


def test_a_mission_may_not_name_a_task_like_a_derived_localize_task(tmp_path):
    text = RECON.read_text().replace("id: watch_p1", "id: localize_t1")
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(ConfigError, match="reserved for the localization"):
        load_mission(tmp_path / "m.yaml")


def test_a_negative_localize_sigma_is_refused_with_the_key_named(tmp_path):
    (tmp_path / "m.yaml").write_text(RECON.read_text().replace("localize_sigma: 5.0", "localize_sigma: -1.0"))
    with pytest.raises(ConfigError, match="localize_sigma"):
        load_mission(tmp_path / "m.yaml")


def _cov(s):
    return [[s * s, 0.0], [0.0, s * s]]


def test_a_target_is_localized_after_consecutive_good_fixes_from_enough_vehicles_only():
    mon = LocalizationMonitor({"t1": 5.0}, fixes=3, min_sources=2)
    assert mon.update("t1", 1.0, (0, 0), _cov(4.0), 3) is None
    assert mon.update("t1", 2.0, (0, 0), _cov(4.0), 3) is None
    assert mon.update("t1", 3.0, (0, 0), _cov(9.0), 3) is None  # a bad fix starts the count again
    assert mon.update("t1", 4.0, (0, 0), _cov(4.0), 1) is None  # one observer is no triangulation
    for t in (5.0, 6.0):
        assert mon.update("t1", t, (1, 2), _cov(4.0), 2) is None
    done = mon.update("t1", 7.0, (1.5, 2.5), _cov(4.0), 2)
    assert done is not None and done.t == 7.0 and done.position == (1.5, 2.5) and done.sigma == pytest.approx(4.0)
    assert mon.update("t1", 8.0, (0, 0), _cov(1.0), 5) is None  # once only
    assert mon.update("t2", 8.0, (0, 0), _cov(1.0), 5) is None  # not asked for


def test_fix_sigma_is_the_worst_axis_and_refuses_invalid_covariances():
    assert fix_sigma([[9.0, 0.0], [0.0, 1.0]]) == pytest.approx(3.0)
    assert fix_sigma([[math.nan, 0.0], [0.0, 1.0]]) == math.inf
    assert fix_sigma([[-1.0, 0.0], [0.0, 1.0]]) == math.inf
    with pytest.raises(ValueError):
        LocalizationMonitor({"t1": 0.0})
