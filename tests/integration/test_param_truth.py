"""Every parameter of every agent, set at run time through its parameter service: applied or refused.

All agents run as users start them (`ros2 run`): the simulator with its network emulator,
recorder, mavlink_bridge and px4_hil, and the three level stacks. For each node the test sets
EVERY parameter its module declares (PARAMS), one request each, through rcl_interfaces'
SetParameters (what `ros2 param set` calls), to a valid value different from the current one:
- a parameter the module lists as LIVE must be accepted, read back with the new value by
  GetParameters, and the node must log the change on /rosout (the on_set line names it);
- every other parameter must be refused as read-only, and keep its value.
No parameter may be accepted and ignored. The node must declare nothing else (besides rclpy's
own use_sim_time and QoS overrides), so no undeclared parameter escapes the check.
"""

from __future__ import annotations

import importlib
import math
import time

from helpers.ros_harness import DATA

# (package, agent module, fully-qualified node name)
NODES = [
    ("uav_sim_bridge", "sim_bridge", "/sim/sim_bridge"),
    ("uav_sim_bridge", "network_emulator", "/sim/network_emulator"),
    ("uav_sim_bridge", "recorder", "/sim/recorder"),
    ("uav_sim_bridge", "mavlink_bridge", "/team/mavlink_bridge"),
    ("uav_sim_bridge", "px4_hil", "/sim/px4_hil"),
    ("uav_level1_vehicle", "sensing_agent", "/uav1/sensing_agent"),
    ("uav_level1_vehicle", "vehicle_control_agent", "/uav1/vehicle_control_agent"),
    ("uav_level1_vehicle", "communication_agent", "/uav1/communication_agent"),
    ("uav_level2_formation", "formation_control_agent", "/uav1/formation_control_agent"),
    ("uav_level2_formation", "obstacle_avoidance_agent", "/uav1/obstacle_avoidance_agent"),
    ("uav_level2_formation", "local_mission_planning_agent", "/uav1/local_mission_planning_agent"),
    ("uav_level2_formation", "fdi_agent", "/uav1/fdi_agent"),
    ("uav_level2_formation", "local_situation_awareness_agent", "/uav1/local_situation_awareness_agent"),
    ("uav_level3_planning", "mission_planning_agent", "/team/mission_planning_agent"),
    ("uav_level3_planning", "knowledge_fusion_agent", "/team/knowledge_fusion_agent"),
    ("uav_level3_planning", "global_situation_awareness_agent", "/team/global_situation_awareness_agent"),
    ("uav_level3_planning", "performance_measurement_agent", "/team/performance_measurement_agent"),
    ("uav_level3_planning", "qos_assessment_agent", "/team/qos_assessment_agent"),
    ("uav_level3_planning", "view_agent", "/team/view_agent"),
    ("uav_level3_planning", "foxglove_server", "/team/foxglove_server"),
    ("uav_level3_planning", "commander_console", "/team/commander_console"),
]
#: Valid new values where "a bit different" is not one (strings and lists of a live parameter).
SPECIAL = {
    ("network_emulator", "partitions"): "uav1|uav2",
    ("network_emulator", "partition_schedule"): ["100 200 uav1|uav2"],
    ("network_emulator", "bandwidth_scope"): "link",
}
RCLPY_OWN = ("use_sim_time", "qos_overrides.", "start_type_description_service")
PX4_PORT = 26110
FOXGLOVE_PORT = 26130
CONSOLE_PORT = 26140
MAV_PORT = 26120  # mavlink_bridge listens here (no autopilot answers)  # this engineer's port range (px4_hil listens on port + instance)


def _new_value(agent: str, p, current):
    if (agent, p.name) in SPECIAL:
        return SPECIAL[(agent, p.name)]
    if isinstance(current, bool):
        return not current
    if isinstance(current, int):
        hi = p.max if p.max is not None else current + 2
        return int(current + 1 if current + 1 <= hi else current - 1)
    if isinstance(current, float):
        lo = p.min if p.min is not None else -math.inf
        hi = p.max if p.max is not None else math.inf
        for cand in (current * 0.8 if current else 0.5, current * 1.25 if current else -0.5, (lo + hi) / 2, lo, hi):
            if math.isfinite(cand) and lo <= cand <= hi and cand != current:
                return float(cand)
        raise AssertionError(f"{agent}.{p.name}: no other value in [{lo}, {hi}]")
    if isinstance(current, str):
        return current + "_x"
    if isinstance(current, list):
        return [*current, "x"] if not current or isinstance(current[0], str) else [*current, current[0]]
    raise AssertionError(f"{agent}.{p.name}: unexpected type {type(current).__name__}")


