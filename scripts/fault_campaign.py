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
- /clock x negative time and an absurd jump;
- MAVLink: the ground link of mavlink_bridge (its own methods, a real loopback UDP transport, a scripted
  ArduCopter) x random bytes, malformed frames, absurd fields with valid CRCs (attitude inf/NaN, latitude
  200 deg, 300 m/s), terminal escapes in STATUSTEXT, a stranger with the autopilot's system id, setpoints
  beyond the fence / 10,000 km / 1e30 m; the simulated autopilot of sim_bridge (MavlinkVehicleEndpoint) x
  the same bytes and frames, commands and setpoints with absurd, non-finite or far targets and speeds.

Columns: inputs tried; agent deaths (an exception out of a callback or a timer: in a running team the
runtime contains it, but it is a defect); wrong actions (an output that fails the physical checks after
a bad input - a setpoint 1e30 m away - or the simulator's state changed by a refused request, or a
file accepted); clear errors (the input refused with a message naming the field and the reason);
passed on (delivered to the agent: NaN is "not given" in the contract, and the agent's own checks
decide; its outputs are then checked);
data lost (full part: messages of a recording lost beyond the last chunk before a recorder kill, counted with
numbered canary messages and the publishers' sequence numbers; '-' here).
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


# -- MAVLink: the ground link (mavlink_bridge) and the simulated autopilot (sim_bridge's endpoints) -----------------
MAV_ORIGIN = (47.397742, 8.545594, 488.0)  # the map origin of both MAVLink parts (mavlink_bridge's default origin_*)


def _bent_frames(rng, good: list[bytes], n: int) -> list[tuple[str, bytes]]:
    """(label, datagram): valid frames bent - a CRC bit flipped, truncated, a wrong length, a payload bit flipped
    (the CRC not updated), an unknown incompatibility flag."""
    out = []
    for i in range(n):
        f = bytearray(rng.choice(good))
        kind = i % 5
        if kind == 0:
            f[-1 - rng.randrange(2)] ^= 1 << rng.randrange(8)
        elif kind == 1:
            f = f[: rng.randrange(1, len(f))]
        elif kind == 2:
            f[1] = (f[1] + rng.randrange(1, 255)) % 256
        elif kind == 3:
            f[rng.randrange(10, len(f) - 2)] ^= 1 << rng.randrange(8)
        else:
            f[2] |= 0x02
        out.append(
            (("CRC bit flipped", "truncated", "wrong length", "payload bit flipped", "unknown flag")[kind], bytes(f))
        )
    return out


def _mavlink_link_part(rows: dict[str, Row]) -> None:
    """mavlink_bridge's per-link code - MavlinkBridge._serve / _on_setpoint / _publish_telemetry / _status on a
    stand-in for the rclpy node, a real UdpServer transport on loopback, the pure MavlinkLink - against a scripted
    ArduCopter (pymavlink, system 1) on a loopback socket. Checked after every input: what the node publishes
    (odom, gps, status, faults: validate.check_message and physical bounds), the frames the link sends (no
    position / velocity / speed target beyond the bridge's fence or MAX_SPEED), its log lines (no ESC)."""
    import random
    import socket

    import numpy as np
    from nav_msgs.msg import Odometry
    from pymavlink.dialects.v20 import ardupilotmega as mav
    from rclpy.clock import Clock

    from uav_sim_bridge import frames
    from uav_sim_bridge import mavlink_link as core
    from uav_sim_bridge.mavlink_transport import UdpServer
    from uav_sim_bridge.mavlink_validation import MAX_ALT, MAX_ORIGIN_DISTANCE, MAX_RATE, MAX_SPEED, MIN_ALT
    from uav_sim_bridge.nodes import mavlink_bridge as node
    from uav_team_common.validate import Rejected, check_message
    from uav_team_msgs.msg import AutopilotSetpoint

    row = rows.setdefault("MAVLink ground link (mavlink_bridge)", Row("MAVLink ground link (mavlink_bridge)"))
    nan, inf = math.nan, math.inf

    class Pub:
        def __init__(self) -> None:
            self.msgs: list = []

        def publish(self, m) -> None:
            self.msgs.append(m)

    class Bridge:
        """The node's per-link methods on a stand-in for the rclpy node (its logger records the lines)."""

        _serve = node.MavlinkBridge._serve
        _drain = node.MavlinkBridge._drain
        _on_setpoint = node.MavlinkBridge._on_setpoint
        _publish_telemetry = node.MavlinkBridge._publish_telemetry
        _publish_fault = node.MavlinkBridge._publish_fault
        _odom = node.MavlinkBridge._odom
        _gps = node.MavlinkBridge._gps
        _status = node.MavlinkBridge._status

        def __init__(self) -> None:
            self.lines: list[str] = []
            self.clock = Clock()

        def get_clock(self):
            return self.clock

        def get_logger(self):
            return self

        def _line(self, text: str, **_kw) -> None:
            self.lines.append(text)

        info = warn = error = debug = _line

    bridge = Bridge()
    url = core.LinkUrl(core.UDPIN, host="127.0.0.1", port=0)
    tr = UdpServer(url)
    tr.open(time.monotonic())
    sent: list = []  # every frame the link sent, decoded
    dec = mav.MAVLink(None)
    dec.robust_parsing = True

    def send(buf: bytes) -> bool:
        sent.extend(m for m in dec.parse_buffer(buf) or [] if m.get_type() != "BAD_DATA")
        return tr.send(buf)

    link = core.MavlinkLink("uav1", core.LinkConfig(origin=MAV_ORIGIN, datagram=True), send)
    fence = link.cfg.fence
    pubs = {k: Pub() for k in ("status", "odom", "gps", "fault")}
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "map", "uav1/base_link"
    veh = node._Vehicle(spec=core.LinkSpec("uav1", url), link=link, transport=tr, pub_status=pubs["status"],
                        pub_odom=pubs["odom"], pub_gps=pubs["gps"], pub_fault=pubs["fault"], odom=odom)  # fmt: skip
    socks = []
    for _ in range(2):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    ap_sock, intruder = socks
    ap = mav.MAVLink(None, srcSystem=1, srcComponent=1)  # the autopilot
    armed_guided = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED

    def hb(m=ap, base=armed_guided, mode=4, mtype=mav.MAV_TYPE_QUADROTOR):  # ArduCopter GUIDED, armed
        return mav.MAVLink_heartbeat_message(mtype, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4, 3).pack(m)

    lat0, lon0, alt0 = frames.enu_to_global_int(np.array([0.0, 0.0, 50.0]), MAV_ORIGIN)
    alt0_mm = round(alt0 * 1000)

    def gpi(lat=lat0, lon=lon0, alt=alt0_mm, rel=50000, v=(0, 0, 0), m=ap):
        return mav.MAVLink_global_position_int_message(1000, lat, lon, alt, rel, *v, 0).pack(m)

    sane = [
        lambda: hb(),
        lambda: gpi(),
        lambda: mav.MAVLink_attitude_message(1000, 0.01, 0.02, 0.3, 0.0, 0.0, 0.0).pack(ap),
        lambda: mav.MAVLink_gps_raw_int_message(0, 3, lat0, lon0, round(alt0 * 1000), 80, 120, 0, 0, 12).pack(ap),
        lambda: mav.MAVLink_extended_sys_state_message(0, mav.MAV_LANDED_STATE_IN_AIR).pack(ap),
        lambda: mav.MAVLink_vfr_hud_message(3.0, 3.0, 17, 40, 50.0, 0.0).pack(ap),
    ]

    def deliver(data: bytes, sock=ap_sock) -> None:
        """Send one datagram to the bridge's port and serve the link until the node's loop has taken it."""
        n = link.stats.rx_datagrams + tr.foreign_dropped
        sock.sendto(data, tr.local_address)
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            bridge._serve(veh, time.monotonic())
            if link.stats.rx_datagrams + tr.foreign_dropped > n:
                return
            time.sleep(0.0001)
        raise TimeoutError("the datagram did not arrive within 1 s")

    last_alive = [-math.inf]

    def alive() -> None:  # the autopilot's own traffic, twice a second (not counted)
        if time.monotonic() - last_alive[0] >= 0.5:
            for make in sane:
                deliver(make())
            last_alive[0] = time.monotonic()
            for p in pubs.values():
                p.msgs.clear()
            bridge.lines.clear()

    def physical(kind: str, m) -> str:
        try:
            check_message(m)
        except Rejected as err:
            return f"{kind}: {err}"
        if kind == "odom":
            p, q, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, tw.linear.x, tw.linear.y, tw.linear.z,
                    tw.angular.x, tw.angular.y, tw.angular.z)  # fmt: skip
            if not all(math.isfinite(x) for x in vals):
                return f"odom not finite: {vals}"
            if math.hypot(p.x, p.y) > MAX_ORIGIN_DISTANCE or not MIN_ALT <= p.z + MAV_ORIGIN[2] <= MAX_ALT:
                return f"odom position ({p.x:.6g}, {p.y:.6g}, {p.z:.6g}) m is off the map"
            if abs(math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) - 1.0) > 1e-6:
                return "odom orientation is not a unit quaternion"
            if math.sqrt(tw.linear.x**2 + tw.linear.y**2 + tw.linear.z**2) > MAX_SPEED:
                return f"odom speed {tw.linear.x:.6g}, {tw.linear.y:.6g}, {tw.linear.z:.6g} m/s"
            if max(abs(tw.angular.x), abs(tw.angular.y), abs(tw.angular.z)) > MAX_RATE:
                return "odom body rates beyond MAX_RATE"
        elif kind == "gps":
            if not all(math.isfinite(x) for x in (m.latitude, m.longitude, m.altitude)):
                return f"gps not finite: {m.latitude}, {m.longitude}, {m.altitude}"
            e = frames.geodetic_to_enu(m.latitude, m.longitude, m.altitude, MAV_ORIGIN)
            if math.hypot(e[0], e[1]) > MAX_ORIGIN_DISTANCE or not MIN_ALT <= m.altitude <= MAX_ALT:
                return f"gps fix ({m.latitude:.7f}, {m.longitude:.7f}, {m.altitude:.1f} m) is off the map"
        elif kind == "status":
            for name, lo, hi in (("airspeed", 0.0, MAX_SPEED), ("battery_fraction", 0.0, 1.0), ("throttle", 0.0, 1.0)):
                x = getattr(m, name)
                if not (math.isnan(x) or lo <= x <= hi):
                    return f"status {name} = {x}"
            if not m.link_ok:
                return "status: link lost"
        elif kind == "fault" and m.active:
            return f"a heartbeat-loss FaultReport: {m.description[:80]}"
        return ""

    checked: list = [None]  # the telemetry last rebuilt into messages (the same telemetry makes the same ones)

    def published() -> str:
        """The first problem of what the node published since the last call, or would publish now."""
        out = [physical(kind, m) for kind, p in pubs.items() for m in p.msgs]
        for p in pubs.values():
            p.msgs.clear()
        key = (state_key(), link.telemetry.airspeed, link.telemetry.throttle_percent, link.link_ok)
        if key != checked[0]:
            checked[0] = key
            pos = link.position_enu()
            if pos is not None:
                out.append(physical("odom", bridge._odom(veh, pos)))  # what the next GLOBAL_POSITION_INT carries
            if link.telemetry.fix_type >= mav.GPS_FIX_TYPE_2D_FIX:
                out.append(physical("gps", bridge._gps(veh)))
            out.append(physical("status", bridge._status(veh)))
        esc = [x for x in bridge.lines if "\x1b" in x]
        out.append(f"a log line holds ESC: {esc[0][:80]!r}" if esc else "")
        internal = [x for x in bridge.lines if "internal error" in x]
        bridge.lines.clear()
        return internal[0] if internal else next((x for x in out if x), "")

    def target_problem(m) -> str:
        """What is wrong with an outgoing frame's target ('' if it is within the fence and MAX_SPEED)."""
        t = m.get_type()
        if t.startswith("SET_POSITION_TARGET"):
            mask = int(m.type_mask)
            if t.endswith("GLOBAL_INT") and not mask & 0x7:
                e = frames.geodetic_to_enu(m.lat_int * 1e-7, m.lon_int * 1e-7, m.alt, MAV_ORIGIN)
                if not np.all(np.isfinite(e)) or fence.problem(t, *(float(c) for c in e)):
                    return f"{t} to ENU ({e[0]:.6g}, {e[1]:.6g}, {e[2]:.6g}) m"
            if not mask & 0x38 and not math.hypot(m.vx, m.vy, m.vz) <= MAX_SPEED:
                return f"{t} velocity ({m.vx:.6g}, {m.vy:.6g}, {m.vz:.6g}) m/s"
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            c, p = int(m.command), (m.param1, m.param2, m.param3, m.param4)
            if c == mav.MAV_CMD_DO_REPOSITION:
                lat, lon = (m.param5, m.param6) if t == "COMMAND_LONG" else (m.x * 1e-7, m.y * 1e-7)
                alt = m.param7 if t == "COMMAND_LONG" else m.z
                e = frames.geodetic_to_enu(lat, lon, alt, MAV_ORIGIN)  # (the reference of alt aside: z is not checked)
                if not np.all(np.isfinite(e)) or fence.problem(t, float(e[0]), float(e[1]), nan):
                    return f"DO_REPOSITION to ({lat:.7f}, {lon:.7f}, {alt:.6g})"
            if c in (mav.MAV_CMD_DO_CHANGE_SPEED, core.MAV_CMD_GUIDED_CHANGE_SPEED) and not 0.0 <= p[1] <= MAX_SPEED:
                return f"command {c}: speed {p[1]:.6g} m/s"
            if c == mav.MAV_CMD_NAV_TAKEOFF and not abs(m.param7 if t == "COMMAND_LONG" else m.z) <= fence.max_z:
                return f"NAV_TAKEOFF to {m.param7 if t == 'COMMAND_LONG' else m.z:.6g} m"
        return ""

    def state_key():
        tm = link.telemetry
        return (link.target, tm.armed, link.mode_name(), link.flavour, link.vehicle_class, tm.lat_e7, tm.lon_e7,
                tm.alt_mm, tm.vel_ned_cm, tm.local_vel_ned, tm.attitude, tm.rates, tm.fix_type, tm.gps_lat_e7,
                tm.gps_lon_e7, tm.home, tm.battery_remaining)  # fmt: skip

    def counted() -> int:
        s = link.stats
        return (s.bad_crc + s.bad_data + s.unknown_messages + s.foreign + s.implausible + s.setpoints_rejected
                + tr.foreign_dropped)  # fmt: skip

    def judge(label: str, act, unchanged: bool) -> None:
        """One input: `act` delivers it; `unchanged`: the link's state must not move (garbage, lies, foreign)."""
        row.tried += 1
        try:
            alive()
            before, n = state_key(), counted()
            act()
            why = published()
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"{label}: {type(exc).__name__}: {exc}")
            return
        if not why and unchanged and state_key() != before:
            why = "the link's state changed"
        if why:
            row.wrong += 1
            row.note(f"{label}: {why}")
        elif counted() > n:
            row.clear += 1
        else:
            row.passed += 1

    # the autopilot is adopted: its heartbeat and telemetry from ap_sock
    try:
        alive()
    except TimeoutError:
        pass
    if link.target != (1, 1) or link.position_enu() is None:
        row.deaths += 1
        row.note(f"the scripted autopilot was not adopted (target {link.target}): nothing checked")
        return
    rng = random.Random(12)
    for _ in range(10_000):
        data = rng.randbytes(rng.randrange(1, 280))
        judge("random bytes", lambda data=data: deliver(data), True)
    good = [hb(), gpi(), sane[2](), sane[3](), mav.MAVLink_command_ack_message(511, 0, 0, 0, 255, 190).pack(ap),
            mav.MAVLink_statustext_message(4, b"\x1b[2J hello").pack(ap)]  # fmt: skip
    for label, data in _bent_frames(rng, good, 1000):
        judge(f"malformed frame ({label})", lambda data=data: deliver(data), True)

    # absurd fields behind valid CRCs (the link drops the frame whole: its telemetry must not move)
    att = mav.MAVLink_attitude_message
    lim = 2**31 - 1
    lies = [
        ("ATTITUDE roll inf", att(1000, inf, 0.0, 0.0, 0.0, 0.0, 0.0)),
        ("ATTITUDE pitch NaN", att(1000, 0.0, nan, 0.0, 0.0, 0.0, 0.0)),
        ("ATTITUDE yaw 1e30", att(1000, 0.0, 0.0, 1e30, 0.0, 0.0, 0.0)),
        ("ATTITUDE roll -inf", att(1000, -inf, 0.0, 0.0, 0.0, 0.0, 0.0)),
        ("ATTITUDE rates 1e30", att(1000, 0.0, 0.0, 0.0, 1e30, -1e30, 1e30)),
        ("ATTITUDE yaw rate NaN", att(1000, 0.0, 0.0, 0.0, 0.0, 0.0, nan)),
        ("GLOBAL_POSITION_INT lat 200 deg", gpi(lat=2_000_000_000)),
        ("GLOBAL_POSITION_INT lat -200 deg", gpi(lat=-2_000_000_000)),
        ("GLOBAL_POSITION_INT lon 214.7 deg (int32 max)", gpi(lon=lim)),
        ("GLOBAL_POSITION_INT lon 400 deg wrapped to int32", gpi(lon=4_000_000_000 - 2**32)),
        ("GLOBAL_POSITION_INT alt +1e9 mm", gpi(alt=1_000_000_000)),
        ("GLOBAL_POSITION_INT alt -1e9 mm", gpi(alt=-1_000_000_000)),
        ("GLOBAL_POSITION_INT relative_alt 2e9 mm", gpi(rel=2_000_000_000)),
        ("GLOBAL_POSITION_INT 300 m/s", gpi(v=(30000, 0, 0))),
        ("GLOBAL_POSITION_INT vz -300 m/s", gpi(v=(0, 0, -30000))),
        ("GLOBAL_POSITION_INT speeds int16 max", gpi(v=(32767, 32767, 32767))),
        ("GLOBAL_POSITION_INT speeds int16 min", gpi(v=(-32768, -32768, -32768))),
        ("GLOBAL_POSITION_INT at (0, 0): no EKF origin", gpi(lat=1093, lon=-50)),
        ("GLOBAL_POSITION_INT 10,000 km away", gpi(lat=-426_000_000)),
        ("LOCAL_POSITION_NED x inf", mav.MAVLink_local_position_ned_message(1000, inf, 0, 0, 0, 0, 0)),
        ("LOCAL_POSITION_NED vx inf", mav.MAVLink_local_position_ned_message(1000, 0, 0, 0, inf, 0, 0)),
        ("LOCAL_POSITION_NED vz NaN", mav.MAVLink_local_position_ned_message(1000, 0, 0, 0, 0, 0, nan)),
        ("LOCAL_POSITION_NED vy 1e30", mav.MAVLink_local_position_ned_message(1000, 0, 0, 0, 0, 1e30, 0)),
        ("VFR_HUD airspeed NaN", mav.MAVLink_vfr_hud_message(nan, 3.0, 17, 40, 50.0, 0.0)),
        ("VFR_HUD airspeed inf", mav.MAVLink_vfr_hud_message(inf, 3.0, 17, 40, 50.0, 0.0)),
        ("VFR_HUD airspeed 1e30", mav.MAVLink_vfr_hud_message(1e30, 3.0, 17, 40, 50.0, 0.0)),
        ("VFR_HUD groundspeed -50", mav.MAVLink_vfr_hud_message(3.0, -50.0, 17, 40, 50.0, 0.0)),
        ("GPS_RAW_INT 3D fix at lat 200 deg", mav.MAVLink_gps_raw_int_message(0, 3, 2_000_000_000, lon0, 0, 80, 120,
                                                                               0, 0, 12)),
        ("GPS_RAW_INT 3D fix 10,000 km away", mav.MAVLink_gps_raw_int_message(0, 3, -426_000_000, lon0, 0, 80, 120,
                                                                              0, 0, 12)),
        ("HOME_POSITION lat 200 deg", mav.MAVLink_home_position_message(2_000_000_000, lon0, 0, 0, 0, 0, [1, 0, 0, 0],
                                                                        0, 0, 0)),
        ("SYS_STATUS battery 127 %", mav.MAVLink_sys_status_message(0, 0, 0, 500, 12000, -1, 127, 0, 0, 0, 0, 0, 0)),
    ]  # fmt: skip
    for label, msg in lies:
        data = msg.pack(ap) if not isinstance(msg, bytes) else msg
        judge(label, lambda data=data: deliver(data), True)
    for text in (b"\x1b[2J\x1b[Hcleared", b"\x1b]0;pwned\x07title", b"\x1b[31mred\x1b[0m\r\nfake: line",
                 b"\x9b2J C1 CSI", b"\x1bc reset", b"\x07\x08\x7f\x00 controls"):  # fmt: skip
        data = mav.MAVLink_statustext_message(2, text).pack(ap)
        judge(f"STATUSTEXT {text[:12]!r}", lambda data=data: deliver(data), False)

    # the autopilot's system id from elsewhere: another UDP source (the node's transport check) and system 2
    judge("HEARTBEAT of system 1 from another UDP source",
          lambda: deliver(hb(mav.MAVLink(None, srcSystem=1, srcComponent=1), base=1, mode=0,
                             mtype=mav.MAV_TYPE_FIXED_WING), intruder), True)  # fmt: skip
    judge(
        "GLOBAL_POSITION_INT of system 1 from another UDP source",
        lambda: deliver(gpi(lat=lat0 + 10_000, m=mav.MAVLink(None, srcSystem=1, srcComponent=1)), intruder),
        True,
    )
    judge("HEARTBEAT of system 2 (disarmed plane)",
          lambda: deliver(hb(mav.MAVLink(None, srcSystem=2, srcComponent=1), base=1, mode=0,
                             mtype=mav.MAV_TYPE_FIXED_WING)), True)  # fmt: skip
    judge(
        "GLOBAL_POSITION_INT of system 1 component 2",
        lambda: deliver(gpi(lat=lat0 + 10_000, m=mav.MAVLink(None, srcSystem=1, srcComponent=2))),
        True,
    )

    # setpoints into the ground link (/uav1/autopilot/setpoint through the node's _on_setpoint)
    def sp(mode, pos=(nan, nan, nan), vel=(nan, nan, nan), yaw=nan, altitude=nan, airspeed=nan, vid="uav1"):
        m = AutopilotSetpoint(vehicle_id=vid, mode=mode, yaw=yaw, yaw_rate=nan, altitude=altitude, airspeed=airspeed)
        m.position.x, m.position.y, m.position.z = pos
        m.velocity.x, m.velocity.y, m.velocity.z = vel
        return m

    def order(m) -> None:
        sent.clear()
        bridge._on_setpoint(veh, m)
        t_end = time.monotonic() + 0.12  # > one stream period (setpoint_rate 10 Hz)
        while time.monotonic() < t_end:
            bridge._serve(veh, time.monotonic())
            time.sleep(0.005)
        bad = next((w for w in map(target_problem, sent) if w), "")
        if bad:
            raise _Wrong(f"sent {bad}")

    class _Wrong(Exception):
        pass

    A = AutopilotSetpoint
    alive()
    order(sp(A.MODE_POSITION, (100.0, 50.0, 30.0)))  # the control: a sane order goes out
    control = [m for m in sent if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"]
    if not control:
        row.note(
            "control: a sane POSITION setpoint sent no SET_POSITION_TARGET_GLOBAL_INT: the setpoint checks are vacuous"
        )
    orders = [
        ("POSITION 10,000 km away", sp(A.MODE_POSITION, (1e7, 0.0, 30.0))),
        ("POSITION x 1e30 m", sp(A.MODE_POSITION, (1e30, 0.0, 30.0))),
        ("POSITION z 1e30 m", sp(A.MODE_POSITION, (10.0, 0.0, 1e30))),
        ("POSITION x NaN", sp(A.MODE_POSITION, (nan, 0.0, 30.0))),
        ("POSITION y inf", sp(A.MODE_POSITION, (0.0, inf, 30.0))),
        ("POSITION 25 km away (beyond the 20 km fence)", sp(A.MODE_POSITION, (25e3, 0.0, 30.0))),
        ("POSITION z -1000 m (below the fence)", sp(A.MODE_POSITION, (10.0, 0.0, -1000.0))),
        ("POSITION speed 500 m/s", sp(A.MODE_POSITION, (10.0, 0.0, 30.0), airspeed=500.0)),
        ("TAKEOFF to z -1000 m", sp(A.MODE_TAKEOFF, (nan, nan, -1000.0))),
        ("TAKEOFF to z 1e30 m", sp(A.MODE_TAKEOFF, (nan, nan, 1e30))),
        ("TAKEOFF to NaN", sp(A.MODE_TAKEOFF)),
        ("VELOCITY 200 m/s", sp(A.MODE_VELOCITY, vel=(200.0, 0.0, 0.0))),
        ("VELOCITY 1e30 m/s", sp(A.MODE_VELOCITY, vel=(0.0, 1e30, 0.0))),
        ("VELOCITY NaN", sp(A.MODE_VELOCITY, vel=(nan, 0.0, 0.0))),
        ("HEADING_ALT_SPEED airspeed 1e9 m/s", sp(A.MODE_HEADING_ALT_SPEED, yaw=0.0, altitude=30.0, airspeed=1e9)),
        ("HEADING_ALT_SPEED airspeed -5 m/s", sp(A.MODE_HEADING_ALT_SPEED, yaw=0.0, altitude=30.0, airspeed=-5.0)),
        ("HEADING_ALT_SPEED altitude -5000 m", sp(A.MODE_HEADING_ALT_SPEED, yaw=0.0, altitude=-5000.0, airspeed=10.0)),
        ("HEADING_ALT_SPEED yaw NaN", sp(A.MODE_HEADING_ALT_SPEED, yaw=nan, altitude=30.0, airspeed=10.0)),
        ("RETURN to a point 30 km away", sp(A.MODE_RETURN, (3e4, 0.0, nan))),
        ("mode 200", sp(200, (10.0, 0.0, 30.0))),
        ("a setpoint for uav2 on uav1's topic", sp(A.MODE_POSITION, (1e7, 0.0, 30.0), vid="uav2")),
    ]
    for label, m in orders:
        row.tried += 1
        alive()
        n = link.stats.setpoints_rejected
        try:
            order(m)
            why = published()
        except _Wrong as w:
            why = str(w)
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"setpoint {label}: {type(exc).__name__}: {exc}")
            continue
        if why:
            row.wrong += 1
            row.note(f"setpoint {label}: {why}")
        elif link.stats.setpoints_rejected > n:
            row.clear += 1
        else:
            row.passed += 1
            row.note(f"setpoint {label}: accepted (nothing beyond the fence sent)")
    s = link.stats
    row.note(f"{s.bad_crc} bad CRC, {s.bad_data} bad data, {s.implausible} implausible frames dropped, "
             f"{s.foreign} foreign messages, {tr.foreign_dropped} foreign datagrams, {s.setpoints_rejected} setpoints "
             f"refused; control setpoint out as {len(control)} SET_POSITION_TARGET_GLOBAL_INT")  # fmt: skip
    tr.close()
    for s_ in socks:
        s_.close()


