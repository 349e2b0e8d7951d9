"""frames.py: ENU <-> NED, REP 103 <-> aerospace attitude, geodetic <-> ENU and MAVLink's integer encodings."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from uav_sim_bridge import frames

ORIGIN = (47.397742, 8.545594, 488.0)


def test_enu_ned_axis_swap_is_its_own_inverse_and_maps_east_to_east():
    v = np.array([1.0, 2.0, 3.0])  # 1 m east, 2 m north, 3 m up
    assert np.allclose(frames.enu_to_ned(v), [2.0, 1.0, -3.0])
    assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
    stack = np.arange(12.0).reshape(4, 3)
    assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(stack)), stack)


@pytest.mark.parametrize(
    ("yaw_enu", "heading_ned"),
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, 3 * math.pi / 2), (-math.pi / 2, math.pi)],
)
def test_yaw_and_heading_conventions(yaw_enu, heading_ned):
    assert frames.yaw_enu_to_heading_ned(yaw_enu) == pytest.approx(heading_ned)
    assert frames.wrap_pi(frames.heading_ned_to_yaw_enu(heading_ned) - yaw_enu) == pytest.approx(0.0, abs=1e-12)
    y = frames.mavlink_yaw_from_enu(yaw_enu)
    assert -math.pi <= y < math.pi and frames.wrap_pi(y - heading_ned) == pytest.approx(0.0, abs=1e-12)


def test_yaw_rate_changes_sign_between_enu_and_ned():
    assert frames.yaw_rate_enu_to_ned(0.3) == -0.3  # a left (CCW) turn is a negative NED yaw rate


def test_mavlink_attitude_to_rep103_quaternion_points_the_nose_where_the_heading_says():
    # heading 90 deg (east), 10 deg nose up, 5 deg right wing down
    phi, theta, psi = math.radians(5), math.radians(10), math.radians(90)
    rpy, q = frames.attitude_to_enu_flu(phi, theta, psi)
    assert rpy == pytest.approx([phi, -theta, 0.0], abs=1e-12)  # REP 103 pitch is nose down
    nose = frames.quaternion_rotate(q, [1.0, 0.0, 0.0])  # FLU x axis in ENU
    assert nose == pytest.approx([math.cos(theta), 0.0, math.sin(theta)], abs=1e-12)
    left = frames.quaternion_rotate(q, [0.0, 1.0, 0.0])
    assert left[2] > 0  # right wing down = left wing up
    # the inverse rotation takes world vectors into the body
    v_world = np.array([3.0, -1.0, 2.0])
    assert frames.quaternion_rotate_inverse(q, frames.quaternion_rotate(q, v_world)) == pytest.approx(v_world)


def test_body_rates_frd_to_flu():
    assert frames.frd_to_flu(np.array([0.1, 0.2, 0.3])) == pytest.approx([0.1, -0.2, -0.3])


def test_geodetic_round_trip_and_agreement_with_pymap3d():
    for enu in ([0.0, 0.0, 0.0], [200.0, 0.0, 30.0], [-1500.0, 2500.0, 120.0]):
        lat, lon, alt = frames.enu_to_geodetic(*enu, ORIGIN)
        assert frames.geodetic_to_enu(lat, lon, alt, ORIGIN) == pytest.approx(enu, abs=1e-6)
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, *ORIGIN)
        assert (e, n, u) == pytest.approx(enu, abs=1e-6)
    # 200 m east at this latitude is ~0.00265 deg of longitude, the same latitude
    lat, lon, _ = frames.enu_to_geodetic(200.0, 0.0, 0.0, ORIGIN)
    assert lat == pytest.approx(ORIGIN[0], abs=1e-6)
    assert (lon - ORIGIN[1]) * 111_320 * math.cos(math.radians(ORIGIN[0])) == pytest.approx(200.0, rel=2e-3)


def test_global_int_encoding_round_trip_is_good_to_a_centimetre():
    for enu in ([0.0, 0.0, 0.0], [200.0, 0.0, 30.0], [-3210.5, 987.25, 45.5]):
        lat_e7, lon_e7, alt_m = frames.enu_to_global_int(np.array(enu), ORIGIN)
        assert isinstance(lat_e7, int) and isinstance(lon_e7, int)
        back = frames.global_int_to_enu(lat_e7, lon_e7, round(alt_m * 1000), ORIGIN)
        assert back == pytest.approx(enu, abs=0.015)  # 1e-7 deg is 1.1 cm
    assert frames.degrees_to_e7(47.397742) == 473977420
    with pytest.raises(ValueError):
        frames.degrees_to_e7(math.nan)
    with pytest.raises(ValueError):
        frames.degrees_to_e7(181.0)


def test_point_along_heading():
    assert frames.point_along_heading(10.0, 20.0, math.pi / 2, 100.0) == pytest.approx((10.0, 120.0))
    assert frames.point_along_heading(0.0, 0.0, 0.0, 5.0) == pytest.approx((5.0, 0.0))


@pytest.mark.parametrize("origin", [ORIGIN, (-33.9, 151.2, 10.0), (78.2, 15.6, -20.0), (0.0, -179.9, 0.0)])
def test_fast_geodetic_to_enu_agrees_with_pymap3d_far_out_and_at_any_origin(origin):
    rng = np.random.default_rng(3)
    for _ in range(200):
        lat = origin[0] + rng.uniform(-0.4, 0.4)
        lon = origin[1] + rng.uniform(-0.4, 0.4)
        alt = origin[2] + rng.uniform(-200.0, 5000.0)
        expected = pymap3d.geodetic2enu(lat, lon, alt, *origin)
        assert frames.geodetic_to_enu(lat, lon, alt, origin) == pytest.approx(expected, abs=1e-6)
