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