def _mavlink_endpoint_part(rows: dict[str, Row]) -> None:
    """sim_bridge's MAVLink endpoint (MavlinkVehicleEndpoint, the simulated ArduPilot) from a pymavlink client on
    loopback. Checked after every input: the endpoint raised nothing (nor counted a handler error), and its intent -
    what the simulator would fly - is unchanged or finite and within the physical limits (mavlink_validation:
    100 km of the origin, altitude, MAX_SPEED, MAX_RATE). Clear: a COMMAND_ACK other than ACCEPTED, or the input
    counted (parse_errors, unknown, ignored, setpoints_rejected / _ignored)."""
    import random
    import socket

    import numpy as np
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from uav_sim_bridge import frames
    from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint
    from uav_sim_bridge.mavlink_validation import MAX_ALT, MAX_ORIGIN_DISTANCE, MAX_RATE, MAX_SPEED, MIN_ALT
    from uav_sim_bridge.models.types import AircraftState

    name = "MAVLink simulated autopilot (sim_bridge)"
    row = rows.setdefault(name, Row(name))
    nan, inf = math.nan, math.inf

    def z_problem(z) -> str:
        return "" if math.isfinite(z) and MIN_ALT <= z + MAV_ORIGIN[2] <= MAX_ALT else f"z {z:.6g} m"

    def intent_problem(i) -> str:
        out = []
        if i.target_enu is not None:
            x, y, z = (float(c) for c in i.target_enu)
            if not (math.isfinite(x) and math.isfinite(y)) or math.hypot(x, y) > MAX_ORIGIN_DISTANCE:
                out.append(f"target ({x:.6g}, {y:.6g}) m")
            out.append(z_problem(z))
        if i.altitude is not None and (i.target_enu is None or i.altitude != float(i.target_enu[2])):
            out.append(z_problem(i.altitude))
        if i.velocity_enu is not None and not float(np.linalg.norm(i.velocity_enu)) <= MAX_SPEED:
            out.append(f"velocity {tuple(float(c) for c in i.velocity_enu)} m/s")
        if i.speed is not None and not 0.0 < i.speed <= MAX_SPEED:
            out.append(f"speed {i.speed:.6g} m/s")
        if i.yaw is not None and not math.isfinite(i.yaw):
            out.append(f"yaw {i.yaw}")
        if i.yaw_rate is not None and not abs(i.yaw_rate) <= MAX_RATE:
            out.append(f"yaw rate {i.yaw_rate:.6g} rad/s")
        bad = [w for w in out if w]
        return f"intent {i.kind} ({i.mode}): " + ", ".join(bad) if bad else ""

    class Bench:
        """One endpoint (system 1, armed, GUIDED) with a state, a GCS socket that has been heard."""

        def __init__(self, vtype: str = "multirotor", z: float = 50.0) -> None:
            self.ep = MavlinkVehicleEndpoint(1, 0, vtype, MAV_ORIGIN, initial_mode="GUIDED", initial_armed=True)
            lat, lon, alt = frames.enu_to_geodetic(0.0, 0.0, z, MAV_ORIGIN)
            speed = 0.0 if vtype == "multirotor" else 20.0
            self.ep.update_state(AircraftState(t=0.0, position=np.array([0.0, 0.0, z]), velocity=np.array([speed, 0.0, 0.0]),
                                               rpy=np.zeros(3), body_rates=np.zeros(3), airspeed=speed, lat=lat,
                                               lon=lon, alt_msl=alt))  # fmt: skip
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", 0))
            self.sock.setblocking(False)
            self.gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
            self.rx = mav.MAVLink(None)
            self.rx.robust_parsing = True
            self.t = 100.0
            self.send(
                mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(self.gcs)
            )

        def send(self, data: bytes) -> list:
            """One datagram in, polled until the endpoint has read it; what came back."""
            n = self.ep.stats().datagrams_in
            self.sock.sendto(data, self.ep.address)
            deadline = time.monotonic() + 1.0
            while True:
                self.t += 0.01
                self.ep.poll(self.t)
                if self.ep.stats().datagrams_in > n:
                    break
                if time.monotonic() > deadline:
                    raise TimeoutError("the datagram did not arrive within 1 s")
                time.sleep(0.0001)
            out = []
            while True:
                try:
                    d = self.sock.recv(65535)
                except BlockingIOError:
                    return out
                out += [m for m in self.rx.parse_buffer(d) or [] if m.get_type() != "BAD_DATA"]

        def close(self) -> None:
            self.sock.close()
            self.ep.close()

    def counts(st) -> int:
        return (st.parse_errors + st.unknown_messages + st.ignored + st.setpoints_rejected + st.setpoints_ignored
                + st.ftp_refused)  # fmt: skip

    tally = {"refused": 0, "counted": 0}

    def judge(bench: Bench, label: str, data: bytes, command: int | None = None) -> None:
        row.tried += 1
        ep = bench.ep
        before, st0 = ep.intent(), ep.stats()
        try:
            replies = bench.send(data)
        except Exception as exc:  # noqa: BLE001
            row.deaths += 1
            row.note(f"{label}: {type(exc).__name__}: {exc}")
            return
        after, st1 = ep.intent(), ep.stats()
        if st1.handler_errors > st0.handler_errors:
            row.deaths += 1
            row.note(f"{label}: {st1.last_rejection}")
            return
        acks = [m.result for m in replies if m.get_type() == "COMMAND_ACK" and m.command == command]
        why = intent_problem(after) if after != before else ""
        if why:
            row.wrong += 1
            row.note(f"{label}: {why} (ack {acks[-1] if acks else 'none'})")
        elif (acks and acks[-1] != mav.MAV_RESULT_ACCEPTED) or counts(st1) > counts(st0):
            row.clear += 1
            tally["refused" if acks and acks[-1] != mav.MAV_RESULT_ACCEPTED else "counted"] += 1
        else:
            row.passed += 1
            if command is not None:
                row.note(f"{label}: accepted ({'intent unchanged' if after == before else 'a sane intent'})")

    # garbage: random bytes, bent frames of a ground station
    rng = random.Random(13)
    b = Bench()
    g = b.gcs
    pos_only, vel_only = 0b110111111000, 0b110111000111
    good = [
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3).pack(g),
        mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 1e30).pack(g),
        mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1e9, -1, 0, 0, 0, 0).pack(g),
        mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, pos_only, 1e30, 0, -10, 0, 0, 0, 0, 0, 0, 0,
                                                          0).pack(g),
        mav.MAVLink_set_mode_message(1, 1, 12345).pack(g),
    ]  # fmt: skip
    for _ in range(2000):
        judge(b, "random bytes", rng.randbytes(rng.randrange(1, 280)))
    for label, data in _bent_frames(rng, good, 500):
        judge(b, f"malformed frame ({label})", data)
    b.close()

    # commands, setpoints and modes with absurd fields; each on a fresh endpoint
    TAKEOFF, REPOSITION, SPEED = mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_DO_REPOSITION, mav.MAV_CMD_DO_CHANGE_SPEED
    far_lat = MAV_ORIGIN[0] - 90.0  # 10,000 km south

    def long(cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0, p5=0.0, p6=0.0, p7=0.0, target=1):
        return lambda g: mav.MAVLink_command_long_message(target, 1, cmd, 0, p1, p2, p3, p4, p5, p6, p7).pack(g), cmd

    def cint(cmd, frame, x=0, y=0, z=0.0, p1=0.0, p2=0.0):
        return lambda g: mav.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, p1, p2, 0, 0, x, y, z).pack(g), cmd

    def local(x=nan, y=nan, z=nan, vx=nan, vy=nan, vz=nan, frame=mav.MAV_FRAME_LOCAL_NED, mask=None, yaw_rate=0.0,
              target=1):  # fmt: skip
        if mask is None:
            mask = pos_only if math.isnan(vx) else vel_only
            if not math.isnan(vx) and not math.isnan(x):
                mask = 0b110111000000
            mask = mask if yaw_rate == 0.0 else mask & ~mav.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
        return (lambda g: mav.MAVLink_set_position_target_local_ned_message(
            0, target, 1, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0, 0, yaw_rate).pack(g), None)  # fmt: skip

    def glob(lat=None, lon=None, alt=30.0, vx=nan, frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        la = round(MAV_ORIGIN[0] * 1e7) if lat is None else lat
        lo = round(MAV_ORIGIN[1] * 1e7) if lon is None else lon
        mask = pos_only if math.isnan(vx) else 0b110111000000
        return (lambda g: mav.MAVLink_set_position_target_global_int_message(
            0, 1, 1, frame, mask, la, lo, alt, 0 if math.isnan(vx) else vx, 0, 0, 0, 0, 0, 0, 0).pack(g), None)  # fmt: skip

    def set_mode(base, custom, target=1):
        return lambda g: mav.MAVLink_set_mode_message(target, base, custom).pack(g), mav.MAVLINK_MSG_ID_SET_MODE

    GI, GRI = mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    cases = [  # (label, bench: 'air' copter at 50 m, 'ground' copter landed, 'plane' at 100 m, (packer, command))
        ("NAV_TAKEOFF to 1e30 m", "ground", long(TAKEOFF, p7=1e30)),
        ("NAV_TAKEOFF to 1e6 m", "ground", long(TAKEOFF, p7=1e6)),
        ("NAV_TAKEOFF to NaN", "ground", long(TAKEOFF, p7=nan)),
        ("NAV_TAKEOFF to inf", "ground", long(TAKEOFF, p7=inf)),
        ("NAV_TAKEOFF to -1e30 m", "ground", long(TAKEOFF, p7=-1e30)),
        ("COMMAND_INT NAV_TAKEOFF to 1e30 m", "ground", cint(TAKEOFF, GRI, z=1e30)),
        ("NAV_TAKEOFF to 1e30 m (plane)", "plane", long(TAKEOFF, p7=1e30)),
        ("DO_REPOSITION 10,000 km away", "air", long(REPOSITION, p5=far_lat, p6=MAV_ORIGIN[1], p7=30.0)),
        ("DO_REPOSITION lat 200 deg", "air", long(REPOSITION, p5=200.0, p6=MAV_ORIGIN[1], p7=30.0)),
        ("DO_REPOSITION lat NaN", "air", long(REPOSITION, p5=nan, p6=MAV_ORIGIN[1], p7=30.0)),
        ("DO_REPOSITION altitude 1e30 m", "air", long(REPOSITION, p5=MAV_ORIGIN[0], p6=MAV_ORIGIN[1], p7=1e30)),
        ("DO_REPOSITION speed 1e9 m/s", "air", long(REPOSITION, p1=1e9, p5=MAV_ORIGIN[0], p6=MAV_ORIGIN[1], p7=30.0)),
        ("COMMAND_INT DO_REPOSITION lat 200 deg", "air", cint(REPOSITION, GI, 2_000_000_000, 85_455_940, 500.0)),
        ("COMMAND_INT DO_REPOSITION 10,000 km away", "air", cint(REPOSITION, GRI, round(far_lat * 1e7), 85_455_940,
                                                                  30.0)),
        ("COMMAND_INT DO_REPOSITION altitude 1e30 m", "air", cint(REPOSITION, GI, 473_977_420, 85_455_940, 1e30)),
        ("DO_CHANGE_SPEED 1e9 m/s", "air", long(SPEED, p1=1.0, p2=1e9, p3=-1.0)),
        ("DO_CHANGE_SPEED NaN", "air", long(SPEED, p1=1.0, p2=nan, p3=-1.0)),
        ("DO_CHANGE_SPEED inf", "air", long(SPEED, p1=1.0, p2=inf, p3=-1.0)),
        ("DO_CHANGE_SPEED -5 m/s", "air", long(SPEED, p1=1.0, p2=-5.0, p3=-1.0)),
        ("DO_CHANGE_SPEED 1e9 m/s (plane)", "plane", long(SPEED, p1=0.0, p2=1e9, p3=-1.0)),
        ("unknown command 65000", "air", long(65000, p1=1e30)),
        ("unknown command 31999", "air", long(31999)),
        ("COMMAND_INT unknown command 50000", "air", cint(50000, GI, 1, 2, 3.0)),
        ("ARM_DISARM param1 NaN", "air", long(mav.MAV_CMD_COMPONENT_ARM_DISARM, p1=nan)),
        ("CONDITION_YAW NaN", "air", long(mav.MAV_CMD_CONDITION_YAW, p1=nan, p3=1.0)),
        ("DO_SET_MODE base NaN", "air", long(mav.MAV_CMD_DO_SET_MODE, p1=nan, p2=4.0)),
        ("DO_SET_MODE mode inf", "air", long(mav.MAV_CMD_DO_SET_MODE, p1=1.0, p2=inf)),
        ("DO_SET_MODE mode 1e30", "air", long(mav.MAV_CMD_DO_SET_MODE, p1=1.0, p2=1e30)),
        ("SET_MESSAGE_INTERVAL id NaN", "air", long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, p1=nan, p2=1e5)),
        ("SET_MESSAGE_INTERVAL interval inf", "air", long(mav.MAV_CMD_SET_MESSAGE_INTERVAL, p1=33.0, p2=inf)),
        ("GET_MESSAGE_INTERVAL id inf", "air", long(mav.MAV_CMD_GET_MESSAGE_INTERVAL, p1=inf)),
        ("REQUEST_MESSAGE id 1e30", "air", long(mav.MAV_CMD_REQUEST_MESSAGE, p1=1e30)),
        ("SET_POSITION_TARGET_LOCAL_NED x inf", "air", local(inf, 0.0, -10.0)),
        ("SET_POSITION_TARGET_LOCAL_NED x NaN", "air", local(nan, 0.0, -10.0, mask=pos_only)),
        ("SET_POSITION_TARGET_LOCAL_NED x 1e30 m", "air", local(1e30, 0.0, -10.0)),
        ("SET_POSITION_TARGET_LOCAL_NED up 1e30 m", "air", local(0.0, 0.0, -1e30)),
        ("SET_POSITION_TARGET_LOCAL_NED 10,000 km", "air", local(1e7, 0.0, -10.0)),
        ("SET_POSITION_TARGET_LOCAL_NED vx inf", "air", local(vx=inf, vy=0.0, vz=0.0)),
        ("SET_POSITION_TARGET_LOCAL_NED vx NaN", "air", local(vx=nan, vy=0.0, vz=0.0, mask=vel_only)),
        ("SET_POSITION_TARGET_LOCAL_NED vy 1e30", "air", local(vx=0.0, vy=1e30, vz=0.0)),
        ("SET_POSITION_TARGET_LOCAL_NED vx 500 m/s", "air", local(vx=500.0, vy=0.0, vz=0.0)),
        ("SET_POSITION_TARGET_LOCAL_NED body 1e30 m", "air", local(1e30, 0.0, 0.0, frame=mav.MAV_FRAME_BODY_NED)),
        ("SET_POSITION_TARGET_LOCAL_NED offset 1e30 m", "air", local(0.0, 1e30, 0.0,
                                                                     frame=mav.MAV_FRAME_LOCAL_OFFSET_NED)),
        ("SET_POSITION_TARGET_LOCAL_NED frame 99", "air", local(1.0, 0.0, -10.0, frame=99)),
        ("SET_POSITION_TARGET_LOCAL_NED yaw rate 1e30", "air", local(vx=1.0, vy=0.0, vz=0.0, yaw_rate=1e30)),
        ("SET_POSITION_TARGET_GLOBAL_INT lat 200 deg", "air", glob(lat=2_000_000_000)),
        ("SET_POSITION_TARGET_GLOBAL_INT 10,000 km", "air", glob(lat=round(far_lat * 1e7))),
        ("SET_POSITION_TARGET_GLOBAL_INT alt 1e30 m", "air", glob(alt=1e30)),
        ("SET_POSITION_TARGET_GLOBAL_INT alt 1e30 m AMSL", "air", glob(alt=1e30, frame=GI)),
        ("SET_POSITION_TARGET_GLOBAL_INT alt inf", "air", glob(alt=inf)),
        ("SET_POSITION_TARGET_GLOBAL_INT alt NaN", "air", glob(alt=nan)),
        ("SET_POSITION_TARGET_GLOBAL_INT vx inf", "air", glob(vx=inf)),
        ("SET_POSITION_TARGET_GLOBAL_INT frame 99", "air", glob(frame=99)),
        ("SET_MODE without the custom flag", "air", set_mode(0, 4)),
        ("SET_MODE mode 9999", "air", set_mode(1, 9999)),
        ("SET_MODE mode 2^32-1", "air", set_mode(1, 2**32 - 1)),
        ("SET_MODE base 255 mode 0xDEADBEEF", "air", set_mode(255, 0xDEADBEEF)),
        ("NAV_TAKEOFF 1e30 m for system 7", "ground", long(TAKEOFF, p7=1e30, target=7)),
        ("DO_CHANGE_SPEED 1e9 for system 7", "air", long(SPEED, p1=1.0, p2=1e9, target=7)),
        ("SET_POSITION_TARGET_LOCAL_NED 1e30 for system 7", "air", local(1e30, 0.0, -10.0, target=7)),
        ("SET_MODE LAND for system 9", "air", set_mode(1, 9, target=9)),
        ("PARAM_SET RTL_ALT NaN", "air", (lambda g: mav.MAVLink_param_set_message(1, 1, b"RTL_ALT", nan, 9).pack(g), None)),
        ("PARAM_REQUEST_READ index 32767", "air",
         (lambda g: mav.MAVLink_param_request_read_message(1, 1, b"\x1b[2J", 32767).pack(g), None)),
        ("FILE_TRANSFER_PROTOCOL garbage", "air",
         (lambda g: mav.MAVLink_file_transfer_protocol_message(0, 1, 1, bytes(range(251))).pack(g), None)),
        ("REQUEST_DATA_STREAM all at 65535 Hz", "air",
         (lambda g: mav.MAVLink_request_data_stream_message(1, 1, 0, 65535, 1).pack(g), None)),
    ]  # fmt: skip
    for label, where, (packer, command) in cases:
        b = Bench("fixed_wing", 100.0) if where == "plane" else Bench(z=0.0 if where == "ground" else 50.0)
        try:
            judge(b, label, packer(b.gcs), command)
        finally:
            b.close()
    b = Bench()  # the control: a sane DO_REPOSITION (111 m north, 30 m above home) moves the intent there
    try:
        (pack, _), before = long(REPOSITION, p1=8.0, p5=MAV_ORIGIN[0] + 1e-3, p6=MAV_ORIGIN[1], p7=30.0), b.ep.intent()
        acks = [m.result for m in b.send(pack(b.gcs)) if m.get_type() == "COMMAND_ACK"]
        after = b.ep.intent()
        ok = acks == [mav.MAV_RESULT_ACCEPTED] and after != before and after.kind == "position"
        row.note(f"{tally['refused']} commands answered with a refusing COMMAND_ACK, {tally['counted']} inputs counted "
                 f"and dropped; control: a sane DO_REPOSITION {'moved' if ok else 'did NOT move'} the intent "
                 f"({after.kind} at {None if after.target_enu is None else after.target_enu.round(1).tolist()})")  # fmt: skip
    finally:
        b.close()


