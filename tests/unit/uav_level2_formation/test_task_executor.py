"""Task library execution: orders per task type, waypoint progress, completion, skipping completed tasks."""

import math

from uav_level2_formation.task_executor import FOLLOW, GOTO, HOLD, ORBIT, RTL, TaskExecutor, TaskSpec


def test_goto_then_timed_orbit_then_return():
    ex = TaskExecutor(arrive_radius=10.0)
    ex.assign([
        TaskSpec("go", "goto", route=((0.0, 0.0, 50.0), (100.0, 0.0, 50.0)), point=(100.0, 0.0, 50.0), altitude=50.0),
        TaskSpec("watch", "orbit_point", route=((100.0, 0.0, 50.0), (100.0, 200.0, 50.0)), point=(100.0, 200.0, 50.0),
                 radius=60.0, duration=30.0),
        TaskSpec("home", "return", point=(0.0, 0.0, 0.0)),
    ])  # fmt: skip
    order, done = ex.step(0.0, (0.0, 0.0))  # at the first waypoint already: go to the second
    assert order.order == GOTO and order.position == (100.0, 0.0, 50.0) and done == []
    assert ex.step(1.0, (50.0, 0.0)) == (None, [])  # same order: nothing to re-issue
    order, done = ex.step(2.0, (95.0, 0.0))
    assert done == ["go"] and order.order == GOTO and order.position == (100.0, 200.0, 50.0)
    order, done = ex.step(3.0, (100.0, 195.0))
    assert order.order == ORBIT and order.radius == 60.0 and done == []
    assert ex.step(32.0, (160.0, 200.0)) == (None, [])
    order, done = ex.step(33.5, (160.0, 200.0))
    assert done == ["watch"] and order.order == RTL
    order, done = ex.step(60.0, (3.0, 4.0))
    assert done == ["home"] and order.order == HOLD and ex.progress(60.0) == 1.0


def test_survey_completes_at_the_last_lane_point_and_a_formation_never_completes():
    lanes = tuple((float(x), float(y), 60.0) for x, y in [(0, 0), (100, 0), (100, 40), (0, 40)])
    ex = TaskExecutor(arrive_radius=5.0)
    ex.assign([TaskSpec("s", "survey_area", route=lanes), TaskSpec("f", "track_target", has_formation=True)])
    for k, p in enumerate(lanes[:-1]):
        order, done = ex.step(float(k), p[:2])
        assert order.order == GOTO and order.position == lanes[k + 1] and done == []
        assert math.isclose(ex.progress(float(k)), (k + 1) / 4)
    order, done = ex.step(9.0, (1.0, 40.0))
    assert done == ["s"] and order.order == FOLLOW
    assert ex.step(1e6, (0.0, 0.0)) == (None, [])


def test_a_new_assignment_skips_completed_tasks_and_empty_means_hold():
    ex = TaskExecutor(arrive_radius=5.0)
    ex.assign([TaskSpec("go", "goto", point=(10.0, 0.0, 30.0))])
    assert ex.step(0.0, (0.0, 0.0))[0].order == GOTO
    assert ex.step(1.0, (10.0, 0.0))[1] == ["go"]
    ex.assign([TaskSpec("go", "goto", point=(10.0, 0.0, 30.0)), TaskSpec("f", "formation")])
    assert ex.step(2.0, (10.0, 0.0))[0].order == FOLLOW
    ex.assign([])
    assert ex.step(3.0, (10.0, 0.0))[0].order == HOLD


def test_a_replan_that_keeps_the_current_task_keeps_its_progress():
    lanes = tuple((float(x), 0.0, 60.0) for x in range(0, 500, 100))
    ex = TaskExecutor(arrive_radius=5.0)
    ex.assign([TaskSpec("s", "survey_area", route=lanes)])
    for k in range(3):
        ex.step(float(k), lanes[k][:2])
    assert ex.waypoint == 3
    ex.assign([TaskSpec("s", "survey_area", route=lanes), TaskSpec("go", "goto", point=(0.0, 0.0, 50.0))])
    order, _ = ex.step(4.0, (250.0, 0.0))
    assert ex.waypoint == 3 and order.position == lanes[3]  # not back to the start of the survey


def test_a_replan_with_a_new_transit_leg_resumes_the_survey_at_the_lane_point_it_was_heading_for():
    lanes = ((100.0, 0.0, 50.0), (100.0, 300.0, 50.0), (150.0, 300.0, 50.0), (150.0, 0.0, 50.0))
    ex = TaskExecutor(arrive_radius=5.0)
    ex.assign([TaskSpec("s", "survey_area", route=((0.0, 0.0, 50.0), *lanes))])
    ex.step(0.0, (0.0, 0.0))
    order, _ = ex.step(1.0, (100.0, 0.0))
    assert order.position == lanes[1] and ex.step(2.0, (100.0, 150.0)) == (None, [])
    # level 3 re-plans (another vehicle lost): the route now starts where this vehicle is
    ex.assign([TaskSpec("s", "survey_area", route=((100.0, 150.0, 50.0), *lanes[1:]))])
    order, _ = ex.step(3.0, (100.0, 151.0))
    assert order.order == GOTO and order.position == lanes[1]  # on along the lane, not back to its start


def test_a_replan_keeps_a_watch_orbit_that_has_started_and_its_clock():
    route = ((0.0, 0.0, 50.0), (200.0, 0.0, 50.0))
    ex = TaskExecutor(arrive_radius=10.0)
    ex.assign([TaskSpec("w", "orbit_point", route=route, point=(200.0, 0.0, 50.0), radius=40.0, duration=100.0)])
    ex.step(0.0, (0.0, 0.0))
    assert ex.step(20.0, (200.0, 0.0))[0].order == ORBIT
    ex.assign([TaskSpec("w", "orbit_point", route=((240.0, 0.0, 50.0), (200.0, 0.0, 50.0)), point=(200.0, 0.0, 50.0),
                        radius=40.0, duration=100.0)])  # fmt: skip
    order, done = ex.step(60.0, (240.0, 0.0))
    assert order.order == ORBIT and done == []
    assert ex.step(119.0, (160.0, 0.0)) == (None, [])
    assert ex.step(120.5, (160.0, 0.0))[1] == ["w"]  # 100 s after the orbit began at t = 20, not after the re-plan


def test_localize_flies_to_the_reported_position_then_orbits_it_and_never_ends_by_itself():
    ex = TaskExecutor(arrive_radius=10.0)
    ex.assign([
        TaskSpec("localize_t1", "localize", route=((0.0, 0.0, 100.0), (300.0, 0.0, 100.0)), point=(300.0, 0.0, 100.0),
                 radius=100.0, altitude=100.0, speed=15.0),
        TaskSpec("track", "track_target", has_formation=True),
    ])  # fmt: skip
    order, _ = ex.step(0.0, (0.0, 0.0))
    assert order.order == GOTO and order.position == (300.0, 0.0, 100.0)
    order, done = ex.step(20.0, (295.0, 0.0))
    assert order.order == ORBIT and order.radius == 100.0 and done == []
    assert ex.step(1e5, (400.0, 0.0)) == (None, [])
    ex.assign([TaskSpec("track", "track_target", has_formation=True)])  # level 3: localized, re-planned
    assert ex.step(1e5 + 1, (400.0, 0.0))[0].order == FOLLOW
