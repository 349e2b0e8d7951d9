"""Level-3 picture of a flying pair: performance, QoS and global situation agents publish what ground truth says."""

from __future__ import annotations

import math

from helpers.ros_harness import start_pair_team


def _truth_distance(m) -> float:
    p = {t.track_id: t.position for t in m.tracks}
    a, b = p["uav1"], p["uav2"]
    return math.dist((a.x, a.y, a.z), (b.x, b.y, b.z))


def test_performance_qos_and_situation_of_a_flying_pair(launcher, probe):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from uav_team_common import names
    from uav_team_msgs.msg import LinkQualityArray, SituationPicture, TeamPerformance, TrackArray

    sim_time = ("-p", "use_sim_time:=true")
    start_pair_team(launcher, network=True)
    for agent in ("performance_measurement_agent", "qos_assessment_agent", "global_situation_awareness_agent"):
        launcher.run("uav_level3_planning", agent, *sim_time, name=agent)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)

    perf = probe.wait_for_message(
        TeamPerformance, names.TEAM_PERFORMANCE, names.COMMAND_QOS, timeout=60.0,
        where=lambda m: m.formation_id == "pair_orbit/orbit_t1" and math.isfinite(m.current_min_separation),
    )  # fmt: skip
    probe.spin_until(lambda: truth, 10.0, "ground truth")
    assert perf.radius_predicted == 100.0 and perf.tasks_total == 1 and perf.collisions == 0
    assert abs(perf.current_min_separation - _truth_distance(truth[-1])) < 30.0  # 1 s of flight at 15 m/s, both ways
    assert perf.min_separation <= perf.current_min_separation
    assert list(perf.min_separation_pair) == ["uav1", "uav2"]

    qos = probe.wait_for_message(
        LinkQualityArray, names.TEAM_QOS, names.COMMAND_QOS, timeout=30.0,
        where=lambda m: len(m.links) == 2 and all(lk.connected for lk in m.links),
    )  # fmt: skip
    assert qos.mission_quality > 0.8 and qos.alerts == [], (qos.mission_quality, qos.alerts)
    assert all(lk.loss_rate < 0.2 and lk.latency_mean < 0.2 for lk in qos.links)

    sit = probe.wait_for_message(
        SituationPicture, names.TEAM_SITUATION, names.COMMAND_QOS, timeout=30.0,
        where=lambda m: len(m.vehicles) == 2 and all(v.available for v in m.vehicles),
    )  # fmt: skip
    probe.spin_until(lambda: truth, 10.0, "ground truth")
    gt = {t.track_id: t.position for t in truth[-1].tracks}
    for v in sit.vehicles:
        assert v.task_id == "orbit_t1"
        assert math.dist((v.position.x, v.position.y), (gt[v.vehicle_id].x, gt[v.vehicle_id].y)) < 30.0

    # cut the radio: the QoS agent reports the partition from what the receivers no longer hear
    client = probe.node.create_client(SetParameters, "/sim/network_emulator/set_parameters")
    probe.spin_until(client.service_is_ready, 30.0, "network_emulator parameters")
    fut = client.call_async(
        SetParameters.Request(parameters=[Parameter("partitions", value="uav1|uav2").to_parameter_msg()])
    )
    probe.spin_until(fut.done, 10.0, "set partitions")
    assert fut.result().results[0].successful
    cut = probe.wait_for_message(
        LinkQualityArray, names.TEAM_QOS, names.COMMAND_QOS, timeout=30.0,
        where=lambda m: any("partitioned" in a for a in m.alerts),
    )  # fmt: skip
    assert cut.mission_quality == 0.0 and not any(lk.connected for lk in cut.links)
