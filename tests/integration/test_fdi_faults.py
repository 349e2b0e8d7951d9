"""Injected faults are detected by fdi_agent and the vehicle reconfigures (6-DOF, full stack)."""

from __future__ import annotations

import re

from helpers.ros_harness import start_pair_team, team_output


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _setpoints_from(launcher, vid: str, source: str) -> int:
    """How often vehicle control of `vid` switched its setpoints to `source` (its log is its record of orders)."""
    text = team_output(launcher, "level1")
    return len(re.findall(rf"{vid}\.vehicle_control_agent\]: setpoints now from {source} ", text))


def test_engine_out_within_3_s_and_heartbeat_loss_within_3_s_then_reconfiguration(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TaskStatus
    from uav_team_msgs.srv import InjectFault

    start_pair_team(launcher)
    detected = {
        v: probe.subscribe(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS)
        for v in ("uav1", "uav2")
    }
    truth = probe.subscribe(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
    probe.wait_for_message(
        TaskStatus, names.vehicle_topic("uav1", names.MISSION_STATUS), names.COMMAND_QOS, timeout=60.0,
        where=lambda m: m.current_order == "follow_guidance",
    )  # fmt: skip
    probe.spin_for(5.0)  # nominal flight with sensor noise: no alarm may be raised
    assert not detected["uav1"] and not detected["uav2"], [d.description for d in detected["uav1"] + detected["uav2"]]

    holds = _setpoints_from(launcher, "uav1", "hold")
    res = probe.call(
        InjectFault,
        names.INJECT_FAULT_SRV,
        InjectFault.Request(vehicle_id="uav1", fault=FaultReport.FAULT_ENGINE_OUT),
    )
    assert res.success, res.message
    probe.spin_until(
        lambda: any(d.fault == FaultReport.FAULT_ENGINE_OUT and d.active for d in detected["uav1"]),
        15.0,
        "engine-out detection",
    )
    onset = next(f.onset_time for f in truth if f.vehicle_id == "uav1")
    d = next(d for d in detected["uav1"] if d.fault == FaultReport.FAULT_ENGINE_OUT)
    # The latency depends on the throttle at the onset: the missing thrust power is a u^2 V (fdi/detectors.py), 17 W/kg
    # at a cruise throttle of 0.5 against the 15 W/kg threshold, so near cruise the residual crosses it only once the
    # autopilot opens the throttle. Measured 1.16 and 1.28 s in quiet runs, 2.28 s once in CI (throttle 0.85 at the
    # detection): the bound is engine_confirm (0.8 s) plus up to 2 s for the autopilot's response, plus margin.
    assert _t(d.header.stamp) - onset <= 3.0, (onset, _t(d.header.stamp), d.description)
    assert d.action == FaultReport.ACTION_LEAVE_FORMATION and d.replan_requested
    assert d.residual < d.threshold
    print(f"engine out detected {_t(d.header.stamp) - onset:.3f} s after the onset (simulated time)")
    # the reconfiguration: uav1's vehicle control leaves the formation and holds
    probe.spin_until(lambda: _setpoints_from(launcher, "uav1", "hold") > holds, 10.0, "uav1's vehicle control holding")

    res = probe.call(
        InjectFault,
        names.INJECT_FAULT_SRV,
        InjectFault.Request(vehicle_id="uav2", fault=FaultReport.FAULT_HEARTBEAT_LOSS),
    )
    assert res.success, res.message
    probe.spin_until(
        lambda: any(d.fault == FaultReport.FAULT_HEARTBEAT_LOSS for d in detected["uav2"]),
        15.0,
        "heartbeat-loss detection",
    )
    onset = next(f.onset_time for f in truth if f.vehicle_id == "uav2")
    hb = next(d for d in detected["uav2"] if d.fault == FaultReport.FAULT_HEARTBEAT_LOSS)
    assert _t(hb.header.stamp) - onset <= 3.0, (onset, _t(hb.header.stamp), hb.description)
    print(f"heartbeat loss detected {_t(hb.header.stamp) - onset:.3f} s after the onset (simulated time)")
    assert hb.action == FaultReport.ACTION_NONE  # configured: the autopilot's own failsafe acts
    assert all(d.fault == FaultReport.FAULT_HEARTBEAT_LOSS for d in detected["uav2"])  # nothing else was flagged

    bad = probe.call(
        InjectFault,
        names.INJECT_FAULT_SRV,
        InjectFault.Request(vehicle_id="uav1", fault=FaultReport.FAULT_BATTERY_LOW),
    )
    assert not bad.success and "not simulated yet" in bad.message
