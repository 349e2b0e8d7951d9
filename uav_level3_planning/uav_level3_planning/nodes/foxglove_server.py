"""foxglove_server (level 3, /team): a Foxglove WebSocket server streaming the team's topics live.

    ros2 run uav_level3_planning foxglove_server --ros-args -p use_sim_time:=true -p port:=8765
    # then in Foxglove: Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765,
    # and import the layout uav_level3_planning/config/foxglove_layout.json

Streams every topic of the graph that `topics` names or that matches a
`vehicle_topics` suffix under a vehicle namespace (/<id>/state, ...), as the
foxglove_bridge of ROS does: serialized CDR straight from DDS (no decoding
here), each channel with its type's complete ``ros2msg`` definition
(core/msgdef.py), so Foxglove decodes TF, markers and every uav_team_msgs type.
Topics are found every `discover_period` s; each is subscribed with the QoS
its publishers offer (reliable / transient local only if every publisher is),
so latched topics like /team/plan arrive at once. Under `use_sim_time` the
server advertises Foxglove's Time capability and broadcasts /clock, so the
app's clock is the simulation's and TF lookups match the stamps.
Binds `host` (127.0.0.1 by default: loopback only) and `port` (0 = any free port;
the port is logged).
"""

from __future__ import annotations

import fnmatch
import time

import foxglove
from foxglove import Capability, Channel, Schema
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uav_level3_planning.core.msgdef import full_definition
from uav_team_common.names import CLOCK_QOS
from uav_team_common.params import Param, declare
from uav_team_common.runtime import AgentConfigError, run_agent

TEAM_TOPICS = [
    "/tf",
    "/tf_static",
    "/team/markers",
    "/team/plan",
    "/team/situation",
    "/team/tracks",
    "/team/performance",
    "/team/qos",
    "/diagnostics",
    "/rosout",
    "/clock",
]
VEHICLE_TOPICS = ["state", "mission/status", "mission/task", "fdi/faults", "autopilot/status", "guidance/command"]
PARAMS = (
    Param("host", "127.0.0.1", "Address the WebSocket server binds (127.0.0.1 = this machine only)"),
    Param("port", 8765, "TCP port of the WebSocket server (0 = any free port, logged)", "", 0, 65535),
    Param("topics", TEAM_TOPICS, "Topics to stream (shell patterns allowed, e.g. /team/*)"),
    Param("vehicle_topics", VEHICLE_TOPICS, "Per-vehicle topics to stream, relative to /<id>/"),
    Param("discover_period", 2.0, "How often the graph is searched for new topics", "s", 0.1, 60.0),
)


def qos_for(infos) -> QoSProfile:
    """A subscription QoS compatible with every publisher of a topic (reliable / latched only if all are)."""
    reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def wanted(topic: str, patterns: list[str], vehicle_suffixes: list[str]) -> bool:
    if any(fnmatch.fnmatchcase(topic, p) for p in patterns):
        return True
    parts = topic.strip("/").split("/", 1)
    return len(parts) == 2 and parts[0] not in ("team", "sim") and parts[1] in vehicle_suffixes


class FoxgloveServer(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("foxglove_server", namespace=namespace)
        p = declare(self, PARAMS)
        self.patterns = [t for t in p["topics"] if t]
        self.vehicle_suffixes = [t.strip("/") for t in p["vehicle_topics"] if t.strip("/")]
        self.sim_time = self.get_parameter("use_sim_time").value
        caps = [Capability.Time] if self.sim_time else []
        try:
            self.server = foxglove.start_server(
                name="uav-team", host=p["host"], port=p["port"], capabilities=caps, supported_encodings=["cdr"]
            )
        except Exception as e:  # the sdk raises its own error types for a port in use / a bad host
            raise AgentConfigError(f"cannot start the Foxglove server on {p['host']}:{p['port']}: {e}") from e
        self.port = self.server.port
        self.channels: dict[str, Channel] = {}
        self.failed: set[str] = set()
        if self.sim_time:
            self.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)
        self.create_timer(p["discover_period"], self._discover)
        self._discover()
        self.get_logger().info(f"Foxglove WebSocket server on ws://{p['host']}:{self.port} (Foxglove: Open connection)")

    def _on_clock(self, m: Clock) -> None:
        self.server.broadcast_time(m.clock.sec * 1_000_000_000 + m.clock.nanosec)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if (
                topic in self.channels
                or topic in self.failed
                or not wanted(topic, self.patterns, self.vehicle_suffixes)
            ):
                continue
            if len(types) != 1:
                self.failed.add(topic)
                self.get_logger().warn(f"not streaming {topic}: published with several types {types}")
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher, whose QoS decides ours
            type_name = types[0]
            try:
                definition = full_definition(type_name)
                msg_type = _import(type_name)
            except (FileNotFoundError, ValueError, ImportError, AttributeError) as e:
                self.failed.add(topic)
                self.get_logger().warn(f"not streaming {topic} ({type_name}): {e}")
                continue
            ch = Channel(
                topic,
                message_encoding="cdr",
                schema=Schema(name=type_name, encoding="ros2msg", data=definition.encode()),
            )
            self.channels[topic] = ch
            qos = qos_for(infos)
            self.create_subscription(msg_type, topic, self._logger_for(ch), qos, raw=True)
            self.get_logger().info(f"streaming {topic} ({type_name})")

    def _logger_for(self, ch: Channel):
        def log(data: bytes) -> None:
            ns = self.get_clock().now().nanoseconds if self.sim_time else time.time_ns()
            ch.log(bytes(data), log_time=ns)

        return log

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def _import(type_name: str):
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def main(args=None) -> int:
    return run_agent(FoxgloveServer, args)
