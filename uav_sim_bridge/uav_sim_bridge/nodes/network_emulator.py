"""network_emulator (/sim): the radio between the vehicles' communication agents.

    ros2 run uav_sim_bridge network_emulator --ros-args -p vehicles:="[uav1, uav2, uav3]" \
        -p range:=2000.0 -p loss:=0.05 -p latency_mean:=0.05 -p latency_jitter:=0.02 -p use_sim_time:=true

Subscribes  /team/comm/broadcast (TeamBroadcast, best effort): what each vehicle transmits
            /sim/faults (FaultReport, reliable, transient local): the simulator's injected faults;
            while a FAULT_COMM_LOSS is active on a vehicle its radio is down - every broadcast
            from and to it is dropped (reason link_down in the statistics)
Publishes   /<id>/comm/rx (TeamBroadcast, best effort): what vehicle <id> receives - every other
            vehicle's broadcast, unchanged, after range, partition, loss, bandwidth and latency
            (the model: uav_sim_bridge/network.py)
            /sim/network/stats (LinkQualityArray, reliable): ground-truth statistics of every directed link
            at `stats_rate`, over the last `stats_window` seconds

Vehicles are the `vehicles` parameter plus every sender seen. Each delayed message goes
out when the node clock (sim time under the simulator) reaches its delivery time: one
timer, re-armed for the earliest message in flight. The latency in /sim/network/stats is the
measured one, from this node's reception to its publication.
Partitions: `partition_schedule` (times from the emulator's time origin: 0 of sim
time, or the node's start on wall time) and `partitions`, which - like the link
parameters - can be changed at run time through the node's parameter services
(rcl_interfaces/srv/SetParameters), e.g.
``ros2 param set /sim/network_emulator partitions "uav1,uav2|uav3"``.
"""

from __future__ import annotations

import math
import re

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from uav_sim_bridge.network import Groups, LinkModel, NetworkModel, PartitionWindow, parse_groups, parse_schedule
from uav_team_common import names
from uav_team_common.params import Param, declare
from uav_team_common.runtime import run_agent
from uav_team_msgs.msg import FaultReport, LinkQuality, LinkQualityArray, TeamBroadcast

PARAMS = (
    Param(
        "vehicles",
        [""],
        "Vehicles that receive before they first send (senders are added when seen); empty entries are ignored",
    ),
    Param("range", 0.0, "Largest sender-receiver distance a message crosses; 0 = unlimited", "m", 0.0, 1e7),
    Param("loss", 0.0, "Probability that a message is lost on a link (independent per link and message)", "", 0.0, 1.0),
    Param("latency_mean", 0.0, "Mean latency added to every delivered message", "s", 0.0, 60.0),
    Param(
        "latency_jitter",
        0.0,
        "Half-width of the uniform spread of the latency about its mean (clipped at 0)",
        "s",
        0.0,
        60.0,
    ),
    Param(
        "bandwidth", 0.0, "Cap on serialized bytes per second (see bandwidth_scope); 0 = unlimited", "bytes/s", 0.0, 1e9
    ),
    Param(
        "bandwidth_scope",
        "receiver",
        "'receiver': one cap shared by all a vehicle receives; 'link': one cap per sender-receiver pair",
    ),
    Param("queue_limit", 1.0, "Longest a message waits for bandwidth before it is dropped", "s", 0.0, 60.0),
    Param(
        "partitions",
        "",
        "Groups that cannot hear each other, e.g. 'uav1,uav2|uav3' (unlisted ids form one more group); '' = none",
    ),
    Param(
        "partition_schedule",
        [""],
        "Timed partitions 'START END GROUPS', e.g. '30 60 uav1|uav2,uav3' (s from the time origin; END may be inf)",
    ),
    Param("seed", 0, "Seed of the loss and latency draws (one stream per link)", "", 0, 2**31 - 1),
    Param("stats_rate", 1.0, "Rate of /sim/network/stats", "Hz", 0.01, 100.0),
    Param("stats_window", 5.0, "Sliding window of the link statistics", "s", 0.1, 3600.0),
    Param(
        "connected_timeout", 1.0, "A link is connected while its last delivery is at most this old", "s", 0.01, 3600.0
    ),
)

