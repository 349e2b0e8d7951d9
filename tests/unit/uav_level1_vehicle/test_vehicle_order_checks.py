"""Orders of vehicle control: every refusal reason, multirotor setpoints, and fixed-wing
goto / orbit / rtl / climb flown closed-loop on the simulator's unicycle model (seed 002)."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.envelope import FIXED_WING, MULTIROTOR, Geofence, VehicleType
from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Order,
    OrderRequest,
    SetpointMode,
    VehicleController,
    VehicleSnapshot,
)
from uav_sim_bridge.models.kinematic_vehicles import UnicycleVehicle
from uav_sim_bridge.models.types import HeadingAltSpeedCommand

FW, MR = VehicleType.FIXED_WING, VehicleType.MULTIROTOR
NAN = float("nan")
ORIGIN = (47.397742, 8.545594, 488.0)


def snap(t=0.0, pos=(0.0, 0.0, 100.0), yaw=0.0, speed=15.0, armed=None):
    v = np.array([speed * math.cos(yaw), speed * math.sin(yaw), 0.0])
    return VehicleSnapshot(t, np.array(pos, dtype=float), yaw, yaw, speed, v, armed)


def fw(cfg: ControllerConfig | None = None):
    c = VehicleController(cfg or ControllerConfig(), FW)
    c.set_home((0.0, 0.0, 100.0))
    return c


def refused(c, req, s=None):
    ok, why = c.command(req, snap() if s is None else s)
    assert not ok, f"{req} was accepted"
    return why


def accepted(c, req, s=None):
    ok, why = c.command(req, snap() if s is None else s)
    assert ok, why
    return why


# -- refusals ---------------------------------------------------------------------------
def test_speed_outside_the_envelope_is_refused_naming_the_range():
    c = fw()
    assert refused(c, OrderRequest(Order.GOTO, (400.0, 0.0, 100.0), speed=25.0)) == (
        "speed 25 m/s outside the fixed-wing envelope [14, 20] m/s"
    )
    assert "speed 8 m/s outside" in refused(c, OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), speed=8.0, radius=80.0))
    assert "negative" in refused(c, OrderRequest(Order.GOTO, (400.0, 0.0, 100.0), speed=-3.0))
    m = VehicleController(vehicle_type=MR)
    assert "multirotor envelope [0, 10] m/s" in refused(m, OrderRequest(Order.GOTO, (50.0, 0.0, 30.0), speed=12.0))


def test_orbit_below_the_minimum_turn_radius_is_refused_stating_both_numbers():
    c = fw()
    r_min = FIXED_WING.min_turn_radius(15.0)  # 15^2 / (g tan 30 deg) = 39.7 m
    why = refused(c, OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=30.0))
    assert why.startswith(f"radius 30 m is below the minimum turn radius {r_min:.1f} m") and "39.7" in why
    assert "at 15 m/s and 30 deg bank" in why
    # the radius bound grows with V^2: 45 m is fine at 15 m/s but not at 20 m/s (70.6 m)
    accepted(c, OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=45.0))
    assert "70.6 m" in refused(c, OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=45.0, speed=20.0))
    # a multirotor's tilt limit bounds it the same way: 10 m/s needs 17.7 m
    m = VehicleController(vehicle_type=MR)
    why = refused(m, OrderRequest(Order.ORBIT, (20.0, 0.0, 30.0), radius=10.0, speed=10.0), snap(pos=(0, 0, 30)))
    assert "minimum turn radius 17.7 m" in why
    assert "radius > 0" in refused(c, OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0)))


def test_orders_outside_the_geofence_are_refused():
    fence = Geofence.box(-1000.0, -1000.0, 1000.0, 1000.0, 30.0, 300.0)
    c = fw(ControllerConfig(geofence=fence))
    why = refused(c, OrderRequest(Order.GOTO, (1500.0, 0.0, 100.0)))
    assert why == "the goto point (1500, 0) m is outside the geofence (box x [-1000, 1000] m, y [-1000, 1000] m)"
    assert "above the geofence ceiling 300 m" in refused(c, OrderRequest(Order.GOTO, (500.0, 0.0, 350.0)))
    assert "below the geofence floor 30 m" in refused(c, OrderRequest(Order.GOTO, (500.0, 0.0, 0.0)))
    # the loiter circle at the end of a goto (59.6 m) must fit, and so must an orbit
    assert "the loiter circle at the goto point" in refused(c, OrderRequest(Order.GOTO, (970.0, 0.0, 100.0)))
    why = refused(c, OrderRequest(Order.ORBIT, (900.0, 0.0, 100.0), radius=150.0))
    assert (
        why.startswith("the orbit (radius 150 m about (900, 0) m) leaves the geofence") and "100 m from its edge" in why
    )
    accepted(c, OrderRequest(Order.ORBIT, (800.0, 0.0, 100.0), radius=150.0))
    assert "above the geofence ceiling" in refused(c, OrderRequest(Order.TAKEOFF, altitude=500.0))
    outside = snap(pos=(1200.0, 0.0, 100.0))
    assert "the take-off position (1200, 0) m is outside" in refused(
        c, OrderRequest(Order.TAKEOFF, altitude=150.0), outside
    )


def test_goto_whose_straight_path_leaves_a_polygon_fence_is_refused():
    # an L-shaped fence: the corner (800, 800) is cut out
    L = [-200.0, -200.0, 1000.0, -200.0, 1000.0, 400.0, 400.0, 400.0, 400.0, 1000.0, -200.0, 1000.0]
    c = fw(ControllerConfig(geofence=Geofence.from_flat(L, 20.0, 400.0)))
    s = snap(pos=(900.0, 100.0, 100.0))
    why = refused(c, OrderRequest(Order.GOTO, (100.0, 900.0, 100.0)), s)  # both ends inside, the middle is not
    assert why.startswith(
        "the straight path from (900, 100) m to (100, 900) m leaves the geofence (polygon of 6 vertices)"
    )
    accepted(c, OrderRequest(Order.GOTO, (0.0, 200.0, 100.0)), s)


def test_infeasible_climb_or_descent_to_a_goto_point_is_refused():
    c = fw()
    why = refused(c, OrderRequest(Order.GOTO, (300.0, 0.0, 250.0)))
    # 150 m over the 240 m to the loiter circle at 15 m/s: 9.4 m/s of climb, the aircraft does 2.5
    assert why.startswith("climbing 150 m over the 240 m to the loiter circle at 15 m/s needs 9.4 m/s")
    assert "maximum climb rate 2.5 m/s" in why
    assert "maximum sink rate 2.5 m/s" in refused(c, OrderRequest(Order.GOTO, (300.0, 0.0, 30.0)))
    accepted(c, OrderRequest(Order.GOTO, (2000.0, 0.0, 250.0)))  # 150 m over 1940 m: 1.2 m/s


def test_takeoff_of_an_airborne_fixed_wing_is_a_climb_and_on_the_ground_it_is_refused():
    c = fw()
    assert "climbing to 150 m in a loiter" in accepted(c, OrderRequest(Order.TAKEOFF, altitude=150.0))
    parked = snap(pos=(0.0, 0.0, 0.3), speed=0.0)
    assert "a fixed wing on the ground cannot take off" in refused(
        c, OrderRequest(Order.TAKEOFF, altitude=150.0), parked
    )
    assert "finite altitude" in refused(c, OrderRequest(Order.TAKEOFF))


def test_orders_needing_the_vehicle_type_or_a_state_are_refused_until_known_but_hold_and_follow_are_not():
    c = VehicleController()
    assert "vehicle type is not known yet" in refused(c, OrderRequest(Order.GOTO, (400.0, 0.0, 100.0)))
    assert c.command(OrderRequest(Order.HOLD), None)[0] and c.command(OrderRequest(Order.FOLLOW_GUIDANCE), None)[0]
    c.set_vehicle_type(FW)
    assert c.command(OrderRequest(Order.RTL), None) == (False, "no state estimate yet")


def test_a_multirotor_on_the_ground_must_take_off_first():
    m = VehicleController(vehicle_type=MR)
    parked = snap(pos=(0.0, 0.0, 0.15), speed=0.0, armed=False)
    for req in (OrderRequest(Order.GOTO, (50.0, 0.0, 30.0)), OrderRequest(Order.FOLLOW_GUIDANCE)):
        assert "on the ground: take off first" in refused(m, req, parked)
    assert refused(m, OrderRequest(Order.RTL), parked) == "the vehicle is on the ground"
    accepted(m, OrderRequest(Order.TAKEOFF, altitude=30.0), parked)
    assert "finite position" in refused(m, OrderRequest(Order.GOTO, (NAN, 0.0, 30.0)), snap(pos=(0, 0, 30)))


# -- multirotor: the autopilot's modes -------------------------------------------------
def test_multirotor_orders_become_takeoff_position_velocity_land_and_return_setpoints():
    m = VehicleController(vehicle_type=MR)
    parked = snap(pos=(5.0, -3.0, 0.15), speed=0.0, armed=False)
    accepted(m, OrderRequest(Order.TAKEOFF, altitude=30.0), parked)
    sp = m.update(parked, None)
    assert sp.mode is SetpointMode.TAKEOFF and sp.position == (5.0, -3.0, 30.0) and not m.complete
    m.update(snap(1.0, pos=(5.0, -3.0, 29.5), speed=0.2, armed=True), None)
    assert m.complete and m.phase == "at 30 m"

    up = snap(2.0, pos=(5.0, -3.0, 30.0), speed=0.0, armed=True)
    accepted(m, OrderRequest(Order.GOTO, (200.0, 0.0, 30.0), speed=8.0), up)
    sp = m.update(up, None)
    assert sp.mode is SetpointMode.POSITION and sp.position == (200.0, 0.0, 30.0) and sp.airspeed == 8.0
    assert math.isnan(sp.yaw)  # face the travel direction
    m.update(snap(30.0, pos=(199.0, 0.5, 30.2), speed=0.3, armed=True), None)
    assert m.complete and m.phase == "arrived, hovering"

    there = snap(31.0, pos=(200.0, 0.0, 30.0), speed=0.0, armed=True)
    accepted(m, OrderRequest(Order.ORBIT, (200.0, 40.0, 35.0), radius=40.0, speed=5.0), there)
    sp = m.update(there, None)
    assert sp.mode is SetpointMode.VELOCITY and math.hypot(*sp.velocity[:2]) == pytest.approx(5.0)
    assert sp.velocity[0] == pytest.approx(5.0) and sp.velocity[2] > 0  # on the circle, CCW: east; climbing to 35 m

    accepted(m, OrderRequest(Order.LAND), there)
    assert m.update(there, None).mode is SetpointMode.LAND and not m.complete
    m.update(snap(60.0, pos=(200.0, 0.0, 0.15), speed=0.0, armed=False), None)
    assert m.complete and m.phase == "landed"
    assert any("land: landed (complete)" in e for e in m.drain_events())

    assert "the autopilot's home" in accepted(m, OrderRequest(Order.RTL), there)
    sp = m.update(there, None)
    assert sp.mode is SetpointMode.RETURN and sp.position is None  # the autopilot's home and altitude
    accepted(m, OrderRequest(Order.HOLD), there)
    assert m.update(there, None).mode is SetpointMode.HOLD


# -- fixed wing, closed loop on the unicycle -------------------------------------------
class Flight:
    """A controller flying the simulator's unicycle at 20 Hz (physics 100 Hz)."""

    def __init__(self, ctrl, pos=(0.0, 0.0, 100.0), yaw=math.pi / 2, airspeed=15.0):
        self.ctrl = ctrl
        self.uav = UnicycleVehicle(ORIGIN, pos, yaw, airspeed, dt=0.01)
        self.track: list[tuple[float, float, float, float]] = []  # t, x, y, z

    def snap(self) -> VehicleSnapshot:
        st = self.uav.state()
        course = math.atan2(st.velocity[1], st.velocity[0])
        return VehicleSnapshot(st.t, st.position, float(st.rpy[2]), course, st.airspeed, st.velocity)

    def order(self, req: OrderRequest) -> str:
        return accepted(self.ctrl, req, self.snap())

    def fly(self, seconds: float, until=None) -> float:
        """Fly; returns the time `until(ctrl)` first held (or the end)."""
        t_end = self.uav.sim_time + seconds
        while self.uav.sim_time < t_end - 1e-9:
            s = self.snap()
            sp = self.ctrl.update(s, None)
            assert sp.mode is SetpointMode.HEADING_ALT_SPEED
            self.uav.set_command(HeadingAltSpeedCommand(sp.yaw, sp.yaw_rate, sp.altitude, sp.airspeed))
            for _ in range(5):
                self.uav.step()
            p = self.uav.state().position
            self.track.append((self.uav.sim_time, float(p[0]), float(p[1]), float(p[2])))
            if until is not None and until(self.ctrl):
                return self.uav.sim_time
        return self.uav.sim_time

    def radii(self, center, since: float) -> np.ndarray:
        a = np.array([r for r in self.track if r[0] >= since])
        return np.hypot(a[:, 1] - center[0], a[:, 2] - center[1])


