"""Run-time control of the simulator: spawn, remove, wind (services of ARCHITECTURE 3.2)."""

from __future__ import annotations

import math
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data"


def test_spawn_remove_and_wind_show_in_ground_truth(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray
    from uav_team_msgs.srv import RemoveVehicle, SetWind, SpawnVehicle

    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)

    def ids_now() -> set[str]:
        return {t.track_id for t in truth[-1].tracks if t.object_class == 3} if truth else set()

    probe.spin_until(lambda: ids_now() == {"uav1", "uav2"}, 60.0, "ground truth of uav1, uav2")

    req = SpawnVehicle.Request(vehicle_id="uav3", model="zagi_mav", yaw=0.0, speed=15.0)
    req.position.x, req.position.y, req.position.z = 0.0, 300.0, 120.0
    res = probe.call(SpawnVehicle, names.SPAWN_VEHICLE_SRV, req)
    assert res.success, res.message
    n = len(truth)
    probe.spin_until(lambda: len(truth) > n and "uav3" in ids_now(), 10.0, "uav3 in ground truth")
    uav3 = next(t for t in truth[-1].tracks if t.track_id == "uav3")
    assert math.hypot(uav3.position.x - 0.0, uav3.position.y - 300.0) < 20.0 and abs(uav3.position.z - 120.0) < 3.0

    dup = probe.call(SpawnVehicle, names.SPAWN_VEHICLE_SRV, req)
    assert not dup.success and "already exists" in dup.message
    bad = SpawnVehicle.Request(vehicle_id="Bad Id", model="zagi_mav", speed=15.0)
    assert "lowercase id" in probe.call(SpawnVehicle, names.SPAWN_VEHICLE_SRV, bad).message

    res = probe.call(RemoveVehicle, names.REMOVE_VEHICLE_SRV, RemoveVehicle.Request(vehicle_id="uav1"))
    assert res.success, res.message
    n = len(truth)
    probe.spin_until(lambda: len(truth) > n, 10.0, "ground truth after the removal")
    assert ids_now() == {"uav2", "uav3"}
    missing = probe.call(RemoveVehicle, names.REMOVE_VEHICLE_SRV, RemoveVehicle.Request(vehicle_id="uav9"))
    assert not missing.success and "no vehicle 'uav9'" in missing.message

    def ground_velocity(vid: str) -> tuple[float, float]:
        t = next(t for t in truth[-1].tracks if t.track_id == vid)
        return t.velocity.x, t.velocity.y

    wreq = SetWind.Request()
    wreq.wind.x, wreq.wind.y, wreq.wind.z = 0.0, 5.0, 0.0  # air moving north at 5 m/s
    before = ground_velocity("uav2")
    res = probe.call(SetWind, names.SET_WIND_SRV, wreq)
    assert res.success, res.message
    # The air mass now carries every aircraft north: once the autopilot has settled
    # (heading and airspeed held), the ground velocity has gained 5 m/s north.
    probe.spin_until(
        lambda: abs(ground_velocity("uav2")[1] - before[1] - 5.0) < 0.5, 30.0, "the wind in uav2's ground velocity"
    )
    nan = SetWind.Request()
    nan.wind.x = float("nan")
    assert not probe.call(SetWind, names.SET_WIND_SRV, nan).success
