"""network_emulator between /team/comm/broadcast and every /<id>/comm/rx, on wall time.

1000 broadcasts from two senders (100/s) through the running node: the loss and latency the
receivers measure are the configured ones within 10 %, and /sim/network/stats reports the same.
Then range and a partition set at run time through the parameter service.
"""

from __future__ import annotations

import math
import time

import pytest

LOSS, LATENCY, JITTER = 0.2, 0.1, 0.02
N_MESSAGES = 1000  # from two senders
PERIOD = 0.02  # s between the two senders' rounds: 100 broadcasts/s
VEHICLES = ("uav1", "uav2", "uav3", "uav4")  # uav3 and uav4 only listen
LINE = ("uav1", "uav2", "uav3")  # the range and partition test's team
SENDERS = ("uav1", "uav2")
NODE = "/sim/network_emulator"


def _broadcast(probe, pub, sender: str, seq: int, pos: tuple[float, float, float]):
    from uav_team_msgs.msg import TeamBroadcast

    m = TeamBroadcast(vehicle_id=sender, seq=seq)
    m.header.stamp = probe.node.get_clock().now().to_msg()
    m.header.frame_id = "map"
    m.position.x, m.position.y, m.position.z = pos
    m.battery_fraction = math.nan
    pub.publish(m)
    return m


