#!/usr/bin/env python3
"""Fault campaign (issue 12): hostile inputs at every boundary, and process faults; prints a table.

    python scripts/fault_campaign.py --quick     # in-process part, about a minute (the suite runs it)
    python scripts/fault_campaign.py --full      # + kill -9 of each process kind of a team (lockstep, real
                                                 #   time, mission completion after the kills) and CPU hogs on both
                                                 #   cores during real-time missions (pair, recon5)
    python scripts/fault_campaign.py --kills     # the kill -9 part alone
    python scripts/fault_campaign.py --hog recon5  # the reference mission in real time, both cores hogged

Quick part, every agent of levels 1-3 instantiated in this process (one vehicle, the runtime's input
guard installed as `ros2 run` does), the simulator with a small scenario:
- every subscribed topic of every agent x bad-input classes: NaN, +-inf, huge (1e30), empty message,
  wrong frame, bad covariances (1e300, asymmetric, indefinite), stamps in the past (negative) and the
  future (int32 max); after each input every timer of the agent runs once;
- every simulator service (spawn, remove, wind, fault) x bad requests, and /team/submit_mission x bad
  paths (a system file, a device, a directory, outside the mission directories);
- every file kind (scenario, mission) x oversize, deep nesting, duplicate keys, anchor bomb, recursive
  alias, big integers, bad ids, huge positions, too many vehicles, a FIFO, a device;
- /clock x negative time and an absurd jump.

Columns: inputs tried; agent deaths (an exception out of a callback or a timer: in a running team the
runtime contains it, but it is a defect); wrong actions (an output that fails the physical checks after
a bad input - a setpoint 1e30 m away - or the simulator's state changed by a refused request, or a
file accepted); clear errors (the input refused with a message naming the field and the reason);
passed on (delivered to the agent: NaN is "not given" in the contract, and the agent's own checks
decide; its outputs are then checked);
data lost (full part: messages of a recording lost beyond the last chunk after a kill; '-' here).
Exit status 1 if any agent died or any wrong action happened.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Row:
    boundary: str
    tried: int = 0
    deaths: int = 0
    wrong: int = 0
    clear: int = 0
    passed: int = 0
    lost: str = "-"
    notes: list[str] = field(default_factory=list)

    def note(self, text: str) -> None:
        if len(self.notes) < 5:
            self.notes.append(text[:200])


# -- bad inputs ----------------------------------------------------------------------------------------------------
def _float_paths(msg, prefix=""):
    """(path, kind) of every float / float-array field of a message (first element of message sequences)."""
    for name, t in msg.get_fields_and_field_types().items():
        v = getattr(msg, name)
        path = f"{prefix}{name}"
        base = t.split("<", 1)[-1].rstrip(">").split("[")[0]
        if base in ("double", "float"):
            yield path, ("array" if (t.startswith("sequence") or "[" in t) else "scalar")
        elif "/" in base and hasattr(v, "get_fields_and_field_types"):
            yield from _float_paths(v, path + ".")


def _set(msg, path: str, value) -> None:
    *head, last = path.split(".")
    obj = msg
    for h in head:
        obj = getattr(obj, h)
    setattr(obj, last, value)


def _get(msg, path: str):
    obj = msg
    for h in path.split("."):
        obj = getattr(obj, h)
    return obj


def _with_elements(msg):
    """The message with one element in every message sequence (so that their fields get bad values too)."""
    m = copy.deepcopy(msg)
    for name, t in m.get_fields_and_field_types().items():
        if t.startswith("sequence<") and "/" in t:
            pkg, _, typ = t[len("sequence<") :].rstrip(">").split(",")[0].partition("/")
            import importlib

            cls = getattr(importlib.import_module(f"{pkg}.msg"), typ)
            setattr(m, name, [_with_elements(cls())])
    return m


def bad_messages(msg_type):
    """(label, message) of every bad-input class for one message type."""
    base = _with_elements(msg_type())
    out = [("empty", msg_type())]
    for path, kind in _float_paths(base):
        for label, v in (("NaN", math.nan), ("inf", math.inf), ("-inf", -math.inf), ("huge", 1e30)):
            m = copy.deepcopy(base)
            if kind == "scalar":
                _set(m, path, v)
            else:
                n = len(_get(m, path)) or 1
                _set(m, path, [v] * n)
            out.append((f"{label} {path}", m))
        if kind == "array" and "covariance" in path:
            n = len(_get(base, path))
            k = math.isqrt(n) if n else 0
            if k * k == n and k > 1:
                for label, cov in (
                    ("covariance 1e300", [1e300 if i % (k + 1) == 0 else 0.0 for i in range(n)]),
                    ("covariance asymmetric", [1.0 if i % (k + 1) == 0 else (5.0 if i == 1 else 0.0) for i in range(n)]),
                    ("covariance indefinite", [(-4.0 if i == 0 else 1.0) if i % (k + 1) == 0 else 0.0 for i in range(n)]),
                ):  # fmt: skip
                    m = copy.deepcopy(base)
                    _set(m, path, cov)
                    out.append((f"{label} {path}", m))
    if "header" in base.get_fields_and_field_types():
        for label, sec in (("stamp past (negative)", -5), ("stamp future (int32 max)", 2**31 - 1)):
            m = copy.deepcopy(base)
            m.header.stamp.sec = sec
            out.append((label, m))
        m = copy.deepcopy(base)
        m.header.frame_id = "wrong_frame"
        out.append(("wrong frame", m))
    return out


# -- output checks (wrong actions) ---------------------------------------------------------------------------------
class Outputs:
    """Wraps every publisher of a node: an output that fails validate.check_message is a wrong action."""

    def __init__(self, node) -> None:
        from uav_team_common.validate import Rejected, check_message

        self.bad: list[str] = []
        for pub in list(node.publishers):
            orig = pub.publish

            def publish(msg, orig=orig, topic=pub.topic_name):
                try:
                    if hasattr(msg, "get_fields_and_field_types"):
                        check_message(msg)
                except Rejected as err:
                    self.bad.append(f"{topic}: {err}")
                return orig(msg)

            pub.publish = publish


AGENTS = {
    "uav_level1_vehicle.nodes.sensing_agent": "SensingAgent",
    "uav_level1_vehicle.nodes.vehicle_control_agent": "VehicleControlAgent",
    "uav_level1_vehicle.nodes.communication_agent": "CommunicationAgent",
    "uav_level2_formation.nodes.formation_control_agent": "FormationControlAgent",
    "uav_level2_formation.nodes.obstacle_avoidance_agent": "ObstacleAvoidanceAgent",
    "uav_level2_formation.nodes.local_mission_planning_agent": "LocalMissionPlanningAgent",
    "uav_level2_formation.nodes.local_situation_awareness_agent": "LocalSituationAwarenessAgent",
    "uav_level2_formation.nodes.fdi_agent": "FdiAgent",
    "uav_level3_planning.nodes.mission_planning_agent": "MissionPlanningAgent",
    "uav_level3_planning.nodes.knowledge_fusion_agent": "KnowledgeFusionAgent",
    "uav_level3_planning.nodes.global_situation_awareness_agent": "GlobalSituationAwarenessAgent",
    "uav_level3_planning.nodes.performance_measurement_agent": "PerformanceMeasurementAgent",
    "uav_level3_planning.nodes.qos_assessment_agent": "QosAssessmentAgent",
}
PER_VEHICLE = ("uav_level1_vehicle", "uav_level2_formation")


def topic_campaign(rows: dict[str, Row]) -> None:
    import importlib

    from uav_team_common.validate import guard_node

    for mod_name, cls_name in AGENTS.items():
        cls = getattr(importlib.import_module(mod_name), cls_name)
        node = cls(namespace="/uav1") if mod_name.startswith(PER_VEHICLE) else cls()
        guard = guard_node(node)
        outs = Outputs(node)
        for sub in list(node.subscriptions):
            topic = sub.topic_name
            if topic in ("/clock", "/parameter_events"):
                continue
            row = rows.setdefault(f"topic {sub.msg_type.__name__}", Row(f"topic {sub.msg_type.__name__}"))
            for label, msg in bad_messages(sub.msg_type):
                row.tried += 1
                before = (guard.total, len(outs.bad))
                try:
                    sub.callback(msg)
                    for tmr in list(node.timers):
                        tmr.callback()
                except Exception as exc:  # noqa: BLE001 - what the campaign counts
                    row.deaths += 1
                    row.note(f"{cls_name} {topic} {label}: {type(exc).__name__}: {exc}")
                    continue
                if len(outs.bad) > before[1]:
                    row.wrong += 1
                    row.note(f"{cls_name} {topic} {label}: output {outs.bad[-1]}")
                elif guard.total > before[0]:
                    row.clear += 1
                else:
                    row.passed += 1
        node.destroy_node()


SCENARIO = """
name: campaign
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
vehicles:
  - {id: uav1, model: unicycle, position: [0.0, 0.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav2, model: point_mass, position: [100.0, 0.0, 50.0], yaw_deg: 0.0}
"""


def service_campaign(rows: dict[str, Row], tmp: Path) -> None:
    import numpy as np

    from uav_sim_bridge.nodes.sim_bridge import SimBridge
    from uav_team_msgs.srv import InjectFault, RemoveVehicle, SetWind, SpawnVehicle

    sim = SimBridge()
    srv = {s.srv_name: s.callback for s in sim.services}

    def snapshot():
        return (
            sorted(sim.sim.vehicles),
            tuple(float(x) for x in sim.sim.wind),
            len(sim.sim.faults),
            sim.sim.turbulence,
        )

    def spawn(vid="x1", model="zagi_mav", pos=(0.0, 0.0, 100.0), yaw=0.0, speed=15.0):
        r = SpawnVehicle.Request(vehicle_id=vid, model=model, yaw=yaw, speed=speed)
        r.position.x, r.position.y, r.position.z = pos
        return "/sim/spawn_vehicle", r, SpawnVehicle.Response()

    def wind(w=(0.0, 0.0, 0.0), t=0.0):
        r = SetWind.Request(turbulence=t)
        r.wind.x, r.wind.y, r.wind.z = w
        return "/sim/set_wind", r, SetWind.Response()

    def fault(vid="uav1", code=1, mag=0.0, dur=1.0):
        return (
            "/sim/inject_fault",
            InjectFault.Request(vehicle_id=vid, fault=code, magnitude=mag, duration=dur),
            InjectFault.Response(),
        )

    cases = [
        spawn(pos=(1e30, 0.0, 100.0)), spawn(speed=1e9), spawn(pos=(math.nan, 0.0, 100.0)), spawn(pos=(0, 0, -1e7)),
        spawn(yaw=math.inf), spawn(vid=""), spawn(vid="x" * 10000), spawn(vid="uav1"), spawn(model="nope"),
        spawn(vid="Bad Id"), spawn(speed=-5.0), spawn(pos=(0.0, 0.0, 1e6)),
        wind((1e9, 0.0, 0.0)), wind((math.nan, 0.0, 0.0)), wind((0.0, 0.0, -math.inf)), wind((0, 0, 0), 1e6),
        wind((0, 0, 0), -1.0), wind((0, 0, 0), math.nan),
        fault(mag=1e300), fault(dur=-1.0), fault(dur=math.inf), fault(vid="ghost"), fault(code=200),
        fault(vid="x" * 5000), fault(code=2, mag=50.0), fault(code=5, mag=-1.0),
        ("/sim/remove_vehicle", RemoveVehicle.Request(vehicle_id="ghost"), RemoveVehicle.Response()),
        ("/sim/remove_vehicle", RemoveVehicle.Request(vehicle_id="\x1b[2J" * 100), RemoveVehicle.Response()),
    ]  # fmt: skip
    for name, req, res in cases:
        row = rows.setdefault(f"service {name}", Row(f"service {name}"))
        row.tried += 1
        before = snapshot()
        try:
            out = srv[name](req, res)
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"{name}: {type(exc).__name__}: {exc}")
            continue
        for _ in range(120):
            sim.sim.step()
        finite = all(
            np.all(np.isfinite(s.position)) and np.all(np.isfinite(s.velocity)) for s in sim.sim.states().values()
        )
        if out.success or snapshot() != before or not finite:
            row.wrong += 1
            row.note(f"{name}: accepted or changed the simulation: {out.message[:120]}")
        elif out.message and len(out.message) < 500 and "rejected" in out.message:
            row.clear += 1
        else:
            row.passed += 1
            row.note(f"{name}: refused without a clear reason: {out.message[:120]!r}")
    sim.destroy_node()

    # /team/submit_mission: paths
    from uav_level3_planning.nodes.mission_planning_agent import MissionPlanningAgent
    from uav_team_msgs.srv import SubmitMission

    mpa = MissionPlanningAgent()
    submit = next(s.callback for s in mpa.services if s.srv_name == "/team/submit_mission")
    bomb = tmp / "bomb_mission.yaml"
    bomb.write_text("\n".join(["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"] + [
        f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 12)]) + "\n")  # fmt: skip
    fifo = tmp / "fifo_mission.yaml"
    os.mkfifo(fifo)
    row = rows.setdefault("service /team/submit_mission", Row("service /team/submit_mission"))
    for path in ("/etc/passwd", "/etc/shadow", "/dev/zero", "/proc/self/environ", str(tmp), str(bomb), str(fifo),
                 "", "\x00", "../" * 50 + "etc/passwd", "x" * 5000):  # fmt: skip
        row.tried += 1
        try:
            res = submit(SubmitMission.Request(mission_file=path), SubmitMission.Response())
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"{path[:40]!r}: {type(exc).__name__}: {exc}")
            continue
        leaked = any(s in res.message for s in ("root:", "PATH=", "daemon:"))
        if res.accepted or leaked or len(res.message) > 600:
            row.wrong += 1
            row.note(f"{path[:40]!r}: accepted or echoed content: {res.message[:100]!r}")
        else:
            row.clear += 1
    mpa.destroy_node()


def file_campaign(rows: dict[str, Row], tmp: Path) -> None:
    import signal

    from uav_level3_planning.core.mission import load_mission
    from uav_sim_bridge.scenario import load_scenario
    from uav_team_common.config_reader import ConfigError

    head = "name: s\norigin: {lat: 47.0, lon: 8.0, alt: 400.0}\nduration: 10.0\nvehicles:\n"
    veh = "  - {{id: {id}, model: unicycle, position: [{x}, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}}\n"
    mhead = "mission_id: m\nvehicles: [{v}]\ntasks:\n  - {{id: w, type: orbit_point, point: [{x}, 0], radius: 60, altitude: 80}}\n"
    bomb = "\n".join(["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"] + [
        f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 12)]) + "\n"  # fmt: skip
    common = {
        "oversize": "a: " + "x" * 2_000_000 + "\n",
        "deep nesting": "a: " + "[" * 20000 + "]" * 20000 + "\n",
        "anchor bomb": bomb,
        "recursive alias": "a: &a [1, *a]\n",
        "big integer": "seed: " + "9" * 6000 + "\n",
        "not UTF-8": "name: \xff\xfe\n",
    }
    kinds = {
        "scenario": (load_scenario, {
            **common,
            "duplicate keys": head + veh.format(id="uav1", x=0) + "name: t\n",
            "bad id": head + veh.format(id="'Bad Id'", x=0),
            "huge position": head + veh.format(id="uav1", x="1.0e+30"),
            "101 vehicles": head + "".join(veh.format(id=f"uav{i}", x=i * 10) for i in range(101)),
            "long id": head + veh.format(id="u" * 5000, x=0),
            "infinite": head + veh.format(id="uav1", x=".inf"),
        }),
        "mission": (load_mission, {
            **common,
            "duplicate keys": mhead.format(v="uav1", x=0) + "mission_id: n\n",
            "bad id": mhead.format(v="'1 bad'", x=0),
            "huge position": mhead.format(v="uav1", x="1.0e+30"),
            "101 vehicles": mhead.format(v=", ".join(f"uav{i}" for i in range(101)), x=0),
            "no-fly zone over everything": mhead.format(v="uav1", x=100)
            + "zones:\n  - {id: all, kind: no_fly, center: [0, 0], radius: 90000}\n",
        }),
    }  # fmt: skip

    def alarm(*_):
        raise TimeoutError("no answer within 20 s")

    signal.signal(signal.SIGALRM, alarm)
    for kind, (loader, cases) in kinds.items():
        row = rows.setdefault(f"file {kind}", Row(f"file {kind}"))
        extra = [("device /dev/zero", "/dev/zero"), ("FIFO", None)]
        for label, text in [*cases.items(), *extra]:
            row.tried += 1
            if label == "FIFO":
                path = tmp / f"{kind}_fifo.yaml"
                os.mkfifo(path)
            elif text is not None and text.startswith("/dev/"):
                path = Path(text)
            else:
                path = tmp / f"{kind}_{label.replace(' ', '_')}.yaml"
                path.write_bytes(text.encode("latin-1") if label == "not UTF-8" else text.encode())
            signal.alarm(20)
            try:
                loader(path)
                row.wrong += 1
                row.note(f"{kind} {label}: accepted")
            except ConfigError as err:
                if len(str(err)) < 500:
                    row.clear += 1
                else:
                    row.passed += 1
                    row.note(f"{kind} {label}: error of {len(str(err))} characters")
            except Exception as exc:  # noqa: BLE001
                row.deaths += 1
                row.note(f"{kind} {label}: {type(exc).__name__}: {str(exc)[:100]}")
            finally:
                signal.alarm(0)


def clock_campaign(rows: dict[str, Row]) -> None:
    import rclpy
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from uav_team_common.validate import guard_node

    node = rclpy.create_node("campaign_clock", parameter_overrides=[Parameter("use_sim_time", value=True)])
    guard_node(node)
    sub = node._time_source._clock_sub
    good = Clock()
    good.clock.sec = 100
    sub.callback(good)
    row = rows.setdefault("topic /clock", Row("topic /clock"))
    for sec, ns in ((-1, 0), (-(2**31), 0), (2**31 - 1, 0), (100, 999_999_999)):
        row.tried += 1
        m = Clock()
        m.clock.sec, m.clock.nanosec = sec, ns
        t0 = node.get_clock().now().nanoseconds
        try:
            sub.callback(m)
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"/clock {sec}: {type(exc).__name__}: {exc}")
            continue
        t1 = node.get_clock().now().nanoseconds
        ok = sec >= 0 and abs(sec - 100) < 86_400
        if not ok and t1 != t0:
            row.wrong += 1
        elif not ok:
            row.clear += 1
        else:
            row.passed += 1
    node.destroy_node()


def quick(tmp: Path) -> dict[str, Row]:
    import rclpy

    scenario = tmp / "campaign.yaml"
    scenario.write_text(SCENARIO)
    rclpy.init(args=["--ros-args", "-p", "vehicles:=[uav1,uav2]", "-p", f"scenario_file:={scenario}",
                     "-p", f"mission_dirs:={tmp / 'missions'}"])  # fmt: skip
    (tmp / "missions").mkdir()
    rows: dict[str, Row] = {}
    try:
        topic_campaign(rows)
        service_campaign(rows, tmp)
        file_campaign(rows, tmp)
        clock_campaign(rows)
    finally:
        rclpy.try_shutdown()
    return rows


# -- full part: process faults of a running team ---------------------------------------------------------------------
KILL_KINDS = ("level1", "level2", "level3", "network", "recorder", "sim")  # every process kind of the pair team
DETECT_WITHIN = 3.0  # s wall, kill -> the supervisor's "died" event (issue 12's acceptance)
LOCKSTEP_WAIT = 5.0  # s wall: the longest the lockstep may stand still on a dead member (the acceptance)


class _Probe:
    """One rclpy node in its own context: /clock (wall time of every advance) and /team/plan."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from uav_team_common import names
        from uav_team_msgs.msg import TeamPlan

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("campaign_kill_probe", context=self.ctx)
        self.exe = SingleThreadedExecutor(context=self.ctx)
        self.exe.add_node(self.node)
        self.advances: list[tuple[float, float]] = []  # (wall, simulated) at each advance of /clock
        self.plans: list = []
        self.completed = TeamPlan.STATE_COMPLETED

        def on_clock(m):
            t = m.clock.sec + m.clock.nanosec * 1e-9
            if not self.advances or t > self.advances[-1][1]:
                self.advances.append((time.time(), t))

        self.node.create_subscription(Clock, names.CLOCK, on_clock, names.CLOCK_QOS)
        self.node.create_subscription(TeamPlan, names.TEAM_PLAN, self.plans.append, names.LATCHED_QOS)

    def spin(self, seconds: float, until=None) -> bool:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.exe.spin_once(timeout_sec=0.2)
            if until is not None and until():
                return True
        return until is not None and until()

    def stall(self, t0: float, t1: float) -> float:
        """Longest wall interval without a /clock advance within [t0, t1]."""
        marks = [t0, *(w for w, _ in self.advances if t0 < w < t1), t1]
        return max(b - a for a, b in zip(marks, marks[1:], strict=False))

    def close(self) -> None:
        import rclpy

        self.exe.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def full(tmp: Path, rows: dict[str, Row]) -> None:
    """kill -9 of each process kind of a bring-up team mid-mission, lockstep and real time; CPU hog."""
    kill_part(tmp, rows)
    hog_run(tmp, rows, "pair")
    hog_run(tmp, rows, "recon5")


def kill_part(tmp: Path, rows: dict[str, Row]) -> None:
    """The pair team on a finite mission (tests/data/pair_watch_mission.yaml, recorded to MCAP): each process
    kind is killed with SIGKILL in turn; detection, restart and rejoin are timed from the supervisor's events,
    the lockstep's standstill from /clock; then the mission must complete (the plan COMPLETED) and every
    recording file must open (after the restarted recorder's repair)."""
    import json
    import signal
    import subprocess

    from uav_sim_bridge.recording import is_complete

    data = ROOT / "tests" / "data"
    for mode in ("--lockstep", "--realtime"):
        logs = tmp / f"team{mode}"
        events = logs / "events.jsonl"
        mcap = tmp / f"team{mode}.mcap"
        cmd = ["ros2", "run", "uav_team_bringup", "team", "default", "--scenario", str(data / "pair.yaml"),
               "--mission", str(data / "pair_watch_mission.yaml"), mode, "--logs", str(logs), "--events", str(events),
               "--mcap", str(mcap)]  # fmt: skip
        probe = _Probe()
        team = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        try:

            def evs(events=events):
                return [json.loads(x) for x in events.read_text().splitlines()] if events.exists() else []

            def ev(kind, name, after):
                return next((e for e in evs() if e.get("event") == kind and e.get("name") == name
                             and e.get("t", 0) > after), None)  # fmt: skip

            probe.spin(300.0, lambda: any(e.get("event") == "started" and e.get("name") == "sim" for e in evs()))
            probe.spin(20.0)  # mid-mission
            for kind in KILL_KINDS:
                row = rows.setdefault(f"kill -9 {kind} {mode[2:]}", Row(f"kill -9 {kind} {mode[2:]}"))
                started = [e for e in evs() if e.get("event") == "started" and e.get("name") == kind]
                if not started or "pid" not in started[-1]:
                    row.note(f"no pid of {kind} in the events")
                    continue
                row.tried += 1
                pid = int(started[-1]["pid"])
                t_kill = time.time()
                os.kill(pid, signal.SIGKILL)
                probe.spin(120.0, lambda kind=kind, t_kill=t_kill: ev("rejoined", kind, t_kill) is not None)
                died, back = ev("died", kind, t_kill), ev("rejoined", kind, t_kill)
                if back is None:
                    row.deaths += 1
                    row.note(f"{kind} not rejoined within 120 s")
                    continue
                detect = died["t"] - t_kill if died else math.inf
                text = f"{kind}: detected {detect:.2f} s, rejoined {back['t'] - t_kill:.1f} s after the kill"
                ok = detect <= DETECT_WITHIN
                if mode == "--lockstep" and kind in ("level1", "level2"):
                    probe.spin(LOCKSTEP_WAIT + 5.0)
                    stall = probe.stall(t_kill, time.time())
                    text += f"; lockstep stood still at most {stall:.1f} s"
                    ok = ok and stall <= LOCKSTEP_WAIT
                row.note(text)
                if ok:
                    row.clear += 1
                else:
                    row.wrong += 1
                    row.note(f"over a bound: detection <= {DETECT_WITHIN} s, lockstep standstill <= {LOCKSTEP_WAIT} s")
                probe.spin(10.0)
            row = rows.setdefault(f"mission after the kills {mode[2:]}", Row(f"mission after the kills {mode[2:]}"))
            row.tried += 1
            done = probe.spin(900.0, lambda probe=probe: bool(probe.plans) and probe.plans[-1].state == probe.completed)
            if team.poll() is not None:
                row.deaths += 1
                row.note(f"the supervisor ended (exit {team.returncode})")
            elif not done:
                row.wrong += 1
                last = probe.plans[-1].state if probe.plans else "none"
                row.note(f"the plan did not reach COMPLETED within 900 s (last state {last})")
            else:
                row.clear += 1
                t_sim = probe.advances[-1][1] if probe.advances else math.nan
                row.note(f"plan COMPLETED at simulated t = {t_sim:.0f} s after {len(KILL_KINDS)} kills")
        finally:
            try:
                os.killpg(team.pid, signal.SIGTERM)
                team.wait(30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(team.pid, signal.SIGKILL)
            probe.close()
        row = rows.setdefault(f"recording after the kills {mode[2:]}", Row(f"recording after the kills {mode[2:]}"))
        files = sorted(tmp.glob(f"team{mode}*.mcap"))
        row.tried += len(files)
        bad = [f.name for f in files if not is_complete(f)]
        row.wrong += len(bad)
        row.clear += len(files) - len(bad)
        row.lost = "0" if files and not bad else f"{len(bad)} files"
        row.note(f"{len(files)} MCAP files (one per recorder start), {len(bad)} do not open: {bad}")


HOG_FLIGHTS = {
    # name: (team file, scenario, mission, vehicles, wall seconds observed, faults the scenario injects)
    "pair": ("default", "tests/data/pair.yaml", "tests/data/pair_mission.yaml", ("uav1", "uav2"), 180.0, ()),
    "recon5": (
        "uav_team_bringup/teams/recon5.yaml", "uav_sim_bridge/scenarios/recon5.yaml",
        "uav_level3_planning/missions/recon5.yaml", ("uav1", "uav2", "uav3", "uav4", "uav5"), 330.0,
        (("uav2", 1),),  # engine_out of uav2 at t = 120 s (FaultReport.FAULT_ENGINE_OUT)
    ),
}  # fmt: skip


def dropped_for_good(reasons: list[str], ids, faulty: set[str]) -> list[str]:
    """Vehicles (not in ``faulty``) that a plan revision took out and no later revision took back.

    The mission planner's revision reasons (mission_planning_agent._on_fault / _readmit): "<fault> <id>" (engine_out uav2)
    takes a vehicle out; "<fault> cleared <id>", "<fault> retracted <id>", "fault cleared <id> (...)" take it
    back. Any other reason that names a vehicle (a target localized, "initial") does neither."""
    out: dict[str, bool] = {}
    for reason in reasons:
        words = reason.replace("(", " ").split()
        back = "cleared" in words or "retracted" in words
        for v in ids:
            if v in words and v not in faulty and (back or words[-1] == v):
                out[v] = not back
    return sorted(v for v, o in out.items() if o)


def hog_run(tmp: Path, rows: dict[str, Row], flight: str = "pair") -> None:
    """A real-time mission with two `while 1: pass` processes saturating both cores.

    Counted: FaultReports that are active and not a fault the scenario injects (false), FDI's timing
    statuses (its own "overloaded, evidence not trusted"), and vehicles dropped for good (a plan revision
    that takes a vehicle out for a fault it does not have, not followed by one that takes it back)."""
    import signal
    import subprocess

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TeamPlan

    teamfile, scen, mission, ids, observe, injected = HOG_FLIGHTS[flight]
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"], start_new_session=True) for _ in range(2)]
    logs = tmp / f"team_hog_{flight}"
    team = subprocess.Popen(
        ["ros2", "run", "uav_team_bringup", "team", teamfile if teamfile == "default" else str(ROOT / teamfile),
         "--scenario", str(ROOT / scen), "--mission", str(ROOT / mission), "--realtime", "--logs", str(logs)],
        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )  # fmt: skip
    row = rows.setdefault(f"CPU hog real time ({flight})", Row(f"CPU hog real time ({flight})"))
    ctx = Context()
    try:
        rclpy.init(context=ctx)
        node = rclpy.create_node("campaign_hog_probe", context=ctx)
        exe = SingleThreadedExecutor(context=ctx)
        exe.add_node(node)
        faults: list = []
        for v in ids:
            node.create_subscription(
                FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), faults.append, names.EVENT_QOS
            )
        timing: list = []  # fdi_agent's <ns>/fdi_agent/timing statuses: proof that FDI ran, and whether it trusted
        plans: list = []
        node.create_subscription(TeamPlan, names.TEAM_PLAN, plans.append, names.LATCHED_QOS)

        def on_diag(m):
            timing.extend(st for st in m.status if st.name.endswith("/fdi_agent/timing"))

        node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag, names.COMMAND_QOS)
        t0 = time.monotonic()
        while time.monotonic() - t0 < observe and team.poll() is None:
            exe.spin_once(timeout_sec=0.5)
        row.tried += 1
        false = [f for f in faults if f.active and (f.vehicle_id, f.fault) not in injected]
        true = [f for f in faults if f.active and (f.vehicle_id, f.fault) in injected]
        degraded = sum(1 for st in timing if st.level != DiagnosticStatus.OK)
        dropped = dropped_for_good([pl.reason for pl in plans], ids, {v for v, _ in injected})
        completed = any(pl.state == TeamPlan.STATE_COMPLETED for pl in plans)
        row.note(f"{len(timing)} FDI timing statuses received, {degraded} of them degraded (evidence not trusted)")
        row.note(f"{len(true)} FaultReports of the injected faults {list(injected)}; plan revisions: "
                 + ", ".join(f"r{pl.revision} {pl.reason}" for pl in plans[-6:]))  # fmt: skip
        if not timing:
            row.deaths += 1
            row.note("no FDI diagnostics at all: the check would be vacuous (the team did not run)")
        elif false or dropped:
            row.wrong += len(false) + len(dropped)
            for f in false[:3]:
                row.note(f"false FaultReport {f.vehicle_id} fault {f.fault}: {f.description[:100]}")
            if dropped:
                row.note(f"vehicles dropped for good: {dropped}")
        else:
            row.clear += 1
            row.note(f"{observe:.0f} s with both cores hogged: {len(faults)} FaultReports, {len(false)} false, "
                     f"no vehicle dropped; mission {'completed' if completed else 'not completed'}")  # fmt: skip
        exe.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        for p in hogs:
            os.killpg(p.pid, signal.SIGKILL)
        try:  # the team may have ended by itself (the simulator's duration reached)
            os.killpg(team.pid, signal.SIGTERM)
            team.wait(30)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(team.pid, signal.SIGKILL)


