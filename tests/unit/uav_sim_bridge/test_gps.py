"""The simulated GPS receiver (models/gps.py) and the GPS faults of the team simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.frames import enu_to_geodetic, geodetic_to_enu
from uav_sim_bridge.models.gps import BIAS_DIRECTION, GpsParams, GpsReceiver
from uav_sim_bridge.models.types import AircraftState
from uav_sim_bridge.scenario import GeodeticOrigin, Scenario, VehicleSpec, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

ORIGIN = (47.397742, 8.545594, 488.0)
N = 4000


def state_at(p) -> AircraftState:
    lat, lon, alt = enu_to_geodetic(*p, ORIGIN)
    return AircraftState(0.0, p, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 15.0, lat, lon, alt)


def fixes(rx: GpsReceiver, p=(120.0, -80.0, 50.0), **faults) -> np.ndarray:
    """(N, 3) ENU positions of N fixes, recovered from their lat/lon/alt."""
    s = state_at(p)
    out = []
    for _ in range(N):
        f = rx.measure(s, **faults)
        out.append(geodetic_to_enu(f.lat, f.lon, f.alt, ORIGIN))
    return np.array(out)


def test_fixes_are_truth_plus_white_noise_of_the_configured_sigma():
    rx = GpsReceiver(GpsParams(sigma_horizontal=1.5, sigma_vertical=3.0), seed=7)
    e = fixes(rx) - np.array([120.0, -80.0, 50.0])
    assert np.all(np.abs(e.mean(axis=0)) < 4.0 * np.array([1.5, 1.5, 3.0]) / math.sqrt(N))  # unbiased
    np.testing.assert_allclose(e.std(axis=0), [1.5, 1.5, 3.0], rtol=0.05)
    assert abs(np.corrcoef(e[:-1, 0], e[1:, 0])[0, 1]) < 0.05  # white
    f = rx.measure(state_at((0.0, 0.0, 0.0)))
    assert f.fix and f.sigma_horizontal == 1.5 and f.sigma_vertical == 3.0
    np.testing.assert_allclose(geodetic_to_enu(f.lat, f.lon, f.alt, ORIGIN), f.position, atol=1e-5)
    far = GpsReceiver(GpsParams(0.0, 0.0), seed=0).measure(state_at((3000.0, -2000.0, 80.0)), bias=100.0)
    # 3.6 km from the origin the vehicle's local axes are turned ~0.02 deg from the map's: 4 cm on 100 m
    exact = geodetic_to_enu(far.lat, far.lon, far.alt, ORIGIN)
    np.testing.assert_allclose(exact, np.array([3000.0, -2000.0, 80.0]) + 100.0 * BIAS_DIRECTION, atol=0.05)


def test_bias_points_north_east_by_its_magnitude_and_noise_factor_scales_sigma():
    rx = GpsReceiver(GpsParams(1.0, 2.0), seed=1)
    e = fixes(rx, bias=10.0) - np.array([120.0, -80.0, 50.0])
    np.testing.assert_allclose(e.mean(axis=0), 10.0 * BIAS_DIRECTION, atol=0.1)
    assert BIAS_DIRECTION[0] == BIAS_DIRECTION[1] > 0 and BIAS_DIRECTION[2] == 0.0  # north-east, horizontal
    e = fixes(rx, noise_factor=5.0) - np.array([120.0, -80.0, 50.0])
    np.testing.assert_allclose(e.std(axis=0), [5.0, 5.0, 10.0], rtol=0.05)


def test_loss_gives_no_fix_and_nan_and_the_noise_stream_stays_aligned():
    a, b = GpsReceiver(seed=(3, 42)), GpsReceiver(seed=(3, 42))
    s = state_at((0.0, 0.0, 10.0))
    lost = a.measure(s, lost=True)
    assert not lost.fix and all(math.isnan(x) for x in (lost.lat, lost.lon, lost.alt, lost.sigma_horizontal))
    assert np.all(np.isnan(lost.position))
    b.measure(s)
    np.testing.assert_array_equal(a.measure(s).position, b.measure(s).position)  # same seed, same draws
    with pytest.raises(ValueError, match="sigma_vertical"):
        GpsParams(1.0, -1.0).validate()


def test_team_simulator_gps_faults_act_at_once_and_clear_with_their_duration():
    spec = VehicleSpec("u", "unicycle", (0.0, 0.0, 100.0), 0.0, 15.0)
    sim = TeamSimulator(Scenario("t", "<t>", GeodeticOrigin(*ORIGIN), 5, 0.0, (spec,)), gps=GpsParams(0.0, 0.0))
    truth = sim.states()["u"].position
    np.testing.assert_allclose(sim.gps_fix("u").position, truth, atol=1e-9)  # no noise configured
    sim.inject_fault("u", "gps_bias", magnitude=20.0, duration=1.0)
    np.testing.assert_allclose(sim.gps_fix("u").position - truth, 20.0 * BIAS_DIRECTION, atol=1e-9)
    sim.inject_fault("u", "gps_loss", duration=0.5)
    assert not sim.gps_fix("u").fix
    for _ in range(int(0.5 * sim.physics_rate) + 1):
        sim.step()
    f = sim.gps_fix("u")
    assert f.fix and np.linalg.norm(f.position - sim.states()["u"].position) == pytest.approx(20.0)
    for _ in range(int(0.5 * sim.physics_rate) + 1):
        sim.step()
    np.testing.assert_allclose(sim.gps_fix("u").position, sim.states()["u"].position, atol=1e-9)
    with pytest.raises(ValueError, match="factor on the GPS noise"):
        sim.inject_fault("u", "sensor_noise", magnitude=0.0)
    assert sim.inject_fault("u", "sensor_noise", magnitude=4.0).fault == "sensor_noise"
    assert sim.inject_fault("u", "comm_loss").fault == "comm_loss"  # carried out by the network emulator


def test_noisy_fixes_repeat_exactly_for_the_same_scenario_seed():
    def run(seed: int) -> np.ndarray:
        spec = VehicleSpec("u", "unicycle", (0.0, 0.0, 100.0), 0.0, 15.0)
        sim = TeamSimulator(Scenario("t", "<t>", GeodeticOrigin(*ORIGIN), seed, 0.0, (spec,)))
        out = []
        for _ in range(20):
            sim.step()
            out.append(sim.gps_fix("u").position)
        return np.array(out)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_scenario_events_schedule_every_simulated_fault(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(
        "name: s\norigin: {lat: 47.0, lon: 8.0, alt: 400.0}\nduration: 10.0\n"
        "vehicles:\n  - {id: uav1, model: unicycle, position: [0, 0, 100], yaw: 0.0, airspeed: 15}\n"
        "events:\n"
        "  - {t: 3.0, vehicle: uav1, fault: gps_bias, magnitude: 15.0}\n"
        "  - {t: 1.0, vehicle: uav1, fault: gps_loss, duration: 2.0}\n"
        "  - {t: 2.0, vehicle: uav1, fault: sensor_noise, magnitude: 3.0}\n"
        "  - {t: 4.0, vehicle: uav1, fault: comm_loss, duration: 1.0}\n"
    )
    sc = load_scenario(f)
    assert [(e.t, e.fault) for e in sc.events] == [
        (1.0, "gps_loss"),
        (2.0, "sensor_noise"),
        (3.0, "gps_bias"),
        (4.0, "comm_loss"),
    ]
