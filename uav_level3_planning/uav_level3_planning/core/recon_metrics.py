"""Reference reconnaissance mission: what a run did, measured (pure Python + numpy; no rclpy).

Used by the integration test (tests/integration/test_reference_mission.py) and
by scripts/analyze_recon.py (the demo). Both collect the same :class:`RunRecord`
from what the nodes publish — /sim/ground_truth (where every vehicle and target
really is), /team/plan, /<id>/mission/status, /<id>/fdi/faults, /team/tracks —
with the duck-typed ``add_*`` functions (any object with the message's fields
will do: rclpy messages, or the MCAP reader's decoded ones), then compute:

- :func:`survey_coverage` — the fraction of the district (the union of the
  mission's survey areas, on a grid of ``cell`` m) that came within half the
  sensor swath of a vehicle while it was flying a survey task, over time;
- :func:`localization` — the fused track's error against the true target
  position, at the moment level 3 declared the target localized and after;
- :func:`separation` — the minimum 3-D distance between any two vehicles over
  time (ground truth), and :func:`building_intrusions` — samples of a vehicle
  inside a building box (footprint and below its roof);
- :func:`formation_error` — the orbit about the true target: RMS radius error
  against the planned radius, and the worst gap error against 360°/n;
- :func:`timeline` — plan approvals and their reasons, tasks started and
  completed, faults detected, re-plans, mission completion;
- :func:`evaluate` — the four acceptance criteria of the reference mission
  (coverage, localization, no collision, completion despite the failure),
  each with its value, bound and PASS/FAIL.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uav_level3_planning.core.mission import Mission, ZoneSpec, finite_task_ids, localize_task_id
from uav_team_common.geometry import inside_polygon
from uav_team_common.vocabulary import Fault, PlanState, TaskState

# The interfaces' constants (the core does not import the messages).
PLAN_PROPOSED, PLAN_APPROVED, PLAN_REJECTED, PLAN_EXECUTING, PLAN_COMPLETED, PLAN_ABORTED = tuple(PlanState)
STATUS_PENDING, STATUS_ACTIVE, STATUS_COMPLETED = TaskState.PENDING, TaskState.ACTIVE, TaskState.COMPLETED
FAULT_NAMES = {int(f): f.label for f in Fault if f is not Fault.NONE}


def stamp_s(stamp) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


@dataclass(frozen=True)
class PlanEvent:
    t: float  # s (sim time)
    revision: int
    state: int
    reason: str
    tasks: dict[str, tuple[tuple[str, str], ...]]  # vehicle -> ((task id, type), ...)
    members: dict[str, tuple[str, ...]]  # formation task id -> members
    radius: dict[str, float]  # formation task id -> planned radius (m)
    target: dict[str, str]  # formation task id -> target id


@dataclass(frozen=True)
class StatusEvent:
    t: float
    vehicle: str
    task_id: str
    state: int


@dataclass(frozen=True)
class FaultEvent:
    t: float
    vehicle: str
    fault: str
    active: bool
    replan_requested: bool
    description: str


@dataclass(frozen=True)
class TrackFix:
    t: float
    target: str
    position: tuple[float, float]
    sigma: float  # m, 1-sigma along the worst axis
    sources: int


@dataclass
class RunRecord:
    """Everything the analysis needs from a run, in sim time."""

    vehicles: tuple[str, ...]
    targets: tuple[str, ...]
    truth_t: list[float] = field(default_factory=list)
    truth: list[dict[str, tuple[float, float, float]]] = field(default_factory=list)
    plans: list[PlanEvent] = field(default_factory=list)
    statuses: list[StatusEvent] = field(default_factory=list)
    faults: list[FaultEvent] = field(default_factory=list)
    injected: list[FaultEvent] = field(default_factory=list)  # /sim/faults: the simulator's ground truth
    tracks: list[TrackFix] = field(default_factory=list)

    def positions(self, ids: Sequence[str]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(times (T,), positions (T, len(ids), 3)) of the samples that hold every id."""
        keep = [k for k, s in enumerate(self.truth) if all(i in s for i in ids)]
        t = np.array([self.truth_t[k] for k in keep], dtype=float)
        p = np.array([[self.truth[k][i] for i in ids] for k in keep], dtype=float).reshape(len(keep), len(ids), 3)
        order = np.argsort(t, kind="stable")
        return t[order], p[order]