def test_fixed_wing_goto_flies_to_the_point_then_loiters_at_the_loiter_radius():
    f = Flight(fw())
    f.order(OrderRequest(Order.GOTO, (400.0, 0.0, 100.0)))
    t0 = f.uav.sim_time
    t_arrive = f.fly(90.0, until=lambda c: c.complete)
    assert f.ctrl.complete and f.ctrl.phase == "arrived, loitering at 60 m", f.ctrl.phase
    # 400 m less the loiter radius at 15 m/s, plus the quarter turn from north: well under a minute
    assert t_arrive - t0 < 35.0
    f.fly(120.0)
    r = f.radii((400.0, 0.0), since=t_arrive + 30.0)
    r_loiter = 1.5 * FIXED_WING.min_turn_radius(15.0)
    assert np.abs(r - r_loiter).max() < 3.0, (r.min(), r.max(), r_loiter)
    assert max(abs(z - 100.0) for *_, z in f.track) < 0.5


def test_fixed_wing_orbit_converges_to_the_ordered_radius_and_direction():
    f = Flight(fw())
    f.order(OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=80.0, clockwise=True, speed=18.0))
    t_on = f.fly(120.0, until=lambda c: c.complete)
    assert f.ctrl.phase == "on the orbit"
    f.fly(120.0)
    a = np.array([r for r in f.track if r[0] >= t_on + 30.0])
    r = np.hypot(a[:, 1] - 400.0, a[:, 2])
    assert np.abs(r - 80.0).max() < 3.0, (r.min(), r.max())
    phi = np.unwrap(np.arctan2(a[:, 2], a[:, 1] - 400.0))
    assert phi[-1] < phi[0] - 2 * math.pi  # clockwise: more than a full turn the negative way
    speed = np.abs(np.diff(phi)).mean() / 0.05 * 80.0
    assert speed == pytest.approx(18.0, rel=0.03)


