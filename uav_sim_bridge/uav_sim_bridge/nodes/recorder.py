"""recorder: write every topic of a run (or a chosen set) to one MCAP file.

Node /sim/recorder. Every `discovery_period` it looks at the graph
(get_topic_names_and_types) and subscribes to each new topic that has a
publisher and passes the filter, with a serialized (raw=True) subscription whose
QoS matches every publisher: reliable only if all publishers are reliable,
transient local only if all are (so latched plans and tasks are recorded too),
as rosbag2 does. When a later publisher would not match, the subscription is
made again with the weaker QoS.

Each message goes to the file as received (CDR bytes), with the schema rosbag2's
MCAP storage writes (`ros2msg`, the full definition text from the installed .msg
files), sequence = the publisher's sequence number, and times in **wall
clock** (UTC ns since the epoch), as `ros2 bag record` writes them without
--use-sim-time and as Foxglove's timeline expects: log_time = the receive time,
publish_time = the publisher's source timestamp (both never 0, also for /rosout
before the first /clock). Simulated time stays in the data: /clock and each
message's header.stamp (Foxglove: "log time" vs. "header stamp" ordering). A
metadata record `recording` holds the wall-clock start (ISO 8601 and ns) and the
simulated time at start. docs/recording.md says more.

The file gets its summary and footer when the node ends (SIGINT, SIGTERM,
shutdown); `ros2 bag info/play` and Foxglove read it. A finished chunk is written
out every `flush_period`, so a kill -9 loses at most that much; such a file lacks
its footer: `python -m uav_sim_bridge.recording recover FILE` repairs it, and a
recorder started again on the same `output` repairs it itself and writes a new
file beside it (<stem>_1.mcap, ...) instead of refusing.
"""

from __future__ import annotations

import atexit
import functools
import importlib
import os
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

from uav_sim_bridge.recording import (
    DefinitionNotFound,
    McapRunWriter,
    OfferedQoS,
    TopicFilter,
    fresh_path,
    full_definition,
    is_complete,
    qos_profiles_yaml,
    repair_in_place,
    request_policies,
    starts_with_header,
)
from uav_team_common.names import SIM_NS
from uav_team_common.params import READ_ONLY_NOTE, Param, declare, on_set, set_timer_rate
from uav_team_common.runtime import AgentConfigError, run_agent

PARAMS = (
    Param(
        "output",
        "",
        "Path of the .mcap file to write (required; parent directories are made; if it exists, a new "
        "<stem>_<n>.mcap beside it, after repairing it if a crash left it without its footer)",
    ),
    Param("topics", [], "Topics to record, absolute names; empty = every topic"),
    Param("exclude", [], "Regular expressions (searched anywhere in the name); a matching topic is not recorded"),
    Param("include_hidden", False, "Also record hidden topics (a name part starting with '_', e.g. action internals)"),
    Param("discovery_period", 1.0, "How often the graph is searched for new topics and publishers", "s", 0.05, 3600.0),
    Param("queue_depth", 100, "History depth of each subscription (keep last)", "", 1, 100000),
    Param(
        "flush_period",
        2.0,
        "Write out the current chunk this often (what a hard kill can lose); 0 = at the end only",
        "s",
        0.0,
        3600.0,
    ),
)
LIST_PARAMS = ("topics", "exclude")
#: Parameters `ros2 param set` applies while the node runs; the rest are read-only.
LIVE = ("discovery_period", "flush_period")


def _declare_string_lists(node: Node, params: tuple[Param, ...]) -> dict[str, list[str]]:
    """String-list parameters; an empty list from YAML or `-p x:=[]` arrives unset and means []."""
    out = {}
    for p in params:
        try:
            descriptor = ParameterDescriptor(
                description=p.description, read_only=True, additional_constraints=READ_ONLY_NOTE
            )
            value = node.declare_parameter(p.name, Parameter.Type.STRING_ARRAY, descriptor).value
        except InvalidParameterTypeException as exc:
            raise ValueError(f"parameter '{p.name}': expected a list of strings ({exc})") from exc
        out[p.name] = [str(v) for v in (value or [])]
    return out