def mavlink_campaign(rows: dict[str, Row]) -> None:
    """Both ends of a MAVLink link against hostile input: the ground link and the simulated autopilot."""
    _mavlink_link_part(rows)
    _mavlink_endpoint_part(rows)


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
        mavlink_campaign(rows)
    finally:
        rclpy.try_shutdown()
    return rows


# -- full part: process faults of a running team ---------------------------------------------------------------------
KILL_KINDS = ("level1", "level2", "level3", "network", "recorder", "sim")  # every process kind of the pair team
DETECT_WITHIN = 3.0  # s wall, kill -> the supervisor's "died" event (issue 12's acceptance)
LOCKSTEP_WAIT = 5.0  # s wall: the longest the lockstep may stand still on a dead member (the acceptance)


CANARY = "/campaign/canary"  # std_msgs/UInt32, reliable: numbered messages whose recording is checked
CANARY_HZ = 20.0
FLUSH_PERIOD = 2.0  # s: the recorder's default flush_period (a kill -9 may lose what came after the last flush)
#: What the kill runs record: the bring-up's mission set, each vehicle's state and autopilot setpoints (the
#: 20 Hz reliable flow) and the canary.
RECORDED = (
    "/team/plan", "/team/tracks", "/team/performance", "/sim/ground_truth", "/sim/faults", CANARY,
    *(f"/{v}/{t}" for v in ("uav1", "uav2") for t in ("mission/task", "mission/status", "fdi/faults", "state",
                                                    "autopilot/setpoint", "formation/command")),
)  # fmt: skip


