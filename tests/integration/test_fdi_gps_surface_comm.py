"""GPS loss, GPS bias, stuck aileron and comm loss injected in the simulator are identified by fdi_agent
(6-DOF pair team, full stack) and each is followed by its configured reconfiguration.

Truth: /sim/faults (the simulator's report of what it injected, with the onset). Detection: /<id>/fdi/faults.
Reconfiguration: vehicle_control's own record of the order it flies ("setpoints now from hold / rtl") after
fdi_agent's order was accepted, and /diagnostics shows the detector in ERROR.
"""

from __future__ import annotations

import re

from helpers.ros_harness import start_pair_team, team_output


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _inject(probe, vid: str, fault: int, magnitude: float = 0.0, duration: float = 0.0) -> None:
    from uav_team_common import names
    from uav_team_msgs.srv import InjectFault

    req = InjectFault.Request(vehicle_id=vid, fault=fault, magnitude=magnitude, duration=duration)
    res = probe.call(InjectFault, names.INJECT_FAULT_SRV, req)
    assert res.success, res.message


def _first(box, fault: int, active: bool = True):
    return next((d for d in box if d.fault == fault and d.active == active), None)


def _setpoints_from(launcher, vid: str, source: str) -> int:
    """How often vehicle control of `vid` switched its setpoints to `source` (its log is its record of orders)."""
    text = team_output(launcher, "level1")
    return len(re.findall(rf"{vid}\.vehicle_control_agent\]: setpoints now from {source} ", text))


def _orders_accepted(launcher, vid: str, order: str) -> int:
    text = team_output(launcher, "level1")
    return len(re.findall(rf"{vid}\.vehicle_control_agent\]: order {order}: accepted", text))


def _flying_formation(probe, detected) -> None:
    from uav_team_common import names
    from uav_team_msgs.msg import TaskStatus

    for v in ("uav1", "uav2"):
        probe.wait_for_message(
            TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS, timeout=90.0,
            where=lambda m: m.current_order == "follow_guidance",
        )  # fmt: skip
    probe.spin_for(8.0)  # nominal flight with sensor noise: no alarm may be raised
    assert not any(detected.values()), [d.description for box in detected.values() for d in box]


