"""Airspeed of the estimate: the autopilot's measurement through the wind estimate, right in wind, NaN when stale."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.estimate import EstimatorConfig, NoiseModel, RawState, StateEstimator, WindEstimator

WIND = np.array([4.0, 0.0, 0.0])  # m/s, ENU: circle5_wind4's


def fly(est, t0, t1, airspeed=15.0, turn_rate=0.15, wind=WIND, status_rate=5.0, climb=0.0, measure=True):
    """A fixed wing at constant airspeed turning at turn_rate in a steady wind: 50 Hz raw states, airspeed
    measurements at status_rate. Returns [(t, estimated airspeed, ground speed)]."""
    out = []
    for k in range(int(round(t0 * 50)), int(round(t1 * 50))):
        t = k / 50
        psi = 0.3 + turn_rate * t
        vh = math.sqrt(airspeed**2 - climb**2)
        v = np.array([vh * math.cos(psi), vh * math.sin(psi), climb]) + wind
        q = np.array([0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2)])
        e = est.on_raw(RawState(t, np.zeros(3), v, q, np.zeros(3), math.nan))
        out.append((t, e.airspeed, e.groundspeed))
        if measure and k % int(round(50 / status_rate)) == 0:
            assert est.on_airspeed(t, airspeed) == ""
    return np.array(out)


def test_in_a_4_m_s_wind_the_airspeed_is_within_0_5_m_s_of_truth_where_the_ground_speed_is_4_m_s_off():
    est = StateEstimator(EstimatorConfig(), np.random.default_rng(0))  # default noise: INS 0.1 m/s, pitot 0.3 m/s
    run = fly(est, 0.0, 120.0)
    settled = run[run[:, 0] > 45.0]  # after the first full turn
    assert math.isnan(run[0, 1]) and np.all(np.isfinite(run[1:, 1]))  # from the first measurement on
    assert np.abs(settled[:, 1] - 15.0).max() < 0.5, np.abs(settled[:, 1] - 15.0).max()
    assert np.abs(settled[:, 1] - 15.0).mean() < 0.15
    assert np.abs(settled[:, 2] - 15.0).max() > 3.5  # the ground speed swings by the wind: the bug it replaces
    assert est.wind_estimate == pytest.approx(WIND[:2], abs=0.3)
    # with a perfect INS the 0.3-m/s pitot noise moves the airspeed by small wind updates only (holding each
    # noisy 5 Hz measurement would step it by 0.4 m/s rms every 0.2 s)
    quiet = StateEstimator(EstimatorConfig(NoiseModel(velocity_sigma=0.0)), np.random.default_rng(0))
    steps = np.abs(np.diff(fly(quiet, 0.0, 120.0)[2250:, 1]))
    assert steps.max() < 0.2 and np.sqrt(np.mean(steps[steps > 0] ** 2)) < 0.06


def test_calm_air_climbing_and_a_multirotor_like_slow_vehicle():
    est = StateEstimator(EstimatorConfig(NoiseModel(airspeed_sigma=0.0)), np.random.default_rng(1))
    run = fly(est, 0.0, 30.0, wind=np.zeros(3), climb=2.0)
    assert np.abs(run[5:, 1] - 15.0).max() < 0.4
    w = WindEstimator(0.3)
    w.update(0.0, 4.0, np.array([0.0, 0.0, 0.0]))  # hovering in a 4 m/s wind: the direction is not observable
    assert w.updates == 0 and w.airspeed(np.zeros(3)) == 0.0


def test_no_measurement_gives_nan_and_a_stale_one_goes_nan_after_the_timeout():
    est = StateEstimator(EstimatorConfig(airspeed_timeout=1.0), np.random.default_rng(2))
    assert np.all(np.isnan(fly(est, 0.0, 2.0, measure=False)[:, 1]))  # never measured: unknown
    fly(est, 2.0, 10.0)
    late = fly(est, 10.0, 12.0, measure=False)
    assert np.all(np.isfinite(late[late[:, 0] <= 10.8, 1])) and np.all(np.isnan(late[late[:, 0] > 11.0, 1]))


def test_garbage_airspeed_measurements_are_rejected_with_a_reason():
    est = StateEstimator(EstimatorConfig(), np.random.default_rng(3))
    assert "no INS velocity" in est.on_airspeed(0.0, 15.0)
    fly(est, 0.0, 1.0)
    w = est.wind_estimate
    assert "non-finite" in est.on_airspeed(1.0, math.nan)
    assert "non-finite" in est.on_airspeed(math.inf, 15.0)
    assert "implausible" in est.on_airspeed(1.0, -2.0)
    assert "implausible" in est.on_airspeed(1.0, 400.0)
    assert est.wind_estimate == pytest.approx(w)


def test_a_bad_airspeed_configuration_is_refused():
    with pytest.raises(ValueError, match="airspeed_sigma"):
        StateEstimator(EstimatorConfig(NoiseModel(airspeed_sigma=-1.0)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="airspeed_timeout"):
        StateEstimator(EstimatorConfig(airspeed_timeout=math.nan), np.random.default_rng(0))
