"""The run recorder: an MCAP file written by a run opens with the `mcap` reader and
holds every topic of the run.

A two-vehicle team (sim_bridge on tests/data/pair.yaml in real time, the level-1
and level-2 stacks for uav1 and uav2, mission planning on pair_mission.yaml) runs
with /sim/recorder recording every topic. The topics the probe's graph shows with a
publisher during the run (except ones only the probe publishes, and hidden ones,
which the recorder leaves out by default as `ros2 bag record` does) must all be in
the file with messages; every message decodes with mcap_ros2, a few decode to the
values the nodes publish, and the publishers' sequence numbers show what was lost.
/rosout and /parameter_events are recorded too (nothing is excluded by default);
the probe changes one of its parameters during the run so that /parameter_events
has traffic after every subscription is up.
"""

from __future__ import annotations

import time
from collections import defaultdict

from helpers.ros_harness import start_pair_team

SIM = ("-p", "use_sim_time:=true")
VEHICLES = ("uav1", "uav2")


def _graph_topics(probe) -> dict[str, str]:
    """Topics with at least one publisher other than the probe itself: {name: type}."""
    me = probe.node.get_name()
    out = {}
    for name, types in probe.node.get_topic_names_and_types():
        if any(part.startswith("_") for part in name.split("/")):  # hidden: not recorded by default
            continue
        pubs = [
            i for i in probe.node.get_publishers_info_by_topic(name) if (i.node_name, i.node_namespace) != (me, "/")
        ]
        if pubs:
            out[name] = types[0]
    return out