def _start_everything(launcher, tmp_path) -> None:
    sim = ("-p", "use_sim_time:=true")
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")
    launcher.run("uav_sim_bridge", "network_emulator", *sim, "-p", "vehicles:=[uav1,uav2]", name="netem")
    launcher.run("uav_sim_bridge", "recorder", "-p", f"output:={tmp_path / 'rec.mcap'}", name="recorder")
    launcher.run(
        "uav_sim_bridge", "mavlink_bridge", "-p", f"links:=['uav9=udp://127.0.0.1:{MAV_PORT}']", name="mavlink_bridge"
    )
    launcher.run(
        "uav_sim_bridge", "px4_hil", "-p", f"port:={PX4_PORT}", "-p", "publish_clock:=false", "-p", "vehicle_id:=uav9",
        name="px4_hil",
    )  # fmt: skip
    launcher.run("uav_level3_planning", "foxglove_server", *sim, "-p", f"port:={FOXGLOVE_PORT}", name="foxglove")
    launcher.run("uav_level3_planning", "commander_console", *sim, "-p", f"port:={CONSOLE_PORT}", name="console")
    launcher.run("uav_level1_vehicle", "level1_stack", *sim, args=("--vehicles", "uav1"), name="level1")
    launcher.run("uav_level2_formation", "level2_stack", *sim, args=("--vehicles", "uav1"), name="level2")
    launcher.run(
        "uav_level3_planning", "level3_stack", *sim, "-p", "vehicles:=[uav1,uav2]",
        "-p", f"mission_file:={DATA / 'pair_mission.yaml'}", "-p", "auto_approve:=false", name="level3",
    )  # fmt: skip


def test_every_parameter_of_every_agent_is_applied_or_refused_as_read_only(launcher, probe, tmp_path):
    from rcl_interfaces.msg import Log
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    logs = probe.subscribe(
        Log,
        "/rosout",
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE),
    )
    _start_everything(launcher, tmp_path)
    probe.wait_for_nodes({fq for _, _, fq in NODES}, timeout=180.0)

    verdicts: dict[str, str] = {}
    failures: list[str] = []
    for pkg, agent, fq in NODES:
        mod = importlib.import_module(f"{pkg}.nodes.{agent}")
        live = set(getattr(mod, "LIVE", ()))
        declared = {p.name for p in mod.PARAMS}
        listed = probe.call(ListParameters, f"{fq}/list_parameters", ListParameters.Request(), timeout=60.0)
        extra = {n for n in listed.result.names if n not in declared and not n.startswith(RCLPY_OWN)}
        if extra:
            failures.append(f"{fq}: parameters outside the module's PARAMS (unchecked): {sorted(extra)}")

        def get(name: str, fq=fq):
            r = probe.call(GetParameters, f"{fq}/get_parameters", GetParameters.Request(names=[name]))
            return parameter_value_to_python(r.values[0]) if r.values else None

        current = {p.name: get(p.name) for p in mod.PARAMS}
        missing = sorted(k for k in current if k not in listed.result.names)
        if missing:
            failures.append(f"{fq}: declared in PARAMS but not on the node: {missing}")
        for p in mod.PARAMS:
            key = f"{fq} {p.name}"
            cur = current[p.name]
            if p.name in missing:
                continue
            if cur is None:  # a string list declared without a value (the recorder's `topics: []`)
                cur = []
            if not isinstance(cur, (bool, int, float, str)):
                cur = list(cur)
            new = _new_value(agent, p, cur)
            req = SetParameters.Request(parameters=[Parameter(p.name, value=new).to_parameter_msg()])
            n_logs = len(logs)
            res = probe.call(SetParameters, f"{fq}/set_parameters", req, timeout=30.0).results[0]
            now = get(p.name)
            if now is None and isinstance(cur, list):
                now = []
            if p.name in live:
                if not res.successful:
                    failures.append(f"{key}: live but refused {new!r}: {res.reason}")
                    continue
                if (list(now) if isinstance(new, list) else now) != new:
                    failures.append(f"{key}: accepted {new!r} but reads back {now!r}")
                    continue
                logger = fq.strip("/").replace("/", ".")
                deadline = time.monotonic() + 10.0

                def logged(n_logs=n_logs, logger=logger, name=p.name) -> bool:
                    return any(m.name == logger and name in m.msg for m in logs[n_logs:])

                while not logged() and time.monotonic() < deadline:
                    probe.spin_for(0.1)
                if not logged():
                    failures.append(f"{key}: accepted, but the node logged nothing about it (silently ignored?)")
                    continue
                verdicts[key] = "applied"
            else:
                if res.successful:
                    failures.append(f"{key}: not live, yet a set to {new!r} succeeded (silently ignored)")
                elif "read-only" not in res.reason:
                    failures.append(f"{key}: refused without saying it is read-only: {res.reason}")
                elif (list(now) if isinstance(cur, list) else now) != cur:
                    failures.append(f"{key}: refused but its value changed {cur!r} -> {now!r}")
                else:
                    verdicts[key] = "read-only"
    n_applied = sum(v == "applied" for v in verdicts.values())
    print(
        f"\n{len(verdicts)} parameters checked on {len(NODES)} nodes: {n_applied} applied, {len(verdicts) - n_applied} refused as read-only"
    )
    dead = [p.name for p in launcher.procs if not p.alive()]
    assert not dead, f"processes died while their parameters were set: {dead}"
    assert not failures, "\n".join(failures)