#: Parameters that may change at run time (the rest take effect only at start).
LINK_PARAMS = ("range", "loss", "latency_mean", "latency_jitter", "bandwidth", "bandwidth_scope", "queue_limit")
DYNAMIC = (*LINK_PARAMS, "partitions", "partition_schedule")
#: What gen_config.py marks live (the rest is read-only).
LIVE = DYNAMIC

#: The team's broadcasts arrive best effort (SENSOR_QOS), from every vehicle: a deeper queue than
#: SENSOR_QOS's 5 so that a short stall of this process is not an unmodelled loss.
BROADCAST_IN_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=500,
)

MIN_WAIT_NS = 20_000  # shortest delivery timer period (20 us)

_VEHICLE_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")  # one ROS name token: becomes /<id>/comm/rx


def _configure(values: dict) -> tuple[LinkModel, tuple[PartitionWindow, ...], Groups]:
    """The link model, partition schedule and run-time partition; ValueError naming the parameter."""
    try:
        link = LinkModel(**{k: values[k] for k in LINK_PARAMS}).validate()
    except ValueError as exc:
        name, _, why = str(exc).partition(": ")  # the core's message starts with the field name
        raise ValueError(f"parameter '{name}': {why}") from None
    return link, _parsed("partition_schedule", parse_schedule, values), _parsed("partitions", parse_groups, values)


def _parsed(name: str, parse, values: dict):
    try:
        return parse(values[name])
    except ValueError as exc:
        raise ValueError(f"parameter '{name}': {exc}") from None


