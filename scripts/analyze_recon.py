#!/usr/bin/env python3
"""Offline analysis of a reference reconnaissance run (issue 6, `scripts/demo.sh`).

Reads the run's MCAP recording (``run.mcap``, written by the recorder that
``scripts/start_team.sh --mcap`` starts: /team/plan, /team/tracks,
/<id>/mission/status, /<id>/fdi/faults, /sim/faults, /sim/ground_truth), the
scenario and the mission, measures the run with
``uav_level3_planning.core.recon_metrics`` and writes into the run directory:

* ``plan.md`` / ``plan.json`` — every approved plan revision: why it exists and
  each vehicle's tasks with their routes (length, planned duration);
* ``timeline.md`` / ``timeline.json`` — plan approved, tasks started and
  completed, fault injected and detected, re-plan, localization, mission complete;
* ``tracks.png`` — the vehicles' tracks over the map (district, buildings,
  hazard and no-fly zones, the target's true path and the fused fixes, where
  the engine failed); ``coverage.png`` — coverage of the district over time;
  ``formation.png`` — the orbit about the target: radius and gap errors;
  ``separation.png`` — the minimum inter-vehicle distance over time;
* ``summary.md`` / ``summary.json`` — PASS / FAIL of the four acceptance
  criteria: survey coverage >= 90 %, target localized within 10 m, no
  collision (separation above the safety distance, no vehicle in a building),
  mission completed despite the failure.

Usage (as ``scripts/demo.sh`` calls it)::

    python scripts/analyze_recon.py --run-dir results/<run> \\
        --scenario uav_sim_bridge/scenarios/recon5.yaml --mission uav_level3_planning/missions/recon5.yaml

Exit code 0 when the analysis ran (whatever the verdict; ``--strict``: 1 on FAIL),
2 with a one-line message when an input is missing or malformed.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

_REPO_ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("uav_level3_planning", "uav_level2_formation", "uav_sim_bridge", "uav_team_msgs"):
    if str(_REPO_ROOT / _pkg) not in sys.path:
        sys.path.append(str(_REPO_ROOT / _pkg))

from uav_level3_planning.core import recon_metrics as rm  # noqa: E402
from uav_level3_planning.core.mission import ConfigError, Mission, load_mission  # noqa: E402
from uav_level3_planning.core.planner import path_length  # noqa: E402
from uav_sim_bridge.scenario import Scenario, load_scenario  # noqa: E402


def read_mcap(path: Path, scenario: Scenario) -> tuple[rm.RunRecord, list[dict[str, Any]]]:
    """The run record, and every approved plan revision with its routes (for plan.md / plan.json)."""
    from mcap_ros2.reader import read_ros2_messages

    rec = rm.RunRecord(tuple(scenario.vehicle_ids()), tuple(t.id for t in scenario.targets))
    plans: dict[int, dict[str, Any]] = {}
    for m in read_ros2_messages(str(path)):
        topic, msg = m.channel.topic, m.ros_msg
        if topic == "/sim/ground_truth":
            rm.add_ground_truth(rec, msg)
        elif topic == "/team/plan":
            rm.add_plan(rec, msg)
            if msg.state in (rm.PLAN_APPROVED, rm.PLAN_EXECUTING) and msg.revision not in plans:
                plans[msg.revision] = plan_dict(msg)
        elif topic == "/team/tracks":
            rm.add_tracks(rec, msg)
        elif topic.endswith("/mission/status"):
            rm.add_status(rec, msg)
        elif topic.endswith("/fdi/faults"):
            rm.add_fault(rec, msg)
        elif topic == "/sim/faults":
            rm.add_fault(rec, msg, injected=True)
    return rec, [plans[k] for k in sorted(plans)]


def plan_dict(msg) -> dict[str, Any]:
    out = {"revision": int(msg.revision), "t": rm.stamp_s(msg.header.stamp), "reason": msg.reason,
           "total_cost_s": float(msg.total_cost), "assignments": {}}  # fmt: skip
    for a in msg.assignments:
        tasks = []
        for t in a.tasks:
            route = [(round(p.x, 1), round(p.y, 1)) for p in t.route]
            length = path_length(route)
            d = {"task": t.task_id, "type": t.type, "route": route, "route_length_m": round(length, 1),
                 "speed_mps": float(t.speed) if math.isfinite(t.speed) else None,
                 "altitude_m": float(t.altitude) if math.isfinite(t.altitude) else None}  # fmt: skip
            if d["speed_mps"]:
                d["route_time_s"] = round(length / d["speed_mps"], 1)
            if t.formation.law:
                d["formation"] = {"law": t.formation.law, "members": list(t.formation.members),
                                  "target": t.formation.target_id, "radius_m": float(t.radius),
                                  "center": [round(t.formation.center.x, 1), round(t.formation.center.y, 1)]}  # fmt: skip
            tasks.append(d)
        out["assignments"][a.vehicle_id] = tasks
    return out


def plan_markdown(plans: list[dict[str, Any]], mission: Mission) -> str:
    lines = [f"# Plans of mission {mission.id}", "", mission.description, ""]
    for p in plans:
        lines += [f"## Revision {p['revision']} — approved at t = {p['t']:.1f} s ({p['reason']})", "",
                  "| vehicle | model | task | type | route (m) | planned time (s) | detail |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for v, tasks in p["assignments"].items():
            model = mission.info(v).model
            if not tasks:
                lines.append(f"| {v} | {model} | — | | | | no task (lost, or nothing to do) |")
            for d in tasks:
                detail = ""
                if "formation" in d:
                    f = d["formation"]
                    detail = (f"{f['law']} about {f['target']} ({f['center'][0]:.0f}, {f['center'][1]:.0f}), "
                              f"R = {f['radius_m']:.0f} m, members {', '.join(f['members'])}")  # fmt: skip
                lines.append(
                    f"| {v} | {model} | {d['task']} | {d['type']} | {d['route_length_m']:.0f} | "
                    f"{d.get('route_time_s', '')} | {detail} |"
                )
        lines.append("")
    return "\n".join(lines)


def timeline_markdown(ev: Sequence[rm.Event]) -> str:
    lines = ["# Timeline (simulated time)", "", "| t (s) | event | detail |", "|---:|---|---|"]
    lines += [f"| {e.t:.1f} | {e.kind} | {e.text} |" for e in ev]
    return "\n".join(lines) + "\n"


def _figure(w: float = 8.0, h: float = 6.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def plot_tracks(path: Path, rec: rm.RunRecord, mission: Mission, ev: rm.Evaluation) -> None:
    from matplotlib.patches import Polygon

    fig = _figure(8.5, 8.0)
    ax = fig.add_subplot(111)
    for t in mission.tasks:
        if t.type == "survey_area":
            ax.add_patch(Polygon(t.area, closed=True, fill=True, fc="#e8f0ff", ec="#5577aa", lw=1.0, ls="--"))
            cx, cy = np.mean(np.asarray(t.area), axis=0)
            ax.text(cx, cy, t.id, ha="center", va="center", fontsize=7, color="#5577aa")
        if t.type == "orbit_point" and t.point is not None:
            ax.plot(*t.point, marker="*", ms=12, color="purple")
            ax.text(t.point[0] + 8, t.point[1] + 8, t.id, fontsize=7, color="purple")
    style = {"building": ("#888888", "#444444"), "no_fly": ("#ffcccc", "#cc0000"), "hazard": ("#ffe9b3", "#cc8800")}
    for z in mission.zones:
        fc, ec = style.get(z.kind, ("#dddddd", "#333333"))
        ax.add_patch(Polygon(rm.zone_polygon(z), closed=True, fc=fc, ec=ec, alpha=0.8, lw=1.0))
        c = np.mean(rm.zone_polygon(z), axis=0)
        label = f"{z.id}\n{z.ceiling:.0f} m" if z.kind == "building" else f"{z.id} ({z.kind})"
        ax.text(c[0], c[1], label, ha="center", va="center", fontsize=6)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:brown", "tab:pink", "tab:olive"]
    for k, v in enumerate(rec.vehicles):
        t, p = rec.positions([v])
        if t.size:
            q = p[:, 0]
            ax.plot(q[:, 0], q[:, 1], lw=0.9, color=colors[k % len(colors)], label=f"{v} ({mission.info(v).model})")
            ax.plot(q[0, 0], q[0, 1], "o", ms=4, color=colors[k % len(colors)])
    for f in rec.injected:
        if not f.active:
            continue
        t, p = rec.positions([f.vehicle])
        if t.size:
            k = int(np.searchsorted(t, f.t).clip(0, t.size - 1))
            ax.plot(p[k, 0, 0], p[k, 0, 1], "X", ms=11, color="black", label=f"{f.fault} {f.vehicle} (t={f.t:.0f} s)")
    for tid in rec.targets:
        t, p = rec.positions([tid])
        if t.size:
            ax.plot(p[:, 0, 0], p[:, 0, 1], color="black", lw=2.0, label=f"target {tid} (truth)")
        fx = np.array([f.position for f in rec.tracks if f.target == tid])
        if fx.size:
            ax.plot(fx[:, 0], fx[:, 1], ".", ms=2, color="magenta", label=f"{tid} fused fixes")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{mission.id}: tracks over the map")
    ax.legend(fontsize=6, loc="lower right")
    ax.grid(alpha=0.3)
    fig.savefig(path)


def plot_series(path: Path, x, ys: list[tuple[Any, str]], ylabel: str, title: str, hline=None, events=()) -> None:
    fig = _figure(8.0, 3.6)
    ax = fig.add_subplot(111)
    for y, label in ys:
        ax.plot(x if not isinstance(y, tuple) else y[0], y if not isinstance(y, tuple) else y[1], label=label, lw=1.0)
    if hline is not None:
        ax.axhline(hline[0], color="red", ls="--", lw=0.8, label=hline[1])
    for t, label in events:
        ax.axvline(t, color="gray", ls=":", lw=0.8)
        ax.text(t, ax.get_ylim()[1], label, fontsize=6, rotation=90, va="top", ha="right")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def summary_dict(ev: rm.Evaluation, rec: rm.RunRecord, fe: rm.FormationError, safety: float) -> dict[str, Any]:
    def num(x: float) -> float | None:
        return float(x) if x is not None and math.isfinite(x) else None

    return {
        "verdict": "PASS" if ev.passed else "FAIL",
        "criteria": [
            {"name": c.name, "value": num(c.value), "bound": c.bound, "pass": c.passed, "detail": c.detail}
            for c in ev.criteria
        ],
        "coverage": ev.coverage.final,
        "localization": {
            "target": ev.localization.target,
            "localized_at_s": num(ev.localization.localized_at),
            "error_at_localization_m": num(ev.localization.error_at_localization),
            "median_error_after_m": num(ev.localization.median_after),
            "p90_error_after_m": num(ev.localization.p90_after),
        },  # fmt: skip
        "separation": {
            "min_m": num(ev.separation.min_distance),
            "pair": list(ev.separation.min_pair),
            "t_s": num(ev.separation.min_time),
            "safety_distance_m": safety,
        },  # fmt: skip
        "building_intrusions": [vars(i) for i in ev.intrusions],
        "replans": [
            {
                "vehicle": r.vehicle,
                "fault": r.fault,
                "detected_s": r.detected,
                "approved_s": num(r.approved),
                "revision": r.revision,
                "latency_s": num(r.latency),
                "lost_tasks": list(r.lost_tasks),
                "reassigned": {k: list(v) for k, v in r.reassigned.items()},
            }
            for r in ev.replans
        ],  # fmt: skip
        "injected_faults": [{"vehicle": f.vehicle, "fault": f.fault, "t_s": f.t} for f in rec.injected if f.active],
        "mission_completed_at_s": num(ev.completed_at),
        "formation": {
            "final_radius_rms_error_m": num(fe.radius_rms_error[-1]) if fe.times.size else None,
            "median_radius_rms_error_m": num(float(np.median(fe.radius_rms_error))) if fe.times.size else None,
        },
        "sim_time_s": num(max(rec.truth_t)) if rec.truth_t else None,
    }


def summary_markdown(s: dict[str, Any], mission: Mission) -> str:
    lines = [f"# Reference mission {mission.id}: {s['verdict']}", "", mission.description, "",
             "| criterion | value | bound | result |", "|---|---:|---|---|"]  # fmt: skip
    for c in s["criteria"]:
        v = c["value"]
        val = "—" if v is None else (f"{v:.1%}" if c["name"] == "survey coverage" else f"{v:.2f}")
        lines.append(f"| {c['name']} | {val} | {c['bound']} | {'PASS' if c['pass'] else 'FAIL'} |")
    lines += ["", "Details:", ""] + [f"- **{c['name']}**: {c['detail']}" for c in s["criteria"]]
    lines += ["", "Figures: `tracks.png`, `coverage.png`, `formation.png`, `separation.png`; "
              "the plan: `plan.md`; events: `timeline.md`.", ""]  # fmt: skip
    return "\n".join(lines)


def analyze(run_dir: Path, scenario: Scenario, mission: Mission, mcap: Path, safety: float) -> dict[str, Any]:
    rec, plans = read_mcap(mcap, scenario)
    if not rec.truth_t:
        raise ValueError(f"{mcap}: no /sim/ground_truth message: did the run start?")
    ev = rm.evaluate(rec, mission, safety_distance=safety)
    track_task = next((t.id for t in mission.tasks if t.type == "track_target"), "")
    fe = rm.formation_error(rec, track_task)
    (run_dir / "plan.json").write_text(json.dumps(plans, indent=1))
    (run_dir / "plan.md").write_text(plan_markdown(plans, mission))
    (run_dir / "timeline.json").write_text(json.dumps([vars(e) for e in ev.events], indent=1))
    (run_dir / "timeline.md").write_text(timeline_markdown(ev.events))
    marks = [(f.t, f"{f.fault} {f.vehicle}") for f in rec.injected if f.active]
    if math.isfinite(ev.localization.localized_at):
        marks.append((ev.localization.localized_at, f"{ev.localization.target} localized"))
    if math.isfinite(ev.completed_at):
        marks.append((ev.completed_at, "mission complete"))
    plot_tracks(run_dir / "tracks.png", rec, mission, ev)
    plot_series(run_dir / "coverage.png", ev.coverage.times, [(100 * ev.coverage.fraction, "district covered")],
                "coverage (%)", "Survey coverage of the district", (90.0, "90 % criterion"), marks)  # fmt: skip
    if fe.times.size:
        plot_series(run_dir / "formation.png", fe.times,
                    [(fe.radius_rms_error, "RMS radius error (m)"), (fe.gap_error_deg, "worst gap error (deg)")],
                    "error", f"Bearing-only orbit about the true target ({track_task})", None, marks)  # fmt: skip
    plot_series(run_dir / "separation.png", ev.separation.times, [(ev.separation.minimum, "min pairwise distance")],
                "m", "Minimum separation between vehicles (3-D, ground truth)", (safety, "safety distance"), marks)  # fmt: skip
    s = summary_dict(ev, rec, fe, safety)
    (run_dir / "summary.json").write_text(json.dumps(s, indent=1))
    (run_dir / "summary.md").write_text(summary_markdown(s, mission))
    return s


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--scenario", type=Path, required=True)
    p.add_argument("--mission", type=Path, required=True)
    p.add_argument("--mcap", type=Path, help="the recording (default RUN_DIR/run.mcap)")
    p.add_argument("--safety-distance", type=float, default=10.0, help="m, the no-collision bound (default 10)")
    p.add_argument("--strict", action="store_true", help="exit 1 when a criterion fails")
    a = p.parse_args(argv)
    mcap = a.mcap or a.run_dir / "run.mcap"
    try:
        if not mcap.is_file():
            raise ValueError(f"{mcap}: no such recording")
        scenario, mission = load_scenario(a.scenario), load_mission(a.mission)
        s = analyze(a.run_dir, scenario, mission, mcap, a.safety_distance)
    except (ConfigError, ValueError, OSError) as e:
        print(f"[analyze_recon] {e}", file=sys.stderr)
        return 2
    for c in s["criteria"]:
        print(f"[analyze_recon] {'PASS' if c['pass'] else 'FAIL'} {c['name']}: {c['detail']}")
    print(f"[analyze_recon] verdict {s['verdict']}: {a.run_dir / 'summary.md'}")
    return 1 if a.strict and s["verdict"] != "PASS" else 0


if __name__ == "__main__":
    sys.exit(main())