def test_fixed_wing_rtl_goes_home_and_loiters_there():
    f = Flight(fw(ControllerConfig(return_altitude=120.0)), pos=(0.0, 0.0, 100.0))
    f.order(OrderRequest(Order.GOTO, (900.0, 500.0, 100.0)))
    f.fly(150.0, until=lambda c: c.complete)
    assert f.ctrl.complete
    assert "returning home (0, 0) m at 120 m" in f.order(OrderRequest(Order.RTL))
    t_home = f.fly(200.0, until=lambda c: c.complete)
    assert f.ctrl.phase == "home, loitering at 60 m"
    f.fly(90.0)
    r = f.radii((0.0, 0.0), since=t_home + 30.0)
    assert np.abs(r - 1.5 * FIXED_WING.min_turn_radius(15.0)).max() < 3.0
    assert abs(f.track[-1][3] - 120.0) < 0.5


def test_fixed_wing_goto_with_a_feasible_climb_arrives_at_the_new_altitude():
    f = Flight(fw())
    f.order(OrderRequest(Order.GOTO, (1200.0, 0.0, 140.0), speed=16.0))
    f.fly(150.0, until=lambda c: c.complete)
    assert f.ctrl.complete and abs(f.track[-1][3] - 140.0) <= FIXED_WING.altitude_tolerance
    x, y = f.track[-1][1:3]
    assert math.hypot(x - 1200.0, y) < 1.5 * FIXED_WING.min_turn_radius(16.0) + FIXED_WING.arrival_tolerance


