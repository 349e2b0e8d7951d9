"""Bearing-only circular formation law (seed 002 eq. (3), Theorem 1, Remark 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.bearings import bearing_matrix, bearings_to_point
from uav_level2_formation.laws.base import FormationLaw, GuidanceOutput, LawInput, available_laws, get_law
from uav_level2_formation.laws.bearing_circular import (
    BearingCircularLaw,
    BearingCircularParams,
    gain_for_radius,
    max_turn_rate,
    min_turn_radius,
    predicted_radius,
    turn_rates,
)
from uav_level3_planning.core.circular_metrics import circular_metrics
from uav_sim_bridge.models.unicycle import arc_step

V = 15.0
K = 0.1
R_PRED = 2.0 * V / (math.pi * K)  # 95.49 m
RADIUS_TOL = 0.02  # 2 %
GAP_TOL_DEG = 2.0


# ---------------------------------------------------------------- helpers
def initial_conditions(n: int, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Random starts 2R-6R from the target (origin), random headings; (B,N,2), (B,N)."""
    pos, hdg = [], []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        r0 = rng.uniform(2.0 * R_PRED, 6.0 * R_PRED, n)
        a0 = rng.uniform(0.0, 2.0 * math.pi, n)
        pos.append(np.stack([r0 * np.cos(a0), r0 * np.sin(a0)], axis=-1))
        hdg.append(rng.uniform(-math.pi, math.pi, n))
    return np.array(pos), np.array(hdg)


def simulate(
    n: int,
    seeds: list[int],
    *,
    rho: float,
    duration: float,
    dt: float,
    sample_period: float | None = None,
    target: bool = True,
    missing_target: str = "drop",
) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop bearings -> eq. (3) -> exact unicycle, batched over seeds.

    Bearings are re-measured every ``sample_period`` (zero-order hold of omega
    in between; None = every step).  Returns times (T,) and positions (B,T,N,2)
    recorded once a second.
    """
    p, th = initial_conditions(n, seeds)
    steps = int(round(duration / dt))
    hold = 1 if sample_period is None else int(round(sample_period / dt))
    rec = max(1, int(round(1.0 / dt)))
    times, track = [], []
    omega = np.zeros(th.shape)
    for s in range(steps + 1):
        if s % rec == 0:
            times.append(s * dt)
            track.append(p.copy())
        if s == steps:
            break
        if s % hold == 0:
            at = bearings_to_point(p, th, np.zeros(2)) if target else None
            omega = turn_rates(at, bearing_matrix(p, th), K, rho, missing_target=missing_target)
        p, th = arc_step(p, th, omega, V, dt)
    return np.array(times), np.swapaxes(np.array(track), 0, 1)


def evenly_spaced_equilibrium(n: int, phase: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Theorem 1 equilibrium: n agents on the R_pred circle, CCW tangent headings."""
    ang = phase + 2.0 * math.pi * np.arange(n) / n
    pos = R_PRED * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return pos, ang + math.pi / 2.0


# ---------------------------------------------------------------- the law itself
def test_predicted_radius_matches_theorem_1_numbers() -> None:
    assert predicted_radius(15.0, 0.1) == pytest.approx(95.493, abs=1e-3)
    assert gain_for_radius(15.0, predicted_radius(15.0, 0.1)) == pytest.approx(0.1)
    assert min_turn_radius(15.0, 45.0) == pytest.approx(15.0**2 / 9.80665)
    assert max_turn_rate(15.0, 45.0) == pytest.approx(9.80665 / 15.0)


@pytest.mark.parametrize("n", [2, 3, 5, 7, 12])
@pytest.mark.parametrize("rho", [0.0, 1.0, 4.0])
def test_evenly_spaced_circle_is_an_equilibrium_for_any_n_and_rho(n: int, rho: float) -> None:
    pos, hdg = evenly_spaced_equilibrium(n)
    w = turn_rates(bearings_to_point(pos, hdg, np.zeros(2)), bearing_matrix(pos, hdg), K, rho)
    np.testing.assert_allclose(w, V / R_PRED, rtol=1e-12)  # = k pi / 2


def test_turn_rate_is_weighted_mean_of_bearings() -> None:
    alpha_t = np.array([1.0, 2.0])
    others = np.array([[np.nan, 3.0], [0.5, np.nan]])
    w = turn_rates(alpha_t, others, k=0.2, rho=3.0)
    np.testing.assert_allclose(w, 0.2 * np.array([(3 * 1.0 + 3.0) / 4, (3 * 2.0 + 0.5) / 4]))


