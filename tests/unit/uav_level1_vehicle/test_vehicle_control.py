"""Vehicle control core: orders and guidance -> setpoints within the envelope."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Envelope,
    Guidance,
    OrbitOrder,
    VehicleController,
    VehicleSnapshot,
    acceleration_to_turn,
    orbit_course,
)


def snap(t=0.0, pos=(0.0, 0.0, 100.0), yaw=0.0, airspeed=15.0, vel=None):
    v = np.array(vel) if vel is not None else np.array([airspeed * math.cos(yaw), airspeed * math.sin(yaw), 0.0])
    return VehicleSnapshot(t, np.array(pos, dtype=float), yaw, yaw, airspeed, v)


def test_heading_rate_guidance_becomes_feed_forward_and_integrated_heading():
    c = VehicleController()
    c.command_follow_guidance()
    sp0 = c.update(snap(0.0), Guidance(0.0, 0.1, 120.0, 16.0))
    sp1 = c.update(snap(0.05), Guidance(0.05, 0.1, 120.0, 16.0))
    assert sp1.source == "guidance" and sp1.yaw_rate == pytest.approx(0.1)
    assert sp1.yaw - sp0.yaw == pytest.approx(0.1 * 0.05)
    assert (sp1.altitude, sp1.airspeed) == (120.0, 16.0)


def test_turn_rate_is_clipped_to_the_bank_limit():
    env = Envelope(max_bank_deg=30.0)
    c = VehicleController(ControllerConfig(envelope=env))
    c.command_follow_guidance()
    sp = c.update(snap(), Guidance(0.0, 5.0, 100.0, 15.0))
    assert sp.yaw_rate == pytest.approx(env.max_turn_rate(15.0))


def test_stale_guidance_falls_back_to_a_loiter_left_of_the_course():
    cfg = ControllerConfig(guidance_timeout=1.0)
    c = VehicleController(cfg)
    c.command_follow_guidance()
    sp = c.update(snap(t=10.0), Guidance(8.0, 0.1, 100.0, 15.0))
    assert sp.source == "hold"
    r = 1.5 * cfg.envelope.min_turn_radius(15.0)
    assert sp.yaw_rate == pytest.approx(15.0 / r)  # CCW orbit feed-forward
    assert c._orbit is not None and c._orbit.center == pytest.approx((0.0, r))


def test_orbit_course_is_tangent_on_the_circle_and_points_inward_outside():
    on = orbit_course(np.array([100.0, 0.0]), (0.0, 0.0), 100.0, clockwise=False, k_orbit=2.0)
    assert on == pytest.approx(math.pi / 2)
    outside = orbit_course(np.array([300.0, 0.0]), (0.0, 0.0), 100.0, clockwise=False, k_orbit=2.0)
    assert math.pi / 2 < outside < math.pi  # turned towards the centre
    cw = orbit_course(np.array([100.0, 0.0]), (0.0, 0.0), 100.0, clockwise=True, k_orbit=2.0)
    assert cw == pytest.approx(-math.pi / 2)


def test_infeasible_orbit_is_refused_with_the_reason():
    c = VehicleController()
    why = c.check_orbit(OrbitOrder((0.0, 0.0), 20.0, False, 100.0, 15.0))
    assert "below the minimum turn radius" in why
    assert "outside" in c.check_orbit(OrbitOrder((0.0, 0.0), 100.0, False, 100.0, 40.0))
    assert c.check_orbit(OrbitOrder((0.0, 0.0), 100.0, False, 100.0, 15.0)) == ""


def test_acceleration_guidance_turns_and_speeds_up_like_a_fixed_wing():
    v = np.array([15.0, 0.0, 0.0])
    omega, dv = acceleration_to_turn(v, (0.0, 1.5, 0.0), lead=2.0)  # 1.5 m/s^2 to the left
    assert omega == pytest.approx(0.1) and dv == pytest.approx(0.0)
    omega, dv = acceleration_to_turn(v, (1.0, 0.0, 0.0), lead=2.0)
    assert omega == pytest.approx(0.0) and dv == pytest.approx(2.0)
    c = VehicleController()
    c.command_follow_guidance()
    sp = c.update(snap(vel=v), Guidance(0.0, float("nan"), float("nan"), float("nan"), acceleration=(0.0, 1.5, 0.0)))
    assert (
        sp.yaw_rate == pytest.approx(0.1) and sp.altitude == pytest.approx(100.0) and sp.airspeed == pytest.approx(15.0)
    )
