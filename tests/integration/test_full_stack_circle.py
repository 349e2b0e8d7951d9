"""Full stack, JSBSim, five UAVs, bearing-only circle (seed 002) in lockstep.

Acceptance (issue: spine): every final radius within 10 % of 2V/(pi k), every
gap within 10 % of 72 deg, minimum separation over the whole run above 0.2 R.
The numbers come from what the simulator publishes on /sim/ground_truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers.ros_harness import start_team

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "uav_sim_bridge" / "scenarios" / "circle5.yaml"
MISSION = REPO / "uav_level3_planning" / "missions" / "orbit_t1.yaml"
TEAM = REPO / "uav_team_bringup" / "teams" / "circle5.yaml"


@pytest.mark.scenario
def test_five_mavs_encircle_the_target_evenly_at_the_predicted_radius(launcher, probe):
    from uav_level2_formation.laws.bearing_circular import gain_for_radius, predicted_radius
    from uav_level3_planning.core.circular_metrics import circular_metrics
    from uav_level3_planning.core.mission import load_mission
    from uav_sim_bridge.scenario import load_scenario
    from uav_team_common.names import EVENT_QOS, FDI_FAULTS, SENSOR_QOS, SIM_GROUND_TRUTH, vehicle_topic
    from uav_team_msgs.msg import FaultReport, TrackArray

    scenario = load_scenario(SCENARIO)
    f = load_mission(MISSION).tasks[0].formation
    r_pred = predicted_radius(f.airspeed, gain_for_radius(f.airspeed, f.radius))
    ids = scenario.vehicle_ids()
    truth = probe.subscribe(TrackArray, SIM_GROUND_TRUTH, SENSOR_QOS)
    alarms = [probe.subscribe(FaultReport, vehicle_topic(v, FDI_FAULTS), EVENT_QOS) for v in ids]
    # The team as scripts/demo.sh --circle flies it (uav_team_bringup/teams/circle5.yaml): the network emulator
    # (without it no vehicle hears the others, the neighbour tables stay empty and the separation filter sees only
    # what the 150 m detector shows), level 1 and 2, mission planning, lockstep; the simulator starts once the
    # team listens.
    team = start_team(launcher, TEAM, "--scenario", str(SCENARIO), "--mission", str(MISSION))

    # 400 s simulated take 160 s of wall time on a quiet 2-core machine and ~640 s at load 8 (RTF 0.63); the
    # bound stays under pytest-timeout's 900 s so a slow run fails with this message.
    probe.spin_until(
        lambda: team.proc.poll() is not None, timeout=840.0, what=f"the {scenario.duration:g} s lockstep run to end"
    )
    assert team.proc.returncode == 0, launcher.report()[-6000:]
    probe.spin_for(0.5)

    samples = {}
    for m in truth:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        pos = {tr.track_id: (tr.position.x, tr.position.y, tr.position.z) for tr in m.tracks}
        if all(v in pos for v in ids):
            samples[round(t, 3)] = [pos[v] for v in ids]
    times = np.array(sorted(samples))
    assert times.size > 0.8 * scenario.duration * 10, f"only {times.size} ground-truth samples received"
    assert times[-1] > scenario.duration - 1.0
    positions = np.array([samples[t] for t in times])
    m = circular_metrics(times, positions, np.zeros(2), predicted_radius=r_pred, radius_tol=0.10, gap_tol_deg=7.2)

    radius_err = np.abs(np.asarray(m.final_radius) / r_pred - 1.0)
    gaps = np.asarray(m.final_gaps_deg)
    report = f"radii {np.round(m.final_radius, 1)}, gaps {np.round(gaps, 1)}, min separation {m.min_separation:.1f} m"
    assert radius_err.max() <= 0.10, report
    assert np.abs(gaps - 72.0).max() <= 7.2, report
    assert m.min_separation > 0.2 * r_pred, report
    # A nominal run with sensor noise raises no fault alarm (FDI runs in level2_stack).
    assert not any(alarms), [f"{a.vehicle_id}: {a.description}" for box in alarms for a in box]
