"""The same order sequence flies the same flight through ROS topics and through MAVLink (issue 4).

Run 1: vehicle_control_agent -> /uav1/autopilot/setpoint -> sim_bridge (the F450 flown through ROS).
Run 2: vehicle_control_agent -> /uav1/autopilot/setpoint -> mavlink_bridge -> MAVLink (udp, loopback) -> the
simulator's ArduCopter-like endpoint of the same F450 (scenario id quad1, linked as uav1), telemetry back into
/uav1/sim/odom and /uav1/autopilot/status through the bridge.
Orders in both: takeoff 30 m -> goto (200, 0, 30) -> orbit it at 30 m -> land. Each phase is checked against
/sim/ground_truth, then the two flights are compared phase by phase.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest

pytestmark = pytest.mark.scenario  # two ~100 s flights

ORIGIN = (47.397742, 8.545594, 488.0)
SCENARIO = """
name: orders_{kind}
origin: {{lat: {lat}, lon: {lon}, alt: {alt}}}
duration: 0.0
vehicles:
  - {{id: {vid}, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0{port}}}
"""
GOAL = (200.0, 0.0, 30.0)
R_ORBIT = 30.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fly(launcher, probe, tmp_path, via_mavlink: bool) -> dict:
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotStatus, TrackArray
    from uav_team_msgs.srv import VehicleCommand

    kind = "mavlink" if via_mavlink else "topics"
    port = _free_udp_port()
    vid = "quad1" if via_mavlink else "uav1"  # the simulator's id; the bridge links quad1 as uav1
    f = tmp_path / f"{kind}.yaml"
    f.write_text(
        SCENARIO.format(
            kind=kind, lat=ORIGIN[0], lon=ORIGIN[1], alt=ORIGIN[2], vid=vid,
            port=f", mavlink_port: {port}" if via_mavlink else "",
        )
    )  # fmt: skip
    sim_time = ("-p", "use_sim_time:=true")
    launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "real_time_factor:=2.0", name=f"sim_{kind}"
    )
    if via_mavlink:
        launcher.run(
            "uav_sim_bridge", "mavlink_bridge", *sim_time, "-p", f"links:=['uav1=udpout://127.0.0.1:{port}']",
            "-p", f"origin_lat:={ORIGIN[0]}", "-p", f"origin_lon:={ORIGIN[1]}", "-p", f"origin_alt:={ORIGIN[2]}",
            name="bridge",
        )  # fmt: skip
    launcher.run("uav_level1_vehicle", "sensing_agent", "-r", "__ns:=/uav1", *sim_time, name=f"sensing_{kind}")
    vc = launcher.run("uav_level1_vehicle", "vehicle_control_agent", "-r", "__ns:=/uav1", *sim_time, name=f"vc_{kind}")
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    status = probe.subscribe(AutopilotStatus, names.vehicle_topic("uav1", names.AUTOPILOT_STATUS), names.COMMAND_QOS)

    def pos() -> np.ndarray | None:
        for m in reversed(truth[-5:]):
            for t in m.tracks:
                if t.track_id == vid:
                    return np.array([t.position.x, t.position.y, t.position.z])
        return None

    def order(**kw) -> None:
        req = VehicleCommand.Request(**{k: v for k, v in kw.items() if k != "position"})
        if "position" in kw:
            req.position.x, req.position.y, req.position.z = kw["position"]
        probe.spin_until(
            lambda: status and status[-1].vehicle_model in ("f450", "quadrotor"), 60.0, f"{kind}: autopilot status"
        )
        # The probe hearing the status does not mean vehicle control has: wait until the agent says it knows the
        # type (it refuses orders that need the envelope until then).
        probe.spin_until(lambda: "vehicle model '" in vc.output(), 30.0, f"{kind}: vehicle control learns the type")
        srv = names.vehicle_topic("uav1", names.VEHICLE_COMMAND_SRV)
        res = probe.call(VehicleCommand, srv, req, timeout=30.0)
        deadline = time.monotonic() + 30.0  # on a loaded machine the first state may reach vehicle control later
        while not res.accepted and "no state estimate yet" in res.message and time.monotonic() < deadline:
            probe.spin_for(0.5)
            res = probe.call(VehicleCommand, srv, req, timeout=30.0)
        assert res.accepted, (kind, kw, res.message)

    out: dict = {}
    probe.spin_until(lambda: pos() is not None, 60.0, f"{kind}: ground truth")
    order(order="takeoff", altitude=30.0)
    probe.spin_until(lambda: pos()[2] > 29.0, 90.0, f"{kind}: takeoff to 30 m")
    out["takeoff"] = pos()
    order(order="goto", position=GOAL, speed=8.0)
    probe.spin_until(lambda: np.linalg.norm(pos() - np.array(GOAL)) < 2.0, 120.0, f"{kind}: goto {GOAL}")
    out["goto"] = pos()
    order(order="orbit", position=GOAL, radius=R_ORBIT, speed=6.0, clockwise=False)
    probe.spin_until(
        lambda: abs(math.dist(pos()[:2], GOAL[:2]) - R_ORBIT) < 2.0, 60.0, f"{kind}: onto the {R_ORBIT:g} m orbit"
    )
    radii, angles = [], []
    for _ in range(60):  # ~6 s of wall time on the orbit
        probe.spin_for(0.1)
        p = pos()
        radii.append(math.dist(p[:2], GOAL[:2]))
        angles.append(math.atan2(p[1] - GOAL[1], p[0] - GOAL[0]))
    out["orbit_radius"] = (float(np.mean(radii)), float(np.max(np.abs(np.array(radii) - R_ORBIT))))
    out["orbit_sweep_deg"] = float(np.degrees(np.sum(np.diff(np.unwrap(angles)))))
    order(order="land")
    probe.spin_until(lambda: pos()[2] < 0.3, 120.0, f"{kind}: land")
    probe.spin_until(lambda: status and not status[-1].armed, 30.0, f"{kind}: disarmed after landing")
    out["land"] = pos()
    launcher.stop_all()
    return out


def test_the_same_orders_through_topics_and_through_mavlink_fly_the_same_flight(launcher, probe, tmp_path):
    ros = _fly(launcher, probe, tmp_path, via_mavlink=False)
    mav = _fly(launcher, probe, tmp_path, via_mavlink=True)
    for run in (ros, mav):
        assert abs(run["takeoff"][2] - 30.0) < 1.5
        assert np.linalg.norm(run["goto"] - np.array(GOAL)) < 2.0
        assert abs(run["orbit_radius"][0] - R_ORBIT) < 2.0 and run["orbit_radius"][1] < 4.0, run["orbit_radius"]
        assert run["orbit_sweep_deg"] > 20.0  # counter-clockwise, moving
        assert math.dist(run["land"][:2], run["goto"][:2]) < R_ORBIT + 5.0 and run["land"][2] < 0.3
    # the same flight: phase end points within a few metres, the same orbit
    assert np.linalg.norm(ros["goto"] - mav["goto"]) < 3.0
    assert abs(ros["orbit_radius"][0] - mav["orbit_radius"][0]) < 1.5
    print({k: (ros[k], mav[k]) for k in ros})