def test_fixed_wing_climb_order_loiters_near_where_it_was_given():
    f = Flight(fw(), pos=(300.0, 300.0, 100.0))
    f.order(OrderRequest(Order.TAKEOFF, altitude=160.0))
    t = f.fly(120.0, until=lambda c: c.complete)
    assert f.ctrl.phase == "at 160 m, loitering" and t < 60.0 / 2.5 + 10.0  # at the 2.5 m/s climb rate
    a = np.array(f.track)
    assert np.hypot(a[:, 1] - 300.0, a[:, 2] - 300.0).max() < 2 * 1.5 * FIXED_WING.min_turn_radius(15.0) + 5.0


def test_multirotor_envelope_defaults_are_the_f450s():
    assert (MULTIROTOR.max_speed, MULTIROTOR.max_climb_rate, MULTIROTOR.max_sink_rate) == (10.0, 3.0, 2.0)


def test_multirotor_return_goes_to_a_home_the_user_set_at_the_configured_altitude():
    m = VehicleController(ControllerConfig(return_altitude=40.0), MR)
    m.set_home((10.0, 20.0, 0.0), explicit=True)
    there = snap(pos=(200.0, 0.0, 30.0), speed=0.0, armed=True)
    assert "returning to (10, 20) m at 40 m, then landing" in accepted(m, OrderRequest(Order.RTL), there)
    assert m.update(there, None).position == (10.0, 20.0, 40.0)
    m.update(snap(90.0, pos=(10.0, 20.0, 0.15), speed=0.0, armed=False), None)
    assert m.complete and m.phase == "landed (home)"


def test_fixed_wing_land_is_the_autopilots_landing_complete_when_parked():
    c = fw()
    assert accepted(c, OrderRequest(Order.LAND)) == "landing"
    sp = c.update(snap(), None)
    assert sp.mode is SetpointMode.LAND and math.isnan(sp.yaw) and not c.complete
    c.update(snap(100.0, pos=(120.0, 40.0, 0.0), speed=0.0), None)  # parked at touchdown
    assert c.complete and c.phase == "landed"
    # landed: nothing but hold and land (a fixed wing cannot take off again here)
    assert "on the ground" in refused(c, OrderRequest(Order.GOTO, (400.0, 0.0, 100.0)), snap(pos=(120, 40, 0), speed=0))