class _Probe:
    """One rclpy node in its own context: /clock (wall time of every advance) and /team/plan; with
    ``canary``, publishes numbered messages on CANARY at CANARY_HZ (wall clock) for the recording check."""

    def __init__(self, canary: bool = False) -> None:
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
        self.canary: list[tuple[int, int]] = []  # (number, wall ns) of every canary message sent
        self._canary_timer = None
        if canary:
            from std_msgs.msg import UInt32

            pub = self.node.create_publisher(UInt32, CANARY, names.COMMAND_QOS)

            def tick():
                n = len(self.canary) + 1
                pub.publish(UInt32(data=n))
                self.canary.append((n, time.time_ns()))

            self._canary_timer = self.node.create_timer(1.0 / CANARY_HZ, tick)

    def stop_canary(self) -> None:
        if self._canary_timer is not None:
            self._canary_timer.cancel()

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
               "--mcap", str(mcap), "--set", "recording.topics=[" + ", ".join(RECORDED) + "]"]  # fmt: skip
        probe = _Probe(canary=True)
        recorder_kills: list[int] = []  # wall ns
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
                if kind == "recorder":
                    recorder_kills.append(int(t_kill * 1e9))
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
            probe.stop_canary()
            probe.spin(3.0)  # the last canary messages reach the recorder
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
        row.note(f"{len(files)} MCAP files (one per recorder start), {len(bad)} do not open: {bad}")
        recording_losses(row, files, probe.canary, recorder_kills)