# ---------------------------------------------------------------------------------------------------------------------
# Collecting (duck-typed: the fields of uav_team_msgs messages)


def add_ground_truth(rec: RunRecord, msg) -> None:
    rec.truth_t.append(stamp_s(msg.header.stamp))
    rec.truth.append({tr.track_id: (tr.position.x, tr.position.y, tr.position.z) for tr in msg.tracks})


def add_plan(rec: RunRecord, msg) -> None:
    tasks, members, radius, target = {}, {}, {}, {}
    for a in msg.assignments:
        tasks[a.vehicle_id] = tuple((t.task_id, t.type) for t in a.tasks)
        for t in a.tasks:
            if t.formation.law:
                members[t.task_id] = tuple(t.formation.members)
                radius[t.task_id] = float(t.radius)
                target[t.task_id] = t.formation.target_id or t.target_id
    rec.plans.append(
        PlanEvent(
            stamp_s(msg.header.stamp), int(msg.revision), int(msg.state), msg.reason, tasks, members, radius, target
        )
    )


def add_status(rec: RunRecord, msg) -> None:
    rec.statuses.append(StatusEvent(stamp_s(msg.header.stamp), msg.vehicle_id, msg.task_id, int(msg.state)))


def add_fault(rec: RunRecord, msg, injected: bool = False) -> None:
    ev = FaultEvent(
        stamp_s(msg.header.stamp), msg.vehicle_id, FAULT_NAMES.get(int(msg.fault), f"fault {msg.fault}"),
        bool(msg.active), bool(msg.replan_requested), msg.description,
    )  # fmt: skip
    (rec.injected if injected else rec.faults).append(ev)


def add_tracks(rec: RunRecord, msg) -> None:
    t = stamp_s(msg.header.stamp)
    for tr in msg.tracks:
        c = np.array(tr.position_covariance, dtype=float).reshape(3, 3)[:2, :2]
        eig = np.linalg.eigvalsh(0.5 * (c + c.T)) if np.all(np.isfinite(c)) else np.array([math.inf])
        sig = float(math.sqrt(eig[-1])) if eig[0] >= 0 and math.isfinite(eig[-1]) else math.inf
        rec.tracks.append(TrackFix(t, tr.track_id, (tr.position.x, tr.position.y), sig, len(tr.sources)))


# ---------------------------------------------------------------------------------------------------------------------
# Geometry


def zone_polygon(z: ZoneSpec, n: int = 48) -> NDArray[np.float64]:
    if z.polygon:
        return np.asarray(z.polygon, dtype=float)
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([z.center[0] + z.radius * np.cos(a), z.center[1] + z.radius * np.sin(a)])


# ---------------------------------------------------------------------------------------------------------------------
# Survey coverage


@dataclass(frozen=True)
class Coverage:
    times: NDArray[np.float64]  # s
    fraction: NDArray[np.float64]  # [0, 1], covered share of the district at each time
    final: float
    cells: NDArray[np.float64]  # (n, 2) cell centres of the district
    covered_at: NDArray[np.float64]  # (n,) first time each cell was seen (inf = never)


def survey_intervals(rec: RunRecord, survey_ids: Iterable[str]) -> dict[str, list[tuple[float, float]]]:
    """Per vehicle, the times it flew a survey task: from its first ACTIVE report of the task to its COMPLETED."""
    ids = set(survey_ids)
    out: dict[str, list[tuple[float, float]]] = {}
    end = max(rec.truth_t) if rec.truth_t else math.inf
    open_: dict[tuple[str, str], float] = {}
    for s in sorted(rec.statuses, key=lambda s: s.t):
        if s.task_id not in ids:
            continue
        key = (s.vehicle, s.task_id)
        if s.state == STATUS_ACTIVE and key not in open_:
            open_[key] = s.t
        elif s.state == STATUS_COMPLETED and key in open_:
            out.setdefault(s.vehicle, []).append((open_.pop(key), s.t))
            open_[key] = math.inf  # closed: a later ACTIVE of the same task does not reopen it
    for (v, _), t0 in open_.items():
        if math.isfinite(t0):
            out.setdefault(v, []).append((t0, end))
    return out


