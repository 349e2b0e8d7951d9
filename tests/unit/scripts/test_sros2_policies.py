"""scripts/sros2_policies.py: a well-formed SROS2 policy with one enclave per agent, from the contract's names."""

from __future__ import annotations

import importlib.util
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def _module():
    spec = importlib.util.spec_from_file_location("sros2_policies", ROOT / "scripts" / "sros2_policies.py")
    m = importlib.util.module_from_spec(spec)
    sys.modules["sros2_policies"] = m  # dataclasses look their module up
    spec.loader.exec_module(m)
    return m


def test_policy_is_well_formed_with_one_enclave_per_agent_and_stack():
    m = _module()
    vehicles = ["uav1", "uav2", "uav3"]
    root = ET.fromstring(m.policy_xml(vehicles))
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    paths = [e.get("path") for e in root.iter("enclave")]
    assert len(paths) == len(set(paths))
    want = {f"/{v}/{a}" for v in vehicles for a in m.VEHICLE_AGENTS} | {f"{ns}/{n}" for ns, n in m.TEAM_AGENTS}
    want |= {f"/{s}" for s in m.STACKS}
    assert set(paths) == want
    for e in root.iter("enclave"):
        for p in e.iter("profile"):
            assert p.get("ns", "").startswith("/") and p.get("node")
            for group in p:
                assert group.tag in ("topics", "services", "actions")
                assert list(group.attrib.values()) == ["ALLOW"]
                items = [i.text for i in group]
                assert items and all(i and i.startswith("/") and " " not in i for i in items)


def test_every_per_vehicle_topic_of_the_contract_has_a_publisher_and_a_subscriber():
    from uav_team_common import names as N

    m = _module()
    root = ET.fromstring(m.policy_xml(["uav1", "uav2"]))
    pubs, subs = set(), set()
    for g in root.iter("topics"):
        (pubs if g.get("publish") else subs).update(t.text for t in g)
    per_vehicle = [
        N.SIM_ODOM, N.SIM_GPS, N.STATE, N.BEARINGS, N.DETECTIONS, N.COMM_RX, N.COMM_NEIGHBORS, N.FORMATION_COMMAND,
        N.FORMATION_SPEC, N.GUIDANCE_COMMAND, N.AUTOPILOT_SETPOINT, N.AUTOPILOT_STATUS, N.LOCAL_SITUATION,
        N.MISSION_TASK, N.MISSION_STATUS, N.FDI_FAULTS,
    ]  # fmt: skip
    for v in ("uav1", "uav2"):
        for t in per_vehicle:
            full = N.vehicle_topic(v, t)
            assert full in pubs, f"nobody may publish {full}"
            assert full in subs, f"nobody may subscribe to {full}"
    # least privilege: only vehicle control publishes a vehicle's setpoints, only the simulator its odometry
    setpoint_publishers = [
        e.get("path") for e in root.iter("enclave")
        for g in e.iter("topics") if g.get("publish") and any(t.text == "/uav1/autopilot/setpoint" for t in g)
    ]  # fmt: skip
    assert sorted(setpoint_publishers) == ["/level1_stack", "/uav1/vehicle_control_agent"]


def test_cli_writes_the_file(tmp_path):
    m = _module()
    out = tmp_path / "policy.xml"
    assert m.main(["--vehicles", "uav1", "-o", str(out)]) == 0
    ET.parse(out)