def test_mcap_of_a_run_opens_and_holds_every_topic(launcher, probe, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from uav_sim_bridge.recording import sequence_gaps
    from uav_team_common import names
    from uav_team_msgs.msg import GuidanceCommand, TaskStatus

    out = tmp_path / "run" / "team.mcap"
    wall_start = time.time_ns()
    rec = launcher.run(
        "uav_sim_bridge", "recorder", *SIM, "-p", f"output:={out}", "-p", "discovery_period:=0.5", name="recorder"
    )
    probe.wait_for_nodes({"/sim/recorder"}, timeout=60.0)  # first, so it sees the team from its start
    start_pair_team(launcher)

    # The data path flows on both vehicles: mission -> spec -> formation -> avoidance.
    for v in VEHICLES:
        probe.wait_for_message(
            TaskStatus,
            names.vehicle_topic(v, names.MISSION_STATUS),
            names.COMMAND_QOS,
            timeout=90.0,
            where=lambda m: m.current_order == "follow_guidance",
        )
        probe.wait_for_message(
            GuidanceCommand, names.vehicle_topic(v, names.GUIDANCE_COMMAND), names.COMMAND_QOS, timeout=30.0
        )

    # Every topic the graph shows during the run, and the recorder subscribed to each of them.
    seen: dict[str, str] = {}
    deadline = time.monotonic() + 6.0
    while time.monotonic() < deadline:
        seen.update(_graph_topics(probe))
        probe.spin_for(0.5)

    def unsubscribed() -> set[str]:
        seen.update(_graph_topics(probe))
        return set(seen) - set(probe.endpoints("/sim/recorder")[1])

    probe.spin_until(lambda: not unsubscribed(), timeout=30.0, what="the recorder subscribing to every topic")
    probe.node.declare_parameter(f"recorder_test_{time.monotonic_ns()}", 1)  # traffic on /parameter_events
    probe.spin_for(3.0)  # every periodic topic (slowest: bearings, mission status at 1 Hz) publishes again
    assert not rec.output().count("Traceback"), rec.output()

    rec.stop()  # SIGTERM, as the launcher stops every node
    wall_end = time.time_ns()
    assert rec.proc.returncode == 0, rec.output()
    assert "wrote" in rec.output(), rec.output()

    # --- the file ---------------------------------------------------------------------
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        start = int(meta["recording"]["wall_clock_start_ns"])
        assert wall_start <= start <= wall_end and meta["recording"]["wall_clock_start"].startswith("20"), meta
        summary = reader.get_summary()
        assert summary is not None, "no summary: the file was not closed cleanly"
        stats = summary.statistics
        channels = {c.topic: c for c in summary.channels.values()}
        counts = {c.topic: stats.channel_message_counts.get(c.id, 0) for c in summary.channels.values()}

        missing = sorted(t for t in seen if t not in channels)
        # Event topics (fault reports) have publishers but no traffic in a nominal run: they must
        # be in the file as channels; every other topic must also carry messages.
        silent = {t for t, typ in seen.items() if typ == "uav_team_msgs/msg/FaultReport"}
        empty = sorted(t for t in seen if counts.get(t, 0) == 0 and t not in silent)
        assert not missing and not empty, (
            f"topics of the run missing from the file: {missing}, without messages: {empty}"
        )
        for topic, typ in seen.items():
            ch = channels[topic]
            schema = summary.schemas[ch.schema_id]
            assert (schema.name, schema.encoding, ch.message_encoding) == (typ, "ros2msg", "cdr"), topic
            assert ch.metadata.get("offered_qos_profiles", "").startswith("- history:"), topic

        first: dict[str, object] = {}
        times = defaultdict(list)  # topic -> [(log_time, publish_time)]
        n = 0
        for _, ch, msg, dec in reader.iter_decoded_messages():  # every message decodes
            n += 1
            first.setdefault(ch.topic, dec)
            times[ch.topic].append((msg.log_time, msg.publish_time))
        assert n == stats.message_count

    # --- values -----------------------------------------------------------------------
    for v in VEHICLES:
        state = first[f"/{v}/state"]
        assert state.vehicle_id == v and state.header.frame_id == "map"
        assert first[f"/{v}/sim/odom"].child_frame_id == f"{v}/base_link"
        assert first[f"/{v}/mission/task"].vehicle_id == v
        assert first[f"/{v}/formation/spec"].law == "bearing_circular"
        # log_time (receive) and publish_time (sent) are wall clock, within the run; sim time is in the data.
        lt, pt = times[f"/{v}/state"][-1]
        assert wall_start <= pt <= lt <= wall_end + 1e9, (wall_start, pt, lt, wall_end)
    assert first["/team/plan"].plan_id == "pair_orbit"
    assert {ta.vehicle_id for ta in first["/team/plan"].assignments} == set(VEHICLES)
    clock_ns = [lt for lt, _ in times["/clock"]]
    assert clock_ns == sorted(clock_ns)
    # No zero stamps anywhere (/rosout before the first /clock included): every time is in the run.
    every = [x for ts in times.values() for pair in ts for x in pair]
    assert min(every) >= wall_start - 1e9 and max(every) <= wall_end + 1e9, (min(every), max(every))
    assert len(times["/rosout"]) > 0

    # --- what was recorded, and what was lost (publisher sequence numbers) --------------
    # publish_time is the publisher's source timestamp, not the receipt time (it was the receipt time,
    # and every sequence number 0, while the recorder's callback did not take rclpy's MessageInfo).
    assert any(pt < lt for ts in times.values() for lt, pt in ts), "publish_time equals log_time everywhere"
    gaps = {g.topic: g for g in sequence_gaps(out)}
    single = {t for t in seen if len(probe.node.get_publishers_info_by_topic(t)) == 1}
    unnumbered = sorted(t for t in single if gaps[t].reason == "no publication sequence numbers recorded")
    assert not unnumbered, f"messages recorded without their publication sequence number on {unnumbered}"
    rows = [
        f"{g.topic:32s} {g.messages:6d} {'reliable   ' if g.reliable else 'best effort'} "
        + (f"missing {g.missing} ({100.0 * g.missing / (g.messages + g.missing):.1f} %)" if g.checked else g.reason)
        for g in gaps.values()
    ]
    span_s = (stats.message_end_time - stats.message_start_time) * 1e-9
    print(f"\nrecorded {stats.message_count} messages on {len(channels)} topics over {span_s:.1f} s (log time)")
    print("\n".join(rows))
    checked = [g for g in gaps.values() if g.checked]
    assert len(checked) >= len(single) // 2, "\n".join(rows)
    lost = {g.topic: g.missing for g in checked if g.reliable and g.missing}
    assert not lost, f"messages of reliable topics lost by the recording: {lost}\n" + "\n".join(rows)
    poor = [g.topic for g in checked if g.missing > 0.1 * (g.messages + g.missing) and g.messages >= 20]
    assert not poor, f"more than 10 % of the messages of best-effort topics lost on {poor}:\n" + "\n".join(rows)


def test_recorder_refuses_to_start_without_an_output(launcher):
    p = launcher.run("uav_sim_bridge", "recorder", name="recorder")
    assert p.wait(timeout=60.0) == 2, p.output()
    assert "output" in p.output(), p.output()


def _messages(path) -> list:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(ch.topic, m.log_time) for _, ch, m in make_reader(f).iter_messages()]