def table(rows: dict[str, Row]) -> str:
    head = f"| {'boundary':40} | tried | agent deaths | wrong actions | clear errors | passed on | data lost |"
    sep = "|" + "-" * 42 + "|-------|--------------|---------------|--------------|-----------|-----------|"
    lines = [head, sep]
    tot = defaultdict(int)
    for r in rows.values():
        lines.append(
            f"| {r.boundary:40} | {r.tried:5} | {r.deaths:12} | {r.wrong:13} | {r.clear:12} | {r.passed:9} | {r.lost:>9} |"
        )
        for k in ("tried", "deaths", "wrong", "clear", "passed"):
            tot[k] += getattr(r, k)
    lines.append(sep)
    lines.append(
        f"| {'total':40} | {tot['tried']:5} | {tot['deaths']:12} | {tot['wrong']:13} | {tot['clear']:12} | {tot['passed']:9} | {'-':>9} |"
    )
    notes = [f"  {r.boundary}: {n}" for r in rows.values() for n in r.notes]
    return "\n".join(lines + (["", "notes:", *notes] if notes else []))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the in-process part only (about a minute)")
    ap.add_argument("--full", action="store_true", help="also kill -9 each process kind of a team and a CPU hog")
    ap.add_argument("--hog", choices=sorted(HOG_FLIGHTS), help="only the CPU-hog real-time mission of this flight")
    ap.add_argument("--kills", action="store_true", help="only the kill -9 part (lockstep and real time)")
    opts = ap.parse_args(argv)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="fault_campaign_") as d:
        tmp = Path(d)
        rows: dict[str, Row] = {}
        if opts.hog:
            hog_run(tmp, rows, opts.hog)
        elif opts.kills:
            kill_part(tmp, rows)
        else:
            rows = quick(tmp)
            if opts.full and not opts.quick:
                full(tmp, rows)
    print(table(rows))
    print(f"\n{time.monotonic() - t0:.0f} s")
    bad = any(r.deaths or r.wrong for r in rows.values())
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