def test_unseen_agents_and_missing_target_leave_the_average() -> None:
    others = np.array([[np.nan, 1.0, np.nan], [np.nan, np.nan, np.nan], [2.0, np.nan, np.nan]])
    w = turn_rates(np.array([np.nan, np.nan, 4.0]), others, k=1.0, rho=2.0)
    np.testing.assert_allclose(w, [1.0, 0.0, (2 * 4.0 + 2.0) / 3])  # agent 1 sees nothing: straight
    # no target at all: mean of the agents' bearings ("drop") or literal eq. (3) with alpha_i = 0 ("zero")
    np.testing.assert_allclose(turn_rates(None, others, 1.0, 1.0), [1.0, 0.0, 2.0])
    np.testing.assert_allclose(turn_rates(None, others, 1.0, 1.0, missing_target="zero"), [0.5, 0.0, 1.0])


def test_turn_rate_saturates_at_the_limit() -> None:
    w = turn_rates(np.array([6.0, 0.1]), np.full((2, 2), np.nan), k=0.1, rho=1.0, omega_max=0.3)
    np.testing.assert_allclose(w, [0.3, 0.01])


def test_team_function_broadcasts_over_a_batch_dimension() -> None:
    rng = np.random.default_rng(3)
    at = rng.uniform(0, 2 * math.pi, (4, 5))
    ao = rng.uniform(0, 2 * math.pi, (4, 5, 5))
    batch = turn_rates(at, ao, K, 2.0)
    np.testing.assert_allclose(batch[2], turn_rates(at[2], ao[2], K, 2.0))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": 0.0}, "gain k must be finite and > 0"),
        ({"k": -0.1}, "gain k must be finite and > 0"),
        ({"k": math.nan}, "gain k must be finite and > 0"),
        ({"rho": -1.0}, "pursuit gain rho must be finite and >= 0"),
        ({"rho": math.nan}, "pursuit gain rho must be finite and >= 0"),
        ({"omega_max": 0.0}, "turn-rate limit omega_max must be > 0"),
        ({"omega_max": math.nan}, "turn-rate limit omega_max must be > 0"),
        ({"altitude": math.nan}, "altitude must be finite"),
        ({"airspeed": 0.0}, "airspeed must be finite and > 0"),
    ],
)
def test_invalid_parameters_are_rejected_with_a_clear_message(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BearingCircularParams(**kwargs)
    base = {"k": K, "rho": 1.0, "omega_max": 1.0}
    base.update({key: v for key, v in kwargs.items() if key in base})
    if set(kwargs) <= set(base):
        with pytest.raises(ValueError, match=message):
            turn_rates(None, np.zeros((1, 1)), **base)


def test_unknown_spec_keys_and_infeasible_gain_are_explained() -> None:
    with pytest.raises(ValueError, match=r"unknown bearing_circular parameter\(s\) \['gain'\]"):
        BearingCircularParams.from_mapping({"gain": 0.1})
    p = BearingCircularParams(k=1.0, omega_max=0.5, airspeed=15.0)
    with pytest.raises(ValueError, match=r"equilibrium turn rate k\*pi/2 = 1.5708 rad/s exceeds omega_max = 0.5000"):
        p.check_feasible()
    BearingCircularParams(k=0.1, omega_max=0.5).check_feasible()


def test_law_class_implements_the_shared_interface() -> None:
    law = get_law("bearing_circular")
    assert isinstance(law, BearingCircularLaw) and isinstance(law, FormationLaw)
    assert "bearing_circular" in available_laws()
    with pytest.raises(ValueError, match="unknown formation law 'nope'; known laws: bearing_circular"):
        get_law("nope")

    pos, hdg = evenly_spaced_equilibrium(5)
    bm = bearing_matrix(pos, hdg)
    at = bearings_to_point(pos, hdg, np.zeros(2))
    team = turn_rates(at, bm, K, 2.0, omega_max=0.5)
    params = BearingCircularParams(k=K, rho=2.0, omega_max=0.5, altitude=120.0, airspeed=V)
    for i in range(5):
        others = np.delete(bm[i], i)
        inp = LawInput(
            position=np.r_[pos[i], 120.0],
            velocity=np.r_[V * np.cos(hdg[i]), V * np.sin(hdg[i]), 0.0],
            yaw=hdg[i],
            speed=V,
            target_bearing=float(at[i]),
            bearings=others,
            bearing_ids=tuple(f"uav{j}" for j in range(5) if j != i),
        )
        out = law.compute(inp, params)
        assert isinstance(out, GuidanceOutput)
        assert out.mode == "heading_rate" and out.law == "bearing_circular"
        assert out.heading_rate == pytest.approx(team[i], rel=1e-12)
        assert out.altitude == 120.0 and out.airspeed == V
        assert out.diagnostics["n_seen"] == 4 and out.diagnostics["saturated"] is False
    # a mapping from a FormationSpec works too and saturation is reported
    out = law.compute(LawInput(np.zeros(3), np.zeros(3), 0.0, V, target_bearing=6.0), {"k": 0.1, "omega_max": 0.2})
    assert out.heading_rate == 0.2 and out.diagnostics["saturated"] is True


# ---------------------------------------------------------------- closed loop (Theorem 1)
SEEDS = [0, 1, 2]
RHO = 2.0  # see test_small_target_weight_can_lose_the_target: rho = 1 fails ~4 % of n = 7 starts


def _assert_converged(times: np.ndarray, track: np.ndarray, n: int) -> list[float]:
    t_conv = []
    for b in range(track.shape[0]):
        m = circular_metrics(
            times, track[b], np.zeros(2), R_PRED, window=60.0, radius_tol=RADIUS_TOL, gap_tol_deg=GAP_TOL_DEG
        )
        assert m.max_abs_radius_error_pct < 100 * RADIUS_TOL, (n, b, m.final_radius)
        assert m.max_abs_gap_error_deg < GAP_TOL_DEG, (n, b, m.final_gaps_deg)
        assert m.converged, (n, b)
        t_conv.append(m.convergence_time)
    return t_conv


@pytest.mark.parametrize(("n", "duration"), [(3, 900.0), (5, 1000.0), (7, 1300.0)])
def test_team_settles_evenly_spaced_on_predicted_radius_with_10hz_bearings(n: int, duration: float) -> None:
    times, track = simulate(n, SEEDS, rho=RHO, duration=duration, dt=0.1)
    _assert_converged(times, track, n)


@pytest.mark.parametrize(("n", "duration"), [(3, 900.0), (5, 1000.0), (7, 1300.0)])
def test_team_still_converges_with_bearings_sampled_every_second(n: int, duration: float) -> None:
    # the unicycle step is exact for a held omega, so dt = sample period = 1 s is the ZOH loop
    times, track = simulate(n, SEEDS, rho=RHO, duration=duration, dt=1.0, sample_period=1.0)
    _assert_converged(times, track, n)


def test_radius_does_not_depend_on_rho_only_the_convergence_time_does() -> None:
    n, seeds = 5, [0, 1, 2, 3]
    results = {}
    for rho in (2.0, 6.0):
        times, track = simulate(n, seeds, rho=rho, duration=1200.0, dt=1.0, sample_period=1.0)
        results[rho] = _assert_converged(times, track, n)
    assert np.mean(results[6.0]) < np.mean(results[2.0])  # larger target weight: faster here


def test_without_target_the_team_circles_a_free_centre_at_the_same_radius() -> None:
    n = 5
    times, track = simulate(n, [0, 1], rho=1.0, duration=1500.0, dt=1.0, sample_period=1.0, target=False)
    for b in range(track.shape[0]):
        centre = track[b].mean(axis=1)  # (T, 2): centroid of an evenly spaced ring is its centre
        m = circular_metrics(times, track[b], centre, R_PRED, window=60.0)
        assert m.max_abs_radius_error_pct < 2.0 and m.max_abs_gap_error_deg < 2.0


def test_literal_no_target_reading_gives_the_n_dependent_radius() -> None:
    # missing_target="zero": omega = k sum(alpha_ij) / (rho + n - 1) -> R = 2V(rho+n-1)/(pi k (n-1))
    n = 3
    times, track = simulate(
        n, [0], rho=1.0, duration=1500.0, dt=1.0, sample_period=1.0, target=False, missing_target="zero"
    )
    centre = track[0].mean(axis=1)
    m = circular_metrics(times, track[0], centre, R_PRED * (1.0 + n - 1) / (n - 1), window=60.0)
    assert m.max_abs_radius_error_pct < 2.0


def test_small_target_weight_can_lose_the_target() -> None:
    """Characterisation, not a requirement: with rho = 1 and n = 7 some starts
    (this one) lock into a rigid ring of the agents' own that orbits the target
    ~300 m away and slowly drifts outward; rho = 2 from the same start converges."""
    times, track = simulate(7, [8], rho=1.0, duration=3000.0, dt=1.0, sample_period=1.0)
    m = circular_metrics(times, track[0], np.zeros(2), R_PRED, window=60.0)
    assert not m.converged and m.max_abs_radius_error_pct > 100.0
    times, track = simulate(7, [8], rho=2.0, duration=1300.0, dt=1.0, sample_period=1.0)
    _assert_converged(times, track, 7)
