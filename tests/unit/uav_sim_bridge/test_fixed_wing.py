"""Tests of the Zagi JSBSim model, its baseline autopilot and the frame helpers.

Model: Beard & McLain, "Small Unmanned Aircraft", 2012, App. E, Table E.1
(Zagi flying wing).  Autopilot: seed paper "Fail-safe bearing-only circular
formation", Fig. 4 (decoupled heading / altitude / speed loops at 50 Hz).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from uav_sim_bridge import frames
from uav_sim_bridge.models.fixed_wing_autopilot import (
    AutopilotGains,
    AutopilotLimits,
    FixedWingAutopilot,
)
from uav_sim_bridge.models.jsbsim_aircraft import (
    DEFAULT_ORIGIN,
    FixedWingVehicle,
    JSBSimAircraft,
)
from uav_sim_bridge.models.types import (
    AircraftState,
    HeadingAltSpeedCommand,
    SurfaceCommand,
)

V0 = 15.0
Z0 = 100.0
YAW0 = 0.3  # rad ENU, deliberately not axis-aligned


def _vehicle(**kwargs: object) -> FixedWingVehicle:
    params: dict[str, object] = {"x": 0.0, "y": 0.0, "z": Z0, "yaw": YAW0, "airspeed": V0}
    params.update(kwargs)
    return FixedWingVehicle(JSBSimAircraft(**params))  # type: ignore[arg-type]


def _fly(
    vehicle: FixedWingVehicle,
    duration: float,
    command: Callable[[float], HeadingAltSpeedCommand] | None = None,
    sample_every: float = 0.1,
) -> list[AircraftState]:
    """Step the vehicle for ``duration`` s, sampling the state."""
    dt = vehicle.aircraft.dt
    every = max(1, round(sample_every / dt))
    out: list[AircraftState] = []
    for i in range(round(duration / dt)):
        if command is not None:
            vehicle.set_command(command(vehicle.sim_time))
        vehicle.step()
        if i % every == 0:
            out.append(vehicle.state())
    return out


def _yaw_err_deg(state: AircraftState, yaw_cmd: float) -> float:
    return math.degrees(frames.wrap_pi(float(state.rpy[2]) - yaw_cmd))


# ---------------------------------------------------------------------------
# Model and wrapper
# ---------------------------------------------------------------------------
def test_model_loads_and_trims_for_level_flight_at_15_m_s() -> None:
    ac = JSBSimAircraft(z=Z0, yaw=YAW0, airspeed=V0)
    trim = ac.trim_point
    assert trim is not None
    assert trim.residual < 1e-5
    assert 0.05 < trim.alpha < 0.2  # ~7 deg
    assert -1.0 < trim.elevator < -0.5  # nose-up virtual elevator
    assert 0.3 < trim.throttle < 0.8
    s = ac.state()
    assert s.airspeed == pytest.approx(V0, abs=1e-3)
    np.testing.assert_allclose(s.position, [0.0, 0.0, Z0], atol=1e-3)
    assert s.rpy[2] == pytest.approx(YAW0, abs=1e-9)
    assert s.theta == pytest.approx(trim.alpha, abs=1e-9)
    assert s.rpy[1] == pytest.approx(-trim.alpha, abs=1e-9)  # REP 103: nose up < 0
    assert s.alt_msl == pytest.approx(DEFAULT_ORIGIN[2] + Z0, abs=1e-3)


def test_initial_enu_pose_and_ground_velocity_are_reported_in_enu() -> None:
    ac = JSBSimAircraft(x=120.0, y=-40.0, z=80.0, yaw=1.0, airspeed=V0)
    s = ac.state()
    np.testing.assert_allclose(s.position, [120.0, -40.0, 80.0], atol=1e-3)
    assert s.rpy[2] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(s.velocity[:2], V0 * np.array([math.cos(1.0), math.sin(1.0)]), atol=1e-6)
    # Flying open loop for 2 s: ENU displacement from pymap3d matches the
    # integrated ENU velocity (checks the geodetic <-> ENU plumbing).
    p0, v_sum, n = s.position.copy(), np.zeros(3), round(2.0 / ac.dt)
    for _ in range(n):
        v_sum += ac.state().velocity
        ac.step()
    disp = ac.state().position - p0
    np.testing.assert_allclose(disp, v_sum * ac.dt, atol=0.05)


def test_set_wind_enu_is_applied_as_ned_and_airspeed_stays_true_airspeed() -> None:
    ac = JSBSimAircraft(z=Z0, yaw=0.0, airspeed=V0, wind_enu=[4.0, 0.0, 0.0])
    s = ac.state()
    assert s.airspeed == pytest.approx(V0, abs=1e-3)  # airspeed kept
    assert s.velocity[0] == pytest.approx(V0 + 4.0, abs=1e-3)  # tailwind east
    np.testing.assert_allclose(ac.wind(), [4.0, 0.0, 0.0], atol=1e-9)
    ac.set_wind([0.0, -3.0, 0.5])
    assert ac.fdm["atmosphere/wind-north-fps"] == pytest.approx(-3.0 / 0.3048)
    assert ac.fdm["atmosphere/wind-east-fps"] == pytest.approx(0.0)
    assert ac.fdm["atmosphere/wind-down-fps"] == pytest.approx(-0.5 / 0.3048)


def test_surface_command_is_clipped_before_reaching_jsbsim() -> None:
    ac = JSBSimAircraft(z=Z0, airspeed=V0)
    ac.apply(SurfaceCommand(aileron=3.0, elevator=-2.0, rudder=0.4, throttle=1.7))
    assert ac.last_command == SurfaceCommand(1.0, -1.0, 0.4, 1.0)
    ac.step()
    assert ac.fdm["fcs/aileron-pos-rad"] == pytest.approx(0.35)
    assert ac.fdm["fcs/elevator-pos-rad"] == pytest.approx(-0.35)
    assert ac.fdm["fcs/throttle-pos-norm"] == pytest.approx(1.0)


# ---------------------------------------------------------------------------
# Closed-loop flight (autopilot 50 Hz on 120 Hz physics)
# ---------------------------------------------------------------------------
def test_straight_and_level_at_15_m_s_holds_altitude_within_2_m_for_60_s() -> None:
    v = _vehicle()
    states = _fly(v, 60.0)
    alt_err = np.array([s.position[2] - Z0 for s in states])
    spd_err = np.array([s.airspeed - V0 for s in states])
    assert np.max(np.abs(alt_err)) < 2.0
    assert np.max(np.abs(spd_err)) < 0.5
    assert max(abs(_yaw_err_deg(s, YAW0)) for s in states) < 2.0


def test_90_deg_heading_change_settles_within_5_deg_and_altitude_within_5_m() -> None:
    v = _vehicle()
    target = YAW0 + 0.5 * math.pi  # left turn (ENU yaw increases)
    v.set_command(HeadingAltSpeedCommand(yaw=target, yaw_rate=0.0, altitude=Z0, airspeed=V0))
    states = _fly(v, 40.0)
    assert max(abs(s.position[2] - Z0) for s in states) < 5.0
    assert max(abs(_yaw_err_deg(s, target)) for s in states if s.t >= 20.0) < 5.0
    assert min(float(s.rpy[0]) for s in states) < -math.radians(20.0)  # banked left
    assert max(abs(float(s.rpy[0])) for s in states) < math.radians(40.0)


def test_airspeed_step_15_to_18_m_s_settles_within_1_m_s() -> None:
    v = _vehicle()
    v.set_command(HeadingAltSpeedCommand(yaw=YAW0, yaw_rate=0.0, altitude=Z0, airspeed=18.0))
    states = _fly(v, 40.0)
    assert max(abs(s.airspeed - 18.0) for s in states if s.t >= 15.0) < 1.0
    assert max(abs(s.position[2] - Z0) for s in states) < 5.0


def test_constant_yaw_rate_command_flies_circle_of_radius_v_over_omega_within_5_percent() -> None:
    omega = 0.15  # rad/s, ENU (counter-clockwise)
    v = _vehicle()

    def cmd(t: float) -> HeadingAltSpeedCommand:
        return HeadingAltSpeedCommand(yaw=YAW0 + omega * t, yaw_rate=omega, altitude=Z0, airspeed=V0)

    states = _fly(v, 65.0, cmd)
    pts = np.array([s.position[:2] for s in states if s.t >= 20.0])  # > 1 revolution
    # Algebraic least-squares circle fit.
    a = np.c_[2.0 * pts, np.ones(len(pts))]
    cx, cy, c = np.linalg.lstsq(a, (pts**2).sum(axis=1), rcond=None)[0]
    radius = math.sqrt(c + cx**2 + cy**2)
    assert radius == pytest.approx(V0 / omega, rel=0.05)
    ring = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
    assert ring.max() - ring.min() < 0.05 * V0 / omega
    assert max(abs(s.position[2] - Z0) for s in states) < 5.0
    # counter-clockwise: angular momentum about the centre is positive
    rel = pts[1:] - np.array([cx, cy])
    step = np.diff(pts, axis=0)
    assert np.mean(rel[:, 0] * step[:, 1] - rel[:, 1] * step[:, 0]) > 0.0


def test_steady_4_m_s_wind_heading_altitude_and_airspeed_are_held_after_30_s() -> None:
    v = _vehicle()
    wind_dir = YAW0 + 0.8  # oblique: tail and cross component
    v.aircraft.set_wind([4.0 * math.cos(wind_dir), 4.0 * math.sin(wind_dir), 0.0])
    states = _fly(v, 90.0)
    late = [s for s in states if s.t >= 30.0]
    assert max(abs(s.position[2] - Z0) for s in late) < 5.0
    assert max(abs(s.airspeed - V0) for s in late) < 1.0
    assert max(abs(_yaw_err_deg(s, YAW0)) for s in late) < 5.0
    # the wind really acts: ground speed differs from airspeed
    assert abs(np.linalg.norm(late[-1].velocity[:2]) - late[-1].airspeed) > 2.0


def test_autopilot_runs_at_50_hz_on_120_hz_physics_with_one_step_jitter() -> None:
    class Recorder(FixedWingAutopilot):
        def __init__(self) -> None:
            super().__init__()
            self.times: list[float] = []
            self.dts: list[float] = []

        def update(self, state: AircraftState, cmd: HeadingAltSpeedCommand, dt: float) -> SurfaceCommand:
            self.times.append(state.t)
            self.dts.append(dt)
            return super().update(state, cmd, dt)

    ap = Recorder()
    v = FixedWingVehicle(JSBSimAircraft(z=Z0, airspeed=V0), autopilot=ap)
    v.run_for(2.0)
    assert len(ap.times) == 100  # 50 Hz over 2 s
    phys = 1.0 / 120.0
    gaps = np.diff(ap.times)
    assert np.all((np.abs(gaps - 2 * phys) < 1e-9) | (np.abs(gaps - 3 * phys) < 1e-9))
    assert np.mean(gaps) == pytest.approx(0.02, abs=1e-3)
    due = np.arange(len(ap.times)) * 0.02
    assert np.all(np.array(ap.times) - due > -1e-9)
    assert np.all(np.array(ap.times) - due < phys + 1e-9)
    np.testing.assert_allclose(ap.dts[1:], gaps)


# ---------------------------------------------------------------------------
# Autopilot (pure, no JSBSim)
# ---------------------------------------------------------------------------
def _state(
    yaw: float = 0.0, z: float = 100.0, airspeed: float = 15.0, roll: float = 0.0, theta: float = 0.1
) -> AircraftState:
    return AircraftState(
        t=0.0,
        position=[0.0, 0.0, z],
        velocity=[airspeed * math.cos(yaw), airspeed * math.sin(yaw), 0.0],
        rpy=[roll, -theta, yaw],
        body_rates=[0.0, 0.0, 0.0],
        airspeed=airspeed,
        lat=0.0,
        lon=0.0,
        alt_msl=z,
    )


def test_autopilot_outputs_respect_limits_and_integrators_do_not_wind_up() -> None:
    lim = AutopilotLimits()
    ap = FixedWingAutopilot(lim, AutopilotGains())
    far = HeadingAltSpeedCommand(yaw=math.pi - 0.1, yaw_rate=0.0, altitude=500.0, airspeed=30.0)
    for _ in range(3000):  # 60 s of saturated errors
        out = ap.update(_state(), far, 0.02)
        assert -1.0 <= out.aileron <= 1.0 and -1.0 <= out.elevator <= 1.0
        assert 0.0 <= out.throttle <= 1.0 and out.rudder == 0.0
        assert abs(ap.bank_command) <= lim.max_bank + 1e-12
        assert lim.min_pitch - 1e-12 <= ap.pitch_command <= lim.max_pitch + 1e-12
    # Once the errors vanish the outputs leave saturation immediately.
    here = HeadingAltSpeedCommand(yaw=0.0, yaw_rate=0.0, altitude=100.0, airspeed=15.0)
    out = ap.update(_state(), here, 0.02)
    assert abs(ap.bank_command) < math.radians(11.0)  # heading-I clamp only
    assert out.throttle < 1.0


def test_coordinated_turn_feedforward_banks_towards_the_commanded_yaw_rate() -> None:
    ap = FixedWingAutopilot()
    omega = 0.3  # ENU, counter-clockwise = left turn
    ap.update(_state(), HeadingAltSpeedCommand(0.0, omega, 100.0, 15.0), 0.02)
    assert ap.bank_command == pytest.approx(-math.atan(15.0 * omega / 9.80665), abs=1e-9)
    ap.reset()
    ap.update(_state(), HeadingAltSpeedCommand(0.0, -10.0, 100.0, 15.0), 0.02)
    assert ap.bank_command == pytest.approx(math.radians(30.0))  # max bank


def test_autopilot_rejects_non_positive_dt() -> None:
    with pytest.raises(ValueError):
        FixedWingAutopilot().update(_state(), HeadingAltSpeedCommand(0, 0, 100, 15), 0.0)


# ---------------------------------------------------------------------------
# Frames
# ---------------------------------------------------------------------------
def test_enu_ned_and_flu_frd_swaps_round_trip() -> None:
    rng = np.random.default_rng(1)
    v = rng.normal(size=(10, 3))
    np.testing.assert_allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
    np.testing.assert_allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)
    np.testing.assert_allclose(frames.frd_to_flu([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])


def test_geodetic_enu_round_trip() -> None:
    origin = DEFAULT_ORIGIN
    for enu in ([0.0, 0.0, 0.0], [1234.5, -987.6, 150.0], [-20000.0, 15000.0, -300.0]):
        lat, lon, alt = frames.enu_to_geodetic(*enu, origin)
        np.testing.assert_allclose(frames.geodetic_to_enu(lat, lon, alt, origin), enu, atol=1e-6)
    lat, lon, alt = frames.enu_to_geodetic(0.0, 1000.0, 0.0, origin)
    assert lat > origin[0] and lon == pytest.approx(origin[1], abs=1e-9)  # y is north


def test_yaw_enu_and_ned_heading_conversions() -> None:
    assert frames.yaw_enu_to_heading_ned(0.0) == pytest.approx(0.5 * math.pi)  # east
    assert frames.yaw_enu_to_heading_ned(0.5 * math.pi) == pytest.approx(0.0)  # north
    assert frames.heading_ned_to_yaw_enu(math.pi) == pytest.approx(-0.5 * math.pi)  # south
    for yaw in np.linspace(-math.pi, math.pi, 37, endpoint=False):
        back = frames.heading_ned_to_yaw_enu(frames.yaw_enu_to_heading_ned(yaw))
        assert frames.wrap_pi(back - yaw) == pytest.approx(0.0, abs=1e-12)


def test_euler_ned_frd_to_enu_flu_matches_the_rotation_matrices() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        phi, theta, psi = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(0, 6.28)
        r_ned_frd = frames.rotation_matrix_from_euler(phi, theta, psi)
        swap_w = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        swap_b = np.diag([1.0, -1.0, -1.0])
        r_enu_flu = swap_w @ r_ned_frd @ swap_b
        rpy = frames.euler_ned_frd_to_enu_flu(phi, theta, psi)
        np.testing.assert_allclose(frames.rotation_matrix_from_euler(*rpy), r_enu_flu, atol=1e-12)
        np.testing.assert_allclose(frames.euler_from_rotation_matrix(r_enu_flu), rpy, atol=1e-9)
        back = frames.euler_enu_flu_to_ned_frd(*rpy)
        np.testing.assert_allclose(back[:2], [phi, theta], atol=1e-12)
        assert frames.wrap_pi(back[2] - psi) == pytest.approx(0.0, abs=1e-12)


def test_quaternion_helpers_round_trip_and_agree_with_rotation_matrix() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        rpy = np.array([rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)])
        q = frames.quaternion_from_euler(*rpy)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(
            frames.rotation_matrix_from_euler(*frames.euler_from_quaternion(q)),
            frames.rotation_matrix_from_euler(*rpy),
            atol=1e-9,
        )
        v = rng.normal(size=3)
        np.testing.assert_allclose(
            frames.quaternion_rotate(q, v), frames.rotation_matrix_from_euler(*rpy) @ v, atol=1e-12
        )
        q2 = frames.quaternion_from_euler(0.1, -0.2, 0.3)
        np.testing.assert_allclose(
            frames.quaternion_rotate(frames.quaternion_multiply(q, q2), v),
            frames.quaternion_rotate(q, frames.quaternion_rotate(q2, v)),
            atol=1e-12,
        )
    np.testing.assert_allclose(
        frames.quaternion_from_euler(0.0, 0.0, 0.5 * math.pi), [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]
    )
