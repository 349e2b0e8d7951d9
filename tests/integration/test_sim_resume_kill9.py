"""`kill -9` of the simulator of a flying team: the bring-up restarts it, it resumes from its checkpoint (issue 12's
kill -9 acceptance for the simulator process).

The pair team (tests/data/pair*.yaml) flies its formation, in lockstep and in real time, through ``ros2 run
uav_team_bringup team``; the simulator checkpoints its state every second of simulated time to the run directory.
Between two checkpoints of the formation flight, the sim_bridge python process gets SIGKILL. The supervisor detects the death, starts the simulator
again with ``resume:=true``, and it rejoins (a new /clock publisher). Then: /clock resumes at most one checkpoint
period before the last time seen before the kill (never back to 0), each vehicle is where it was (within a few tens
of metres of its last ground truth, nowhere near the scenario's start), both stay airborne, and the formation is
flown again with simulated time advancing. The measured times and distances are printed.
"""

from __future__ import annotations

import math
import os
import re
import signal
import time

import pytest

from helpers.ros_harness import DATA, start_team, team_events

DETECT_WITHIN = 3.0  # s of wall time from the kill to the supervisor's "died" event (the acceptance)
CHECKPOINT_PERIOD = 1.0  # s of simulated time (uav_team_bringup planner.SIM_CHECKPOINT_PERIOD)
NEAR = 40.0  # m: a resumed vehicle is this close to its last ground truth before the kill (15 m/s x 1 s + margin)
STARTS = {"uav1": (-300.0, 0.0, 100.0), "uav2": (300.0, 0.0, 100.0)}  # tests/data/pair.yaml


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _event(team, kind: str, name: str, after: float = 0.0) -> dict | None:
    return next((e for e in team_events(team) if e["event"] == kind and e.get("name") == name and e["t"] > after), None)


def _positions(msg) -> dict[str, tuple[float, float, float]]:
    return {tr.track_id: (tr.position.x, tr.position.y, tr.position.z) for tr in msg.tracks if tr.object_class == 3}


@pytest.mark.scenario
def test_a_killed_simulator_is_restarted_and_resumes_its_checkpoint_in_lockstep(launcher, probe):
    _kill_the_simulator(launcher, probe, "lockstep", ("--lockstep",), 20.6)


@pytest.mark.scenario
def test_a_killed_simulator_is_restarted_and_resumes_its_checkpoint_in_real_time(launcher, probe):
    _kill_the_simulator(launcher, probe, "real time", ("--realtime",), 15.6)