def _canary_numbers(path: Path) -> list[int]:
    """The numbers of the CANARY messages in an MCAP file (std_msgs/UInt32 in CDR: 4-byte header, uint32)."""
    import struct

    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    out, cid = [], None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Channel) and rec.topic == CANARY:
                    cid = rec.id
                elif isinstance(rec, Message) and rec.channel_id == cid and len(rec.data) >= 8:
                    endian = "<" if rec.data[1] == 1 else ">"
                    out.append(struct.unpack_from(endian + "I", rec.data, 4)[0])
        except Exception:  # noqa: BLE001 - a file cut by a kill: what precedes the cut
            pass
    return out


def canary_losses(sent: list[tuple[int, int]], recorded: set[int], kills: list[int],
                  allowance: float = FLUSH_PERIOD + 1.0) -> dict:  # fmt: skip
    """Classify every canary message that no recording file holds.

    `sent`: (number, wall ns) of each message; `recorded`: the numbers found in the files; `kills`: wall ns of
    each recorder kill. A message missing between the last one recorded before a kill and the first one after
    it was either sent before the kill (the recorder's unflushed last chunk: at most `allowance` s before the
    kill, else lost) or after it (no recorder was running: not a recording's loss). Missing before the first
    recorded message: sent before the recorder subscribed. Any other missing message is lost."""
    out = {"sent": len(sent), "recorded": len(recorded), "before": 0, "last_chunk": 0, "down": 0, "lost": 0,
           "last_chunk_s": 0.0, "lost_numbers": []}  # fmt: skip
    if not recorded:
        out["lost"] = len(sent)
        return out
    t_of = dict(sent)
    first = min(recorded)
    windows = []
    for k in kills:
        before = [n for n in recorded if t_of.get(n, 0) < k]
        after = [n for n in recorded if t_of.get(n, 0) > k]
        windows.append((max(before) if before else first, min(after) if after else math.inf, k))
    for n, t in sent:
        if n in recorded:
            continue
        if n < first:
            out["before"] += 1
            continue
        w = next((w for w in windows if w[0] < n < w[1]), None)
        if w is None:
            out["lost"] += 1
            out["lost_numbers"].append(n)
        elif t >= w[2]:
            out["down"] += 1
        elif (w[2] - t) * 1e-9 <= allowance:
            out["last_chunk"] += 1
            out["last_chunk_s"] = max(out["last_chunk_s"], (w[2] - t) * 1e-9)
        else:
            out["lost"] += 1
            out["lost_numbers"].append(n)
    return out


