"""Tests of the JSBSim F450 multirotor, its baseline cascaded controller and
the vehicle wrapper (:mod:`uav_sim_bridge.models.multirotor`).

Model: JSBSim's own ``aircraft/F450`` (1.4 kg X quadcopter).  Controller:
PX4-style cascade (sqrt-controller position loop, PI velocity loop with a
tilt limit, Mellinger-Kumar thrust projection, Brescianini et al. tilt-
prioritised attitude P, rate PID, X mixer).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from uav_sim_bridge import frames
from uav_sim_bridge.models.jsbsim_aircraft import DEFAULT_ORIGIN
from uav_sim_bridge.models.multirotor import (
    MODE_HOLD,
    MODE_LAND,
    MODE_VELOCITY,
    MOTOR_NAMES,
    JSBSimMultirotor,
    MultirotorCommand,
    MultirotorController,
    MultirotorLimits,
    MultirotorVehicle,
    from_heading_alt_speed,
    sqrt_controller,
)
from uav_sim_bridge.models.types import AircraftState, HeadingAltSpeedCommand

Z0 = 10.0
YAW0 = 0.3  # rad ENU, deliberately not axis-aligned


def _vehicle(controller: MultirotorController | None = None, **kwargs: object) -> MultirotorVehicle:
    params: dict[str, object] = {"x": 0.0, "y": 0.0, "z": Z0, "yaw": YAW0}
    params.update(kwargs)
    return MultirotorVehicle(JSBSimMultirotor(**params), controller=controller)  # type: ignore[arg-type]


def _fly(
    vehicle: MultirotorVehicle,
    duration: float,
    on_step: Callable[[MultirotorVehicle], None] | None = None,
) -> list[AircraftState]:
    """Step for ``duration`` s; return the state after every physics step."""
    out: list[AircraftState] = []
    for _ in range(round(duration / vehicle.aircraft.dt)):
        vehicle.step()
        if on_step is not None:
            on_step(vehicle)
        out.append(vehicle.state())
    return out


def _tilt(state: AircraftState) -> float:
    """Angle between the body z axis and the vertical, rad."""
    return math.acos(max(-1.0, min(1.0, math.cos(state.rpy[0]) * math.cos(state.rpy[1]))))


def _pos_err(states: list[AircraftState], target: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(s.position - target) for s in states])


# ---------------------------------------------------------------------------
# Model and wrapper
# ---------------------------------------------------------------------------
def test_f450_loads_from_jsbsim_root_and_starts_hovering() -> None:
    ac = JSBSimMultirotor(x=3.0, y=-4.0, z=Z0, yaw=YAW0)
    assert ac.mass == pytest.approx(1.4, rel=1e-6)
    assert ac.gear_height == pytest.approx(0.1524, abs=1e-6)
    assert ac.sim_time == 0.0
    assert 0.35 < ac.hover_throttle < 0.5
    s = ac.state()
    np.testing.assert_allclose(s.position, [3.0, -4.0, Z0], atol=1e-3)
    np.testing.assert_allclose(s.velocity, 0.0, atol=1e-6)
    assert s.rpy[2] == pytest.approx(YAW0, abs=1e-9)
    assert not ac.on_ground()
    # Rotors already at hover speed: total thrust = weight.
    assert float(np.sum(ac.motor_thrusts())) == pytest.approx(ac.mass * 9.81, rel=0.01)
    assert np.all(ac.motor_rpm() > 3000.0)
    lat, lon, alt = frames.enu_to_geodetic(3.0, -4.0, Z0, DEFAULT_ORIGIN)
    assert s.lat == pytest.approx(lat, abs=1e-9)
    assert s.alt_msl == pytest.approx(alt, abs=1e-3)


def test_open_loop_hover_throttle_and_motor_torque_signs() -> None:
    """Hover throttle holds height open loop for a while; the FL/AR rotors'
    reaction torque yaws the body counter-clockwise (REP 103 +yaw rate)."""
    ac = JSBSimMultirotor(z=Z0, yaw=YAW0)
    ac.set_motors(np.full(4, ac.hover_throttle))
    for _ in range(60):
        ac.step()
    s = ac.state()
    assert abs(s.position[2] - Z0) < 0.02
    assert abs(s.velocity[2]) < 0.05
    # Speed up FL and AR (indices 2, 3), slow FR and AL: same total thrust.
    u = ac.hover_throttle
    ac.set_motors([u - 0.03, u - 0.03, u + 0.03, u + 0.03])
    for _ in range(60):
        ac.step()
    s = ac.state()
    assert s.body_rates[2] > 0.05
    assert abs(s.body_rates[0]) < 1e-3 and abs(s.body_rates[1]) < 1e-3
    assert MOTOR_NAMES == ("FR", "AL", "FL", "AR")


def test_ground_start_rests_on_the_gear_disarmed() -> None:
    veh = _vehicle(x=5.0, y=-3.0, yaw=1.0, on_ground=True)
    assert veh.aircraft.on_ground()
    assert not veh.controller.armed
    states = _fly(veh, 2.0)
    s = states[-1]
    assert s.position[2] == pytest.approx(veh.aircraft.gear_height, abs=0.01)
    np.testing.assert_allclose(s.position[:2], [5.0, -3.0], atol=0.01)
    assert max(float(np.linalg.norm(st.velocity)) for st in states) < 1e-3  # no ground chatter
    np.testing.assert_allclose(veh.aircraft.last_motor_command, 0.0)
    # "hold" does not arm a vehicle on the ground.
    veh.set_command(MultirotorCommand.hold())
    _fly(veh, 0.5)
    assert not veh.controller.armed


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError):
        MultirotorCommand("loiter")
    with pytest.raises(ValueError):
        MultirotorCommand("position")
    with pytest.raises(ValueError):
        MultirotorCommand("velocity")
    with pytest.raises(ValueError):
        MultirotorCommand("takeoff")
    with pytest.raises(ValueError):
        JSBSimMultirotor(z=0.1)
    with pytest.raises(ValueError):
        JSBSimMultirotor(substeps=0)


# ---------------------------------------------------------------------------
# Controller pieces
# ---------------------------------------------------------------------------
def test_sqrt_controller_is_continuous_and_braking_limited() -> None:
    kp, acc = 1.0, 3.0
    lin = acc / kp**2
    for e in (lin - 1e-6, lin + 1e-6):
        assert sqrt_controller(e, kp, acc) == pytest.approx(kp * lin, abs=1e-5)
    assert sqrt_controller(-50.0, kp, acc) == pytest.approx(-math.sqrt(2 * acc * (50.0 - lin / 2)))
    assert sqrt_controller(0.5, kp, acc) == pytest.approx(0.5)


def test_mixer_signs_and_hover() -> None:
    c = MultirotorController()
    c.reset(armed=True)
    hover = c.motor_commands([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1 / 120)
    np.testing.assert_allclose(hover, c.hover_throttle, atol=1e-9)
    # Right wing down error (roll > 0) -> roll back left: right rotors (FR, AR) up.
    c.reset(armed=True)
    u = c.motor_commands([0.1, 0.0, 0.0], [0.0, 0.0, 0.0], 1 / 120)
    assert u[0] > u[2] and u[3] > u[1]
    # Nose down (REP 103 pitch > 0) -> pitch up: front rotors (FR, FL) up.
    c.reset(armed=True)
    u = c.motor_commands([0.0, 0.1, 0.0], [0.0, 0.0, 0.0], 1 / 120)
    assert u[0] > u[3] and u[2] > u[1]
    # Yaw left of the set-point (yaw > 0) -> yaw right: FR/AL (CW torque) up.
    c.reset(armed=True)
    u = c.motor_commands([0.0, 0.0, 0.1], [0.0, 0.0, 0.0], 1 / 120)
    assert u[0] > u[2] and u[1] > u[3]
    assert np.mean(u) == pytest.approx(c.hover_throttle, abs=0.01)
    c.reset(armed=False)
    np.testing.assert_allclose(c.motor_commands([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1 / 120), 0.0)


def test_from_heading_alt_speed() -> None:
    cmd = from_heading_alt_speed(HeadingAltSpeedCommand(yaw=2.0, yaw_rate=0.1, altitude=25.0, airspeed=5.0))
    assert cmd.mode == MODE_VELOCITY
    assert cmd.velocity is not None
    np.testing.assert_allclose(cmd.velocity, [5 * math.cos(2.0), 5 * math.sin(2.0), 0.0])
    assert cmd.yaw == 2.0 and cmd.altitude == 25.0 and cmd.yaw_rate == 0.1


# ---------------------------------------------------------------------------
# Closed loop
# ---------------------------------------------------------------------------
def test_hover_holds_altitude() -> None:
    veh = _vehicle()
    assert veh.controller.armed and veh.command.mode == MODE_HOLD
    states = _fly(veh, 20.0)
    err = _pos_err(states, np.array([0.0, 0.0, Z0]))
    assert err.max() < 0.02
    assert max(abs(frames.wrap_pi(float(s.rpy[2]) - YAW0)) for s in states) < 1e-3


def test_reaches_position_setpoint_within_1m_and_holds_it() -> None:
    """Acceptance: a set-point 20 m away horizontally and 10 m up."""
    target = np.array([20.0 * math.cos(0.5), 20.0 * math.sin(0.5), Z0 + 10.0])
    veh = _vehicle()
    veh.set_command(MultirotorCommand.goto(target, yaw=-1.0))
    dt = veh.aircraft.dt
    states = _fly(veh, 25.0)
    err = _pos_err(states, target)
    outside = np.nonzero(err >= 1.0)[0]
    settle = (outside[-1] + 1) * dt
    assert settle < 6.0  # measured 3.6 s
    assert err[-round(10.0 / dt) :].max() < 1.0  # held within 1 m for the last 10 s
    assert err[-round(10.0 / dt) :].max() < 0.3  # in fact within ~0.2 m
    assert err[-1] < 0.1
    assert abs(frames.wrap_pi(float(states[-1].rpy[2]) + 1.0)) < math.radians(1.0)


def test_yaw_turn_in_place() -> None:
    veh = _vehicle()
    yaw_sp = frames.wrap_pi(YAW0 + math.pi - 0.05)
    veh.set_command(MultirotorCommand.goto([0.0, 0.0, Z0], yaw=yaw_sp))
    states = _fly(veh, 6.0)
    assert _pos_err(states, np.array([0.0, 0.0, Z0])).max() < 0.1
    assert abs(frames.wrap_pi(float(states[-1].rpy[2]) - yaw_sp)) < math.radians(1.0)
    lim = veh.controller.limits
    assert max(abs(float(s.body_rates[2])) for s in states) < lim.max_yaw_rate * 1.1


def test_takeoff_from_ground_to_30m() -> None:
    veh = _vehicle(x=5.0, y=-3.0, yaw=1.0, on_ground=True)
    _fly(veh, 1.0)
    veh.set_command(MultirotorCommand.takeoff(30.0))
    states = _fly(veh, 20.0)
    assert veh.controller.armed and not veh.aircraft.on_ground()
    s = states[-1]
    assert s.position[2] == pytest.approx(30.0, abs=0.1)
    xy_dev = max(float(np.linalg.norm(st.position[:2] - [5.0, -3.0])) for st in states)
    assert xy_dev < 0.1
    assert max(float(st.velocity[2]) for st in states) < veh.controller.limits.max_climb_rate + 0.1
    assert max(float(st.position[2]) for st in states) < 30.3  # no big overshoot
    assert max(_tilt(st) for st in states) < math.radians(3.0)
    assert abs(frames.wrap_pi(float(s.rpy[2]) - 1.0)) < math.radians(0.5)


def test_land_on_the_ground_and_disarm() -> None:
    veh = _vehicle(x=2.0, y=1.0)
    veh.set_command(MultirotorCommand.land())
    states = _fly(veh, 16.0)
    lim = veh.controller.limits
    assert veh.command.mode == MODE_LAND
    assert not veh.controller.armed
    assert veh.aircraft.on_ground()
    np.testing.assert_allclose(veh.aircraft.last_motor_command, 0.0)
    s = states[-1]
    assert s.position[2] == pytest.approx(veh.aircraft.gear_height, abs=0.01)
    np.testing.assert_allclose(s.position[:2], [2.0, 1.0], atol=0.05)
    vz = np.array([float(st.velocity[2]) for st in states])
    assert vz.min() > -(lim.land_speed_fast + 0.1)
    # Touchdown at the slow landing rate.
    z = np.array([float(st.position[2]) for st in states])
    near = z < 1.0
    assert vz[near].min() > -(lim.land_speed + 0.1)
    # A new take-off re-arms.
    veh.set_command(MultirotorCommand.takeoff(5.0))
    states = _fly(veh, 6.0)
    assert veh.controller.armed
    assert states[-1].position[2] == pytest.approx(5.0, abs=0.2)


def test_velocity_mode_tracks_commanded_velocity() -> None:
    veh = _vehicle(z=30.0)
    v_cmd = np.array([3.0, -2.0, 1.0])
    veh.set_command(MultirotorCommand.fly(v_cmd, yaw=0.0))
    states = _fly(veh, 8.0)
    late = np.array([s.velocity for s in states[-round(3.0 / veh.aircraft.dt) :]])
    assert np.abs(late - v_cmd).max() < 0.1
    # Fixed-wing style set-point: ground speed along yaw at an altitude.
    veh.set_command(HeadingAltSpeedCommand(yaw=1.0, yaw_rate=0.0, altitude=30.0, airspeed=6.0))
    states = _fly(veh, 12.0)
    s = states[-1]
    np.testing.assert_allclose(s.velocity, [6.0 * math.cos(1.0), 6.0 * math.sin(1.0), 0.0], atol=0.1)
    assert s.position[2] == pytest.approx(30.0, abs=0.1)
    assert abs(frames.wrap_pi(float(s.rpy[2]) - 1.0)) < math.radians(1.0)


@pytest.mark.parametrize("wind", [(4.0, 0.0, 0.0), (-2.0 * math.sqrt(2.0), 2.0 * math.sqrt(2.0), 0.0)])
def test_holds_position_within_1m_in_4ms_steady_wind(wind: tuple[float, float, float]) -> None:
    # Wind present from the start, ...
    veh = _vehicle(wind_enu=wind)
    np.testing.assert_allclose(veh.aircraft.wind(), wind, atol=1e-9)
    states = _fly(veh, 10.0)
    assert _pos_err(states, np.array([0.0, 0.0, Z0])).max() < 1.0
    assert states[-1].airspeed == pytest.approx(4.0, abs=0.05)
    # ... and a position change flown in it.
    target = np.array([-15.0, 10.0, Z0 + 5.0])
    veh.set_command(MultirotorCommand.goto(target))
    states = _fly(veh, 20.0)
    err = _pos_err(states, target)
    assert err[-round(10.0 / veh.aircraft.dt) :].max() < 1.0
    # Wind switched on while hovering (a 4 m/s step gust).
    veh = _vehicle()
    _fly(veh, 0.5)
    veh.aircraft.set_wind(wind)
    states = _fly(veh, 10.0)
    assert _pos_err(states, np.array([0.0, 0.0, Z0])).max() < 1.0


def test_envelope_limits_respected() -> None:
    lim = MultirotorLimits()
    veh = _vehicle(z=20.0)
    # Far horizontal target: speed and tilt limited.
    veh.set_command(MultirotorCommand.goto([80.0, -30.0, 20.0]))
    states = _fly(veh, 15.0)
    hspeed = max(float(np.linalg.norm(s.velocity[:2])) for s in states)
    assert lim.max_horizontal_speed - 0.3 < hspeed < lim.max_horizontal_speed + 0.2
    assert max(_tilt(s) for s in states) < lim.max_tilt + math.radians(1.5)
    # Velocity commands beyond the envelope are clipped.
    veh.set_command(MultirotorCommand.fly([0.0, 0.0, 10.0]))
    states = _fly(veh, 4.0)
    assert max(float(s.velocity[2]) for s in states) < lim.max_climb_rate + 0.1
    veh.set_command(MultirotorCommand.fly([0.0, 0.0, -10.0]))
    states = _fly(veh, 4.0)
    assert min(float(s.velocity[2]) for s in states) > -(lim.max_descent_rate + 0.1)
    # Tighter custom envelope.
    tight = replace(lim, max_tilt=math.radians(12.0), max_horizontal_speed=4.0)
    veh = _vehicle(controller=MultirotorController(limits=tight), z=20.0)
    veh.set_command(MultirotorCommand.fly([20.0, 0.0, 0.0], altitude=20.0))
    states = _fly(veh, 8.0)
    assert max(float(np.linalg.norm(s.velocity[:2])) for s in states) < 4.0 + 0.1
    assert max(_tilt(s) for s in states) < tight.max_tilt + math.radians(1.0)
    assert float(states[-1].velocity[0]) == pytest.approx(4.0, abs=0.1)


def test_vehicle_interface_matches_fixed_wing() -> None:
    veh = MultirotorVehicle.create(z=Z0, yaw=YAW0)
    for name in ("set_command", "step", "run_for", "state", "reset_autopilot"):
        assert callable(getattr(veh, name))
    assert callable(veh.aircraft.set_wind)
    t0 = veh.sim_time
    veh.run_for(1.0)
    assert veh.sim_time == pytest.approx(t0 + 1.0, abs=1e-9)
    assert veh.aircraft.dt == pytest.approx(1.0 / 120.0)
    with pytest.raises(TypeError):
        veh.set_command("up")  # type: ignore[arg-type]


def test_hold_at_speed_brakes_to_the_stopping_point() -> None:
    veh = _vehicle(z=20.0, yaw=0.0)
    veh.set_command(MultirotorCommand.fly([8.0, 0.0, 0.0], yaw=0.0, altitude=20.0))
    veh.run_for(6.0)
    s0 = veh.state()
    assert s0.velocity[0] == pytest.approx(8.0, abs=0.05)
    veh.set_command(MultirotorCommand.hold())
    states = _fly(veh, 10.0)
    stop = s0.position[0] + 8.0**2 / (2.0 * veh.controller.limits.horizontal_brake_accel)
    x = np.array([float(s.position[0]) for s in states])
    assert x.max() < stop + 0.3  # no overshoot past the braking point
    assert x[-1] == pytest.approx(stop, abs=0.3)
    assert float(np.linalg.norm(states[-1].velocity)) < 0.02