def survey_coverage(rec: RunRecord, mission: Mission, cell: float = 5.0) -> Coverage:
    surveys = [t for t in mission.tasks if t.type == "survey_area"]
    if not surveys:
        raise ValueError(f"mission {mission.id} has no survey_area task")
    polys = [np.asarray(t.area, dtype=float) for t in surveys]
    allp = np.vstack(polys)
    xs = np.arange(allp[:, 0].min() + cell / 2, allp[:, 0].max(), cell)
    ys = np.arange(allp[:, 1].min() + cell / 2, allp[:, 1].max(), cell)
    gx, gy = (a.ravel() for a in np.meshgrid(xs, ys, indexing="ij"))
    inside = np.zeros(gx.shape, dtype=bool)
    for p in polys:
        inside |= inside_polygon(gx, gy, p)
    cells = np.column_stack([gx[inside], gy[inside]])
    half = max(t.sensor_swath for t in surveys) / 2.0
    covered_at = np.full(len(cells), math.inf)
    intervals = survey_intervals(rec, [t.id for t in surveys])
    tt = np.asarray(rec.truth_t, dtype=float)
    for v, spans in intervals.items():
        idx = [k for k, s in enumerate(rec.truth) if v in s and any(a <= tt[k] <= b for a, b in spans)]
        if not idx:
            continue
        t = tt[idx]
        xy = np.array([rec.truth[k][v][:2] for k in idx], dtype=float)
        for c0 in range(0, len(cells), 512):  # chunks keep the distance matrix small
            c = cells[c0 : c0 + 512]
            d2 = (c[:, None, 0] - xy[None, :, 0]) ** 2 + (c[:, None, 1] - xy[None, :, 1]) ** 2
            hit = d2 <= half * half
            first = np.where(hit.any(axis=1), t[np.argmax(hit, axis=1)], math.inf)
            covered_at[c0 : c0 + 512] = np.minimum(covered_at[c0 : c0 + 512], first)
    times = np.array(sorted(set(rec.truth_t)), dtype=float)
    srt = np.sort(covered_at)
    frac = np.searchsorted(srt, times, side="right") / max(len(cells), 1)
    final = float(np.isfinite(covered_at).mean()) if len(cells) else 0.0
    return Coverage(times, frac, final, cells, covered_at)


# ---------------------------------------------------------------------------------------------------------------------
# Localization


@dataclass(frozen=True)
class LocalizationResult:
    target: str
    localized_at: float  # s, when level 3 declared it (the plan revision that completed localize_<target>); NaN
    error_at_localization: float  # m, the fused fix level 3 acted on vs the truth
    times: NDArray[np.float64]  # s, every fused fix
    errors: NDArray[np.float64]  # m
    sigmas: NDArray[np.float64]  # m, the fixes' own 1-sigma
    median_after: float  # m, median error of the fixes from the localization on
    p90_after: float  # m


def _target_track(rec: RunRecord, target: str) -> tuple[NDArray, NDArray]:
    t, p = rec.positions([target])
    return t, p[:, 0, :2]


def localization(rec: RunRecord, target: str) -> LocalizationResult:
    tt, tp = _target_track(rec, target)
    fixes = [f for f in rec.tracks if f.target == target]
    nan = math.nan
    if not fixes or tt.size == 0:
        e = np.zeros(0)
        return LocalizationResult(target, nan, nan, e, e, e, nan, nan)
    ft = np.array([f.t for f in fixes])
    fp = np.array([f.position for f in fixes])
    truth = np.column_stack([np.interp(ft, tt, tp[:, 0]), np.interp(ft, tt, tp[:, 1])])
    err = np.hypot(*(fp - truth).T)
    sig = np.array([f.sigma for f in fixes])
    when = nan
    lid = localize_task_id(target)
    for p in sorted(rec.plans, key=lambda p: p.t):
        if "localized" in p.reason and p.reason.startswith(target + " "):
            when = p.t
            break
    if math.isnan(when):
        # no such re-plan (e.g. a mission without localization): the first fix that the plan no longer searches on
        done = [p.t for p in rec.plans if not any(lid == tid for ts in p.tasks.values() for tid, _ in ts)]
        when = min(done) if done else nan
    at = nan
    after = err
    if not math.isnan(when):
        before = np.nonzero(ft <= when + 1e-6)[0]
        at = float(err[before[-1]]) if before.size else nan
        after = err[ft >= when - 1e-6]
    med = float(np.median(after)) if after.size else nan
    p90 = float(np.percentile(after, 90)) if after.size else nan
    return LocalizationResult(target, when, at, ft, err, sig, med, p90)


# ---------------------------------------------------------------------------------------------------------------------
# Safety