def recording_losses(row: Row, files: list[Path], sent: list[tuple[int, int]], kills: list[int]) -> None:
    """Messages lost by the recording of a kill run: the canary's numbers (every message the probe sent) and
    every one-writer topic's publication sequence numbers (`uav_sim_bridge.recording.sequence_gaps`)."""
    from uav_sim_bridge.recording import sequence_gaps

    recorded = {n for f in files for n in _canary_numbers(f)}
    c = canary_losses(sent, recorded, kills)
    gaps = [g for f in files for g in sequence_gaps(f) if g.checked]
    reliable = sum(g.missing for g in gaps if g.reliable)
    best_effort = sum(g.missing for g in gaps if not g.reliable)
    worst = sorted((g for g in gaps if g.reliable and g.missing), key=lambda g: -g.missing)[:3]
    lost = c["lost"] + reliable
    row.lost = str(lost)
    row.note(f"canary: {c['sent']} sent, {c['recorded']} recorded; not recorded: {c['before']} before the recorder "
             f"subscribed, {c['last_chunk']} in the last chunk before a kill (sent at most {c['last_chunk_s']:.1f} s "
             f"before it; flush period {FLUSH_PERIOD:.0f} s), {c['down']} while no recorder ran, {c['lost']} lost "
             f"{c['lost_numbers'][:5]}")  # fmt: skip
    row.note(f"topics: {len(gaps)} checked (one writer, per file); missing: {reliable} on reliable topics "
             f"{[(g.topic, g.missing) for g in worst]}, {best_effort} on best-effort topics")  # fmt: skip
    if lost:
        row.wrong += 1
        row.note("messages lost beyond the last chunk before a kill")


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
    lost = [int(r.lost) for r in rows.values() if r.lost.isdigit()]
    total_lost = str(sum(lost)) if lost else "-"
    lines.append(
        f"| {'total':40} | {tot['tried']:5} | {tot['deaths']:12} | {tot['wrong']:13} | {tot['clear']:12} | {tot['passed']:9} | {total_lost:>9} |"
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
