"""Ten minutes of nominal flight raise no fault alarm: five JSBSim MAVs, full stack with the network emulator,
bearing-only circle (circle5), lockstep, sensor noise everywhere.

Noise: GPS 1 m horizontal / 2 m vertical (simulator), INS velocity 0.1 m/s and yaw 0.5 deg, pitot 0.3 m/s
(sensing defaults), bearings 2 deg (seed 002's noise study). Every fdi_agent detector must have been evaluated
(its /diagnostics status says so), and its largest residual is reported against its threshold.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "uav_sim_bridge" / "scenarios" / "circle5.yaml"
MISSION = REPO / "uav_level3_planning" / "missions" / "orbit_t1.yaml"
DURATION = 600.0  # s of simulated time
DETECTORS = ("engine_out", "surface_stuck", "gps_loss", "gps_bias", "comm_loss", "heartbeat_loss")


@pytest.mark.scenario
@pytest.mark.timeout(2400)  # ~4 min on an idle 2-core machine; far longer when other simulations share it
def test_ten_minutes_of_noisy_nominal_formation_flight_raise_zero_fault_reports(launcher, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from uav_sim_bridge.scenario import load_scenario
    from uav_team_common.names import DIAGNOSTICS, EVENT_QOS, FDI_FAULTS, vehicle_topic
    from uav_team_msgs.msg import FaultReport

    ids = load_scenario(SCENARIO).vehicle_ids()
    vehicles = ",".join(ids)
    sim_time = ("-p", "use_sim_time:=true")
    alarms = [probe.subscribe(FaultReport, vehicle_topic(v, FDI_FAULTS), EVENT_QOS) for v in ids]
    deep = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=200)
    evaluated: set[tuple[str, str]] = set()
    worst: dict[tuple[str, str], float] = {}  # (vehicle, detector) -> largest |residual / threshold|

    def on_diag(m: DiagnosticArray) -> None:
        for s in m.status:
            parts = s.name.split("/")
            if len(parts) != 3 or parts[1] != "fdi_agent" or parts[2] not in DETECTORS:
                continue
            kv = {k.key: k.value for k in s.values}
            if kv.get("evaluated") == "true":
                key = (parts[0], parts[2])
                evaluated.add(key)
                # toward the alarm (the engine residual alarms below its negative threshold; a bank residual
                # of either sign is a stuck surface); 1 Hz samples of the instantaneous residual, whose
                # excursions beyond the threshold are short (each detector's confirmation time is the guard)
                ratio = float(kv["residual"]) / float(kv["threshold"])
                if parts[2] == "surface_stuck":
                    ratio = abs(ratio)
                if parts[2] in ("engine_out", "surface_stuck", "gps_bias"):  # (timeouts: the age is the residual)
                    worst[key] = max(worst.get(key, -1.0), ratio)

    probe.node.create_subscription(DiagnosticArray, DIAGNOSTICS, on_diag, deep)
    launcher.run("uav_sim_bridge", "network_emulator", *sim_time, "-p", f"vehicles:=[{vehicles}]", name="net")
    launcher.run(
        "uav_level1_vehicle", "level1_stack", *sim_time, "-p", "lockstep_guidance_lag:=0.3",
        "-p", "bearing_sigma_deg:=2.0", args=("--vehicles", vehicles), name="level1",
    )  # fmt: skip
    launcher.run("uav_level2_formation", "level2_stack", *sim_time, args=("--vehicles", vehicles), name="level2")
    launcher.run(
        "uav_level3_planning", "mission_planning_agent", *sim_time, "-p", f"mission_file:={MISSION}", name="level3"
    )
    t0 = time.monotonic()
    sim = launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={SCENARIO}", "-p", "lockstep:=true",
        "-p", f"duration:={DURATION}", name="sim",
    )  # fmt: skip
    probe.spin_until(
        lambda: sim.proc.poll() is not None, timeout=2300.0, what=f"the {DURATION:g} s lockstep run to end"
    )
    wall = time.monotonic() - t0
    assert sim.proc.returncode == 0, sim.output()[-3000:]
    probe.spin_for(1.0)
    margins = ", ".join(f"{v}/{d} {r:.2f}" for (v, d), r in sorted(worst.items()))
    print(f"{DURATION:g} s simulated in {wall:.0f} s of wall time; largest |residual|/threshold: {margins}")
    missing = sorted({(v, d) for v in ids for d in DETECTORS} - evaluated)
    assert not missing, f"detectors never evaluated: {missing}"
    assert not any(alarms), [f"{a.vehicle_id}: {a.description}" for box in alarms for a in box]
    # the residuals moved (the detectors were not quiet for want of input)
    assert all(worst.get((v, d), 0.0) > 0.05 for v in ids for d in ("engine_out", "surface_stuck", "gps_bias")), margins
