"""Sensing acceptance (issue 4): bearing noise and sampling period as configured, over 1000 samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.bearings import SampleClock, bearings_to, wrap_pi


def test_measured_bearing_noise_and_sampling_period_match_the_configuration_over_1000_samples():
    """A vehicle circling a target and passing another vehicle, raw data at 50 Hz with stamp jitter;
    the sensor configured at sigma = 2 deg and a 0.5-s period. Within 10 % over 1000 samples."""
    sigma, period = math.radians(2.0), 0.5
    rng, jitter = np.random.default_rng(11), np.random.default_rng(12)
    clock = SampleClock(period)
    stamps, errors = [], []
    target = np.array([0.0, 0.0, 0.0])
    k = 0
    while len(stamps) < 1000:
        t = k * 0.02 + jitter.uniform(-0.002, 0.002)  # odometry stamps, 50 Hz
        k += 1
        if not clock.due(t):
            continue
        own = np.array([100.0 * math.cos(0.15 * t), 100.0 * math.sin(0.15 * t), 100.0])
        yaw = 0.15 * t + math.pi / 2
        other = np.array([200.0 * math.cos(-0.1 * t), 200.0 * math.sin(-0.1 * t), 100.0])
        pts = np.vstack([target, other])
        truth = bearings_to(own, yaw, pts)
        meas = bearings_to(own, yaw, pts, sigma=sigma, rng=rng)
        stamps.append(t)
        errors.extend(wrap_pi(meas - truth))
    errors = np.asarray(errors)
    periods = np.diff(stamps)
    assert len(stamps) == 1000 and len(errors) == 2000
    assert np.std(errors) == pytest.approx(sigma, rel=0.10)
    assert abs(np.mean(errors)) < 0.1 * sigma
    assert np.mean(periods) == pytest.approx(period, rel=0.10)
    assert np.all(np.abs(periods - period) <= 0.02 + 0.004)  # one raw sample of jitter at most


def test_the_sample_clock_keeps_the_grid_without_drift_and_skips_gaps():
    clock = SampleClock(1.0)
    times = [k * 0.02 for k in range(5001)]  # 100 s
    due = [t for t in times if clock.due(t)]
    assert len(due) == 101 and due[-1] == pytest.approx(100.0)
    clock = SampleClock(1.0)
    gap = [0.0, 0.5, 1.0, 4.3, 4.9, 5.0, 5.02]
    assert [t for t in gap if clock.due(t)] == [0.0, 1.0, 4.3, 5.0]
    fast = SampleClock(0.001)  # faster than the raw data: every raw sample
    assert all(fast.due(k * 0.02) for k in range(10))
    with pytest.raises(ValueError, match="period"):
        SampleClock(0.0)
