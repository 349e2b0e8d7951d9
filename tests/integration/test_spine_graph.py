"""Every spine agent starts with `ros2 run` and shows the contract's graph.

ARCHITECTURE section 3: node names, namespaces, topics and types. Single-agent
executables serve uav1; the *_stack executables serve uav2 with the same names.
Then the data path is checked end to end on what the nodes publish.
"""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
SIM = ("-p", "use_sim_time:=true")

# fully-qualified node -> (published topics, subscribed topics), with types
VEHICLE_NODES = {
    "sensing_agent": (
        {
            "state": "uav_team_msgs/msg/VehicleState",
            "sensing/bearings": "uav_team_msgs/msg/BearingArray",
            "sensing/detections": "uav_team_msgs/msg/DetectionArray",
        },
        {"sim/odom": "nav_msgs/msg/Odometry", "/sim/ground_truth": "uav_team_msgs/msg/TrackArray"},
    ),
    "vehicle_control_agent": (
        {"autopilot/setpoint": "uav_team_msgs/msg/AutopilotSetpoint"},
        {"state": "uav_team_msgs/msg/VehicleState", "guidance/command": "uav_team_msgs/msg/GuidanceCommand"},
    ),
    "formation_control_agent": (
        {"formation/command": "uav_team_msgs/msg/GuidanceCommand"},
        {
            "formation/spec": "uav_team_msgs/msg/FormationSpec",
            "sensing/bearings": "uav_team_msgs/msg/BearingArray",
            "state": "uav_team_msgs/msg/VehicleState",
        },
    ),
    "obstacle_avoidance_agent": (
        {"guidance/command": "uav_team_msgs/msg/GuidanceCommand"},
        {
            "formation/command": "uav_team_msgs/msg/GuidanceCommand",
            "state": "uav_team_msgs/msg/VehicleState",
            "sensing/detections": "uav_team_msgs/msg/DetectionArray",
        },
    ),
    "local_mission_planning_agent": (
        {"formation/spec": "uav_team_msgs/msg/FormationSpec", "mission/status": "uav_team_msgs/msg/TaskStatus"},
        {"mission/task": "uav_team_msgs/msg/TaskAssignment"},
    ),
    "communication_agent": (
        {
            "/team/comm/broadcast": "uav_team_msgs/msg/TeamBroadcast",
            "comm/neighbors": "uav_team_msgs/msg/NeighborTable",
        },
        {"state": "uav_team_msgs/msg/VehicleState", "comm/rx": "uav_team_msgs/msg/TeamBroadcast"},
    ),
    "fdi_agent": (
        {"fdi/faults": "uav_team_msgs/msg/FaultReport", "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"},
        {"state": "uav_team_msgs/msg/VehicleState", "autopilot/status": "uav_team_msgs/msg/AutopilotStatus"},
    ),
}
LEVEL1 = ("sensing_agent", "vehicle_control_agent", "communication_agent")


def _abs(ns: str, topic: str) -> str:
    return topic if topic.startswith("/") else f"{ns}/{topic}"


def _check_node(probe, fq: str, pubs: dict[str, str], subs: dict[str, str]) -> list[str]:
    ns = fq.rsplit("/", 1)[0]
    got_pub, got_sub = probe.endpoints(fq)
    errors = []
    for kind, want, got in (("publishes", pubs, got_pub), ("subscribes", subs, got_sub)):
        for topic, typ in want.items():
            t = _abs(ns, topic)
            if typ not in got.get(t, []):
                errors.append(f"{fq} {kind} {t} [{typ}]: found {got.get(t)}")
    return errors


def test_spine_nodes_show_contract_names_topics_and_types(launcher, probe):
    launcher.run(
        "uav_sim_bridge",
        "sim_bridge",
        "-p",
        f"scenario_file:={DATA / 'pair.yaml'}",
        "-p",
        "real_time_factor:=1.0",
        name="sim",
    )
    for exe in VEHICLE_NODES:
        pkg = "uav_level1_vehicle" if exe in LEVEL1 else "uav_level2_formation"
        launcher.run(pkg, exe, "-r", "__ns:=/uav1", *SIM, name=f"uav1-{exe}")
    launcher.run("uav_level1_vehicle", "level1_stack", *SIM, args=("--vehicles", "uav2"), name="level1_stack")
    launcher.run("uav_level2_formation", "level2_stack", *SIM, args=("--vehicles", "uav2"), name="level2_stack")
    launcher.run(
        "uav_level3_planning",
        "mission_planning_agent",
        *SIM,
        "-p",
        f"mission_file:={DATA / 'pair_mission.yaml'}",
        name="l3",
    )

    expected = {f"/{v}/{n}" for v in ("uav1", "uav2") for n in VEHICLE_NODES} | {
        "/sim/sim_bridge",
        "/team/mission_planning_agent",
    }
    probe.wait_for_nodes(expected, timeout=90.0)

    def graph_errors() -> list[str]:
        errs = []
        for v in ("uav1", "uav2"):
            for n, (pubs, subs) in VEHICLE_NODES.items():
                errs += _check_node(probe, f"/{v}/{n}", pubs, subs)
        sim_pubs = {"/clock": "rosgraph_msgs/msg/Clock", "/sim/ground_truth": "uav_team_msgs/msg/TrackArray"}
        sim_subs = {}
        for v in ("uav1", "uav2"):
            sim_pubs[f"/{v}/sim/odom"] = "nav_msgs/msg/Odometry"
            sim_pubs[f"/{v}/autopilot/status"] = "uav_team_msgs/msg/AutopilotStatus"
            sim_subs[f"/{v}/autopilot/setpoint"] = "uav_team_msgs/msg/AutopilotSetpoint"
        errs += _check_node(probe, "/sim/sim_bridge", sim_pubs, sim_subs)
        l3_pubs = {"/team/plan": "uav_team_msgs/msg/TeamPlan"}
        l3_pubs.update({f"/{v}/mission/task": "uav_team_msgs/msg/TaskAssignment" for v in ("uav1", "uav2")})
        errs += _check_node(probe, "/team/mission_planning_agent", l3_pubs, {})
        return errs

    # A node is in the graph as soon as it exists; its endpoints follow as its constructor creates them. With
    # seventeen processes starting at once on two cores (a fresh clone compiles every import: the suite runs
    # with PYTHONDONTWRITEBYTECODE) that took over 60 s once in CI: wait up to 180 s.
    try:
        probe.spin_until(lambda: not graph_errors(), timeout=180.0, what="the contract's topics on every node")
    except TimeoutError:
        assert graph_errors() == []  # shows which node lacks which topic
    assert "uav_team_msgs/srv/VehicleCommand" in probe.services("/uav1/vehicle_control_agent").get(
        "/uav1/vehicle_control/command", []
    )
    assert "uav_team_msgs/srv/ApprovePlan" in probe.services("/team/mission_planning_agent").get(
        "/team/approve_plan", []
    )


