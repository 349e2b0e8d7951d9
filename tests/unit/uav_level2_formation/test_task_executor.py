"""Task library execution: orders per task type, waypoint progress, completion, skipping completed tasks."""

import math
import random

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


def _loiter_path(center, radius, phase0, clockwise, n=720):
    """Points of one full turn about center, starting at phase0."""
    s = -1.0 if clockwise else 1.0
    return [
        (center[0] + radius * math.cos(phase0 + s * 2 * math.pi * k / n),
         center[1] + radius * math.sin(phase0 + s * 2 * math.pi * k / n))
        for k in range(n + 1)
    ]  # fmt: skip


def test_a_fixed_wing_loitering_about_a_waypoint_reaches_it_within_half_a_turn():
    """The mixed-team mission's watch_e: level 1 flies a wing's goto to a 60 m loiter circle about the point,
    never within a 30 m arrive_radius of it; passing it (across the line square to the leg) counts."""
    ex = TaskExecutor(arrive_radius=30.0, pass_radius=120.0)
    entry, centre = (146.0, 51.0, 60.0), (150.0, 120.0, 60.0)
    ex.assign([TaskSpec("watch_e", "orbit_point", route=(entry,), point=centre, radius=70.0, duration=60.0)])
    order, _ = ex.step(0.0, (120.0, 0.0))
    assert order.order == GOTO and order.position == entry
    assert ex.step(1.0, (135.0, 20.0)) == (None, [])  # approaching: not passed
    path = _loiter_path(entry[:2], 60.0, math.pi, clockwise=False)  # on the circle, on the near side
    for k, p in enumerate(path):
        order, _ = ex.step(2.0 + k, p)
        if order is not None:
            break
    assert order is not None and order.order == ORBIT, "never reached the entry point"
    assert k <= len(path) // 2 + 1, f"reached after {k / (len(path) - 1) * 360:.0f} deg of the loiter"


def test_waypoint_passing_random_campaign():
    """Random legs, loiter radii in (arrive_radius, pass_radius), phases and senses: every loiter about the
    waypoint reaches it within half a turn; a straight approach never counts before the vehicle is
    abreast of the waypoint; a vehicle passing farther than pass_radius does not count."""
    rnd = random.Random(11)
    fails = []
    for trial in range(300):
        a = (rnd.uniform(-500, 500), rnd.uniform(-500, 500))
        heading, length = rnd.uniform(-math.pi, math.pi), rnd.uniform(150.0, 800.0)
        w = (a[0] + length * math.cos(heading), a[1] + length * math.sin(heading), 60.0)
        u = (math.cos(heading), math.sin(heading))
        ex = TaskExecutor(arrive_radius=30.0, pass_radius=120.0)
        ex.assign([TaskSpec("g", "goto", route=((a[0], a[1], 60.0), w), point=w)])
        ex.step(0.0, a)  # at the first waypoint: heading for w
        # a straight approach offset sideways by up to 0.9 pass_radius: not reached before abreast of w
        off = rnd.uniform(-0.9, 0.9) * 120.0
        reached_at = None
        for k in range(1, 200):
            along = length * k / 100.0
            p = (a[0] + along * u[0] - off * u[1], a[1] + along * u[1] + off * u[0])
            _, done = ex.step(float(k), p)
            if done:
                reached_at = along
                break
        if reached_at is None or reached_at < length - 30.0 - 1e-6 and abs(off) > 30.0:
            fails.append((trial, "approach", reached_at, length, off))
        # a loiter about w from a random phase
        ex = TaskExecutor(arrive_radius=30.0, pass_radius=120.0)
        ex.assign([TaskSpec("g", "goto", route=((a[0], a[1], 60.0), w), point=w)])
        ex.step(0.0, a)
        r = rnd.uniform(31.0, 119.0)
        path = _loiter_path(w[:2], r, rnd.uniform(-math.pi, math.pi), rnd.random() < 0.5)
        k = next((k for k, p in enumerate(path) if ex.step(1.0 + k, p)[1]), None)
        if k is None or k > len(path) // 2 + 1:
            fails.append((trial, "loiter", k, r))
    assert not fails, fails[:5]
    # passing farther than pass_radius: never
    ex = TaskExecutor(arrive_radius=30.0, pass_radius=120.0)
    ex.assign([TaskSpec("g", "goto", route=((0.0, 0.0, 60.0), (500.0, 0.0, 60.0)), point=(500.0, 0.0, 60.0))])
    ex.step(0.0, (0.0, 0.0))
    assert all(not ex.step(float(k), (float(x), 130.0))[1] for k, x in enumerate(range(0, 1000, 10)))
