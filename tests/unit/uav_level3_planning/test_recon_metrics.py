"""Reference-mission metrics (core/recon_metrics.py) on synthetic runs whose answers are known."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from uav_level3_planning.core import recon_metrics as rm
from uav_level3_planning.core.mission import Mission, TaskRequest, ZoneSpec

SQUARE = ((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0))


def _mission(**kw) -> Mission:
    tasks = kw.pop("tasks", (TaskRequest("s1", "survey_area", area=SQUARE, altitude=50.0, lane_spacing=20.0),))
    return Mission("m", "m.yaml", "", ("a", "b"), (), tuple(tasks), zones=tuple(kw.pop("zones", ())))


def _record(paths: dict[str, np.ndarray], times: np.ndarray) -> rm.RunRecord:
    rec = rm.RunRecord(tuple(v for v in paths if v != "t1"), ("t1",) if "t1" in paths else ())
    for k, t in enumerate(times):
        rec.truth_t.append(float(t))
        rec.truth.append({v: tuple(float(c) for c in p[k]) for v, p in paths.items()})
    return rec


def _lanes(spacing: float, n_per_lane: int = 200) -> np.ndarray:
    pts = []
    for i, y in enumerate(np.arange(spacing / 2, 100.0, spacing)):
        xs = np.linspace(0.0, 100.0, n_per_lane)
        pts += [(x, y, 50.0) for x in (xs if i % 2 == 0 else xs[::-1])]
    return np.array(pts)


def test_a_lawnmower_with_lanes_one_swath_apart_covers_the_area_and_half_the_lanes_half_of_it():
    lanes = _lanes(20.0)
    t = np.arange(len(lanes), dtype=float) * 0.1
    rec = _record({"a": lanes, "b": np.tile([500.0, 500.0, 50.0], (len(t), 1))}, t)
    rec.statuses += [
        rm.StatusEvent(0.0, "a", "s1", rm.STATUS_ACTIVE),
        rm.StatusEvent(t[-1], "a", "s1", rm.STATUS_COMPLETED),
    ]
    cov = rm.survey_coverage(rec, _mission(), cell=2.0)
    assert cov.final == pytest.approx(1.0)
    assert np.all(np.diff(cov.fraction) >= 0) and cov.fraction[0] < 0.05
    # the same flight, but only the first half of it counted as surveying: about half the area
    rec.statuses[1] = rm.StatusEvent(t[len(t) // 2], "a", "s1", rm.STATUS_COMPLETED)
    assert rm.survey_coverage(rec, _mission(), cell=2.0).final == pytest.approx(0.5, abs=0.05)


def test_coverage_counts_only_vehicles_flying_a_survey():
    lanes = _lanes(20.0)
    t = np.arange(len(lanes), dtype=float)
    rec = _record({"a": lanes, "b": lanes}, t)  # b flies the same lanes, but on no survey task
    assert rm.survey_coverage(rec, _mission(), cell=2.0).final == 0.0
    rec.statuses.append(rm.StatusEvent(0.0, "b", "s1", rm.STATUS_ACTIVE))  # never completed: counts to the end
    assert rm.survey_coverage(rec, _mission(), cell=2.0).final == pytest.approx(1.0)


def test_lanes_wider_apart_than_the_swath_leave_gaps():
    lanes = _lanes(40.0)  # lanes at y = 20 and 60 m, swath = lane_spacing 20 m: 2 x 20 m of the 100 m seen
    t = np.arange(len(lanes), dtype=float)
    rec = _record({"a": lanes, "b": lanes + 1000.0}, t)
    rec.statuses.append(rm.StatusEvent(0.0, "a", "s1", rm.STATUS_ACTIVE))
    assert rm.survey_coverage(rec, _mission(), cell=2.0).final == pytest.approx(0.4, abs=0.03)


def test_separation_minimum_pair_and_time():
    t = np.arange(0.0, 10.0, 0.5)
    a = np.column_stack([t * 10, np.zeros_like(t), np.full_like(t, 50.0)])
    b = np.column_stack([100 - t * 10, np.full_like(t, 6.0), np.full_like(t, 50.0)])
    c = np.tile([0.0, 500.0, 50.0], (len(t), 1))
    sep = rm.separation(_record({"a": a, "b": b, "c": c}, t))
    assert sep.min_distance == pytest.approx(6.0) and sep.min_time == pytest.approx(5.0)
    assert sep.min_pair == ("a", "b")


def test_a_vehicle_below_a_roof_inside_the_footprint_is_an_intrusion_above_it_is_not():
    box = ZoneSpec("b1", "building", ((40.0, 40.0), (60.0, 40.0), (60.0, 60.0), (40.0, 60.0)), ceiling=30.0)
    t = np.arange(0.0, 10.0, 1.0)
    over = np.column_stack([t * 10 + 5, np.full_like(t, 50.0), np.full_like(t, 35.0)])  # x = 45 m at t = 4 s
    rec = _record({"a": over, "b": over - [0.0, 0.0, 10.0]}, t)
    out = rm.building_intrusions(rec, [box])
    assert [(i.vehicle, i.zone, i.t) for i in out] == [("b", "b1", 4.0)]
    assert rm.building_intrusions(rec, [ZoneSpec("h", "hazard", (), (50.0, 50.0), 30.0)]) == []


def _fix(t, target, xy, sigma=1.0, n=3):
    c = [sigma**2, 0.0, 0.0, 0.0, sigma**2, 0.0, 0.0, 0.0, 0.0]
    tr = NS(track_id=target, position=NS(x=xy[0], y=xy[1], z=0.0), position_covariance=c, sources=["a"] * n)
    return NS(header=NS(stamp=NS(sec=int(t), nanosec=int(round((t % 1) * 1e9)))), tracks=[tr])


def test_localization_error_against_the_moving_truth_at_and_after_the_declaration():
    t = np.arange(0.0, 60.0, 0.1)
    target = np.column_stack([-100 + 0.8 * t, np.full_like(t, -250.0), np.zeros_like(t)])
    rec = _record({"t1": target, "a": target + [0, 100, 100]}, t)
    for k in range(1, 60):  # fixes 3 m north of the truth, the first ten 30 m off
        off = 30.0 if k <= 10 else 3.0
        rm.add_tracks(rec, _fix(float(k), "t1", (-100 + 0.8 * k, -250.0 + off), sigma=2.0))
    rec.plans.append(rm.PlanEvent(20.0, 2, rm.PLAN_APPROVED, "t1 localized at (-84, -247) m", {}, {}, {}, {}))
    loc = rm.localization(rec, "t1")
    assert loc.localized_at == 20.0
    assert loc.error_at_localization == pytest.approx(3.0, abs=1e-6)
    assert loc.median_after == pytest.approx(3.0, abs=1e-6) and loc.p90_after == pytest.approx(3.0, abs=1e-6)
    assert loc.errors[:10] == pytest.approx([30.0] * 10) and loc.sigmas[0] == pytest.approx(2.0)


def _plan(t, rev, state, reason, tasks, members=None):
    members = members or {}
    return rm.PlanEvent(t, rev, state, reason, tasks, members, {k: 100.0 for k in members}, {k: "t1" for k in members})


def test_replan_latency_and_reassignment_and_the_timeline():
    rec = rm.RunRecord(("a", "b"), ())
    rec.plans += [
        _plan(1.0, 1, rm.PLAN_APPROVED, "initial", {"a": (("w", "orbit_point"),), "b": (("s", "survey_area"),)}),
        _plan(50.4, 2, rm.PLAN_APPROVED, "engine_out a", {"a": (), "b": (("s", "survey_area"), ("w", "orbit_point"))}),
        _plan(90.0, 2, rm.PLAN_COMPLETED, "engine_out a", {"a": (), "b": ()}),
    ]
    rec.faults.append(rm.FaultEvent(50.0, "a", "engine_out", True, True, "energy residual"))
    rec.injected.append(rm.FaultEvent(49.0, "a", "engine_out", True, False, ""))
    rec.statuses += [
        rm.StatusEvent(2.0, "b", "s", rm.STATUS_ACTIVE),
        rm.StatusEvent(60.0, "b", "s", rm.STATUS_COMPLETED),
    ]
    rec.faults.append(rm.FaultEvent(55.0, "a", "engine_out", True, True, "again"))  # already out: no re-plan due
    (r,) = rm.replans(rec)
    assert r.latency == pytest.approx(0.4) and r.revision == 2 and r.lost_tasks == ("w",)
    assert r.reassigned == {"w": ("b",)}
    kinds = [e.kind for e in rm.timeline(rec)]
    assert kinds == [
        "plan_approved", "task_started", "fault_injected", "fault_detected", "replan_approved", "fault_detected",
        "task_completed", "mission_complete",
    ]  # fmt: skip
    assert rm.mission_completed_at(rec) == 90.0


def test_a_fault_without_an_answering_replan_has_no_latency():
    rec = rm.RunRecord(("a",), ())
    rec.plans.append(_plan(1.0, 1, rm.PLAN_APPROVED, "initial", {"a": (("w", "orbit_point"),)}))
    rec.faults.append(rm.FaultEvent(5.0, "a", "engine_out", True, True, ""))
    (r,) = rm.replans(rec)
    assert math.isnan(r.latency) and r.revision == -1


def test_formation_error_of_two_members_evenly_on_the_planned_circle_is_zero_and_counts_who_flies_it():
    t = np.arange(0.0, 20.0, 1.0)
    ang = 0.15 * t
    c = np.column_stack([0.5 * t, np.zeros_like(t), np.zeros_like(t)])
    a = c + np.column_stack([100 * np.cos(ang), 100 * np.sin(ang), np.full_like(t, 100.0)])
    b = c + np.column_stack([100 * np.cos(ang + math.pi), 100 * np.sin(ang + math.pi), np.full_like(t, 100.0)])
    rec = _record({"t1": c, "a": a, "b": b}, t)
    tasks = {"a": (("trk", "track_target"),), "b": (("trk", "track_target"),)}
    rec.plans.append(_plan(0.0, 1, rm.PLAN_APPROVED, "initial", tasks, {"trk": ("a", "b")}))
    fe = rm.formation_error(rec, "trk")
    assert fe.times.size == t.size and np.allclose(fe.radius_rms_error, 0, atol=1e-9)
    assert np.allclose(fe.gap_error_deg, 0, atol=1e-6)
    # while they still search (localize first), the orbit is not measured
    rec.plans[0] = _plan(0.0, 1, rm.PLAN_APPROVED, "initial",
                         {v: (("localize_t1", "localize"), ("trk", "track_target")) for v in "ab"}, {"trk": ("a", "b")})  # fmt: skip
    assert rm.formation_error(rec, "trk").times.size == 0


def test_constants_mirror_the_messages():
    msg = pytest.importorskip("uav_team_msgs.msg")
    assert (rm.PLAN_APPROVED, rm.PLAN_COMPLETED, rm.PLAN_PROPOSED) == (
        msg.TeamPlan.STATE_APPROVED, msg.TeamPlan.STATE_COMPLETED, msg.TeamPlan.STATE_PROPOSED,
    )  # fmt: skip
    assert (rm.STATUS_ACTIVE, rm.STATUS_COMPLETED) == (msg.TaskStatus.STATE_ACTIVE, msg.TaskStatus.STATE_COMPLETED)
    assert rm.FAULT_NAMES[msg.FaultReport.FAULT_ENGINE_OUT] == "engine_out"


def test_a_replan_stamped_in_the_same_clock_tick_as_the_fault_report_answers_it():
    rec = rm.RunRecord(("a", "b"), ())
    rec.plans += [
        _plan(1.0, 1, rm.PLAN_APPROVED, "initial", {"a": (("w", "orbit_point"),), "b": ()}),
        _plan(50.0, 2, rm.PLAN_APPROVED, "engine_out a", {"a": (), "b": (("w", "orbit_point"),)}),
    ]
    rec.faults.append(rm.FaultEvent(50.0, "a", "engine_out", True, True, ""))
    (r,) = rm.replans(rec)
    assert r.latency == 0.0 and r.lost_tasks == ("w",) and r.reassigned == {"w": ("b",)}