def test_gps_loss_within_1_s_then_hold_and_rejoin_and_a_gps_bias_within_1_s_then_hold(launcher, probe):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport

    start_pair_team(launcher)
    detected = {
        v: probe.subscribe(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS)
        for v in ("uav1", "uav2")
    }
    truth = probe.subscribe(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
    diags = probe.subscribe(DiagnosticArray, names.DIAGNOSTICS, names.COMMAND_QOS)
    _flying_formation(probe, detected)
    holds = _setpoints_from(launcher, "uav1", "hold")

    # GPS loss on uav1 for 12 s
    _inject(probe, "uav1", FaultReport.FAULT_GPS_LOSS, duration=12.0)
    probe.spin_until(lambda: _first(detected["uav1"], FaultReport.FAULT_GPS_LOSS), 15.0, "GPS-loss detection")
    onset = next(f.onset_time for f in truth if f.fault == FaultReport.FAULT_GPS_LOSS)
    d = _first(detected["uav1"], FaultReport.FAULT_GPS_LOSS)
    delay = _t(d.header.stamp) - onset
    print(f"GPS loss detected {delay:.3f} s after the onset (simulated time): {d.description}")
    assert 0.0 <= delay <= 1.0, (onset, _t(d.header.stamp), d.description)
    assert d.action == FaultReport.ACTION_LEAVE_FORMATION and d.replan_requested
    probe.spin_until(lambda: _setpoints_from(launcher, "uav1", "hold") > holds, 10.0, "uav1's vehicle control holding")
    probe.spin_until(
        lambda: any(
            s.name == "uav1/fdi_agent/gps_loss" and s.level == DiagnosticStatus.ERROR for a in diags for s in a.status
        ),
        5.0,
        "/diagnostics: uav1/fdi_agent/gps_loss in ERROR",
    )
    # the fix returns: the fault clears and FDI orders the re-join (follow_guidance; whether the formation still
    # has a slot for uav1 is level 3's re-plan, which the replan_requested report started)
    rejoined = _orders_accepted(launcher, "uav1", "follow_guidance")
    probe.spin_until(lambda: _first(detected["uav1"], FaultReport.FAULT_GPS_LOSS, False), 30.0, "GPS-loss clearing")
    probe.spin_until(
        lambda: _orders_accepted(launcher, "uav1", "follow_guidance") > rejoined, 10.0, "uav1's re-join order accepted"
    )
    assert {d.fault for d in detected["uav1"]} == {FaultReport.FAULT_GPS_LOSS}  # nothing else was flagged
    assert not detected["uav2"], [d.description for d in detected["uav2"]]

    # a 25-m GPS bias on uav2 (permanent)
    holds2 = _setpoints_from(launcher, "uav2", "hold")
    _inject(probe, "uav2", FaultReport.FAULT_GPS_BIAS, magnitude=25.0)
    probe.spin_until(lambda: _first(detected["uav2"], FaultReport.FAULT_GPS_BIAS), 15.0, "GPS-bias detection")
    onset = next(f.onset_time for f in truth if f.fault == FaultReport.FAULT_GPS_BIAS)
    b = _first(detected["uav2"], FaultReport.FAULT_GPS_BIAS)
    delay = _t(b.header.stamp) - onset
    print(f"GPS bias detected {delay:.3f} s after the onset (simulated time): {b.description}")
    assert 0.0 <= delay <= 1.0 and b.residual > b.threshold, (onset, _t(b.header.stamp), b.description)
    assert b.action == FaultReport.ACTION_LEAVE_FORMATION and b.replan_requested
    probe.spin_until(lambda: _setpoints_from(launcher, "uav2", "hold") > holds2, 10.0, "uav2's vehicle control holding")
    probe.spin_for(3.0)
    assert {d.fault for d in detected["uav2"]} == {FaultReport.FAULT_GPS_BIAS}, [
        d.description for d in detected["uav2"]
    ]


def test_a_stuck_aileron_is_identified_then_return_and_comm_loss_is_flagged_in_degraded_mode(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport

    start_pair_team(launcher, network=True)
    detected = {
        v: probe.subscribe(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS)
        for v in ("uav1", "uav2")
    }
    truth = probe.subscribe(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
    _flying_formation(probe, detected)

    # comm loss of uav2 for 8 s: in a pair both lose their only neighbour; degraded = no order, report only
    _inject(probe, "uav2", FaultReport.FAULT_COMM_LOSS, duration=8.0)
    probe.spin_until(lambda: _first(detected["uav2"], FaultReport.FAULT_COMM_LOSS), 15.0, "comm-loss detection")
    onset = next(f.onset_time for f in truth if f.fault == FaultReport.FAULT_COMM_LOSS)
    c = _first(detected["uav2"], FaultReport.FAULT_COMM_LOSS)
    delay = _t(c.header.stamp) - onset
    print(f"comm loss detected {delay:.3f} s after the onset (simulated time): {c.description}")
    assert 2.5 <= delay <= 4.5 and c.action == FaultReport.ACTION_DEGRADED and not c.replan_requested
    probe.spin_until(lambda: _first(detected["uav2"], FaultReport.FAULT_COMM_LOSS, False), 20.0, "comm-loss clearing")
    assert {d.fault for d in detected["uav2"]} == {FaultReport.FAULT_COMM_LOSS}

    # aileron of uav1 stuck slightly right
    rtl = _orders_accepted(launcher, "uav1", "rtl")
    _inject(probe, "uav1", FaultReport.FAULT_SURFACE_STUCK, magnitude=0.1)
    probe.spin_until(lambda: _first(detected["uav1"], FaultReport.FAULT_SURFACE_STUCK), 20.0, "stuck-surface detection")
    onset = next(f.onset_time for f in truth if f.fault == FaultReport.FAULT_SURFACE_STUCK)
    s = _first(detected["uav1"], FaultReport.FAULT_SURFACE_STUCK)
    delay = _t(s.header.stamp) - onset
    print(f"stuck aileron detected {delay:.3f} s after the onset (simulated time): {s.description}")
    assert 0.0 < delay <= 10.0 and s.action == FaultReport.ACTION_RETURN and s.replan_requested
    first = next(d for d in detected["uav1"] if d.active and d.fault != FaultReport.FAULT_COMM_LOSS)
    assert first.fault == FaultReport.FAULT_SURFACE_STUCK, first.description  # identified, not as an engine out
    # vehicle control takes the return order (level 3's re-plan, asked for by the report, may follow at once)
    probe.spin_until(lambda: _orders_accepted(launcher, "uav1", "rtl") > rtl, 10.0, "uav1's return order accepted")
