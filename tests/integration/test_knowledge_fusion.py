"""knowledge_fusion_agent triangulates the target from the vehicles' published bearings."""

from __future__ import annotations

import math

SIM = ("-p", "use_sim_time:=true")


def _good(track) -> bool:
    cxx, cyy = track.position_covariance[0], track.position_covariance[4]
    return len(track.sources) == 3 and cxx > 0 and cyy > 0


TRIO = """
name: trio
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-300.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0}
  - {id: uav2, model: zagi_mav, position: [300.0, 0.0, 100.0], yaw_deg: -90.0, airspeed: 15.0}
  - {id: uav3, model: zagi_mav, position: [0.0, 350.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
"""


def test_target_is_triangulated_from_the_vehicles_bearings(launcher, probe, tmp_path):
    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray

    scenario = tmp_path / "trio.yaml"
    scenario.write_text(TRIO)
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={scenario}", name="sim")
    # Level 1 only: the vehicles loiter where they start, three lines of sight 90-180 deg apart.
    vehicles = ("--vehicles", "uav1,uav2,uav3")
    launcher.run(
        "uav_level1_vehicle", "level1_stack", *SIM, "-p", "bearing_sigma_deg:=1.0", args=vehicles, name="level1"
    )
    launcher.run(
        "uav_level3_planning", "knowledge_fusion_agent", *SIM, "-p", "vehicles:=[uav1,uav2,uav3]", name="level3"
    )
    # A fix from all three (at 300-450 m, 1 deg of bearing noise gives a few metres per line).
    msg = probe.wait_for_message(
        TrackArray, names.TEAM_TRACKS, names.COMMAND_QOS, timeout=90.0, where=lambda m: any(_good(t) for t in m.tracks)
    )
    t1 = next(t for t in msg.tracks if _good(t))
    assert t1.track_id == "t1" and sorted(t1.sources) == ["uav1", "uav2", "uav3"]
    sigma = math.sqrt(t1.position_covariance[0] + t1.position_covariance[4])
    err = math.hypot(t1.position.x, t1.position.y)  # truth: t1 at (0, 0)
    assert sigma < 20.0, sigma
    assert err < 3.0 * sigma + 2.0, (err, sigma)  # consistent with its own covariance
