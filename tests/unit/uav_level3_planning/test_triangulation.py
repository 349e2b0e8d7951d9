"""Bearing-only triangulation and track-to-track fusion (knowledge fusion agent, ARCHITECTURE.md §5).

Acceptance (issue "Level 3 agents"): triangulation of a static target from
three UAVs with 2° bearing noise: position error below 5 % of the mean range,
covariance consistent (Monte-Carlo NEES within the χ² 95 % bounds, fixed seeds).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binom, chi2

from uav_level3_planning.core.triangulation import (
    bearing_fisher_information,
    bearings_to,
    covariance_intersection,
    fuse_information,
    fuse_with_cross_covariance,
    linear_triangulation,
    nees,
    nees_bounds,
    triangulate,
    world_bearings,
)

SIGMA = math.radians(2.0)
TARGET = np.array([300.0, -200.0])
RANGES = np.array([900.0, 1300.0, 1600.0])
ANGLES = np.radians([10.0, 125.0, 250.0])  # where the UAVs are, seen from the target
OBSERVERS = TARGET + np.column_stack([RANGES * np.cos(ANGLES), RANGES * np.sin(ANGLES)])
RUNS = 500


def _monte_carlo(observers: np.ndarray, target: np.ndarray, seed: int, runs: int = RUNS):
    rng = np.random.default_rng(seed)
    truth = bearings_to(observers, target)
    errors, nees_values = [], []
    for _ in range(runs):
        fix = triangulate(observers, truth + rng.normal(0.0, SIGMA, len(observers)), SIGMA)
        assert fix.converged
        errors.append(float(np.hypot(*(fix.position - target))))
        nees_values.append(nees(fix.position, fix.covariance, target))
    return np.array(errors), np.array(nees_values)


def test_three_uavs_two_degree_noise_error_below_5_percent_and_consistent_covariance() -> None:
    errors, nees_values = _monte_carlo(OBSERVERS, TARGET, seed=2024)
    mean_range = RANGES.mean()
    rms_pct = 100.0 * math.sqrt(np.mean(errors**2)) / mean_range
    assert rms_pct < 5.0
    assert 100.0 * np.median(errors) / mean_range < 5.0
    # the estimator reaches the Cramér-Rao bound (no estimator can do better: single runs above 5 % are physics)
    crlb = np.linalg.inv(bearing_fisher_information(OBSERVERS, TARGET, SIGMA))
    crlb_rms_pct = 100.0 * math.sqrt(np.trace(crlb)) / mean_range
    assert rms_pct == pytest.approx(crlb_rms_pct, rel=0.10)
    # NEES: the average is inside the two-sided chi-square 95 % interval ...
    lo, hi = nees_bounds(RUNS, dim=2, confidence=0.95)
    assert lo <= nees_values.mean() <= hi, (nees_values.mean(), lo, hi)
    # ... and the share of runs inside the single-run 95 % gate is binomially plausible
    inside = int(np.sum(nees_values <= chi2.ppf(0.95, 2)))
    assert binom.ppf(0.005, RUNS, 0.95) <= inside <= binom.ppf(0.995, RUNS, 0.95)


def test_consistency_holds_over_random_geometries() -> None:
    rng = np.random.default_rng(7)
    values = []
    for _ in range(300):
        target = rng.uniform(-500, 500, 2)
        a0 = rng.uniform(0, 2 * math.pi)
        a1 = a0 + rng.uniform(math.pi / 3, math.pi)
        a2 = a1 + rng.uniform(math.pi / 3, math.pi)
        r = rng.uniform(500, 2000, 3)
        ang = np.array([a0, a1, a2])
        obs = target + np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        fix = triangulate(obs, bearings_to(obs, target) + rng.normal(0.0, SIGMA, 3), SIGMA)
        values.append(nees(fix.position, fix.covariance, target))
    lo, hi = nees_bounds(len(values))
    assert lo <= np.mean(values) <= hi


def test_noise_free_bearings_recover_the_target_exactly() -> None:
    rng = np.random.default_rng(1)
    for n in (2, 3, 6):
        target = rng.uniform(-1000, 1000, 2)
        obs = target + rng.uniform(300, 2000, (n, 1)) * np.column_stack(
            [np.cos(a := np.sort(rng.uniform(0, 2 * math.pi, n))), np.sin(a)]
        )
        b = bearings_to(obs, target)
        fix = triangulate(obs, b, SIGMA)
        assert np.allclose(fix.position, target, atol=1e-6)
        assert np.allclose(linear_triangulation(obs, b), target, atol=1e-6)
        assert np.all(fix.ahead)
        assert fix.residual_chi2 == pytest.approx(0.0, abs=1e-12)
    # bearings measured from the nose plus the vehicle yaw give the same fix
    yaw = np.array([0.3, -2.0, 2.9])
    rel = bearings_to(OBSERVERS, TARGET) - yaw
    fix = triangulate(OBSERVERS, world_bearings(rel, yaw), SIGMA)
    assert np.allclose(fix.position, TARGET, atol=1e-6)


def test_gauss_newton_improves_on_the_pseudo_linear_estimate() -> None:
    # wide noise and unequal ranges: the pseudo-linear estimate is biased, the refined one is not worse on average
    rng = np.random.default_rng(5)
    lin, gn = [], []
    truth = bearings_to(OBSERVERS, TARGET)
    for _ in range(300):
        fix = triangulate(OBSERVERS, truth + rng.normal(0.0, math.radians(5.0), 3), math.radians(5.0))
        lin.append(np.sum((fix.linear_position - TARGET) ** 2))
        gn.append(np.sum((fix.position - TARGET) ** 2))
    assert np.mean(gn) <= np.mean(lin) * 1.02


def test_fisher_information_matches_a_numerical_jacobian() -> None:
    eps = 1e-3
    H = np.zeros((3, 2))
    for k in range(2):
        d = np.zeros(2)
        d[k] = eps
        H[:, k] = (bearings_to(OBSERVERS, TARGET + d) - bearings_to(OBSERVERS, TARGET - d)) / (2 * eps)
    sig = np.array([1.0, 2.0, 3.0]) * SIGMA
    J = H.T @ np.diag(1.0 / sig**2) @ H
    assert np.allclose(bearing_fisher_information(OBSERVERS, TARGET, sig), J, rtol=1e-6)


def test_track_fusion_consistency_with_and_without_correlation() -> None:
    rng = np.random.default_rng(11)
    P1 = np.array([[400.0, 100.0], [100.0, 200.0]])
    P2 = np.array([[150.0, -50.0], [-50.0, 500.0]])
    L1, L2 = np.linalg.cholesky(P1), np.linalg.cholesky(P2)
    runs = 800
    lo, hi = nees_bounds(runs)
    for rho in (0.0, 0.6):
        P12 = rho * L1 @ L2.T
        out = {"info": [], "ci": [], "bsc": []}
        for _ in range(runs):
            z = rng.normal(size=2)
            e1 = L1 @ z
            e2 = L2 @ (rho * z + math.sqrt(1 - rho**2) * rng.normal(size=2))
            info = fuse_information(e1, P1, e2, P2)
            out["info"].append(nees(info.x, info.P, np.zeros(2)))
            ci = covariance_intersection(e1, P1, e2, P2)
            out["ci"].append(nees(ci.x, ci.P, np.zeros(2)))
            bsc = fuse_with_cross_covariance(e1, P1, e2, P2, P12)
            out["bsc"].append(nees(bsc.x, bsc.P, np.zeros(2)))
        m = {k: float(np.mean(v)) for k, v in out.items()}
        assert lo <= m["bsc"] <= hi  # optimal with the true cross-covariance
        assert m["ci"] <= hi  # conservative whatever the correlation
        if rho == 0.0:
            assert lo <= m["info"] <= hi  # optimal for independent errors
        else:
            assert m["info"] > hi  # over-confident when the errors are correlated
    # information fusion shrinks both, CI is never larger than the better input (trace criterion)
    f = fuse_information(np.zeros(2), P1, np.zeros(2), P2)
    assert np.all(np.linalg.eigvalsh(P1 - f.P) > 0) and np.all(np.linalg.eigvalsh(P2 - f.P) > 0)
    ci = covariance_intersection(np.zeros(2), P1, np.zeros(2), P2)
    assert np.trace(ci.P) <= min(np.trace(P1), np.trace(P2)) + 1e-9
    assert 0.0 <= ci.omega <= 1.0
    # a much better first estimate takes all the weight
    ci = covariance_intersection(np.ones(2), 0.01 * np.eye(2), np.zeros(2), 100 * np.eye(2))
    assert ci.omega == pytest.approx(1.0, abs=1e-3)
    assert np.allclose(ci.x, 1.0, atol=1e-3)


def test_fusing_two_triangulations_is_consistent() -> None:
    # two independent pairs of UAVs triangulate the same target; the fused track is consistent and tighter
    rng = np.random.default_rng(3)
    obs_a = TARGET + np.array([[1000.0, 0.0], [0.0, 1200.0]])
    obs_b = TARGET + np.array([[-900.0, -300.0], [200.0, -1400.0]])
    values = []
    for _ in range(400):
        fa = triangulate(obs_a, bearings_to(obs_a, TARGET) + rng.normal(0, SIGMA, 2), SIGMA)
        fb = triangulate(obs_b, bearings_to(obs_b, TARGET) + rng.normal(0, SIGMA, 2), SIGMA)
        fused = fuse_information(fa.position, fa.covariance, fb.position, fb.covariance)
        values.append(nees(fused.x, fused.P, TARGET))
        assert np.trace(fused.P) < min(np.trace(fa.covariance), np.trace(fb.covariance))
    lo, hi = nees_bounds(len(values))
    assert lo <= np.mean(values) <= hi


def test_invalid_inputs_raise_value_errors() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        triangulate(OBSERVERS[:1], [0.0], SIGMA)
    with pytest.raises(ValueError, match="one bearing per observer"):
        triangulate(OBSERVERS, [0.0, 1.0], SIGMA)
    with pytest.raises(ValueError, match="sigma"):
        triangulate(OBSERVERS, bearings_to(OBSERVERS, TARGET), 0.0)
    with pytest.raises(ValueError, match="finite"):
        triangulate(OBSERVERS, [0.0, math.nan, 1.0], SIGMA)
    with pytest.raises(ValueError, match="parallel"):
        # all on one line through the target: every bearing line is the same line
        obs = np.array([[0.0, 0.0], [100.0, 0.0], [300.0, 0.0]])
        triangulate(obs, bearings_to(obs, np.array([1000.0, 0.0])), SIGMA)
    with pytest.raises(ValueError, match="positive definite"):
        fuse_information(np.zeros(2), -np.eye(2), np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="symmetric"):
        covariance_intersection(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]), np.zeros(2), np.eye(2))
    with pytest.raises(ValueError, match="dimension"):
        fuse_information(np.zeros(2), np.eye(2), np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="omega"):
        covariance_intersection(np.zeros(2), np.eye(2), np.zeros(2), np.eye(2), omega=1.5)
    with pytest.raises(ValueError, match="n_runs"):
        nees_bounds(0)