def _wire_up(probe, received: dict, vehicles: tuple[str, ...]):
    """Receivers on every /<id>/comm/rx as {id: [(msg, arrival s)]} (deep queues: the test must not drop)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from uav_team_common import names
    from uav_team_msgs.msg import TeamBroadcast

    node = probe.node
    deep = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=2 * N_MESSAGES)
    topics = [names.vehicle_topic(v, names.COMM_RX) for v in vehicles]

    def keep(box: list):
        # The arrival time is the middleware's reception stamp (the same system clock as the
        # senders' header stamps), not when this process got round to the callback.
        return lambda m, info: box.append((m, info["received_timestamp"] * 1e-9))

    for v, topic in zip(vehicles, topics, strict=True):
        received[v] = []
        node.create_subscription(TeamBroadcast, topic, keep(received[v]), deep)
    pub = node.create_publisher(TeamBroadcast, names.TEAM_BROADCAST, names.SENSOR_QOS)
    probe.spin_until(
        lambda: pub.get_subscription_count() > 0 and all(node.count_publishers(t) > 0 for t in topics),
        timeout=60.0,
        what=f"{NODE} on {names.TEAM_BROADCAST} and every comm/rx",
    )
    probe.spin_for(1.0)  # let the emulator's side of discovery finish too
    return pub


def test_measured_loss_and_latency_match_the_configured_values_and_team_qos_reports_them(launcher, probe):
    from rclpy.serialization import serialize_message

    from uav_team_common import names
    from uav_team_msgs.msg import LinkQualityArray

    launcher.run(
        "uav_sim_bridge",
        "network_emulator",
        "-p",
        f"vehicles:=[{', '.join(VEHICLES)}]",
        "-p",
        f"loss:={LOSS}",
        "-p",
        f"latency_mean:={LATENCY}",
        "-p",
        f"latency_jitter:={JITTER}",
        "-p",
        "seed:=3",
        "-p",
        "stats_window:=120.0",  # the report covers the whole run
        "-p",
        "stats_rate:=2.0",
        "-p",
        "connected_timeout:=10.0",
        name="net",
    )
    received: dict[str, list] = {}
    reports = probe.subscribe(LinkQualityArray, names.SIM_NETWORK_STATS, names.COMMAND_QOS)
    pub = _wire_up(probe, received, VEHICLES)
    positions = {"uav1": (0.0, 0.0, 100.0), "uav2": (300.0, 0.0, 100.0)}

    sizes = set()
    t_next = time.monotonic()
    for k in range(N_MESSAGES // len(SENDERS)):
        for s in SENDERS:
            sizes.add(len(serialize_message(_broadcast(probe, pub, s, k, positions[s]))))
        t_next += PERIOD
        while (left := t_next - time.monotonic()) > 0:
            probe.executor.spin_once(timeout_sec=left)
    probe.spin_for(LATENCY + JITTER + 1.0)

    # What the receivers measured.
    per_link: dict[tuple[str, str], list[float]] = {}
    for r, box in received.items():
        seen = set()
        for m, t_rx in box:
            assert m.vehicle_id != r, f"{r} received its own broadcast"
            assert (m.vehicle_id, m.seq) not in seen, f"{r} received {m.vehicle_id} #{m.seq} twice"
            seen.add((m.vehicle_id, m.seq))
            stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
            per_link.setdefault((m.vehicle_id, r), []).append(t_rx - stamp)
    links = [(s, r) for s in SENDERS for r in VEHICLES if r != s]
    assert sorted(per_link) == sorted(links)
    offered = N_MESSAGES // len(SENDERS) * len(links)  # each broadcast goes to the three other vehicles
    delivered = sum(len(v) for v in per_link.values())
    latencies = [x for v in per_link.values() for x in v]
    loss = 1.0 - delivered / offered
    latency = sum(latencies) / len(latencies)
    print(
        f"\nmeasured over {offered} link messages: loss {loss:.4f} (configured {LOSS}), latency mean {latency:.4f} s "
        f"max {max(latencies):.4f} s min {min(latencies):.4f} s (configured {LATENCY} +- {JITTER} s)"
    )
    assert loss == pytest.approx(LOSS, rel=0.10)
    assert latency == pytest.approx(LATENCY, rel=0.10)
    # Latency is never below the configured spread; above it only by delivery and scheduling delays
    # (publication, transport, a busy machine: allow a few outliers).
    assert min(latencies) >= LATENCY - JITTER - 1e-3
    late = [x for x in latencies if x > LATENCY + JITTER + 0.02]
    assert len(late) <= 0.05 * len(latencies), f"{len(late)} of {len(latencies)} later than {LATENCY + JITTER + 0.02} s"

    # What /sim/network/stats reports: the same links, loss and latency, and the rates of what went through.
    n_reports = len(reports)
    probe.spin_until(lambda: len(reports) > n_reports, timeout=5.0, what="a /team/qos report after the run")
    report = {(q.from_id, q.to_id): q for q in reports[-1].links}
    assert set(report) == {(s, r) for s in VEHICLES for r in VEHICLES if s != r}
    (size,) = sizes  # every broadcast serializes to the same number of bytes
    for s, r in links:
        q = report[(s, r)]
        measured = 1.0 - len(per_link[(s, r)]) / (N_MESSAGES // len(SENDERS))
        print(f"  {s}->{r}: reported loss {q.loss_rate:.4f} (received: {measured:.4f}), latency {q.latency_mean:.4f} s")
        assert q.loss_rate == pytest.approx(measured, abs=0.01)
        assert q.latency_mean == pytest.approx(LATENCY, rel=0.10)
        # The emulator measures from its reception to its publication: within what the receiver saw.
        assert LATENCY + 0.8 * JITTER <= q.latency_max <= max(per_link[(s, r)]) + 1e-3
        assert q.connected and q.rate > 0.0
        assert q.bandwidth / q.rate == pytest.approx(size, rel=1e-6)  # bytes per delivered message
    assert sum(report[k].loss_rate for k in links) / len(links) == pytest.approx(LOSS, rel=0.10)
    for s, r in (("uav3", "uav1"), ("uav4", "uav2"), ("uav3", "uav4")):  # never sent: nothing measured
        q = report[(s, r)]
        assert not q.connected and q.rate == 0.0 and math.isnan(q.loss_rate) and math.isnan(q.latency_mean)


def _set(probe, client, **values):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    future = client.call_async(req)
    probe.spin_until(future.done, timeout=10.0, what=f"{NODE}/set_parameters {values}")
    return future.result().results[0]


def test_range_cuts_links_and_a_partition_set_at_run_time_splits_the_team(launcher, probe):
    from rcl_interfaces.srv import SetParameters

    launcher.run(
        "uav_sim_bridge",
        "network_emulator",
        "-p",
        f"vehicles:=[{', '.join(LINE)}]",
        "-p",
        "range:=1000.0",
        name="net",
    )
    received: dict[str, list] = {}
    pub = _wire_up(probe, received, LINE)
    client = probe.node.create_client(SetParameters, f"{NODE}/set_parameters")
    probe.spin_until(client.service_is_ready, timeout=30.0, what=f"{NODE}/set_parameters")
    # uav1 -- 500 m -- uav2 -- 900 m -- uav3: uav1 and uav3 are 1400 m apart, out of range.
    positions = {"uav1": (0.0, 0.0, 100.0), "uav2": (500.0, 0.0, 100.0), "uav3": (1400.0, 0.0, 100.0)}

    def heard(first_seq: int) -> set[tuple[str, str]]:
        """(sender, receiver) pairs of a few rounds of broadcasts from everyone, seq >= first_seq."""
        for k in range(first_seq, first_seq + 5):
            for s in LINE:
                _broadcast(probe, pub, s, k, positions[s])
            probe.spin_for(0.02)
        probe.spin_for(0.5)
        return {(m.vehicle_id, r) for r, box in received.items() for m, _ in box if m.seq > first_seq}

    assert heard(0) == {("uav1", "uav2"), ("uav2", "uav1"), ("uav2", "uav3"), ("uav3", "uav2")}

    assert _set(probe, client, partitions="uav1,uav2|uav3").successful
    assert heard(100) == {("uav1", "uav2"), ("uav2", "uav1")}

    bad = _set(probe, client, partitions="uav1||uav3")
    assert not bad.successful and "empty vehicle id" in bad.reason
    fixed = _set(probe, client, seed=5)
    assert not fixed.successful and "read-only" in fixed.reason

    assert _set(probe, client, partitions="", range=0.0).successful
    assert heard(200) == {(s, r) for s in LINE for r in LINE if s != r}


def test_a_malformed_partition_schedule_is_refused_at_start_naming_the_parameter(launcher):
    net = launcher.run(
        "uav_sim_bridge", "network_emulator", "-p", "partition_schedule:=['30 10 uav1|uav2']", name="net"
    )
    assert net.wait(timeout=60.0) == 2, net.output()
    assert "parameter 'partition_schedule': entry 0 '30 10 uav1|uav2': expected 0 <= START < END" in net.output()


def test_under_sim_time_latency_and_the_partition_schedule_follow_the_simulated_clock(launcher, probe):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    from uav_team_common import names

    launcher.run(
        "uav_sim_bridge",
        "network_emulator",
        "-p",
        "use_sim_time:=true",
        "-p",
        "vehicles:=[uav1, uav2]",
        "-p",
        "latency_mean:=2.0",
        "-p",
        "partition_schedule:=['20 30 uav1|uav2']",
        name="net",
    )
    clock_pub = probe.node.create_publisher(Clock, names.CLOCK, names.CLOCK_QOS)
    received: dict[str, list] = {}
    pub = _wire_up(probe, received, ("uav1", "uav2"))

    def set_clock(t: float) -> None:
        for _ in range(5):  # best effort: say it a few times
            clock_pub.publish(Clock(clock=Time(sec=int(t), nanosec=int(round((t % 1.0) * 1e9)))))
            probe.spin_for(0.05)

    def got(seq: int) -> bool:
        return any(m.seq == seq for m, _ in received["uav2"])

    def send_at(t: float, seq: int) -> None:
        set_clock(t)
        _broadcast(probe, pub, "uav1", seq, (0.0, 0.0, 100.0))
        probe.spin_for(0.5)  # received at t: the clock moves on only afterwards

    send_at(10.0, 1)
    set_clock(11.9)
    probe.spin_for(0.5)
    assert not got(1), "delivered before the simulated latency had passed"
    set_clock(12.1)
    probe.spin_until(lambda: got(1), timeout=10.0, what="the message once sim time passed 12 s")

    send_at(25.0, 2)  # inside the scheduled partition
    set_clock(28.0)
    probe.spin_for(0.5)
    assert not got(2), "delivered across a scheduled partition"
    send_at(30.0, 3)  # the partition has ended
    set_clock(32.5)
    probe.spin_until(lambda: got(3), timeout=10.0, what="a message after the partition ended")
