"""Sensing core: the estimator with and without a GPS receiver, GPS loss and dead reckoning."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from uav_level1_vehicle.core.estimate import (
    EstimatorConfig,
    GpsFix,
    NoiseModel,
    RawState,
    StateEstimator,
    enu_from_geodetic,
    gps_fix,
)

ORIGIN = (47.397742, 8.545594, 488.0)
V = np.array([15.0, 2.0, 0.5])  # m/s, ENU: straight flight
QUIET = NoiseModel(0.0, 0.0, 0.0)


def raw(t: float) -> RawState:
    q = np.array([0.0, 0.0, math.sin(0.05), math.cos(0.05)])
    return RawState(t, np.array([-300.0, 0.0, 100.0]) + V * t, V.copy(), q, np.zeros(3), 15.0)


def fix(t: float, offset=(0.0, 0.0, 0.0), has_fix: bool = True) -> GpsFix:
    p = raw(t).position + np.asarray(offset) if has_fix else np.full(3, np.nan)
    return GpsFix(t, p, has_fix, 4.0)


def run(est: StateEstimator, t0: float, t1: float, gps=None, dt: float = 0.02):
    """Feed 50 Hz raw samples (and GPS at 10 Hz via gps(t) -> GpsFix | None) over [t0, t1)."""
    out = []
    for k in range(round((t1 - t0) / dt)):
        t = t0 + k * dt
        if gps is not None and k % 5 == 0:
            f = gps(t)
            if f is not None:
                est.on_gps(f)
        out.append(est.on_raw(raw(t)))
    return out


def test_without_a_receiver_the_estimate_is_truth_plus_noise_and_bias_with_gps_valid():
    noise = NoiseModel(0.5, 0.1, 0.0, position_bias=(3.0, -1.0, 0.0), velocity_bias=(0.2, 0.0, 0.0))
    est = StateEstimator(EstimatorConfig(noise), np.random.default_rng(0))
    out = run(est, 0.0, 40.0)
    err = np.array([e.position - raw(e.t).position for e in out])
    verr = np.array([e.velocity - raw(e.t).velocity for e in out])
    assert est.mode == "no_gps" and all(e.gps_valid for e in out)
    assert err.mean(axis=0) == pytest.approx([3.0, -1.0, 0.0], abs=0.05)
    assert err.std(axis=0) == pytest.approx([0.5] * 3, rel=0.1) and verr.mean(axis=0)[0] == pytest.approx(0.2, abs=0.01)


def test_with_a_receiver_the_position_is_the_fix_carried_forward_by_the_ins_velocity():
    est = StateEstimator(EstimatorConfig(QUIET), np.random.default_rng(0))
    bias = (4.0, -2.0, 1.0)  # what the receiver's error is, here a bias: the estimate must show it
    out = run(est, 0.0, 10.0, gps=lambda t: fix(t, bias))
    assert est.mode == "gps" and all(e.gps_valid for e in out)
    for e in out:
        assert e.position - raw(e.t).position == pytest.approx(bias, abs=1e-9)  # between fixes too
        assert e.position_variance == pytest.approx(4.0, abs=0.01)  # the fix's, not the no-GPS sigma


def test_no_fix_gives_gps_valid_false_at_once_and_dead_reckoning_from_the_last_fix():
    drift = (0.3, 0.0, 0.0)  # m/s INS velocity bias: what dead reckoning drifts with
    cfg = EstimatorConfig(NoiseModel(0.0, 0.0, 0.0, velocity_bias=drift), dead_reckoning_drift=0.5)
    est = StateEstimator(cfg, np.random.default_rng(0))
    run(est, 0.0, 5.0, gps=lambda t: fix(t))
    t_loss = 5.0
    lost = run(est, t_loss, 15.0, gps=lambda t: fix(t, has_fix=False))
    assert est.mode == "dead_reckoning"
    assert not any(e.gps_valid for e in lost)  # the first sample after the NO_FIX message already
    last = lost[-1]
    # Dead reckoning: the last fix (at 4.9 s, exact) + the biased velocity integrated since.
    assert last.position - raw(last.t).position == pytest.approx(np.array(drift) * (last.t - 4.9), abs=1e-6)
    assert last.position_variance == pytest.approx(4.0 + (0.5 * (last.t - 4.9)) ** 2)
    back = run(est, 15.0, 16.0, gps=lambda t: fix(t))
    assert est.mode == "gps" and all(e.gps_valid for e in back)
    assert back[-1].position == pytest.approx(raw(back[-1].t).position + np.array(drift) * 0.08, abs=1e-6)


def test_receiver_silence_longer_than_the_timeout_is_a_gps_loss():
    est = StateEstimator(EstimatorConfig(QUIET, gps_timeout=0.5), np.random.default_rng(0))
    run(est, 0.0, 2.0, gps=lambda t: fix(t))
    silent = run(est, 2.0, 4.0)  # no message at all; the last one was stamped 1.9 s
    valid_until = max(e.t for e in silent if e.gps_valid)
    first_invalid = min(e.t for e in silent if not e.gps_valid)
    assert valid_until == pytest.approx(2.4) and first_invalid == pytest.approx(2.42)
    assert not any(e.gps_valid for e in silent if e.t > 2.41)
    # Dead reckoning without velocity error keeps the truth.
    assert silent[-1].position == pytest.approx(raw(silent[-1].t).position, abs=1e-6)


def test_a_receiver_that_never_had_a_fix_starts_from_the_first_raw_position():
    est = StateEstimator(EstimatorConfig(QUIET), np.random.default_rng(0))
    est.on_gps(fix(0.0, has_fix=False))
    out = run(est, 0.0, 1.0)
    assert est.mode == "dead_reckoning" and not any(e.gps_valid for e in out)
    assert out[-1].position == pytest.approx(raw(out[-1].t).position, abs=1e-6)


def test_dropouts_have_the_configured_rate_and_are_reproducible():
    def drops(seed):
        est = StateEstimator(EstimatorConfig(QUIET, dropout_probability=0.2), np.random.default_rng(seed))
        return [e is None for e in run(est, 0.0, 100.0)]

    a = drops(7)
    assert a == drops(7) and a != drops(8)
    assert np.mean(a) == pytest.approx(0.2, abs=0.02)  # 5000 samples: 3.5 sigma of a binomial


def test_geodetic_fixes_convert_to_the_map_frame():
    lat, lon, alt = pymap3d.enu2geodetic(120.0, -80.0, 35.0, *ORIGIN)
    assert enu_from_geodetic(lat, lon, alt, ORIGIN) == pytest.approx([120.0, -80.0, 35.0], abs=1e-6)
    f = gps_fix(3.0, lat, lon, alt, True, ORIGIN, (1.0, 2.0, 6.0), assumed_sigma=2.5)
    assert (
        f.has_fix and f.variance == pytest.approx([1.0, 2.0, 6.0]) and f.position == pytest.approx([120.0, -80.0, 35.0])
    )
    assert gps_fix(3.0, lat, lon, alt, True, ORIGIN, None, 2.5).variance == pytest.approx([6.25] * 3)
    nan = float("nan")
    for bad in (
        gps_fix(3.0, nan, nan, nan, True, ORIGIN, None, 2.5),
        gps_fix(3.0, lat, lon, alt, False, ORIGIN, None, 2.5),
    ):
        assert not bad.has_fix and np.all(np.isnan(bad.position))


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        (EstimatorConfig(dropout_probability=1.0), "dropout_probability"),
        (EstimatorConfig(gps_timeout=0.0), "gps_timeout"),
        (EstimatorConfig(NoiseModel(velocity_bias=(float("nan"), 0.0, 0.0))), "velocity_bias"),
    ],
)
def test_a_bad_configuration_is_refused(cfg, message):
    with pytest.raises(ValueError, match=message):
        StateEstimator(cfg, np.random.default_rng(0))


def test_a_message_received_late_still_counts_as_a_live_receiver():
    """A lagging node sees a fix stamped 0.8 s before its newest raw sample: not a GPS loss."""
    est = StateEstimator(EstimatorConfig(QUIET, gps_timeout=0.5), np.random.default_rng(0))
    run(est, 0.0, 1.0, gps=lambda t: fix(t))
    est.on_raw(raw(2.0))
    est.on_gps(fix(1.2), received_at=2.0)
    assert est.on_raw(raw(2.02)).gps_valid
    assert not est.on_raw(raw(2.6)).gps_valid  # and then silence


def test_a_first_fix_far_from_the_raw_position_is_reported_as_a_jump():
    """What a wrong geodetic origin looks like: the node warns when the first fix jumps > 100 m."""
    est = StateEstimator(EstimatorConfig(QUIET), np.random.default_rng(0))
    run(est, 0.0, 1.0)
    assert est.last_fix_jump == 0.0
    run(est, 1.0, 1.02, gps=lambda t: fix(t, (300.0, -400.0, 0.0)))  # the first fix
    assert est.last_fix_jump == pytest.approx(500.0, abs=1e-6)