@dataclass(frozen=True)
class Separation:
    times: NDArray[np.float64]
    minimum: NDArray[np.float64]  # m, smallest pairwise 3-D distance at each time
    min_distance: float
    min_time: float
    min_pair: tuple[str, str]


def separation(rec: RunRecord) -> Separation:
    ids = list(rec.vehicles)
    t, p = rec.positions(ids)
    if t.size == 0 or len(ids) < 2:
        return Separation(t, np.zeros(0), math.inf, math.nan, ("", ""))
    iu = np.triu_indices(len(ids), 1)
    d = np.linalg.norm(p[:, :, None, :] - p[:, None, :, :], axis=3)[:, iu[0], iu[1]]
    m = d.min(axis=1)
    k = int(np.argmin(m))
    j = int(np.argmin(d[k]))
    return Separation(t, m, float(m[k]), float(t[k]), (ids[iu[0][j]], ids[iu[1][j]]))


@dataclass(frozen=True)
class Intrusion:
    vehicle: str
    zone: str
    t: float
    position: tuple[float, float, float]


def building_intrusions(rec: RunRecord, zones: Sequence[ZoneSpec]) -> list[Intrusion]:
    """Every (vehicle, building) pair's first sample inside the box: footprint and floor <= z < ceiling."""
    out = []
    for z in (z for z in zones if z.kind == "building"):
        poly = zone_polygon(z)
        for v in rec.vehicles:
            t, p = rec.positions([v])
            if t.size == 0:
                continue
            q = p[:, 0, :]
            hit = inside_polygon(q[:, 0], q[:, 1], poly) & (q[:, 2] >= z.floor) & (q[:, 2] < z.ceiling)
            if hit.any():
                k = int(np.argmax(hit))
                out.append(Intrusion(v, z.id, float(t[k]), tuple(float(c) for c in q[k])))
    return out


# ---------------------------------------------------------------------------------------------------------------------
# Formation


@dataclass(frozen=True)
class FormationError:
    times: NDArray[np.float64]
    radius_rms_error: NDArray[np.float64]  # m, RMS of (distance to the true target - planned radius) over members
    gap_error_deg: NDArray[np.float64]  # deg, worst |gap - 360/n| (NaN with one member)
    members: list[tuple[str, ...]]  # the members in force at each time


def _plan_in_force(plans: Sequence[PlanEvent], t: float) -> PlanEvent | None:
    cur = None
    for p in plans:
        if p.t > t:
            break
        if p.state in (PLAN_APPROVED, PLAN_EXECUTING, PLAN_COMPLETED):
            cur = p
    return cur


def formation_error(rec: RunRecord, task_id: str) -> FormationError:
    """The bearing-only orbit of `task_id` about its (true) target, while the plan in force flies it (not searching)."""
    plans = sorted(rec.plans, key=lambda p: p.t)
    times, rms, gap, mem = [], [], [], []
    for k, t in enumerate(rec.truth_t):
        p = _plan_in_force(plans, t)
        if p is None or task_id not in p.members:
            continue
        members = [v for v in p.members[task_id] if any(tid == task_id for tid, _ in p.tasks.get(v, ())[:1])]
        target = p.target.get(task_id, "")
        s = rec.truth[k]
        if not members or target not in s or not all(v in s for v in members):
            continue
        c = np.array(s[target][:2])
        q = np.array([s[v][:2] for v in members]) - c
        r = np.hypot(q[:, 0], q[:, 1])
        times.append(t)
        rms.append(float(np.sqrt(np.mean((r - p.radius[task_id]) ** 2))))
        if len(members) >= 2:
            a = np.sort(np.arctan2(q[:, 1], q[:, 0]))
            g = np.degrees(np.diff(np.append(a, a[0] + 2 * math.pi)))
            gap.append(float(np.max(np.abs(g - 360.0 / len(members)))))
        else:
            gap.append(math.nan)
        mem.append(tuple(members))
    return FormationError(np.array(times), np.array(rms), np.array(gap), mem)


# ---------------------------------------------------------------------------------------------------------------------
# Events


@dataclass(frozen=True)
class Event:
    t: float
    kind: str  # plan_approved (the first), replan_approved, mission_complete, task_started, task_completed,
    #            fault_injected, fault_detected, fault_cleared
    text: str


