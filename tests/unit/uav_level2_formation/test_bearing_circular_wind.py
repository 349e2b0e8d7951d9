"""Bearing-only circular law in wind: the ground-track form and the rho schedule (laws/bearing_circular.py, "Wind").

Closed loops run the experiment's harness (scripts/experiments/bearing_circular.py):
the seed's unicycle, and (scenario tests) the JSBSim Zagi MAV through
TeamSimulator with level 1's VehicleController.  Bearings sampled every 1 s,
law at 10 Hz, as in the stack.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

_EXPERIMENTS = Path(__file__).resolve().parents[3] / "scripts" / "experiments"
if str(_EXPERIMENTS) not in sys.path:
    sys.path.insert(0, str(_EXPERIMENTS))

import bearing_circular as exp

from uav_level1_vehicle.core.bearings import bearing_matrix, bearings_to_point
from uav_level2_formation.laws.base import LawInput, get_law
from uav_level2_formation.laws.bearing_circular import (
    BearingCircularParams,
    course_relative,
    ground_track,
    ground_track_turn_rates,
    team_commands,
    team_turn_rates,
    turn_rates,
    wind_scheduled_rho,
)
from uav_sim_bridge.models.unicycle import arc_step

V = 15.0
K = 0.1
R_UNI = 2.0 * V / (math.pi * K)
WIND4 = (3.2, -2.4)  # 4 m/s, not along an axis


def _team(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-300.0, 300.0, (n, 2)), rng.uniform(-math.pi, math.pi, n)


def _air_and_ground(th: np.ndarray, wind: tuple[float, float]) -> np.ndarray:
    return V * np.stack([np.cos(th), np.sin(th)], axis=-1) + np.asarray(wind)


# ---------------------------------------------------------------- the law's pieces
def test_without_wind_the_ground_track_form_is_eq3() -> None:
    p, th = _team(6)
    at, bm = bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th)
    sol = ground_track_turn_rates(at, bm, K, 2.0, th, _air_and_ground(th, (0.0, 0.0)), V)
    np.testing.assert_allclose(sol.omega, turn_rates(at, bm, K, 2.0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sol.rho_eff, 2.0)
    np.testing.assert_allclose(sol.track.factor, 1.0, rtol=1e-12)


def test_bearings_are_rotated_from_the_heading_to_the_ground_course() -> None:
    p, th = _team(5, seed=1)
    v_g = _air_and_ground(th, WIND4)
    chi = np.arctan2(v_g[:, 1], v_g[:, 0])
    tr = ground_track(th, v_g, V)
    np.testing.assert_allclose(tr.wind, np.broadcast_to(WIND4, (5, 2)), atol=1e-12)
    rotated = course_relative(bearing_matrix(p, th), tr.crab[:, None])
    measured_from_course = bearing_matrix(p, chi)
    diff = np.angle(np.exp(1j * (rotated - measured_from_course)))
    np.testing.assert_allclose(np.nan_to_num(diff), 0.0, atol=1e-12)
    assert np.all(np.isnan(np.diag(rotated)))


def test_the_heading_rate_gives_the_ground_path_the_commanded_curvature() -> None:
    # chi' / V_g must equal omega_c / V: the ground path flies the no-wind law's curvature
    p, th = _team(4, seed=2)
    at, bm = bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th)
    sol = ground_track_turn_rates(at, bm, K, 2.0, th, _air_and_ground(th, WIND4), V, wind_rho_gain=0.0)
    dt = 1e-4
    chi0 = np.arctan2(*_air_and_ground(th, WIND4)[:, ::-1].T)
    th1 = th + sol.omega * dt
    chi1 = np.arctan2(*_air_and_ground(th1, WIND4)[:, ::-1].T)
    v_g = np.linalg.norm(_air_and_ground(th, WIND4), axis=1)
    curvature = np.angle(np.exp(1j * (chi1 - chi0))) / dt / v_g
    np.testing.assert_allclose(curvature, sol.omega_course / V, rtol=1e-3)
    assert np.ptp(sol.track.factor) > 0.2  # the wind really changes the factor around the team


def test_rho_is_raised_with_the_estimated_wind_and_only_then() -> None:
    np.testing.assert_allclose(wind_scheduled_rho(2.0, [4, 4, 6], [0.0, 4.0, 4.0], 15.0), [2.0, 10 * 4 * 4 / 15, 16.0])
    np.testing.assert_allclose(wind_scheduled_rho(20.0, 4, 4.0, 15.0), 20.0)  # never lowered
    np.testing.assert_allclose(wind_scheduled_rho(0.0, 4, 4.0, 15.0), 0.0)  # rho = 0: target ignored, stays so
    np.testing.assert_allclose(wind_scheduled_rho(2.0, 4, 4.0, 15.0, gain=0.0), 2.0)  # schedule off
    p, th = _team(5, seed=3)
    sol = ground_track_turn_rates(
        bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th), K, 2.0, th, _air_and_ground(th, WIND4), V
    )
    np.testing.assert_allclose(sol.rho_eff, 10 * 4 * 4.0 / V)


def test_without_a_usable_ground_velocity_the_heading_form_is_flown() -> None:
    p, th = _team(3, seed=4)
    at, bm = bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th)
    slow = np.array([[0.0, 0.0], [1.0, 0.5], [np.nan, np.nan]])  # stopped, 1.1 m/s < 0.2 V, unknown
    sol = ground_track_turn_rates(at, bm, K, 2.0, th, slow, V)
    assert not sol.track.valid.any()
    np.testing.assert_allclose(sol.omega, turn_rates(at, bm, K, 2.0))


def test_new_parameters_are_validated_and_read_from_a_spec() -> None:
    with pytest.raises(ValueError, match=r"ground_frame must be 0 \(heading form\) or 1"):
        BearingCircularParams(ground_frame=0.5)
    with pytest.raises(ValueError, match="wind_rho_gain must be finite and >= 0"):
        BearingCircularParams(wind_rho_gain=-1.0)
    p = BearingCircularParams.from_mapping({"k": 0.1, "rho": 2.0, "ground_frame": 0.0, "wind_rho_gain": 5.0})
    assert p.ground_frame == 0.0 and p.wind_rho_gain == 5.0
    assert BearingCircularParams().ground_frame == 1.0  # the ground-track form is the default


def test_law_class_flies_the_target_frame_form_and_reports_it() -> None:
    p, th = _team(5, seed=5)
    v_g = _air_and_ground(th, WIND4)
    at, bm = bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th)
    params = BearingCircularParams(k=K, rho=2.0, omega_max=0.5, airspeed=V)
    team, team_va = team_commands(params, at, bm, th, v_g)
    seed_form = team_turn_rates(BearingCircularParams(k=K, rho=2.0, omega_max=0.5, ground_frame=0.0), at, bm, th, v_g)
    assert np.max(np.abs(team - seed_form)) > 1e-3
    law = get_law("bearing_circular")
    for i in range(5):
        inp = LawInput(
            position=np.r_[p[i], 100.0],
            velocity=np.r_[v_g[i], 0.0],
            yaw=th[i],
            speed=V,
            target_bearing=float(at[i]),
            bearings=np.delete(bm[i], i),
            bearing_ids=tuple(f"uav{j}" for j in range(5) if j != i),
        )
        out = law.compute(inp, params)
        assert out.heading_rate == pytest.approx(team[i], rel=1e-12)
        # at constant airspeed (no speed hold) `speed` (the ground speed when the state has no airspeed) is
        # not used: V is the commanded airspeed; with the speed hold `speed` is the measured airspeed
        const = replace(params, speed_hold=0.0)
        at_v = law.compute(inp, const)
        as_in_the_stack = law.compute(replace(inp, speed=float(np.hypot(*v_g[i]))), const)
        assert as_in_the_stack.heading_rate == pytest.approx(at_v.heading_rate, rel=1e-12)
        assert out.airspeed == pytest.approx(team_va[i], rel=1e-12)  # the speed hold's airspeed
        d = out.diagnostics
        assert d["frame"] == "target" and d["relative_wind"] == pytest.approx(4.0)
        # unlimited airspeed absorbs the whole wind: no rho schedule, only the agents' normalisation (2 rho n_i)
        assert d["rho_eff"] == pytest.approx(2 * 2.0 * 4)


# ---------------------------------------------------------------- closed loop, the seed's unicycle
def _radius(run: exp.Run, **kw) -> dict:
    return exp.radius_metrics(run, **kw)


@pytest.mark.parametrize("n", [4, 6])  # n = 3, 5, 7: test_bearing_circular.py (the same law without wind)
def test_default_law_keeps_theorem_1_without_wind(n: int) -> None:
    p0, h0 = exp.random_starts(n, R_UNI, seed=n)
    m = _radius(exp.simulate_unicycle(p0, h0, exp.uni_params(2.0), 1500.0))
    assert m["max_final_radius_error_pct"] < 2.0, m


def test_seed_heading_form_loses_the_target_in_a_4mps_wind() -> None:
    """Characterisation of the problem the ground-track form solves (n = 5, rho = 2)."""
    p0, h0 = exp.random_starts(5, R_UNI, seed=0)
    run = exp.simulate_unicycle(p0, h0, exp.uni_params(2.0, ground_frame=0.0), 800.0, wind=WIND4)
    m = _radius(run)
    assert m["target_lost"] and min(m["final_radii_m"]) > 5 * R_UNI, m


def test_one_agent_flies_the_exact_circle_in_wind() -> None:
    p0, h0 = exp.random_starts(1, R_UNI, seed=1)
    run = exp.simulate_unicycle(p0, h0, exp.uni_params(2.0), 800.0, wind=WIND4, bearing_period=exp.LAW_PERIOD)
    m = _radius(run)
    assert m["peak_radius_deviation_pct"] < 1.0, m


@pytest.mark.parametrize("n", [3, 5, 7])
def test_team_holds_the_radius_in_a_4mps_wind(n: int) -> None:
    p0, h0 = exp.random_starts(n, R_UNI, seed=10 + n)
    m = _radius(exp.simulate_unicycle(p0, h0, exp.uni_params(2.0), 1500.0, wind=WIND4))
    assert m["max_final_radius_error_pct"] < 5.0, m
    assert m["peak_radius_deviation_pct"] < 10.0, m


def test_without_the_rho_schedule_the_upwind_bunching_distorts_the_ring() -> None:
    """Why the schedule: same start as above (n = 5), ground-track form with wind_rho_gain = 0."""
    p0, h0 = exp.random_starts(5, R_UNI, seed=15)
    m = _radius(exp.simulate_unicycle(p0, h0, exp.uni_params(2.0, wind_rho_gain=0.0), 1500.0, wind=WIND4))
    assert not m["target_lost"] and m["peak_radius_deviation_pct"] > 15.0, m


def test_seven_agents_respace_after_one_leaves_and_one_joins() -> None:
    sc = exp.load_scenario(exp.SCENARIOS / "circle7.yaml")
    scale = R_UNI / exp.MAV_R
    p0 = np.array([v.position[:2] for v in sc.vehicles]) * scale
    h0 = np.array([v.yaw for v in sc.vehicles])
    run = exp.simulate_unicycle(p0, h0, exp.uni_params(2.0), exp.ADD_REMOVE_END, events=exp.add_remove_events(scale))
    before, after_removal, after_addition = exp.add_remove_phases(run)
    assert (after_removal["n"], after_addition["n"]) == (6, 7)
    assert after_removal["passed"] and after_removal["max_gap_error_pct"] < 10.0, after_removal
    assert after_addition["passed"] and after_addition["max_gap_error_pct"] < 10.0, after_addition


@pytest.mark.parametrize("n", [5, 7])
def test_team_still_converges_with_2deg_bearing_noise(n: int) -> None:
    p0, h0 = exp.random_starts(n, R_UNI, seed=2)
    run = exp.simulate_unicycle(p0, h0, exp.uni_params(2.0), 1500.0, sigma_deg=2.0, seed=n)
    m = exp.converged_metrics(run)
    assert m["passed"] and m["max_gap_error_pct"] < 10.0 and m["max_radius_error_pct"] < 10.0, m


def test_harness_unicycle_matches_the_exact_arc_model() -> None:
    # the harness's unicycle is uav_sim_bridge.models.unicycle.arc_step with the wind added
    p0, h0 = exp.random_starts(2, R_UNI, seed=3)
    params = exp.uni_params(2.0)
    run = exp.simulate_unicycle(p0, h0, params, 1.0, wind=WIND4, dt=1.0, bearing_period=1.0)
    at, bm = bearings_to_point(p0, h0, np.zeros(2)), bearing_matrix(p0, h0)
    omega = team_turn_rates(params, at, bm, h0, _air_and_ground(h0, WIND4))
    p1, _ = arc_step(p0, h0, omega, V, 1.0, wind=WIND4)
    np.testing.assert_allclose(run.positions[-1], p1, atol=1e-9)


# ---------------------------------------------------------------- closed loop, JSBSim MAV (TeamSimulator)
@pytest.mark.scenario
def test_mav_team_holds_the_radius_in_a_4mps_wind() -> None:
    # with the stack's separation filter in the loop; these starts settle after ~520 s (the filter's turns
    # break the upwind-bunched ring during the transient), hence the scenario's 700 s
    sc = exp.load_scenario(exp.SCENARIOS / "circle5_wind4.yaml")
    run = exp.simulate_mav(sc, exp.mav_params(2.0), sc.duration)
    assert run.wind == (4.0, 0.0) and sc.duration >= 700.0
    m = _radius(run)
    assert m["max_final_radius_error_pct"] < 10.0, m


@pytest.mark.scenario
def test_mav_team_without_separation_filter_holds_the_radius_in_a_4mps_wind_by_400s() -> None:
    sc = exp.load_scenario(exp.SCENARIOS / "circle5_wind4.yaml")
    m = _radius(exp.simulate_mav(sc, exp.mav_params(2.0), 400.0, safety_radius=None))
    assert m["max_final_radius_error_pct"] < 10.0, m


@pytest.mark.scenario
def test_mav_team_with_the_seed_heading_form_drifts_off_in_a_4mps_wind() -> None:
    sc = exp.load_scenario(exp.SCENARIOS / "circle5_wind4.yaml")
    m = _radius(exp.simulate_mav(sc, exp.mav_params(2.0, ground_frame=0.0), 400.0))
    assert min(m["final_radii_m"]) > 3 * exp.MAV_R, m


@pytest.mark.scenario
def test_mav_team_respaces_after_one_leaves_and_one_joins() -> None:
    sc = exp.load_scenario(exp.SCENARIOS / "circle7.yaml")
    run = exp.simulate_mav(sc, exp.mav_params(2.0), exp.ADD_REMOVE_END, events=exp.add_remove_events())
    _, after_removal, after_addition = exp.add_remove_phases(run)
    assert (after_removal["n"], after_addition["n"]) == (6, 7)
    assert after_removal["passed"], after_removal
    assert after_addition["passed"], after_addition


@pytest.mark.scenario
def test_mav_team_converges_with_2deg_bearing_noise() -> None:
    sc = exp.load_scenario(exp.SCENARIOS / "circle5.yaml")
    m = exp.converged_metrics(exp.simulate_mav(sc, exp.mav_params(2.0), 600.0, sigma_deg=2.0, seed=5))
    assert m["passed"], m