class NetworkEmulator(Node):
    def __init__(self) -> None:
        super().__init__("network_emulator", namespace=names.SIM_NS)
        p = declare(self, PARAMS, live=LIVE)
        vehicles = [v.strip().strip("/") for v in p["vehicles"] if v.strip()]
        bad = [v for v in vehicles if not _VEHICLE_ID.match(v)]
        if bad:
            raise ValueError(f"parameter 'vehicles': {bad} are not vehicle ids (a letter, then letters, digits, _)")
        link, schedule, partition = _configure(p)
        self.model = NetworkModel(
            link,
            seed=p["seed"],
            vehicles=vehicles,
            schedule=schedule,
            stats_window=p["stats_window"],
            connected_timeout=p["connected_timeout"],
        )
        self.model.set_partition(partition)
        # Time origin: 0 of the simulated clock, or the wall time at start.
        self.t0 = 0.0 if self.get_parameter("use_sim_time").value else self._clock_s()
        self.rx_pubs = {}
        for v in self.model.vehicles:
            self._rx_pub(v)
        self.unnamed = 0
        self.pub_qos = self.create_publisher(LinkQualityArray, names.SIM_NETWORK_STATS, names.COMMAND_QOS)
        self.create_subscription(TeamBroadcast, names.TEAM_BROADCAST, self._on_broadcast, BROADCAST_IN_QOS, raw=True)
        self.comm_faults: dict[str, set[float]] = {}  # vehicle -> onset times of its active comm_loss faults
        self.create_subscription(FaultReport, names.SIM_FAULTS, self._on_fault, names.EVENT_QOS)
        self.delivery_timer = self.create_timer(1.0, self._on_delivery_timer, autostart=False)
        self.create_timer(1.0 / p["stats_rate"], self._publish_stats)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"vehicles {list(self.model.vehicles)} (+ every sender); {link}; "
            f"{len(schedule)} scheduled partitions, now {p['partitions'] or 'none'}; seed {p['seed']}"
        )

    # -- time -----------------------------------------------------------------------
    def _clock_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _now(self) -> float:
        """Emulator time: s since the time origin, on the node clock."""
        return self._clock_s() - self.t0

    # -- traffic --------------------------------------------------------------------
    def _rx_pub(self, vid: str):
        pub = self.rx_pubs.get(vid)
        if pub is None:
            pub = self.rx_pubs[vid] = self.create_publisher(
                TeamBroadcast, names.vehicle_topic(vid, names.COMM_RX), names.SENSOR_QOS
            )
        return pub

    def _on_broadcast(self, raw: bytes) -> None:
        msg = deserialize_message(raw, TeamBroadcast)
        vid = msg.vehicle_id.strip().strip("/")
        if not _VEHICLE_ID.match(vid):
            self.unnamed += 1
            self.get_logger().warn(
                f"dropped a broadcast with vehicle_id {msg.vehicle_id!r} (not a vehicle id); {self.unnamed} so far",
                throttle_duration_sec=5.0,
            )
            return
        if vid not in self.rx_pubs:
            self._rx_pub(vid)
            self.get_logger().info(f"new vehicle {vid}: now {len(self.rx_pubs)} vehicles")
        pos = (msg.position.x, msg.position.y, msg.position.z)
        now = self._now()
        self.model.offer(vid, now, pos, len(raw), payload=raw)
        self._deliver(now)  # undelayed messages go out at once

    def _deliver(self, now: float) -> None:
        """Publish every message due by now; arm the timer for the next one."""
        for d in self.model.due(now):
            self._rx_pub(d.receiver).publish(d.payload)  # the sender's bytes, unchanged
        nxt = self.model.next_due()
        if nxt is None:
            self.delivery_timer.cancel()
            return
        # ceil: never wake before the due time; a floor keeps a zero period from spinning.
        self.delivery_timer.timer_period_ns = max(MIN_WAIT_NS, math.ceil((nxt - now) * 1e9))
        self.delivery_timer.reset()

    def _on_delivery_timer(self) -> None:
        self._deliver(self._now())

    def _on_fault(self, msg: FaultReport) -> None:
        """Ground truth of an injected fault: a comm_loss takes the vehicle's radio down while it lasts."""
        if msg.fault != FaultReport.FAULT_COMM_LOSS:
            return
        vid = msg.vehicle_id.strip().strip("/")
        active = self.comm_faults.setdefault(vid, set())
        if msg.active:
            active.add(msg.onset_time)
        else:
            active.discard(msg.onset_time)
        down = bool(active)
        if down != (vid in self.model.links_down):
            self.model.set_link_down(vid, down)
            self.get_logger().warn(f"{vid}: radio {'down (comm_loss fault)' if down else 'back up'}")

    # -- statistics -----------------------------------------------------------------
    def _publish_stats(self) -> None:
        out = LinkQualityArray()
        out.header.stamp = self.get_clock().now().to_msg()
        out.mission_quality = math.nan  # assessed by the qos_assessment_agent, not here
        for s in self.model.link_stats(self._now()):
            out.links.append(
                LinkQuality(
                    from_id=s.sender,
                    to_id=s.receiver,
                    latency_mean=s.latency_mean,
                    latency_max=s.latency_max,
                    loss_rate=s.loss_rate,
                    rate=s.rate,
                    bandwidth=s.bandwidth,
                    connected=s.connected,
                )
            )
        self.pub_qos.publish(out)

    # -- run-time changes -----------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        ours = {q.name for q in PARAMS}
        changed = {q.name: q.value for q in params if q.name in ours}
        fixed = sorted(set(changed) - set(DYNAMIC))
        if fixed:
            return SetParametersResult(successful=False, reason=f"{fixed} take effect only at start")
        if not changed:
            return SetParametersResult(successful=True)
        current = {k: self.get_parameter(k).value for k in DYNAMIC}
        current.update(changed)
        try:
            link, schedule, partition = _configure(current)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if link != self.model.link:
            self.model.set_link(link)
        self.model.set_schedule(schedule)
        self.model.set_partition(partition)
        self.get_logger().info(f"changed {sorted(changed)}: {link}; partitions now {current['partitions'] or 'none'}")
        return SetParametersResult(successful=True)


def main(args=None) -> int:
    return run_agent(NetworkEmulator, args)
