"""Orders through /<id>/vehicle_control/command, flown by the simulator, checked on /sim/ground_truth.

A zagi_mav fixed wing (JSBSim 6-DOF) is ordered goto a point 400 m away, orbit it
at 80 m, rtl; infeasible orders (goto outside the geofence, orbit below the
minimum turn radius) are refused with the reason. An F450 multirotor: takeoff
30 m -> goto 200 m -> orbit -> land, each phase checked against ground truth
(needs a sim_bridge that flies every AutopilotSetpoint mode).
The simulator runs in lockstep with the vehicle's control loop, so the flight
goes as fast as the machine allows and the timeouts below are wall time.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

ZAGI = """
name: orders_zagi
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 1
duration: 0.0
vehicles:
  - {id: uav1, model: zagi_mav, position: [0.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0}
"""
F450 = """
name: orders_f450
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 1
duration: 0.0
vehicles:
  - {id: quad1, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0}
"""
SIM = ("-p", "use_sim_time:=true")
G = 9.80665


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Truth:
    """Ground-truth track of one vehicle: rows of (t, x, y, z, vx, vy, vz)."""

    def __init__(self, probe, vehicle: str) -> None:
        from uav_team_common import names
        from uav_team_msgs.msg import TrackArray

        self.vehicle = vehicle
        self.msgs = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
        self._rows: list[tuple] = []
        self._seen = 0

    def rows(self) -> np.ndarray:
        for m in self.msgs[self._seen :]:
            for tr in m.tracks:
                if tr.track_id == self.vehicle:
                    p, v = tr.position, tr.velocity
                    self._rows.append((_t(m.header.stamp), p.x, p.y, p.z, v.x, v.y, v.z))
        self._seen = len(self.msgs)
        return np.array(self._rows).reshape(-1, 7)

    def now(self) -> float:
        r = self.rows()
        return float(r[-1, 0]) if len(r) else -1.0

    def since(self, t0: float) -> np.ndarray:
        r = self.rows()
        return r[r[:, 0] >= t0]


def wait_for(probe, truth: Truth, ok, timeout: float, what: str) -> float:
    """Spin until ok(latest row) holds on ground truth; the sim time it first held."""
    hit: list[float] = []

    def cond() -> bool:
        r = truth.rows()
        if len(r) and ok(r[-1]):
            hit.append(float(r[-1, 0]))
            return True
        return False

    probe.spin_until(cond, timeout, what)
    return hit[0]


def wait_until_sim(probe, truth: Truth, t: float, timeout: float) -> None:
    probe.spin_until(lambda: truth.now() >= t, timeout, f"simulated time {t:.0f} s")


def order(probe, vehicle: str, timeout: float = 30.0, **fields):
    from uav_team_common import names
    from uav_team_msgs.srv import VehicleCommand

    req = VehicleCommand.Request(**{k: v for k, v in fields.items() if k != "position"})
    if "position" in fields:
        req.position.x, req.position.y, req.position.z = fields["position"]
    return probe.call(VehicleCommand, names.vehicle_topic(vehicle, names.VEHICLE_COMMAND_SRV), req, timeout)


def radius_about(rows: np.ndarray, c) -> np.ndarray:
    return np.hypot(rows[:, 1] - c[0], rows[:, 2] - c[1])


def turned(rows: np.ndarray, c) -> float:
    """Net angle swept about c, rad (positive = counter-clockwise)."""
    phi = np.unwrap(np.arctan2(rows[:, 2] - c[1], rows[:, 1] - c[0]))
    return float(phi[-1] - phi[0])


def start(launcher, tmp_path, scenario: str, vehicle: str):
    f = tmp_path / "scenario.yaml"
    f.write_text(scenario)
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", "-p", "lockstep:=true", name="sim")
    return launcher.run("uav_level1_vehicle", "level1_stack", *SIM, args=("--vehicles", vehicle), name="level1")


def wait_for_type(probe, vehicle: str, mode: int, timeout: float = 90.0) -> None:
    """Vehicle control knows the vehicle (type from autopilot/status, a state) once it streams `mode` setpoints."""
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotSetpoint

    probe.wait_for_message(
        AutopilotSetpoint, names.vehicle_topic(vehicle, names.AUTOPILOT_SETPOINT), names.COMMAND_QOS,
        timeout=timeout, where=lambda m: m.mode == mode,
    )  # fmt: skip


def test_fixed_wing_goto_orbit_rtl_on_ground_truth_and_infeasible_orders_refused(launcher, probe, tmp_path):
    from uav_team_msgs.msg import AutopilotSetpoint
    from uav_team_msgs.srv import VehicleCommand

    Req = VehicleCommand.Request
    level1 = start(launcher, tmp_path, ZAGI, "uav1")
    truth = Truth(probe, "uav1")
    wait_for_type(probe, "uav1", AutopilotSetpoint.MODE_HEADING_ALT_SPEED)  # holding: a fixed-wing loiter
    r_min = 15.0**2 / (G * math.tan(math.radians(30.0)))  # 39.7 m at the default envelope
    r_loiter = 1.5 * r_min

    # Infeasible orders are refused with the reason, and the vehicle keeps holding.
    res = order(probe, "uav1", order=Req.ORDER_GOTO, position=(9000.0, 0.0, 100.0))
    assert not res.accepted and "outside the geofence" in res.message and "(9000, 0) m" in res.message, res.message
    res = order(probe, "uav1", order=Req.ORDER_ORBIT, position=(400.0, 0.0, 100.0), radius=25.0)
    assert not res.accepted, res.message
    assert f"radius 25 m is below the minimum turn radius {r_min:.1f} m" in res.message, res.message
    res = order(probe, "uav1", order=Req.ORDER_ORBIT, position=(400.0, 0.0, 100.0), radius=50.0, speed=20.0)
    assert not res.accepted and "minimum turn radius 70.6 m" in res.message, res.message
    assert "goto refused: the goto point (9000, 0) m is outside the geofence" in level1.output()

    # goto a point 400 m away: fly there, then loiter about it at the loiter radius.
    t0 = truth.now()
    res = order(probe, "uav1", order=Req.ORDER_GOTO, position=(400.0, 0.0, 100.0))
    assert res.accepted, res.message
    t_arr = wait_for(
        probe, truth, lambda r: math.hypot(r[1] - 400.0, r[2]) < r_loiter + 15.0, 300.0, "arrival at (400, 0)"
    )
    assert t_arr - t0 < 60.0, f"400 m at 15 m/s took {t_arr - t0:.0f} s"
    wait_until_sim(probe, truth, t_arr + 60.0, 300.0)
    loiter = truth.since(t_arr + 20.0)
    r = radius_about(loiter, (400.0, 0.0))
    assert np.abs(r - r_loiter).max() < 0.15 * r_loiter, (r.min(), r.max(), r_loiter)
    assert np.abs(loiter[:, 3] - 100.0).max() < 10.0
    probe.spin_until(lambda: "goto: arrived, loitering at 60 m (complete)" in level1.output(), 10.0, "the arrival log")

    # orbit the point at 80 m, clockwise: more than one lap on the circle.
    res = order(probe, "uav1", order=Req.ORDER_ORBIT, position=(400.0, 0.0, 100.0), radius=80.0, clockwise=True)
    assert res.accepted, res.message
    t1 = truth.now()
    t_on = wait_for(probe, truth, lambda r: abs(math.hypot(r[1] - 400.0, r[2]) - 80.0) < 5.0, 300.0, "the 80 m orbit")
    lap = 2 * math.pi * 80.0 / 15.0
    wait_until_sim(probe, truth, t_on + 30.0 + 1.3 * lap, 300.0)  # the turn-around from the CCW loiter settles
    orbit = truth.since(t_on + 30.0)
    r = radius_about(orbit, (400.0, 0.0))
    assert np.abs(r - 80.0).max() < 6.0, (r.min(), r.max())
    assert turned(orbit, (400.0, 0.0)) < -2 * math.pi  # clockwise, a full lap
    assert t_on - t1 < 60.0

    # rtl: back to home (the first state, (0, 0)) and loiter there.
    res = order(probe, "uav1", order=Req.ORDER_RTL)
    assert res.accepted and res.message.startswith("returning home ("), res.message  # home: the first state
    t2 = truth.now()
    t_home = wait_for(probe, truth, lambda r: math.hypot(r[1], r[2]) < r_loiter + 15.0, 300.0, "the return home")
    assert t_home - t2 < 60.0
    wait_until_sim(probe, truth, t_home + 50.0, 300.0)
    home = truth.since(t_home + 20.0)
    r = radius_about(home, (0.0, 0.0))
    assert np.abs(r - r_loiter).max() < 0.15 * r_loiter, (r.min(), r.max())
    probe.spin_until(lambda: "rtl: home, loitering at 60 m (complete)" in level1.output(), 10.0, "the home log")
    assert not re.search(r"rejected setpoint", launcher.procs[0].output())  # the simulator took every setpoint


def _sim_flies_every_mode() -> bool:
    """True once the installed simulator has its setpoint modes (TAKEOFF, POSITION, VELOCITY, LAND, RETURN)."""
    try:
        from uav_sim_bridge.models import setpoint_modes
    except ImportError:
        return False
    return hasattr(setpoint_modes, "MODE_TAKEOFF")


@pytest.mark.skipif(not _sim_flies_every_mode(), reason="sim_bridge does not fly TAKEOFF/POSITION/LAND setpoints yet")
def test_multirotor_takeoff_goto_orbit_land_on_ground_truth(launcher, probe, tmp_path):
    from uav_team_msgs.msg import AutopilotSetpoint
    from uav_team_msgs.srv import VehicleCommand

    Req = VehicleCommand.Request
    level1 = start(launcher, tmp_path, F450, "quad1")
    truth = Truth(probe, "quad1")
    wait_for_type(probe, "quad1", AutopilotSetpoint.MODE_HOLD)
    probe.spin_until(lambda: "vehicle model 'f450': multirotor" in level1.output(), 60.0, "the vehicle type")
    wait_for(probe, truth, lambda r: True, 60.0, "ground truth")
    assert truth.rows()[-1, 3] < 0.5  # on the ground

    res = order(probe, "quad1", order=Req.ORDER_GOTO, position=(200.0, 0.0, 30.0))
    assert not res.accepted and "on the ground: take off first" in res.message, res.message

    res = order(probe, "quad1", order=Req.ORDER_TAKEOFF, altitude=30.0)
    assert res.accepted, res.message
    t_up = wait_for(probe, truth, lambda r: abs(r[3] - 30.0) < 1.0, 300.0, "the climb to 30 m")
    wait_until_sim(probe, truth, t_up + 5.0, 120.0)
    hover = truth.since(t_up + 2.0)
    assert np.abs(hover[:, 3] - 30.0).max() < 1.5 and np.hypot(hover[:, 1], hover[:, 2]).max() < 3.0

    res = order(probe, "quad1", order=Req.ORDER_GOTO, position=(200.0, 0.0, 30.0), speed=8.0)
    assert res.accepted, res.message
    t0 = truth.now()
    t_arr = wait_for(
        probe, truth, lambda r: math.hypot(r[1] - 200.0, r[2]) < 2.0 and abs(r[3] - 30.0) < 1.5, 300.0,
        "arrival at (200, 0, 30)",
    )  # fmt: skip
    assert t_arr - t0 < 200.0 / 8.0 + 20.0
    cruise = truth.since(t0 + 10.0)
    cruise = cruise[cruise[:, 0] < t_arr - 10.0]
    assert len(cruise) and np.hypot(cruise[:, 4], cruise[:, 5]).max() < 8.0 * 1.15  # at the ordered speed
    probe.spin_until(lambda: "goto: arrived, hovering (complete)" in level1.output(), 10.0, "the arrival log")

    res = order(probe, "quad1", order=Req.ORDER_ORBIT, position=(200.0, 30.0, 30.0), radius=30.0, speed=5.0)
    assert res.accepted, res.message
    t_on = wait_for(
        probe, truth, lambda r: abs(math.hypot(r[1] - 200.0, r[2] - 30.0) - 30.0) < 2.0, 120.0, "the 30 m orbit"
    )
    lap = 2 * math.pi * 30.0 / 5.0
    wait_until_sim(probe, truth, t_on + 10.0 + 1.1 * lap, 300.0)
    orbit = truth.since(t_on + 10.0)
    r = radius_about(orbit, (200.0, 30.0))
    assert np.abs(r - 30.0).max() < 2.0, (r.min(), r.max())
    assert turned(orbit, (200.0, 30.0)) > 2 * math.pi  # counter-clockwise, a full lap

    res = order(probe, "quad1", order=Req.ORDER_LAND)
    assert res.accepted, res.message
    t_down = wait_for(probe, truth, lambda r: r[3] < 0.5 and abs(r[6]) < 0.2, 300.0, "the landing")
    wait_until_sim(probe, truth, t_down + 3.0, 60.0)
    assert truth.since(t_down)[:, 3].max() < 0.5  # stays down
    probe.spin_until(lambda: "land: landed (complete)" in level1.output(), 20.0, "the landing log")
