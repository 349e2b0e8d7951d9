"""Sensing core: the state estimate from raw data."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.estimate import NoiseModel, RawState, estimate, is_finite_raw, rotate, yaw_of


def quat_yaw(yaw):
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def raw(yaw=0.3, vel=(10.0, 5.0, 0.0)):
    return RawState(1.0, np.array([1.0, 2.0, 3.0]), np.array(vel), quat_yaw(yaw), np.zeros(3), 15.0)


def test_noise_free_estimate_reproduces_the_raw_state():
    e = estimate(raw(), NoiseModel(0.0, 0.0, 0.0), np.random.default_rng(0))
    assert e.position == pytest.approx([1.0, 2.0, 3.0]) and e.yaw == pytest.approx(0.3)
    assert e.course == pytest.approx(math.atan2(5.0, 10.0)) and e.groundspeed == pytest.approx(math.hypot(10, 5))


def test_noise_has_the_configured_spread():
    rng = np.random.default_rng(1)
    errs = np.array([estimate(raw(), NoiseModel(2.0, 0.0, 0.0), rng).position - [1, 2, 3] for _ in range(4000)])
    assert errs.std(axis=0) == pytest.approx([2.0, 2.0, 2.0], rel=0.05)


def test_rotation_and_yaw_helpers_agree():
    q = quat_yaw(math.pi / 2)
    assert rotate(q, np.array([1.0, 0.0, 0.0])) == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    assert yaw_of(q) == pytest.approx(math.pi / 2)


def test_non_finite_raw_samples_are_detected_and_bad_noise_refused():
    assert is_finite_raw(raw())
    assert not is_finite_raw(raw(vel=(float("nan"), 0.0, 0.0)))
    with pytest.raises(ValueError, match="position_sigma"):
        NoiseModel(-1.0).validate()