def _offer(info: TopicEndpointInfo) -> OfferedQoS:
    q = info.qos_profile
    return OfferedQoS(
        history=q.history.name.lower(),
        depth=int(q.depth),
        reliability=q.reliability.name.lower(),
        durability=q.durability.name.lower(),
        deadline_ns=q.deadline.nanoseconds,
        lifespan_ns=q.lifespan.nanoseconds,
        liveliness=q.liveliness.name.lower(),
        liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def _message_class(type_name: str):
    """The generated Python class of `pkg/msg/Type` (rosidl_runtime_py when present)."""
    try:
        from rosidl_runtime_py.utilities import get_message

        return get_message(type_name)
    except ImportError:
        pkg, ns, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


@dataclass
class _Topic:
    name: str
    type_name: str
    msg_class: type
    has_header: bool
    reliability: str
    durability: str
    publishers: int
    sub: Subscription | None = None


class Recorder(Node):
    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("recorder", namespace=namespace or SIM_NS)
        scalars = tuple(p for p in PARAMS if p.name not in LIST_PARAMS)
        p = declare(self, scalars, live=LIVE)
        p.update(_declare_string_lists(self, tuple(p_ for p_ in PARAMS if p_.name in LIST_PARAMS)))
        if not p["output"]:
            raise AgentConfigError("parameter 'output' (path of the .mcap file) is required")
        self.output = Path(os.path.expanduser(p["output"])).resolve()
        if self.output.exists():
            self.output = self._after_restart(self.output)
        self.filter = TopicFilter(p["topics"], p["exclude"], p["include_hidden"])
        self.depth = p["queue_depth"]
        self.topics: dict[str, _Topic] = {}
        self.skipped: set[str] = set()  # topics that cannot be recorded (unknown type, ...)

        try:
            self.output.parent.mkdir(parents=True, exist_ok=True)
            self.writer = McapRunWriter(self.output, ros_distro=os.environ.get("ROS_DISTRO", "jazzy"))
        except OSError as exc:
            raise AgentConfigError(f"cannot write {self.output}: {exc}") from exc
        atexit.register(self.close)
        self.wall_start_ns = time.time_ns()
        self.writer.add_metadata(
            "recording",
            {
                "wall_clock_start": datetime.fromtimestamp(self.wall_start_ns * 1e-9, UTC).isoformat(),
                "wall_clock_start_ns": str(self.wall_start_ns),
                "sim_time_at_start_ns": str(self.get_clock().now().nanoseconds),
                "use_sim_time": str(bool(self.get_parameter("use_sim_time").value)).lower(),
                "time_base": "log_time, publish_time: wall clock (UTC ns since the epoch), as ros2 bag record; "
                "simulated time: /clock and header.stamp",
            },
        )
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # keeps discovering while sim time stands still
        self._wall = wall
        self._discovery_timer = self.create_timer(p["discovery_period"], self._discover, clock=wall)
        self._flush_timer = None
        self._set_flush_period(p["flush_period"])
        on_set(
            self,
            scalars,
            {
                "discovery_period": lambda v: set_timer_rate(self._discovery_timer, 1.0 / v),
                "flush_period": self._set_flush_period,
            },
        )
        self.get_logger().info(
            f"recording {'every topic' if not self.filter.topics else sorted(self.filter.topics)} to {self.output}"
        )
        self._discover()

    def _set_flush_period(self, period: float) -> None:
        """Write out the chunk every `period` s of wall time (0: only at the end)."""
        if self._flush_timer is not None:
            self.destroy_timer(self._flush_timer)
            self._flush_timer = None
        if period > 0.0:
            self._flush_timer = self.create_timer(period, self.writer.flush, clock=self._wall)

    def _after_restart(self, old: Path) -> Path:
        """A recorder started again on an existing file: repair it if a crash cut it, write a new one."""
        if not is_complete(old):
            try:
                res = repair_in_place(old)
            except OSError as exc:
                raise AgentConfigError(f"{old} exists and cannot be repaired: {exc}") from exc
            self.get_logger().warn(
                f"{old} had no footer (the recorder was killed?): repaired in place, "
                f"{res.messages} messages on {res.channels} topics kept"
            )
        new = fresh_path(old)
        self.get_logger().info(f"{old} exists: recording to {new} instead")
        return new

    # --- graph -------------------------------------------------------------------------
    def _discover(self) -> None:
        if self.writer.closed:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self.skipped or not self.filter.accepts(name):
                continue
            rec = self.topics.get(name)
            if rec is None:
                self._add(name, types)
            elif self.count_publishers(name) != rec.publishers:
                self._recheck(rec)

    def _offers(self, name: str, type_name: str) -> list[TopicEndpointInfo]:
        return [i for i in self.get_publishers_info_by_topic(name) if i.topic_type == type_name]

    def _qos(self, reliability: str, durability: str) -> QoSProfile:
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if durability == "transient_local"
            else DurabilityPolicy.VOLATILE,
        )

    def _add(self, name: str, types: list[str]) -> None:
        type_name = types[0]
        infos = self._offers(name, type_name)
        if not infos:
            return  # no publisher yet: its QoS decides ours, so wait for one
        if len(types) > 1:
            self.get_logger().warn(f"{name} carries several types {types}; recording {type_name} only")
        try:
            msg_class = _message_class(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self.get_logger().warn(f"not recording {name}: type {type_name} is not importable here ({exc})")
            self.skipped.add(name)
            return
        has_header = False
        try:
            encoding, definition = full_definition(type_name)
            schema_id = self.writer.add_schema(type_name, encoding, definition)
            has_header = encoding == "ros2msg" and starts_with_header(definition)
        except (DefinitionNotFound, ValueError, RecursionError) as exc:
            self.get_logger().warn(f"{name}: no message definition for {type_name} ({exc}); recorded without schema")
            schema_id = 0
        offers = [_offer(i) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos} - {"INVALID"}
        self.writer.add_topic(name, schema_id, qos_profiles_yaml(offers), hashes.pop() if len(hashes) == 1 else "")
        rel, dur = request_policies(offers)
        rec = _Topic(name, type_name, msg_class, has_header, rel, dur, self.count_publishers(name))
        self._subscribe(rec)
        self.topics[name] = rec
        self.get_logger().info(f"recording {name} [{type_name}] ({rel}, {dur})")

    def _recheck(self, rec: _Topic) -> None:
        """A publisher came or went: keep the subscription unless a publisher would not match it."""
        infos = self._offers(rec.name, rec.type_name)
        rec.publishers = self.count_publishers(rec.name)
        if not infos:
            return
        rel, dur = request_policies([_offer(i) for i in infos])
        weaker = (rec.reliability == "reliable" and rel != "reliable") or (
            rec.durability == "transient_local" and dur != "transient_local"
        )
        if weaker:
            self.get_logger().warn(f"{rec.name}: a new publisher needs {rel}, {dur}; subscribing again with it")
            rec.reliability, rec.durability = rel, dur
            if rec.sub is not None:
                self.destroy_subscription(rec.sub)
            self._subscribe(rec)

    def _subscribe(self, rec: _Topic) -> None:
        qos = self._qos(rec.reliability, rec.durability)
        rec.sub = self.create_subscription(
            rec.msg_class, rec.name, functools.partial(self._on_message, rec), qos, raw=True
        )

    # --- data --------------------------------------------------------------------------
    def _on_message(self, rec: _Topic, data: bytes, info: dict) -> None:
        """``info`` (rclpy's MessageInfo) is passed because the signature takes two arguments and no default:
        with ``info=None`` rclpy delivers the message only, and every message was written with its receipt
        time as publish_time and sequence 0."""
        if self.writer.closed:
            return
        now = time.time_ns()  # wall clock, also under use_sim_time (rosbag2 without --use-sim-time)
        info = info if isinstance(info, dict) else {}
        sent = info.get("source_timestamp") or 0
        seq = info.get("publication_sequence_number")
        self.writer.write(rec.name, data, now, sent if sent > 0 else now, seq if seq and seq < 2**32 else 0)

    def close(self) -> None:
        """Finish the MCAP (summary, footer) and close the file; safe to call more than once."""
        if self.writer.closed:
            return
        self.writer.close()
        text = (
            f"wrote {sum(self.writer.counts.values())} messages on {len(self.writer.channels)} topics to {self.output}"
        )
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after SIGINT/SIGTERM the context (and /rosout) is already shut down
            print(f"[recorder] {text}", file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args=None) -> int:
    try:
        return run_agent(Recorder, args)
    except RCLError as exc:
        # A SIGTERM that lands while the executor builds its wait set surfaces as "context is
        # not valid" instead of ExternalShutdownException; run_agent's finally has already
        # closed the file by then, so this is a clean stop.
        if "context is not valid" in str(exc):
            return 0
        raise