@pytest.mark.parametrize("vehicle", ["uav1", "uav2"])
def test_single_agents_and_stacks_fly_the_data_path(launcher, probe, vehicle):
    """Plan -> task -> spec -> bearings -> formation command -> guidance -> setpoint, on published data."""
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint, BearingArray, GuidanceCommand, TaskStatus, VehicleState

    launcher.run(
        "uav_sim_bridge",
        "sim_bridge",
        "-p",
        f"scenario_file:={DATA / 'pair.yaml'}",
        "-p",
        "real_time_factor:=2.0",
        name="sim",
    )
    if vehicle == "uav1":  # single-agent executables for one vehicle, the stack for the other
        for pkg, exe in (
            ("uav_level1_vehicle", "sensing_agent"),
            ("uav_level1_vehicle", "vehicle_control_agent"),
            ("uav_level2_formation", "formation_control_agent"),
            ("uav_level2_formation", "obstacle_avoidance_agent"),
            ("uav_level2_formation", "local_mission_planning_agent"),
        ):
            launcher.run(pkg, exe, "-r", "__ns:=/uav1", *SIM, name=exe)
    else:
        launcher.run("uav_level1_vehicle", "level1_stack", *SIM, args=("--vehicles", "uav2"), name="level1_stack")
        launcher.run("uav_level2_formation", "level2_stack", *SIM, args=("--vehicles", "uav2"), name="level2_stack")
    launcher.run(
        "uav_level3_planning",
        "mission_planning_agent",
        *SIM,
        "-p",
        f"mission_file:={DATA / 'pair_mission.yaml'}",
        name="l3",
    )

    t = lambda rel: names.vehicle_topic(vehicle, rel)  # noqa: E731
    state = probe.wait_for_message(VehicleState, t(names.STATE), names.SENSOR_QOS, timeout=60.0)
    assert state.vehicle_id == vehicle and state.header.frame_id == "map"
    bearings = probe.wait_for_message(BearingArray, t(names.BEARINGS), names.SENSOR_QOS, timeout=30.0)
    kinds = {(b.source_type, b.source_id) for b in bearings.bearings}
    other = "uav2" if vehicle == "uav1" else "uav1"
    assert (1, "t1") in kinds and (0, other) in kinds, kinds
    assert all(0.0 <= b.bearing < 6.2832 for b in bearings.bearings)
    status = probe.wait_for_message(
        TaskStatus,
        t(names.MISSION_STATUS),
        names.COMMAND_QOS,
        timeout=30.0,
        where=lambda m: m.current_order == "follow_guidance",
    )
    assert status.task_id == "orbit_t1" and status.state == TaskStatus.STATE_ACTIVE
    fc = probe.wait_for_message(GuidanceCommand, t(names.FORMATION_COMMAND), names.COMMAND_QOS, timeout=30.0)
    assert fc.law == "bearing_circular" and fc.mode == GuidanceCommand.MODE_HEADING_RATE
    assert abs(fc.heading_rate) <= 9.80665 * 0.5774 / 15.0 + 1e-6  # saturated at 30 deg bank
    # Vehicle control flies the safe command: some setpoint carries a guidance turn rate as its feed-forward.
    guidance = probe.subscribe(GuidanceCommand, t(names.GUIDANCE_COMMAND), names.COMMAND_QOS)
    setpoints = probe.subscribe(AutopilotSetpoint, t(names.AUTOPILOT_SETPOINT), names.COMMAND_QOS)

    def matched() -> bool:
        rates = {round(g.heading_rate, 9) for g in guidance if g.law == "bearing_circular"}
        return any(
            s.mode == AutopilotSetpoint.MODE_HEADING_ALT_SPEED and round(s.yaw_rate, 9) in rates for s in setpoints
        )

    probe.spin_until(matched, timeout=30.0, what="a setpoint flying the guidance command")
    sp = setpoints[-1]
    # The law holds the speed relative to the target at V = 15 m/s from the measured airspeed, so its airspeed
    # command moves a little about 15; vehicle control flies it within the envelope.
    assert sp.altitude == pytest.approx(100.0) and 0.9 * 15.0 <= sp.airspeed <= 1.1 * 15.0, sp.airspeed
    assert sp.header.stamp.sec > 0 or sp.header.stamp.nanosec > 0  # stamped on the simulator's clock
