"""Every AutopilotSetpoint mode flown by every simulated vehicle model (models/setpoint_modes.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.frames import wrap_pi
from uav_sim_bridge.models import setpoint_modes as sm
from uav_sim_bridge.models.setpoint_modes import Setpoint, check_setpoint
from uav_sim_bridge.scenario import GeodeticOrigin, Scenario, VehicleSpec
from uav_sim_bridge.sim_core import TeamSimulator

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
NAN3 = (math.nan, math.nan, math.nan)
FIXED_WINGS = ("zagi_mav", "unicycle")
HOVERING = ("f450", "point_mass", "chain4")


def make(model: str, position=(0.0, 0.0, 100.0), yaw: float = 0.0, airspeed: float = 15.0, wind=(0.0, 0.0, 0.0)):
    spec = VehicleSpec("v", model, position, yaw, airspeed)
    return TeamSimulator(Scenario("t", "<test>", ORIGIN, 0, 0.0, (spec,), (), wind))


def fly(sim: TeamSimulator, seconds: float, every: float = 0.1) -> list:
    """Step for `seconds`; the state every `every` s."""
    out = []
    n = round(every * sim.physics_rate)
    for _ in range(round(seconds / every)):
        for _ in range(n):
            sim.step()
        out.append(sim.states()["v"])
    return out


def accept(sim: TeamSimulator, sp: Setpoint) -> None:
    why = sim.set_setpoint("v", sp)
    assert why == "", why


def course(s) -> float:
    return math.atan2(float(s.velocity[1]), float(s.velocity[0]))


def distances(states, center) -> np.ndarray:
    return np.array([math.hypot(s.position[0] - center[0], s.position[1] - center[1]) for s in states])


def swept(states, center) -> float:
    """Angle swept about `center` (rad, > 0 counter-clockwise)."""
    a = np.unwrap([math.atan2(s.position[1] - center[1], s.position[0] - center[0]) for s in states])
    return float(a[-1] - a[0])


# -- checks that need no flight ------------------------------------------------------
def test_mode_constants_are_the_message_constants():
    msg = pytest.importorskip("uav_team_msgs.msg")
    for code, name in sm.MODE_NAMES.items():
        assert getattr(msg.AutopilotSetpoint, f"MODE_{name}") == code


@pytest.mark.parametrize(
    ("sp", "why"),
    [
        (Setpoint(9), "unknown mode 9"),
        (Setpoint(sm.MODE_HEADING_ALT_SPEED, 0.0, 0.0, math.nan, 15.0), "non-finite altitude"),
        (Setpoint(sm.MODE_POSITION, position=(1.0, math.nan, 50.0)), "POSITION: non-finite position.y"),
        (Setpoint(sm.MODE_VELOCITY, velocity=(1.0, 2.0, math.nan)), "non-finite velocity.z (or altitude)"),
        (Setpoint(sm.MODE_TAKEOFF), "TAKEOFF: non-finite position.z"),
        (Setpoint(sm.MODE_TAKEOFF, position=(0.0, 0.0, 0.5)), "not above the ground"),
        (Setpoint(sm.MODE_POSITION, airspeed=-2.0, position=(1.0, 1.0, 50.0)), "negative"),
        (Setpoint(sm.MODE_RETURN, airspeed=0.0), "never gets there"),
    ],
)
def test_bad_setpoints_are_refused_naming_the_field(sp, why):
    assert why in check_setpoint(sp)


def test_setpoints_that_leave_optional_fields_nan_are_valid():
    assert check_setpoint(Setpoint(sm.MODE_HOLD)) == ""
    assert check_setpoint(Setpoint(sm.MODE_LAND)) == ""
    assert check_setpoint(Setpoint(sm.MODE_RETURN)) == ""
    assert check_setpoint(Setpoint(sm.MODE_HEADING_ALT_SPEED, 0.0, math.nan, 100.0, 15.0)) == ""  # no feed-forward
    assert check_setpoint(Setpoint(sm.MODE_VELOCITY, altitude=50.0, velocity=(1.0, 0.0, math.nan))) == ""
    assert check_setpoint(Setpoint(sm.MODE_POSITION, position=(1.0, 2.0, 3.0))) == ""


def test_a_refused_setpoint_leaves_the_mode_being_flown():
    sim = make("unicycle")
    accept(sim, Setpoint(sm.MODE_HOLD))
    assert "non-finite" in sim.set_setpoint("v", Setpoint(sm.MODE_POSITION))
    assert sim.autopilots["v"].mode == sm.MODE_HOLD


# -- multirotor (6-DOF F450) and the hovering kinematic models ----------------------------------------------------------------------
@pytest.mark.parametrize("model", HOVERING)
def test_hovering_on_the_ground_refuses_to_fly_until_takeoff_arms_it_climbs_vertically_and_hovers(model):
    sim = make(model, position=(5.0, -3.0, 0.0), yaw=1.0, airspeed=0.0)
    ap = sim.autopilots["v"]
    assert not ap.armed and ap.mode_name == "LANDED"
    for mode in (sm.MODE_POSITION, sm.MODE_VELOCITY, sm.MODE_RETURN, sm.MODE_HEADING_ALT_SPEED):
        sp = Setpoint(mode, 0.0, 0.0, 30.0, 5.0, (10.0, 10.0, 30.0), (1.0, 0.0, 0.0))
        assert "disarmed on the ground (send TAKEOFF first" in sim.set_setpoint("v", sp)
    accept(sim, Setpoint(sm.MODE_HOLD))  # HOLD on the ground: stays there, disarmed
    fly(sim, 1.0)
    assert not ap.armed
    accept(sim, Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 30.0)))
    states = fly(sim, 20.0)
    assert ap.armed and ap.mode == sm.MODE_TAKEOFF and ap.mode_name == "TAKEOFF"
    assert states[-1].position[2] == pytest.approx(30.0, abs=0.3)
    assert max(math.hypot(s.position[0] - 5.0, s.position[1] + 3.0) for s in states) < 0.2  # vertical
    assert max(s.velocity[2] for s in states) < sim.vehicles["v"].envelope.max_climb_rate + 0.15
    hover = fly(sim, 5.0)
    assert max(abs(s.position[2] - 30.0) for s in hover) < 0.3 and max(np.linalg.norm(s.velocity) for s in hover) < 0.2


@pytest.mark.parametrize("model", HOVERING)
def test_hovering_position_at_the_given_speed_faces_the_travel_then_hovers_there(model):
    sim = make(model, position=(0.0, 0.0, 20.0), yaw=0.0, airspeed=0.0)
    target = (60.0, 40.0, 25.0)
    accept(sim, Setpoint(sm.MODE_POSITION, airspeed=4.0, position=target))
    states = fly(sim, 30.0)
    bearing = math.atan2(40.0, 60.0)
    speeds = [math.hypot(s.velocity[0], s.velocity[1]) for s in states]
    assert max(speeds) < 4.3 and max(speeds) > 3.8  # flies at the commanded speed
    cruising = [s for s in states if math.hypot(s.velocity[0], s.velocity[1]) > 3.5]
    assert cruising and max(abs(wrap_pi(float(s.rpy[2]) - bearing)) for s in cruising) < math.radians(3.0)
    assert np.linalg.norm(states[-1].position - target) < 1.0
    yaw_arrived = float(states[-1].rpy[2])
    hover = fly(sim, 5.0)
    assert max(np.linalg.norm(s.position - target) for s in hover) < 1.0
    assert abs(wrap_pi(float(hover[-1].rpy[2]) - yaw_arrived)) < math.radians(2.0)  # keeps its yaw on arrival
    # NaN speed: the model's cruise speed (its envelope limit)
    accept(sim, Setpoint(sm.MODE_POSITION, position=(60.0, -100.0, 25.0)))
    states = fly(sim, 15.0)
    top = max(math.hypot(s.velocity[0], s.velocity[1]) for s in states)
    assert top == pytest.approx(sim.vehicles["v"].envelope.cruise_speed, abs=0.5)


@pytest.mark.parametrize("model", HOVERING)
def test_hovering_velocity_faces_the_velocity_and_holds_altitude_when_vz_is_nan(model):
    sim = make(model, position=(0.0, 0.0, 30.0), airspeed=0.0)
    accept(sim, Setpoint(sm.MODE_VELOCITY, velocity=(3.0, -2.0, 1.0)))
    s = fly(sim, 10.0)[-1]
    np.testing.assert_allclose(s.velocity, [3.0, -2.0, 1.0], atol=0.15)
    assert abs(wrap_pi(float(s.rpy[2]) - math.atan2(-2.0, 3.0))) < math.radians(2.0)
    accept(sim, Setpoint(sm.MODE_VELOCITY, yaw=0.5, altitude=35.0, velocity=(0.0, 2.0, math.nan)))
    s = fly(sim, 12.0)[-1]
    np.testing.assert_allclose(s.velocity[:2], [0.0, 2.0], atol=0.15)
    assert s.position[2] == pytest.approx(35.0, abs=0.3)
    assert abs(wrap_pi(float(s.rpy[2]) - 0.5)) < math.radians(2.0)


@pytest.mark.parametrize("model", HOVERING)
def test_hovering_hold_stops_and_hovers_where_it_is(model):
    sim = make(model, position=(0.0, 0.0, 30.0), airspeed=0.0)
    accept(sim, Setpoint(sm.MODE_HEADING_ALT_SPEED, math.pi / 2, 0.0, 30.0, 6.0))
    fly(sim, 8.0)
    accept(sim, Setpoint(sm.MODE_HOLD))
    fly(sim, 5.0)
    here = sim.states()["v"].position.copy()
    held = fly(sim, 10.0)
    assert max(np.linalg.norm(s.position - here) for s in held) < 0.5
    assert max(np.linalg.norm(s.velocity) for s in held) < 0.2


@pytest.mark.parametrize("model", HOVERING)
def test_hovering_land_descends_vertically_and_disarms_then_return_goes_home_and_lands_there(model):
    sim = make(model, position=(0.0, 0.0, 0.0), airspeed=0.0)
    ap = sim.autopilots["v"]
    accept(sim, Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 20.0)))
    fly(sim, 12.0)
    accept(sim, Setpoint(sm.MODE_POSITION, position=(40.0, 30.0, 20.0)))
    fly(sim, 15.0)
    accept(sim, Setpoint(sm.MODE_LAND))
    states = fly(sim, 25.0)
    assert not ap.armed and ap.mode_name == "LANDED" and ap.mode == sm.MODE_LAND
    assert max(math.hypot(s.position[0] - 40.0, s.position[1] - 30.0) for s in states) < 1.0
    assert states[-1].position[2] < 0.3
    assert "disarmed" in sim.set_setpoint("v", Setpoint(sm.MODE_RETURN))
    accept(sim, Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 15.0)))
    fly(sim, 10.0)
    accept(sim, Setpoint(sm.MODE_RETURN))
    phases = []
    for _ in range(40):
        states = fly(sim, 1.0)
        phases.append(ap.mode_name)
    assert "RETURN" in phases and "RETURN_LAND" in phases and phases[-1] == "LANDED"
    s = states[-1]
    assert math.hypot(s.position[0], s.position[1]) < HOME_TOLERANCE and s.position[2] < 0.3  # home: the start
    assert ap.mode == sm.MODE_RETURN and not ap.armed
    accept(sim, Setpoint(sm.MODE_RETURN))  # re-sent after landing: accepted, stays landed


HOME_TOLERANCE = sm.HOME_RADIUS + 0.5


# -- fixed wings (6-DOF Zagi and the kinematic unicycle) -------------------------------
@pytest.mark.parametrize("model", FIXED_WINGS)
def test_fixed_wing_hold_loiters_about_the_point_where_the_hold_began(model):
    sim = make(model, yaw=0.3)
    accept(sim, Setpoint(sm.MODE_HOLD))
    center = tuple(sim.states()["v"].position[:2])
    states = fly(sim, 90.0)
    radius = sim.autopilots["v"].loiter_radius_for(15.0)
    assert radius == pytest.approx(sm.LOITER_RADIUS)
    late = states[-400:]  # the last 40 s: more than one circle
    d = distances(late, center)
    assert d.min() > radius - 3.0 and d.max() < radius + 3.0
    assert swept(late, center) > 1.0 * math.pi  # counter-clockwise round the centre
    assert max(abs(s.position[2] - 100.0) for s in states) < 3.0


@pytest.mark.parametrize("model", FIXED_WINGS)
def test_fixed_wing_position_flies_there_and_loiters_about_it_at_its_altitude(model):
    sim = make(model)
    target = (300.0, 200.0, 120.0)
    accept(sim, Setpoint(sm.MODE_POSITION, position=target))
    fly(sim, 40.0)
    late = fly(sim, 40.0)
    d = distances(late, target)
    assert d.min() > sm.LOITER_RADIUS - 3.0 and d.max() < sm.LOITER_RADIUS + 3.0
    assert swept(late, target) > 1.5 * math.pi
    assert max(abs(s.position[2] - 120.0) for s in late) < 2.0
    assert np.mean([s.airspeed for s in late]) == pytest.approx(15.0, abs=1.0)  # NaN airspeed: cruise


def test_fixed_wing_loiter_radius_stays_above_the_minimum_turn_radius_and_speed_in_the_envelope():
    sim = make("zagi_mav")
    env = sim.vehicles["v"].envelope
    target = (0.0, 400.0, 100.0)
    accept(sim, Setpoint(sm.MODE_POSITION, airspeed=60.0, position=target))  # above the envelope: 20 m/s
    radius = sim.autopilots["v"].loiter_radius_for(env.max_speed)
    assert radius == pytest.approx(sm.RADIUS_MARGIN * env.min_turn_radius(20.0)) and radius > sm.LOITER_RADIUS
    fly(sim, 50.0)
    late = fly(sim, 30.0)
    assert np.mean([s.airspeed for s in late]) == pytest.approx(env.max_speed, abs=1.0)
    d = distances(late, target)
    assert d.min() > radius - 3.0 and d.max() < radius + 3.0
    assert max(abs(s.rpy[0]) for s in late) < env.max_bank + math.radians(3.0)


@pytest.mark.parametrize("model", FIXED_WINGS)
def test_fixed_wing_velocity_flies_its_course_speed_and_climb_rate_in_a_crosswind(model):
    sim = make(model, wind=(4.0, 0.0, 0.0))
    accept(sim, Setpoint(sm.MODE_VELOCITY, velocity=(0.0, 16.0, 1.0)))
    states = fly(sim, 40.0)
    late = states[-100:]
    assert max(abs(wrap_pi(course(s) - math.pi / 2)) for s in late) < math.radians(5.0)  # crab into the wind
    assert np.mean([s.airspeed for s in late]) == pytest.approx(16.0, abs=1.0)
    climb = (late[-1].position[2] - late[0].position[2]) / (0.1 * (len(late) - 1))
    assert climb == pytest.approx(1.0, abs=0.2)


@pytest.mark.parametrize("model", FIXED_WINGS)
def test_fixed_wing_takeoff_climbs_holding_heading_then_land_parks_it_and_it_cannot_take_off(model):
    sim = make(model, yaw=0.7)
    ap = sim.autopilots["v"]
    accept(sim, Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 130.0)))
    states = fly(sim, 40.0)
    assert states[-1].position[2] == pytest.approx(130.0, abs=2.0)
    assert max(abs(wrap_pi(float(s.rpy[2]) - 0.7)) for s in states) < math.radians(5.0)
    assert max(s.velocity[2] for s in states) < sim.vehicles["v"].envelope.max_climb_rate + 0.5
    center = tuple(states[-1].position[:2])
    accept(sim, Setpoint(sm.MODE_LAND))
    states = fly(sim, 90.0)
    assert ap.mode_name == "LANDED" and not ap.armed and ap.throttle == 0.0
    s = states[-1]
    assert s.position[2] == 0.0 and np.all(s.velocity == 0.0)
    descending = [x for x in states if x.position[2] > 10.0]
    sink = sim.vehicles["v"].envelope.max_sink_rate
    assert min(x.velocity[2] for x in descending[50:]) > -(sink + 0.5)  # after the pitch-over transient
    assert max(distances(descending, center)) < 2.0 * sm.LOITER_RADIUS  # a loiter, not a glide away
    fly(sim, 1.0)
    assert sim.states()["v"].position[2] == 0.0  # parked
    why = sim.set_setpoint("v", Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 50.0)))
    assert "cannot take off (air-start model" in why
    accept(sim, Setpoint(sm.MODE_HOLD))


@pytest.mark.parametrize("model", FIXED_WINGS)
def test_fixed_wing_return_loiters_about_home_or_the_given_point(model):
    sim = make(model, position=(-200.0, 100.0, 100.0))
    accept(sim, Setpoint(sm.MODE_HEADING_ALT_SPEED, 0.0, 0.0, 100.0, 15.0))
    fly(sim, 20.0)
    accept(sim, Setpoint(sm.MODE_RETURN))
    fly(sim, 40.0)
    late = fly(sim, 30.0)
    d = distances(late, (-200.0, 100.0))
    assert d.min() > sm.LOITER_RADIUS - 3.0 and d.max() < sm.LOITER_RADIUS + 3.0
    accept(sim, Setpoint(sm.MODE_RETURN, position=(100.0, 100.0, 110.0)))
    fly(sim, 40.0)
    late = fly(sim, 30.0)
    d = distances(late, (100.0, 100.0))
    assert d.min() > sm.LOITER_RADIUS - 3.0 and d.max() < sm.LOITER_RADIUS + 3.0
    assert late[-1].position[2] == pytest.approx(110.0, abs=2.0)


def test_re_sent_hold_keeps_its_centre_and_a_direct_command_takes_over():
    sim = make("unicycle")
    accept(sim, Setpoint(sm.MODE_HOLD))
    fly(sim, 10.0)
    accept(sim, Setpoint(sm.MODE_HOLD))  # 20 Hz re-send: the centre stays at the start
    states = fly(sim, 30.0)
    assert distances(states[-100:], (0.0, 0.0)).max() < sm.LOITER_RADIUS + 1.0
    from uav_sim_bridge.models.types import HeadingAltSpeedCommand

    sim.set_command("v", HeadingAltSpeedCommand(math.pi, 0.0, 100.0, 15.0))
    assert sim.autopilots["v"].mode == sm.MODE_HEADING_ALT_SPEED
    states = fly(sim, 20.0)
    assert abs(wrap_pi(float(states[-1].rpy[2]) - math.pi)) < 1e-6  # no loiter any more