_PLAN_KIND = {PLAN_PROPOSED: "plan_proposed", PLAN_APPROVED: "plan_approved", PLAN_REJECTED: "plan_rejected",
              PLAN_EXECUTING: "plan_executing", PLAN_COMPLETED: "mission_complete", PLAN_ABORTED: "plan_aborted"}  # fmt: skip


def timeline(rec: RunRecord) -> list[Event]:
    ev: list[Event] = []
    seen: set[tuple[int, int]] = set()
    for p in rec.plans:
        if (p.revision, p.state) in seen:
            continue
        seen.add((p.revision, p.state))
        if p.state == PLAN_APPROVED:
            tasks = "; ".join(f"{v}: {'+'.join(t for t, _ in ts) or '-'}" for v, ts in sorted(p.tasks.items()))
            kind = "replan_approved" if any(e.kind == "plan_approved" for e in ev) else "plan_approved"
            ev.append(Event(p.t, kind, f"r{p.revision} approved ({p.reason}): {tasks}"))
        elif p.state != PLAN_PROPOSED:
            ev.append(Event(p.t, _PLAN_KIND.get(p.state, "plan"), f"r{p.revision}: {_PLAN_KIND.get(p.state)}"))
    current: dict[str, str] = {}
    done: set[tuple[str, str]] = set()
    for s in sorted(rec.statuses, key=lambda s: s.t):
        if s.state == STATUS_ACTIVE and s.task_id and current.get(s.vehicle) != s.task_id:
            current[s.vehicle] = s.task_id
            ev.append(Event(s.t, "task_started", f"{s.vehicle} started {s.task_id}"))
        elif s.state == STATUS_COMPLETED and s.task_id and (s.vehicle, s.task_id) not in done:
            done.add((s.vehicle, s.task_id))
            ev.append(Event(s.t, "task_completed", f"{s.vehicle} completed {s.task_id}"))
    for f in rec.injected:
        if f.active:
            ev.append(Event(f.t, "fault_injected", f"simulator: {f.fault} on {f.vehicle}"))
    for f in rec.faults:
        kind = "fault_detected" if f.active else "fault_cleared"
        ev.append(
            Event(f.t, kind, f"FDI {f.vehicle}: {f.fault} {'detected' if f.active else 'cleared'} ({f.description})")
        )
    return sorted(ev, key=lambda e: e.t)


@dataclass(frozen=True)
class Replan:
    vehicle: str
    fault: str
    detected: float  # s, FaultReport stamp
    approved: float  # s, the re-plan's approval (NaN if none)
    revision: int
    lost_tasks: tuple[str, ...]  # the lost vehicle's tasks before the fault
    reassigned: dict[str, tuple[str, ...]]  # task -> vehicles holding it after the re-plan
    latency: float  # s


def replans(rec: RunRecord) -> list[Replan]:
    """Each FDI report that requested a re-plan of a vehicle still in the plan, with the approved re-plan that
    answered it (a report about a vehicle the plan in force already leaves without tasks needs none)."""
    plans = sorted((p for p in rec.plans if p.state == PLAN_APPROVED), key=lambda p: p.t)
    out = []
    for f in sorted(rec.faults, key=lambda f: f.t):
        if not (f.active and f.replan_requested):
            continue
        answer = f"{f.fault} {f.vehicle}"
        # the plan in force when the report came (a re-plan stamped in the same clock tick is its answer, not it)
        before = [p for p in plans if p.t < f.t - 1e-9 or (p.t <= f.t + 1e-9 and answer not in p.reason)]
        if before and not before[-1].tasks.get(f.vehicle):
            continue  # already out of the plan
        after = [p for p in plans if answer in p.reason and p.t >= f.t - 1e-9]
        lost = tuple(t for t, _ in before[-1].tasks.get(f.vehicle, ())) if before else ()
        if not after:
            out.append(Replan(f.vehicle, f.fault, f.t, math.nan, -1, lost, {}, math.nan))
            continue
        p = after[0]
        holders = {tid: tuple(v for v, ts in p.tasks.items() if any(x == tid for x, _ in ts)) for tid in lost}
        out.append(Replan(f.vehicle, f.fault, f.t, p.t, p.revision, lost, holders, p.t - f.t))
    return out


def mission_completed_at(rec: RunRecord) -> float:
    done = [p.t for p in rec.plans if p.state == PLAN_COMPLETED]
    return min(done) if done else math.nan


# ---------------------------------------------------------------------------------------------------------------------
# Acceptance