def test_kill_9_loses_at_most_the_last_chunk_and_a_restart_repairs_it_and_writes_a_new_file(launcher, probe, tmp_path):
    """SIGKILL mid-recording: the finished chunks (one per flush_period) survive. The cut file is
    repaired by `python -m uav_sim_bridge.recording recover` (and by a restarted recorder, which
    writes a new file beside it); the repaired file opens with the standard readers."""
    import os
    import shutil
    import signal
    import subprocess
    import sys

    from std_msgs.msg import String

    from uav_sim_bridge.recording import is_complete

    out = tmp_path / "k.mcap"
    rec = launcher.run(
        "uav_sim_bridge", "recorder", "-p", f"output:={out}", "-p", "topics:=[/k9_test]",
        "-p", "flush_period:=0.5", "-p", "discovery_period:=0.2", name="recorder",
    )  # fmt: skip
    pub = probe.node.create_publisher(String, "/k9_test", 10)
    probe.spin_until(lambda: pub.get_subscription_count() > 0, 60.0, "the recorder on /k9_test")
    sent_at = []
    for i in range(60):  # 3 s at 20 Hz
        pub.publish(String(data=f"m{i}"))
        sent_at.append(time.time_ns())
        probe.spin_for(0.05)
    probe.spin_for(1.0)  # at least one flush after the last message
    os.killpg(rec.proc.pid, signal.SIGKILL)
    rec.proc.wait(timeout=10.0)
    assert not is_complete(out), "a killed recorder cannot have written its footer"

    copy = tmp_path / "copy.mcap"
    shutil.copy(out, copy)
    fixed = tmp_path / "fixed.mcap"
    r = subprocess.run(
        [sys.executable, "-m", "uav_sim_bridge.recording", "recover", str(copy), str(fixed)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    got = _messages(fixed)
    # Everything before the last flush survives; the flush period was 0.5 s and 1 s passed since the last message.
    assert len(got) == 60, (len(got), r.stdout)
    assert all(t > 1e18 for _, t in got)  # wall clock, no zero stamps

    # A restart on the same output: the cut file is repaired in place and a new file is written.
    rec2 = launcher.run("uav_sim_bridge", "recorder", "-p", f"output:={out}", "-p", "topics:=[/k9_test]", name="rec2")
    new = tmp_path / "k_1.mcap"
    probe.spin_until(lambda: "recording /k9_test" in rec2.output(), 60.0, "the restarted recorder on /k9_test")
    probe.spin_for(1.0)  # its subscription matched (the killed one's may still linger in discovery)
    pub.publish(String(data="after the restart"))
    probe.spin_for(1.0)
    rec2.stop()
    assert rec2.proc.returncode == 0, rec2.output()
    assert is_complete(out) and len(_messages(out)) == 60, rec2.output()
    assert is_complete(new) and len(_messages(new)) == 1
    assert "repaired" in rec2.output() and str(new) in rec2.output(), rec2.output()
