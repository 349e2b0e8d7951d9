#!/usr/bin/env python3
"""SROS2 access-control policy of a team, generated from the contract's names (uav_team_common.names).

One enclave per agent (``/<vehicle>/<agent>`` for the per-vehicle agents, ``/team/<agent>`` and
``/sim/<agent>`` for the others) with exactly the topics it publishes and subscribes, the services it
serves and calls and the actions it serves and calls; and, for the ``*_stack`` processes (one DDS
participant hosts a level's agents for every vehicle: one enclave per process), one enclave per stack
with the union of its agents' permissions. docs/security.md gives the commands that turn the policy
into a keystore (sros2 is in apt's ros-jazzy-sros2; the PyPI wheels here have no DDS security).

    python scripts/sros2_policies.py --vehicles uav1,uav2,uav3 -o policy.xml
    ros2 security generate_artifacts -k keys -p policy.xml     # keystore + one enclave per agent

Every per-vehicle name below is a constant of uav_team_common.names; a renamed topic changes the policy
(the unit test checks the policy against the names module and that it is well-formed).
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from uav_team_common import names as N


@dataclass(frozen=True)
class Agent:
    """What one agent may do on the graph (per-vehicle names are relative to its namespace)."""

    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    reply: tuple[str, ...] = ()  # services it serves
    request: tuple[str, ...] = ()  # services it calls
    execute: tuple[str, ...] = ()  # actions it serves
    call: tuple[str, ...] = ()  # actions it calls
    per_vehicle_subscribe: tuple[str, ...] = field(default=())  # per-vehicle topics of every vehicle (team agents)
    per_vehicle_publish: tuple[str, ...] = field(default=())


#: per-vehicle agents (namespace /<vehicle>), from their nodes' publishers, subscriptions, services, clients
VEHICLE_AGENTS: dict[str, Agent] = {
    "sensing_agent": Agent(
        publish=(N.STATE, N.BEARINGS, N.DETECTIONS),
        subscribe=(N.SIM_ODOM, N.SIM_GPS, N.SIM_GROUND_TRUTH, N.AUTOPILOT_STATUS),
    ),
    "vehicle_control_agent": Agent(
        publish=(N.AUTOPILOT_SETPOINT,),
        subscribe=(N.STATE, N.GUIDANCE_COMMAND, N.AUTOPILOT_STATUS),
        reply=(N.VEHICLE_COMMAND_SRV,),
    ),
    "communication_agent": Agent(publish=(N.TEAM_BROADCAST, N.COMM_NEIGHBORS), subscribe=(N.STATE, N.COMM_RX)),
    "formation_control_agent": Agent(
        publish=(N.FORMATION_COMMAND,), subscribe=(N.FORMATION_SPEC, N.BEARINGS, N.STATE, N.COMM_NEIGHBORS)
    ),
    "obstacle_avoidance_agent": Agent(
        publish=(N.GUIDANCE_COMMAND,),
        subscribe=(N.FORMATION_COMMAND, N.STATE, N.DETECTIONS, N.COMM_NEIGHBORS, N.LOCAL_SITUATION),
    ),
    "local_mission_planning_agent": Agent(
        publish=(N.FORMATION_SPEC, N.MISSION_STATUS),
        subscribe=(N.MISSION_TASK, N.STATE),
        request=(N.VEHICLE_COMMAND_SRV,),
    ),
    "local_situation_awareness_agent": Agent(
        publish=(N.LOCAL_SITUATION,), subscribe=(N.STATE, N.DETECTIONS, N.COMM_NEIGHBORS)
    ),
    "fdi_agent": Agent(
        publish=(N.FDI_FAULTS, N.DIAGNOSTICS),
        subscribe=(N.STATE, N.AUTOPILOT_STATUS, N.AUTOPILOT_SETPOINT, N.COMM_NEIGHBORS),
        request=(N.VEHICLE_COMMAND_SRV,),
    ),
}
#: team-level and simulator agents: (namespace, node) -> permissions
TEAM_AGENTS: dict[tuple[str, str], Agent] = {
    ("/team", "mission_planning_agent"): Agent(
        publish=(N.TEAM_PLAN,),
        subscribe=(N.TEAM_TRACKS,),
        reply=(N.APPROVE_PLAN_SRV, N.SUBMIT_MISSION_SRV),
        execute=(N.EXECUTE_MISSION_ACTION,),
        per_vehicle_publish=(N.MISSION_TASK,),
        per_vehicle_subscribe=(N.STATE, N.MISSION_STATUS, N.FDI_FAULTS),
    ),
    ("/team", "knowledge_fusion_agent"): Agent(publish=(N.TEAM_TRACKS,), per_vehicle_subscribe=(N.BEARINGS, N.STATE)),
    ("/team", "global_situation_awareness_agent"): Agent(
        publish=(N.TEAM_SITUATION,),
        subscribe=(N.TEAM_PLAN, N.TEAM_TRACKS),
        per_vehicle_subscribe=(N.STATE, N.MISSION_STATUS, N.FDI_FAULTS, N.LOCAL_SITUATION),
    ),
    ("/team", "performance_measurement_agent"): Agent(
        publish=(N.TEAM_PERFORMANCE,),
        subscribe=(N.TEAM_PLAN, N.TEAM_TRACKS),
        per_vehicle_subscribe=(N.STATE, N.MISSION_STATUS),
    ),
    ("/team", "qos_assessment_agent"): Agent(
        publish=(N.TEAM_QOS,), subscribe=(N.TEAM_PLAN,), per_vehicle_subscribe=(N.COMM_NEIGHBORS, N.STATE)
    ),
    ("/team", "commander"): Agent(
        subscribe=(N.TEAM_PLAN, N.TEAM_QOS, N.TEAM_PERFORMANCE, N.TEAM_TRACKS, N.TEAM_SITUATION),
        request=(N.SUBMIT_MISSION_SRV, N.APPROVE_PLAN_SRV),
        call=(N.EXECUTE_MISSION_ACTION,),
        per_vehicle_subscribe=(N.MISSION_STATUS, N.FDI_FAULTS),
    ),
    ("/sim", "sim_bridge"): Agent(
        publish=(N.CLOCK, N.SIM_GROUND_TRUTH, N.SIM_FAULTS, N.DIAGNOSTICS),
        reply=(N.SPAWN_VEHICLE_SRV, N.REMOVE_VEHICLE_SRV, N.SET_WIND_SRV, N.INJECT_FAULT_SRV),
        per_vehicle_publish=(N.SIM_ODOM, N.SIM_GPS, N.AUTOPILOT_STATUS),
        per_vehicle_subscribe=(N.AUTOPILOT_SETPOINT,),
    ),
    ("/sim", "network_emulator"): Agent(
        publish=(N.SIM_NETWORK_STATS,),
        subscribe=(N.TEAM_BROADCAST, N.SIM_FAULTS),
        per_vehicle_publish=(N.COMM_RX,),
    ),
}
#: what every rclpy node does: logging, parameter events, its parameter services, sim time
COMMON_PUBLISH = ("/rosout", "/parameter_events")
COMMON_SUBSCRIBE = (N.CLOCK, "/parameter_events")
PARAM_SERVICES = (
    "~/describe_parameters",
    "~/get_parameter_types",
    "~/get_parameters",
    "~/list_parameters",
    "~/set_parameters",
    "~/set_parameters_atomically",
    "~/get_type_description",
)
#: the *_stack executables: which per-vehicle agents each hosts (one participant: one enclave)
STACKS = {
    "level1_stack": ("sensing_agent", "vehicle_control_agent", "communication_agent"),
    "level2_stack": (
        "formation_control_agent",
        "obstacle_avoidance_agent",
        "local_mission_planning_agent",
        "local_situation_awareness_agent",
        "fdi_agent",
    ),
}


def _abs(ns: str, name: str, node: str) -> str:
    if name.startswith("/"):
        return name
    if name.startswith("~/"):
        return f"{ns.rstrip('/')}/{node}/{name[2:]}"
    return f"{ns.rstrip('/')}/{name}"


def _grants(ns: str, node: str, a: Agent, vehicles: list[str]) -> dict[str, set[str]]:
    g: dict[str, set[str]] = {k: set() for k in ("publish", "subscribe", "reply", "request", "execute", "call")}
    g["publish"] |= {_abs(ns, t, node) for t in (*a.publish, *COMMON_PUBLISH)}
    g["subscribe"] |= {_abs(ns, t, node) for t in (*a.subscribe, *COMMON_SUBSCRIBE)}
    g["reply"] |= {_abs(ns, s, node) for s in (*a.reply, *PARAM_SERVICES)}
    g["request"] |= {_abs(ns, s, node) for s in a.request}
    g["execute"] |= {_abs(ns, s, node) for s in a.execute}
    g["call"] |= {_abs(ns, s, node) for s in a.call}
    for v in vehicles:
        g["publish"] |= {N.vehicle_topic(v, t) for t in a.per_vehicle_publish}
        g["subscribe"] |= {N.vehicle_topic(v, t) for t in a.per_vehicle_subscribe}
    return g


def enclaves(vehicles: list[str]) -> dict[str, list[tuple[str, str, dict[str, set[str]]]]]:
    """enclave path -> [(namespace, node, grants)] (a stack's enclave holds several node profiles)."""
    out: dict[str, list] = {}
    for v in vehicles:
        ns = N.vehicle_ns(v)
        for node, a in VEHICLE_AGENTS.items():
            out[f"{ns}/{node}"] = [(ns, node, _grants(ns, node, a, vehicles))]
    for (ns, node), a in TEAM_AGENTS.items():
        out[f"{ns}/{node}"] = [(ns, node, _grants(ns, node, a, vehicles))]
    for stack, agents in STACKS.items():
        out[f"/{stack}"] = [
            (N.vehicle_ns(v), node, _grants(N.vehicle_ns(v), node, VEHICLE_AGENTS[node], vehicles))
            for v in vehicles
            for node in agents
        ]
    return out


_TAGS = {  # grant -> (element, item element, attribute)
    "publish": ("topics", "topic", "publish"),
    "subscribe": ("topics", "topic", "subscribe"),
    "reply": ("services", "service", "reply"),
    "request": ("services", "service", "request"),
    "execute": ("actions", "action", "execute"),
    "call": ("actions", "action", "call"),
}


def policy_xml(vehicles: list[str]) -> str:
    """The SROS2 policy (format 0.2.0, as `ros2 security generate_artifacts -p` reads it)."""
    root = ET.Element("policy", version="0.2.0")
    encl = ET.SubElement(root, "enclaves")
    for path, profiles in enclaves(vehicles).items():
        e = ET.SubElement(encl, "enclave", path=path)
        ps = ET.SubElement(e, "profiles")
        for ns, node, grants in profiles:
            p = ET.SubElement(ps, "profile", ns=ns, node=node)
            for grant, items in grants.items():
                if not items:
                    continue
                group, item, attr = _TAGS[grant]
                g = ET.SubElement(p, group, {attr: "ALLOW"})
                for name in sorted(items):
                    ET.SubElement(g, item).text = name
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", default="uav1,uav2,uav3,uav4,uav5", help="comma-separated vehicle ids")
    ap.add_argument("-o", "--output", default="-", help="policy file ('-': stdout)")
    opts = ap.parse_args(argv)
    vehicles = [v.strip() for v in opts.vehicles.split(",") if v.strip()]
    if not vehicles:
        ap.error("--vehicles: at least one id")
    text = policy_xml(vehicles)
    if opts.output == "-":
        sys.stdout.write(text)
    else:
        with open(opts.output, "w", encoding="utf-8") as fh:
            fh.write(text)
        print(f"wrote {opts.output}: {len(enclaves(vehicles))} enclaves for {len(vehicles)} vehicles", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