@dataclass(frozen=True)
class Criterion:
    name: str
    value: float
    bound: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class Evaluation:
    criteria: tuple[Criterion, ...]
    coverage: Coverage
    localization: LocalizationResult
    separation: Separation
    intrusions: tuple[Intrusion, ...]
    replans: tuple[Replan, ...]
    completed_at: float
    events: tuple[Event, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.criteria)


def evaluate(
    rec: RunRecord,
    mission: Mission,
    *,
    min_coverage: float = 0.90,
    max_localization_error: float = 10.0,
    safety_distance: float = 10.0,
    cell: float = 5.0,
) -> Evaluation:
    """The reference mission's acceptance: coverage, localization, no collision, completion despite the failure."""
    cov = survey_coverage(rec, mission, cell)
    targets = [t.target for t in mission.tasks if t.type == "track_target"]
    loc = localization(rec, targets[0]) if targets else localization(rec, "")
    sep = separation(rec)
    intr = tuple(building_intrusions(rec, mission.zones))
    rp = tuple(replans(rec))
    done_at = mission_completed_at(rec)
    finite = finite_task_ids(mission)
    completed = {s.task_id for s in rec.statuses if s.state == STATUS_COMPLETED}
    completed |= {localize_task_id(loc.target)} if math.isfinite(loc.localized_at) else set()
    failed = sorted({f.vehicle for f in rec.faults if f.active and f.replan_requested})
    lost_ok = all(math.isfinite(r.latency) and all(v and r.vehicle not in v for v in r.reassigned.values()) for r in rp)
    crit = (
        Criterion(
            "survey coverage", cov.final, f">= {min_coverage:.0%}", cov.final >= min_coverage,
            f"{cov.final:.1%} of {len(cov.cells)} cells of {cell:g} m seen within half the swath",
        ),
        Criterion(
            "target localized", loc.error_at_localization, f"<= {max_localization_error:g} m",
            # The acceptance is the fix level 3 acted on; the tracking error afterwards (a moving target, bearings
            # mostly from the orbiting vehicles) is reported, not judged.
            math.isfinite(loc.error_at_localization) and loc.error_at_localization <= max_localization_error,
            f"fused fix error {loc.error_at_localization:.1f} m when level 3 declared {loc.target} localized at "
            f"t = {loc.localized_at:.1f} s; tracking error afterwards (information) median {loc.median_after:.1f} m, "
            f"90 % {loc.p90_after:.1f} m",
        ),
        Criterion(
            "no collision", sep.min_distance, f"> {safety_distance:g} m, no building entered",
            sep.min_distance > safety_distance and not intr,
            f"min separation {sep.min_distance:.1f} m ({sep.min_pair[0]}-{sep.min_pair[1]} at t = {sep.min_time:.1f} s);"
            f" {len(intr)} building intrusion(s)" + "".join(f"; {i.vehicle} in {i.zone} at {i.t:.1f} s" for i in intr),
        ),
        Criterion(
            "mission completes despite the failure", done_at, "completed, after a re-plan for every lost vehicle",
            math.isfinite(done_at) and bool(rp) and lost_ok and set(finite) <= completed,
            f"failed: {', '.join(failed) or 'none'}; re-plans: "
            + ("; ".join(f"{r.fault} {r.vehicle} at {r.detected:.1f} s -> r{r.revision} after {r.latency:.2f} s"
                         for r in rp) or "none")
            + f"; mission complete at t = {done_at:.1f} s; finite tasks done: "
            + ", ".join(f"{t}{'' if t in completed else ' (NOT DONE)'}" for t in finite),
        ),
    )  # fmt: skip
    return Evaluation(crit, cov, loc, sep, intr, rp, done_at, tuple(timeline(rec)))


__all__ = [
    "Coverage",
    "Criterion",
    "Evaluation",
    "Event",
    "FormationError",
    "Intrusion",
    "LocalizationResult",
    "PlanEvent",
    "Replan",
    "RunRecord",
    "Separation",
    "StatusEvent",
    "TrackFix",
    "add_fault",
    "add_ground_truth",
    "add_plan",
    "add_status",
    "add_tracks",
    "building_intrusions",
    "evaluate",
    "formation_error",
    "inside_polygon",
    "localization",
    "mission_completed_at",
    "replans",
    "separation",
    "survey_coverage",
    "survey_intervals",
    "timeline",
    "zone_polygon",
]
