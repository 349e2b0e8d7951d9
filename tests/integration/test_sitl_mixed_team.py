"""A mixed team (scripts/mixed_team_sitl.sh): two JSBSim fixed wings of sim_bridge and one real ArduCopter
SITL through mavlink_bridge, in one level-3 plan that does not care which is which, flying a mission that
completes.

The script starts the SITL copter (uav3), the bridge, level1_stack and level2_stack for all three, the
simulator (uav1, uav2 only), takes uav3 off through level 1, then mission planning with
uav_level3_planning/missions/mixed_pair_sitl.yaml (two 60 s watches for fixed wings, a field survey for a
multirotor), and exits 0 once level 3 reports the mission complete. Checked: the script's exit code; the
plan on /team/plan gives each task to a vehicle of its kind (both kinds in the plan) and ends COMPLETED;
every task reported COMPLETED by the vehicle it was given to; while active, each wing circled its point
at the mission altitude and the copter flew over its field at the survey altitude (the vehicles' own
`state`). Real time (about 4-5 min): the simulator's clock drives the levels, the SITL runs at speedup 1.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

import pytest

from helpers.sitl import REPO, sitl_dir_or_skip

VEHICLES = ("uav1", "uav2", "uav3")
KIND = {"uav1": "fixed_wing", "uav2": "fixed_wing", "uav3": "multirotor"}
WATCH = {"watch_w": (-150.0, 120.0), "watch_e": (150.0, 120.0)}  # the mission file's points
WATCH_RADIUS, WATCH_Z = 70.0, 60.0
FIELD = (-60.0, 60.0, -330.0, -210.0)  # x0, x1, y0, y1 of survey_s
SURVEY_Z = 40.0
LIMIT_S = 480  # the script's wait for completion


@pytest.mark.scenario
def test_sitl_copter_and_simulated_fixed_wings_complete_one_mission(probe, tmp_path):
    from uav_team_common import names
    from uav_team_msgs.msg import TaskStatus, TeamPlan, VehicleState

    d = sitl_dir_or_skip()
    env = dict(os.environ, UAV_ARDUPILOT_SITL=str(d), RUN_DIR=str(tmp_path / "run"))
    log = (tmp_path / "script.log").open("w")
    proc = subprocess.Popen(
        [str(REPO / "scripts" / "mixed_team_sitl.sh"), str(LIMIT_S)],
        stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True, env=env,
    )  # fmt: skip
    try:
        states = {
            v: probe.subscribe(VehicleState, names.vehicle_topic(v, names.STATE), names.SENSOR_QOS) for v in VEHICLES
        }
        tasks = {
            v: probe.subscribe(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS)
            for v in VEHICLES
        }
        plans = probe.subscribe(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
        t0 = time.monotonic()
        probe.spin_until(lambda: proc.poll() is not None, LIMIT_S + 240.0, "the script to end")
        script = (tmp_path / "script.log").read_text()
        assert proc.returncode == 0, script[-3000:]
        probe.spin_for(2.0)  # the last statuses in flight
        took = time.monotonic() - t0

        # the plan: each task to a vehicle of its kind, both kinds present, and COMPLETED at the end
        assert plans, "no /team/plan"
        given = {t.task_id: a.vehicle_id for p in plans for a in p.assignments for t in a.tasks}
        assert set(given) == {"watch_w", "watch_e", "survey_s"}, given
        assert KIND[given["survey_s"]] == "multirotor", given
        assert all(KIND[given[w]] == "fixed_wing" for w in WATCH), given
        assert plans[-1].state == TeamPlan.STATE_COMPLETED, [p.state for p in plans]

        # every task completed by its vehicle; the interval it was active, on the vehicle's own stamps
        def stamp(m) -> float:
            return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

        spans = {}
        for task, v in given.items():
            rows = [s for s in tasks[v] if s.task_id == task]
            assert any(s.state == TaskStatus.STATE_COMPLETED for s in rows), (task, v, [s.state for s in rows])
            active = [stamp(s) for s in rows if s.state == TaskStatus.STATE_ACTIVE]
            done = min(stamp(s) for s in rows if s.state == TaskStatus.STATE_COMPLETED)
            spans[task] = (min(active) if active else done, done)

        report = []
        for task, (x0, y0) in WATCH.items():
            v = given[task]
            a, b = spans[task]
            # the last 30 s of the watch: on the circle (joined by then)
            rows = [m for m in states[v] if b - 30.0 <= stamp(m) <= b]
            assert len(rows) > 10, f"{v}: {len(rows)} states in the last 30 s of {task}"
            r = sorted(math.hypot(m.pose.position.x - x0, m.pose.position.y - y0) for m in rows)
            z = sorted(m.pose.position.z for m in rows)
            med_r, med_z = r[len(r) // 2], z[len(z) // 2]
            report.append(f"{v} {task}: radius median {med_r:.0f} m ({r[0]:.0f}-{r[-1]:.0f}), z {med_z:.1f} m")
            assert abs(med_r - WATCH_RADIUS) < 0.3 * WATCH_RADIUS, report[-1]
            assert abs(med_z - WATCH_Z) < 8.0, report[-1]
        v = given["survey_s"]
        a, b = spans["survey_s"]
        rows = [m for m in states[v] if a <= stamp(m) <= b]
        assert len(rows) > 10, f"{v}: {len(rows)} states while surveying"
        fx0, fx1, fy0, fy1 = FIELD
        over = [
            m for m in rows if fx0 - 15 <= m.pose.position.x <= fx1 + 15 and fy0 - 15 <= m.pose.position.y <= fy1 + 15
        ]
        xs = [m.pose.position.x for m in over]
        z = sorted(m.pose.position.z for m in over)
        report.append(
            f"{v} survey_s: {b - a:.0f} s, {len(over)}/{len(rows)} states over the field, "
            f"x {min(xs, default=math.nan):.0f}..{max(xs, default=math.nan):.0f} m, z median {z[len(z) // 2] if z else math.nan:.1f} m"
        )
        assert len(over) > 0.5 * len(rows), report[-1]
        assert min(xs) < fx0 + 25 and max(xs) > fx1 - 25, report[-1]  # lanes across the whole field
        assert abs(z[len(z) // 2] - SURVEY_Z) < 5.0, report[-1]
        print(f"\nmixed team mission complete in {took:.0f} s (script start to exit): " + "; ".join(report))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)  # the script's trap stops everything it started
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        log.close()
