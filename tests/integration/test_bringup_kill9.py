"""Supervision through the bring-up: `kill -9` of one stack process of a flying team (issue 11 deliverable 1,
issue 12's kill -9 acceptance).

The pair team (tests/data/pair*.yaml) is started from the default team file by
``ros2 run uav_team_bringup team``; once both vehicles fly their formation, one
stack process (the python process itself, not its group) gets SIGKILL. The
supervisor's events (JSON lines, wall time) show when the death was detected,
when the process was started again and when it rejoined (each of its readiness
topics has an endpoint that did not exist before the death). Then the team
must go on: in lockstep the simulated clock advances again and both vehicles
stay airborne; in real time the restarted level 2 takes its task back and its
vehicle flies the formation again. The measured times are printed.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from helpers.ros_harness import DATA, start_team, team_events

DETECT_WITHIN = 3.0  # s of wall time from the kill to the supervisor's "died" event (the acceptance)


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _event(team, kind: str, name: str, after: float = 0.0) -> dict | None:
    return next((e for e in team_events(team) if e["event"] == kind and e.get("name") == name and e["t"] > after), None)


def _kill_and_measure(probe, team, name: str, timeout: float = 240.0) -> dict[str, float]:
    started = _event(team, "started", name)
    assert started, team_events(team)
    pid = started["pid"]
    os.kill(pid, 0)  # alive
    t_kill = time.time()
    os.kill(pid, signal.SIGKILL)
    probe.spin_until(lambda: _event(team, "rejoined", name, t_kill) is not None, timeout, f"{name} to rejoin")
    died = _event(team, "died", name, t_kill)
    again = _event(team, "started", name, t_kill)
    rejoined = _event(team, "rejoined", name, t_kill)
    assert died and again and rejoined, team_events(team)
    assert died["returncode"] == -signal.SIGKILL and again["pid"] != pid
    return {
        "detected": died["t"] - t_kill,
        "restarted": again["t"] - t_kill,
        "rejoined": rejoined["t"] - t_kill,
        "t_kill": t_kill,
    }


def _wait_formation(probe, ids, timeout: float) -> dict:
    from uav_team_common import names
    from uav_team_msgs.msg import TaskStatus

    status = {
        v: probe.subscribe(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS) for v in ids
    }
    probe.spin_until(
        lambda: all(any(m.current_order == "follow_guidance" for m in status[v]) for v in ids),
        timeout,
        "both vehicles flying the formation",
    )
    return status


@pytest.mark.scenario
def test_a_killed_level1_stack_in_lockstep_is_detected_restarted_and_the_lockstep_resumes(launcher, probe):
    from rosgraph_msgs.msg import Clock

    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray

    ids = ("uav1", "uav2")
    clock = probe.subscribe(Clock, names.CLOCK, names.CLOCK_QOS, keep=10)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, keep=20000)
    team = start_team(
        launcher, "default", "--scenario", str(DATA / "pair.yaml"), "--mission", str(DATA / "pair_mission.yaml"),
        "--lockstep",
    )  # fmt: skip
    _wait_formation(probe, ids, 240.0)
    listens = next(e for e in team_events(team) if e["event"] == "team_listens")
    sim_started = _event(team, "started", "sim")
    assert sim_started and sim_started["t"] >= listens["t"], "the simulator started before the team listened"

    probe.spin_until(lambda: bool(clock) and _t(clock[-1].clock) > 20.0, 240.0, "20 s of formation flight")
    t_sim_kill = _t(clock[-1].clock)
    m = _kill_and_measure(probe, team, "level1")
    t_sim_rejoin = _t(clock[-1].clock)
    # the lockstep resumes: 20 s of simulated time after the rejoin, within a bounded wall time
    probe.spin_until(lambda: _t(clock[-1].clock) > t_sim_rejoin + 20.0, 240.0, "20 s of lockstep after the rejoin")
    after = [m_ for m_ in truth if _t(m_.header.stamp) > t_sim_kill]
    alts = {v: [tr.position.z for msg in after for tr in msg.tracks if tr.track_id == v] for v in ids}
    report = (
        f"level1 kill -9: detected {m['detected']:.2f} s, restarted {m['restarted']:.2f} s, rejoined "
        f"{m['rejoined']:.2f} s after the kill (wall); simulated time at the kill {t_sim_kill:.1f} s, at the rejoin "
        f"{t_sim_rejoin:.1f} s; lowest altitude after the kill {min(min(a) for a in alts.values()):.1f} m"
    )
    print(report)
    assert m["detected"] <= DETECT_WITHIN, report
    assert all(a and min(a) > 30.0 for a in alts.values()), report  # both kept flying
    assert team.proc.poll() is None, team.output()[-3000:]


@pytest.mark.scenario
def test_a_killed_level2_stack_in_real_time_is_restarted_and_its_vehicles_fly_the_formation_again(launcher, probe):
    ids = ("uav1", "uav2")
    team = start_team(
        launcher, "default", "--scenario", str(DATA / "pair.yaml"), "--mission", str(DATA / "pair_mission.yaml"),
    )  # fmt: skip
    _wait_formation(probe, ids, 240.0)
    m = _kill_and_measure(probe, team, "level2")
    # the restarted local mission planning takes the (latched) task back and orders the formation again, and the
    # restarted obstacle avoidance sends guidance again
    from uav_team_common import names
    from uav_team_msgs.msg import GuidanceCommand

    status = _wait_formation(probe, ids, 120.0)
    guidance = {v: probe.subscribe(GuidanceCommand, names.vehicle_topic(v, names.GUIDANCE_COMMAND), names.COMMAND_QOS)
                for v in ids}  # fmt: skip
    probe.spin_until(lambda: all(len(guidance[v]) >= 20 for v in ids), 60.0, "guidance commands from level 2 again")
    t_back = time.time()
    print(
        f"level2 kill -9: detected {m['detected']:.2f} s, restarted {m['restarted']:.2f} s, rejoined "
        f"{m['rejoined']:.2f} s, formation again {t_back - m['t_kill']:.1f} s after the kill (wall)"
    )
    assert m["detected"] <= DETECT_WITHIN
    assert all(status[v] for v in ids)
    assert team.proc.poll() is None, team.output()[-3000:]