def _kill_the_simulator(launcher, probe, mode: str, options: tuple[str, ...], kill_at: float) -> None:
    from rosgraph_msgs.msg import Clock

    from uav_team_bringup.planner import SIM_CHECKPOINT_PERIOD
    from uav_team_common import names
    from uav_team_msgs.msg import TaskStatus, TrackArray

    assert SIM_CHECKPOINT_PERIOD == CHECKPOINT_PERIOD
    ids = ("uav1", "uav2")
    clock: list[tuple[float, float]] = []  # (wall time received, simulated time)
    truth: list[tuple[float, TrackArray]] = []
    probe.node.create_subscription(Clock, names.CLOCK, lambda m: clock.append((time.time(), _t(m.clock))),
                                   names.CLOCK_QOS)  # fmt: skip
    probe.node.create_subscription(TrackArray, names.SIM_GROUND_TRUTH, lambda m: truth.append((time.time(), m)),
                                   names.SENSOR_QOS)  # fmt: skip
    status = {
        v: probe.subscribe(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS) for v in ids
    }
    team = start_team(
        launcher, "default", "--scenario", str(DATA / "pair.yaml"), "--mission", str(DATA / "pair_mission.yaml"),
        *options,
    )  # fmt: skip
    probe.spin_until(
        lambda: all(any(m.current_order == "follow_guidance" for m in status[v]) for v in ids), 240.0,
        "both vehicles flying the formation",
    )  # fmt: skip
    probe.spin_until(
        lambda: bool(clock) and clock[-1][1] > kill_at, 240.0, f"{kill_at} s of flight (between two checkpoints)"
    )
    checkpoint = team.child_logs / "sim_checkpoint.json"
    assert checkpoint.is_file(), f"no checkpoint in the run directory {team.child_logs}"

    started = _event(team, "started", "sim")
    pid = started["pid"]
    os.kill(pid, 0)  # alive
    t_kill = time.time()
    os.kill(pid, signal.SIGKILL)
    t_sim_kill = max(s for w, s in clock if w <= t_kill)
    before = [m for w, m in truth if w <= t_kill]
    last = _positions(before[-1])
    probe.spin_until(lambda: _event(team, "rejoined", "sim", t_kill) is not None, 90.0, "the simulator to rejoin")
    died = _event(team, "died", "sim", t_kill)
    again = _event(team, "started", "sim", t_kill)
    rejoined = _event(team, "rejoined", "sim", t_kill)
    assert died and again and rejoined, team_events(team)
    assert died["returncode"] == -signal.SIGKILL and again["pid"] != pid
    probe.spin_until(lambda: any(w > again["t"] for w, _ in clock), 60.0, "/clock from the restarted simulator")
    t_clock_after = min(s for w, s in clock if w > again["t"])  # the probe may discover the new publisher late
    probe.spin_until(lambda: any(w > again["t"] for w, _ in truth), 60.0, "ground truth from the restarted simulator")
    first = _positions(next(m for w, m in truth if w > again["t"]))

    # the formation again, with the lockstep advancing: 15 s of simulated time after the resume
    for v in ids:
        status[v].clear()
    probe.spin_until(lambda: clock[-1][1] > t_clock_after + 15.0, 180.0, f"15 s of {mode} after the resume")
    probe.spin_until(
        lambda: all(any(m.current_order == "follow_guidance" for m in status[v]) for v in ids), 60.0,
        "both vehicles flying the formation again",
    )  # fmt: skip
    after = [m for w, m in truth if w > again["t"]]
    lowest = min(p[2] for m in after for v, p in _positions(m).items() if v in ids)
    jump = {v: math.dist(first[v], last[v]) for v in ids}
    from_start = {v: math.dist(first[v], STARTS[v]) for v in ids}
    log = (team.child_logs / "sim.log").read_text(errors="replace")
    resumed = [line for line in log.splitlines() if "RESUMED from checkpoint" in line]
    assert resumed, "the restarted simulator did not say it resumed:\n" + log[-3000:]
    t_resume = float(re.search(r"at simulated time ([0-9.]+) s", resumed[0]).group(1))
    back_in_time = t_sim_kill - t_resume
    report = (
        f"sim kill -9 ({mode}): detected {died['t'] - t_kill:.2f} s, restarted {again['t'] - t_kill:.2f} s, rejoined "
        f"{rejoined['t'] - t_kill:.2f} s after the kill (wall); simulated time at the kill {t_sim_kill:.2f} s, "
        f"resumed at {t_resume:.2f} s ({back_in_time:.2f} s back; the first /clock the probe received after the "
        f"restart: {t_clock_after:.2f} s); position jump at the resume "
        + ", ".join(f"{v} {jump[v]:.1f} m" for v in ids)
        + " (from the scenario start: "
        + ", ".join(f"{v} {from_start[v]:.0f} m" for v in ids)
        + f"); lowest altitude after the resume {lowest:.1f} m; log: {resumed[:1]}"
    )
    print(report)
    assert died["t"] - t_kill <= DETECT_WITHIN, report
    assert t_resume >= t_sim_kill - CHECKPOINT_PERIOD - 0.05, report  # never back to 0: at most one period lost
    assert t_clock_after >= t_sim_kill - CHECKPOINT_PERIOD - 0.05, report
    assert t_resume <= t_sim_kill + 0.05, report  # the checkpoint is of this run, not of the future
    assert all(jump[v] < NEAR for v in ids), report  # no teleport
    assert all(from_start[v] > 2 * NEAR for v in ids), report  # not the scenario's initial conditions
    assert lowest > 30.0, report  # both kept flying
    assert team.proc.poll() is None, team.output()[-3000:]
