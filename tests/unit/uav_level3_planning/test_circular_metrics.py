"""Circular-formation metrics (seed 002, Theorem 1 checks)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level3_planning.core.circular_metrics import circular_metrics, min_separation, to_markdown


def _ring(
    times: np.ndarray,
    n: int,
    radius: float,
    centre=(0.0, 0.0),
    omega: float = 0.157,
    offsets_deg: np.ndarray | None = None,
) -> np.ndarray:
    off = np.radians(offsets_deg) if offsets_deg is not None else 2 * math.pi * np.arange(n) / n
    ang = omega * times[:, None] + off[None, :]
    c = np.asarray(centre, float)
    c = np.broadcast_to(c, (times.size, 2)) if c.ndim == 1 else c
    return np.stack([c[:, None, 0] + radius * np.cos(ang), c[:, None, 1] + radius * np.sin(ang)], axis=-1)


def test_perfect_circle_gives_exact_radii_gaps_and_separation() -> None:
    t = np.arange(0.0, 300.0, 0.5)
    for n in (3, 5, 7):
        m = circular_metrics(t, _ring(t, n, 95.5, centre=(40.0, -20.0)), np.array([40.0, -20.0]), 95.5)
        np.testing.assert_allclose(m.final_radius, 95.5, rtol=1e-12)
        np.testing.assert_allclose(m.final_gaps_deg, 360.0 / n, atol=1e-9)
        assert m.max_abs_radius_error_pct < 1e-9 and m.max_abs_gap_error_deg < 1e-9
        assert m.min_separation == pytest.approx(2 * 95.5 * math.sin(math.pi / n))
        assert m.convergence_time == 0.0 and m.converged


def test_gaps_follow_the_angular_order_not_the_vehicle_index() -> None:
    t = np.array([0.0, 1.0])
    m = circular_metrics(t, _ring(t, 4, 50.0, omega=0.0, offsets_deg=np.array([0.0, 200.0, 90.0, 300.0])), np.zeros(2))
    np.testing.assert_allclose(m.final_gaps_deg, [90.0, 110.0, 100.0, 60.0])
    np.testing.assert_array_equal(m.gap_order, [0, 2, 1, 3])
    assert m.max_abs_gap_error_deg == pytest.approx(30.0)
    assert math.isnan(m.max_abs_radius_error_pct)  # no predicted radius given


def test_moving_target_uses_the_target_track() -> None:
    t = np.arange(0.0, 100.0, 1.0)
    centre = np.stack([2.0 * t, 1.0 * t], axis=1)
    m = circular_metrics(t, _ring(t, 5, 80.0, centre=centre), centre, 80.0)
    assert m.max_abs_radius_error_pct < 1e-9 and m.max_abs_gap_error_deg < 1e-9


def test_convergence_time_is_when_the_errors_stay_inside_tolerance() -> None:
    t = np.arange(0.0, 500.0, 1.0)
    r = 95.5 * (1.0 + 0.5 * np.exp(-t / 30.0))  # radius error < 2 % once exp(-t/30) < 0.04
    pos = _ring(t, 3, 1.0) * r[:, None, None]
    m = circular_metrics(t, pos, np.zeros(2), 95.5, radius_tol=0.02)
    assert m.convergence_time == pytest.approx(math.ceil(-30.0 * math.log(0.04)))
    # still outside at the end: not converged
    m = circular_metrics(t[:50], pos[:50], np.zeros(2), 95.5)
    assert m.convergence_time is None and not m.converged


def test_final_radius_is_the_mean_over_the_window() -> None:
    t = np.arange(0.0, 101.0, 1.0)
    r = np.where(t < 80.0, 50.0, 100.0)
    pos = _ring(t, 2, 1.0) * r[:, None, None]
    m = circular_metrics(t, pos, np.zeros(2), window=20.0)
    np.testing.assert_allclose(m.final_radius, 100.0)
    m = circular_metrics(t, pos, np.zeros(2), window=40.0)
    np.testing.assert_allclose(m.final_radius, (20 * 50.0 + 21 * 100.0) / 41)  # samples t = 60..100


def test_min_separation_reports_time_and_pair_in_3d() -> None:
    t = np.arange(0.0, 20.0, 1.0)
    p = np.zeros((t.size, 3, 3))
    p[:, 1, 0] = 100.0
    p[:, 2, 0] = 100.0 - np.abs(t - 12.0)  # approaches vehicle 1, closest at t = 12
    p[:, 2, 2] = 5.0  # 5 m above it then
    p[:, 0, 1] = 300.0
    d, when, pair = min_separation(t, p)
    assert d == pytest.approx(5.0) and when == 12.0 and pair == (1, 2)


def test_markdown_report_is_a_readable_table() -> None:
    t = np.arange(0.0, 100.0, 1.0)
    md = to_markdown(
        circular_metrics(t, _ring(t, 3, 95.5), np.zeros(2), 95.5), title="n = 3", ids=["uav1", "uav2", "uav3"]
    )
    assert md.startswith("### n = 3") and "| max abs gap error (end) | 0.000 deg |" in md
    assert "| uav2 | 95.50 | +0.000 | 120.00 |" in md


def test_bad_shapes_are_explained() -> None:
    with pytest.raises(ValueError, match=r"positions must be \(T, N, 2\|3\)"):
        circular_metrics(np.arange(3.0), np.zeros((4, 2, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="times must be strictly increasing"):
        circular_metrics(np.array([0.0, 0.0]), np.zeros((2, 2, 2)), np.zeros(2))
