"""Vehicle control core: guidance -> setpoints within the envelope, hold, guidance loss."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.envelope import FIXED_WING, Envelope, VehicleType
from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Guidance,
    Order,
    OrderRequest,
    SetpointMode,
    VehicleController,
    VehicleSnapshot,
    acceleration_to_turn,
    orbit_course,
)

FW, MR = VehicleType.FIXED_WING, VehicleType.MULTIROTOR


def snap(t=0.0, pos=(0.0, 0.0, 100.0), yaw=0.0, airspeed=15.0, vel=None, armed=None):
    v = np.array(vel) if vel is not None else np.array([airspeed * math.cos(yaw), airspeed * math.sin(yaw), 0.0])
    return VehicleSnapshot(t, np.array(pos, dtype=float), yaw, yaw, airspeed, v, armed)


def test_heading_rate_guidance_becomes_feed_forward_and_integrated_heading():
    c = VehicleController(vehicle_type=FW)
    c.command_follow_guidance()
    sp0 = c.update(snap(0.0), Guidance(0.0, 0.1, 120.0, 16.0))
    sp1 = c.update(snap(0.05), Guidance(0.05, 0.1, 120.0, 16.0))
    assert sp1.source == "guidance" and sp1.yaw_rate == pytest.approx(0.1)
    assert sp1.mode is SetpointMode.HEADING_ALT_SPEED
    assert sp1.yaw - sp0.yaw == pytest.approx(0.1 * 0.05)
    assert (sp1.altitude, sp1.airspeed) == (120.0, 16.0)


def test_turn_rate_is_clipped_to_the_bank_limit():
    env = Envelope(max_bank_deg=30.0)
    c = VehicleController(ControllerConfig(fixed_wing=env), FW)
    c.command_follow_guidance()
    sp = c.update(snap(), Guidance(0.0, 5.0, 100.0, 15.0))
    assert sp.yaw_rate == pytest.approx(env.max_turn_rate(15.0))


def test_guidance_altitude_and_airspeed_are_clipped_to_the_geofence_and_the_envelope():
    c = VehicleController(vehicle_type=FW)
    c.command_follow_guidance()
    sp = c.update(snap(), Guidance(0.0, 0.0, 900.0, 40.0))
    assert sp.altitude == c.config.geofence.max_altitude and sp.airspeed == FIXED_WING.max_speed


def test_stale_guidance_falls_back_to_a_loiter_left_of_the_course():
    cfg = ControllerConfig(guidance_timeout=1.0)
    c = VehicleController(cfg, FW)
    c.command_follow_guidance()
    sp = c.update(snap(t=10.0), Guidance(8.0, 0.1, 100.0, 15.0))
    assert sp.source == "hold" and c.phase == "waiting for guidance"
    r = 1.5 * cfg.fixed_wing.min_turn_radius(15.0)
    assert sp.yaw_rate == pytest.approx(15.0 / r)  # CCW orbit feed-forward, on the circle
    assert c._circle is not None and c._circle.center == pytest.approx((0.0, r))


def test_hold_of_a_multirotor_or_of_an_unknown_type_is_the_autopilots_hold():
    for vt in (MR, None):
        c = VehicleController(vehicle_type=vt)
        sp = c.update(snap(), None)
        assert sp.mode is SetpointMode.HOLD and math.isnan(sp.yaw) and sp.position is None


def test_guidance_loss_holds_then_returns_after_the_configured_time():
    c = VehicleController(ControllerConfig(guidance_timeout=1.0, guidance_loss_return=20.0), FW)
    c.set_home((0.0, 0.0, 100.0))
    c.command_follow_guidance()
    t = 0.0
    while t < 5.0:
        assert c.update(snap(t, pos=(1000.0, 0.0, 100.0)), Guidance(t, 0.0, 100.0, 15.0)).source == "guidance"
        t += 0.05
    g_last = Guidance(t - 0.05, 0.0, 100.0, 15.0)
    sources = {}
    while t < 40.0:
        sp = c.update(snap(t, pos=(1000.0, 0.0, 100.0)), g_last)
        sources.setdefault(sp.source, t)
        t += 0.05
    assert sources["hold"] == pytest.approx(5.0 + 1.0, abs=0.1)  # after guidance_timeout
    assert sources["rtl"] == pytest.approx(6.0 + 20.0, abs=0.1)  # after guidance_loss_return of hold
    assert c.order is Order.RTL and c._circle.center == (0.0, 0.0)
    events = " | ".join(c.drain_events())
    assert "guidance lost: holding" in events and "guidance lost for 20." in events and "returning home" in events


def test_guidance_loss_return_zero_holds_forever_and_guidance_coming_back_resumes():
    c = VehicleController(ControllerConfig(guidance_timeout=1.0, guidance_loss_return=0.0), FW)
    c.command_follow_guidance()
    c.update(snap(0.0), Guidance(0.0, 0.0, 100.0, 15.0))
    assert c.update(snap(500.0), None).source == "hold" and c.order is Order.FOLLOW_GUIDANCE
    assert c.update(snap(500.05), Guidance(500.0, 0.0, 100.0, 15.0)).source == "guidance"
    assert any("guidance back" in e for e in c.drain_events())


def test_no_return_while_guidance_never_arrived():
    c = VehicleController(ControllerConfig(guidance_loss_return=5.0), FW)
    c.command_follow_guidance()
    for k in range(400):
        sp = c.update(snap(0.05 * k), None)
    assert sp.source == "hold" and c.order is Order.FOLLOW_GUIDANCE and c.phase == "waiting for guidance"


def test_orbit_course_is_tangent_on_the_circle_and_points_inward_outside():
    on = orbit_course(np.array([100.0, 0.0]), (0.0, 0.0), 100.0, clockwise=False, k_orbit=2.0)
    assert on == pytest.approx(math.pi / 2)
    outside = orbit_course(np.array([300.0, 0.0]), (0.0, 0.0), 100.0, clockwise=False, k_orbit=2.0)
    assert math.pi / 2 < outside < math.pi  # turned towards the centre
    cw = orbit_course(np.array([100.0, 0.0]), (0.0, 0.0), 100.0, clockwise=True, k_orbit=2.0)
    assert cw == pytest.approx(-math.pi / 2)


def test_acceleration_guidance_turns_and_speeds_up_like_a_fixed_wing():
    v = np.array([15.0, 0.0, 0.0])
    omega, dv = acceleration_to_turn(v, (0.0, 1.5, 0.0), lead=2.0)  # 1.5 m/s^2 to the left
    assert omega == pytest.approx(0.1) and dv == pytest.approx(0.0)
    omega, dv = acceleration_to_turn(v, (1.0, 0.0, 0.0), lead=2.0)
    assert omega == pytest.approx(0.0) and dv == pytest.approx(2.0)
    c = VehicleController(vehicle_type=FW)
    c.command_follow_guidance()
    sp = c.update(snap(vel=v), Guidance(0.0, float("nan"), float("nan"), float("nan"), acceleration=(0.0, 1.5, 0.0)))
    assert (
        sp.yaw_rate == pytest.approx(0.1) and sp.altitude == pytest.approx(100.0) and sp.airspeed == pytest.approx(15.0)
    )


def test_velocity_and_heading_guidance():
    nan = float("nan")
    c = VehicleController(vehicle_type=FW)
    c.command_follow_guidance()
    sp = c.update(snap(), Guidance(0.0, nan, nan, nan, velocity=(0.0, 16.0, nan)))
    assert sp.yaw == pytest.approx(math.pi / 2) and sp.airspeed == pytest.approx(16.0)
    sp = c.update(snap(0.05), Guidance(0.05, nan, 110.0, 15.0, heading=1.0))
    assert (sp.yaw, sp.yaw_rate, sp.altitude) == (pytest.approx(1.0), 0.0, 110.0)
    m = VehicleController(vehicle_type=MR)
    m.command_follow_guidance()
    sp = m.update(snap(airspeed=3.0), Guidance(0.0, nan, nan, nan, velocity=(30.0, 0.0, nan)))
    assert sp.mode is SetpointMode.VELOCITY and sp.velocity[0] == pytest.approx(m.config.multirotor.max_speed)


def test_vehicle_type_change_starts_over_from_a_hold():
    c = VehicleController(vehicle_type=FW)
    c.set_home((0.0, 0.0, 100.0))
    assert c.command(OrderRequest(Order.GOTO, (500.0, 0.0, 100.0)), snap())[0]
    c.set_vehicle_type(MR)
    assert c.order is Order.HOLD and c.update(snap(), None).mode is SetpointMode.HOLD
