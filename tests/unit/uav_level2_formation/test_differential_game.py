"""Differential-game pursuit formation law (seed 000, ARCHITECTURE.md §6.1) and its experiments."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uav_level2_formation.laws import differential_game_sim as sim
from uav_level2_formation.laws.base import FormationLaw, LawInput, available_laws, get_law
from uav_level2_formation.laws.differential_game import (
    DifferentialGameLaw,
    DifferentialGameParams,
    DifferentialGameSpec,
    avoidance_terms,
    drag_factor,
    guidance,
    miss_vectors,
    reachability,
    reachability_circle,
    reachability_evader,
    thrust_directions,
    value_velocity_gradient,
)
from uav_level2_formation.laws.slots import CircularSlots, TrailingSlots, one_trajectory
from uav_sim_bridge.models.point_mass import PointMassParams

RNG = np.random.default_rng(7)
PURE = DifferentialGameParams(F=3.0, k_drag=0.5, mode="pure", terminal_threshold=0.0, avoidance_weight=0.0)
ZEM = replace(PURE, mode="zem", horizon=1.5)


def unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


# ------------------------------------------------------------ pure / ZEM law
def test_pure_law_thrusts_from_vehicle_to_slot_whatever_the_velocity() -> None:
    x, v = RNG.normal(size=(6, 3)) * 5.0, RNG.normal(size=(6, 3))
    xd, vd = RNG.normal(size=(6, 3)) * 5.0, RNG.normal(size=(6, 3))
    u = thrust_directions(x, v, xd, vd, PURE)
    np.testing.assert_allclose(u, unit(xd - x), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)  # bang-bang: full thrust


def test_pure_law_is_minus_the_seed_value_gradient() -> None:
    """Lemma 1 with V_v = (x - x_d)(1 - e^{-k t})/k: u = -V_v/|V_v| for any t > 0."""
    x, xd = RNG.normal(size=(4, 3)), RNG.normal(size=(4, 3))
    for t in (0.1, 1.0, 10.0):
        vv = value_velocity_gradient(x, xd, 0.5, t)
        np.testing.assert_allclose(thrust_directions(x, np.zeros_like(x), xd, np.zeros_like(x), PURE), -unit(vv))
    assert drag_factor(0.5, 2.0) == pytest.approx((1.0 - math.exp(-1.0)) / 0.5)
    assert drag_factor(0.0, 2.0) == 2.0


def test_zem_reduces_to_pure_law_when_velocities_match() -> None:
    x, xd = RNG.normal(size=(5, 2)) * 3.0, RNG.normal(size=(5, 2)) * 3.0
    v = RNG.normal(size=(5, 2))
    np.testing.assert_allclose(thrust_directions(x, v, xd, v, ZEM), thrust_directions(x, v, xd, v, PURE))
    # and differs otherwise: z = e + (v - v_d)(1 - e^{-k tau})/k
    vd = v + np.array([1.0, 0.0])
    z = miss_vectors(x, v, xd, vd, ZEM)
    np.testing.assert_allclose(z, (x - xd) + (v - vd) * (1.0 - math.exp(-0.75)) / 0.5)
    np.testing.assert_allclose(thrust_directions(x, v, xd, vd, ZEM), -unit(z))


def test_zem_brakes_when_closing_fast() -> None:
    """Slot 1 m ahead, vehicle closing at 3 m/s: the pure law still pushes, the ZEM law brakes."""
    x, xd = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    v, vd = np.array([[3.0, 0.0]]), np.zeros((1, 2))
    assert thrust_directions(x, v, xd, vd, PURE)[0, 0] == pytest.approx(1.0)
    assert thrust_directions(x, v, xd, vd, ZEM)[0, 0] == pytest.approx(-1.0)


# ------------------------------------------------------------ terminal law
def test_terminal_law_is_bounded_linear_with_feed_forward() -> None:
    p = replace(ZEM, terminal_threshold=0.5, linear_gain=4.0)
    assert p.linear_damping == pytest.approx(2.0 * 2.0 - 0.5)  # critical by default
    vd, ad = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 0.5, 0.0]])
    # on the slot: exactly the force that rides it, a_d + k v_d
    g = guidance(np.zeros((1, 3)), vd, np.zeros((1, 3)), vd, p, a_d=ad)
    assert g.terminal[0]
    np.testing.assert_allclose(g.u[0] * p.F, ad[0] + 0.5 * vd[0])
    # small error: linear, |u| < 1
    e = np.array([[0.1, 0.0, 0.0]])
    g = guidance(e, vd, np.zeros((1, 3)), vd, p, a_d=ad)
    np.testing.assert_allclose(g.u[0] * p.F, ad[0] + 0.5 * vd[0] - 4.0 * e[0])
    # large velocity error inside the threshold: saturated at |u| = 1
    g = guidance(e, vd + 10.0, np.zeros((1, 3)), vd, p)
    assert np.linalg.norm(g.u[0]) == pytest.approx(1.0)
    # outside: bang-bang again
    g = guidance(np.array([[0.6, 0.0, 0.0]]), vd, np.zeros((1, 3)), vd, p)
    assert not g.terminal[0] and np.linalg.norm(g.u[0]) == pytest.approx(1.0)


def test_terminal_switch_removes_chatter() -> None:
    """Count thrust reversals (> 90 deg between steps) near the slot, sufficient-thrust run."""
    sc = sim.two_vehicle_scenario()
    late = slice(int(30.0 / sc.dt), None)
    chatter = sim.run(replace(sc, params=replace(sc.params, terminal_threshold=0.0)), PointMassParams)
    smooth = sim.run(sc, PointMassParams)
    assert np.all(sim.direction_reversals(chatter.u[late]) > 50)
    assert np.all(sim.direction_reversals(smooth.u[late]) == 0)
    assert smooth.errors[late].max() < chatter.errors[late].max()


# ------------------------------------------------------------ avoidance
def test_avoidance_makes_the_thrusts_point_apart_inside_the_safety_radius() -> None:
    p = replace(ZEM, avoidance_weight=2.0, avoidance_horizon=0.0)
    # two vehicles 1.5 m apart, each with its slot behind the other one
    x = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    xd = np.array([[5.0, 0.3, 0.0], [-5.0, -0.2, 0.0]])
    z = np.zeros_like(x)
    g = guidance(x, z, xd, z, p)
    assert g.avoiding.all()
    r01 = unit(x[0] - x[1])
    assert g.u[0] @ r01 > 0.0 and g.u[1] @ (-r01) > 0.0
    np.testing.assert_allclose(np.linalg.norm(g.u, axis=1), 1.0)
    # without the term they would thrust towards each other
    u0 = thrust_directions(x, z, xd, z, replace(p, avoidance_weight=0.0))
    assert u0[0] @ r01 < 0.0 and u0[1] @ (-r01) < 0.0


def test_avoidance_inactive_outside_safety_radius_and_barrier_grows_towards_collision() -> None:
    p = replace(ZEM, avoidance_weight=2.0, avoidance_horizon=0.0)
    x = np.array([[0.0, 0.0], [2.2, 0.0]])
    xd = np.array([[9.0, 1.0], [-9.0, 0.0]])
    z = np.zeros_like(x)
    g = guidance(x, z, xd, z, p)
    assert not g.avoiding.any()
    np.testing.assert_allclose(g.u, thrust_directions(x, z, xd, z, replace(p, avoidance_weight=0.0)))
    mags = []
    for d in (1.9, 1.5, 1.1, 1.01):
        a, active, dstar = avoidance_terms(
            np.zeros((1, 2)), np.zeros((1, 2)), np.array([[[d, 0.0]]]), np.zeros((1, 1, 2)), p
        )
        assert active[0] and dstar[0, 0] == pytest.approx(d)
        assert a[0, 0] < 0.0  # points away from the neighbour at +x
        mags.append(np.linalg.norm(a[0]))
    assert mags == sorted(mags) and mags[0] == pytest.approx(2.0 * 1.0 / 0.9)


def test_avoidance_uses_the_predicted_separation_and_margin() -> None:
    p = replace(ZEM, avoidance_weight=2.0, avoidance_horizon=1.0)
    xo = np.array([[[3.0, 0.0]]])
    closing = avoidance_terms(np.zeros((1, 2)), np.array([[2.0, 0.0]]), xo, np.zeros((1, 1, 2)), p)
    assert closing[1][0] and closing[2][0, 0] < 2.0  # actual 3 m, predicted < 2 m: brake now
    still = avoidance_terms(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[[2.05, 0.0]]]), np.zeros((1, 1, 2)), p)
    assert not still[1][0]
    margin = avoidance_terms(
        np.zeros((1, 2)),
        np.zeros((1, 2)),
        np.array([[[2.05, 0.0]]]),
        np.zeros((1, 1, 2)),
        replace(p, avoidance_margin=0.1),
    )
    assert margin[1][0]


def test_coincident_vehicles_are_pushed_apart_deterministically() -> None:
    p = replace(ZEM, avoidance_weight=2.0)
    x = np.zeros((2, 3))
    u = thrust_directions(x, np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 3)), p)
    assert np.all(np.isfinite(u)) and (u[0] - u[1])[0] != 0.0
    assert u[0] @ u[1] < 0.0


def test_adjacency_limits_who_is_avoided() -> None:
    p = replace(ZEM, avoidance_weight=2.0)
    x = np.array([[0.0, 0.0], [1.5, 0.0]])
    z = np.zeros_like(x)
    xd = np.array([[5.0, 0.0], [-5.0, 0.0]])
    g = guidance(x, z, xd, z, p, adjacency=np.array([[False, False], [True, False]]))
    assert g.avoiding.tolist() == [False, True]


# ------------------------------------------------------------ per-vehicle law
def test_registry_and_protocol() -> None:
    assert "differential_game" in available_laws()
    law = get_law("differential_game")
    assert isinstance(law, DifferentialGameLaw) and isinstance(law, FormationLaw)


def test_per_vehicle_law_matches_the_team_function() -> None:
    p = DifferentialGameParams(F=2.0, k_drag=0.4, avoidance_weight=2.0, terminal_threshold=0.3)
    x = np.array([[0.0, 0.0, 0.0], [1.2, 0.5, 0.0], [0.2, 1.1, 0.3]])
    v = np.array([[0.5, 0.0, 0.0], [-0.2, 0.1, 0.0], [0.0, 0.0, 0.1]])
    xd = np.array([[4.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.3, 1.0, 0.3]])
    vd = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    ad = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.2, 0.0]])
    team = guidance(x, v, xd, vd, p, a_d=ad)
    law = DifferentialGameLaw()
    for i in range(3):
        others = [j for j in range(3) if j != i]
        inp = LawInput(
            position=x[i],
            velocity=v[i],
            yaw=0.0,
            speed=1.0,
            neighbor_ids=tuple(f"uav{j}" for j in others),
            neighbor_positions=x[others],
            neighbor_velocities=v[others],
            bearing_ids=(),
        )
        out = law.compute(inp, DifferentialGameSpec(p, xd[i], vd[i], ad[i]))
        assert out.mode == "acceleration" and out.law == "differential_game"
        np.testing.assert_allclose(out.acceleration, p.F * team.u[i], atol=1e-12)
        assert out.diagnostics["terminal"] == bool(team.terminal[i])
        assert out.diagnostics["avoiding"] == bool(team.avoiding[i])
        assert out.diagnostics["position_error"] == pytest.approx(np.linalg.norm(x[i] - xd[i]))


def test_per_vehicle_law_from_mapping() -> None:
    inp = LawInput(position=[0.0, 0.0, 10.0], velocity=[0.0, 0.0, 0.0], yaw=0.0, speed=0.0)
    out = DifferentialGameLaw().compute(
        inp, {"F": 2.0, "mode": "pure", "slot_position": [3.0, 4.0, 10.0], "slot_velocity": [0.0, 0.0, 0.0]}
    )
    np.testing.assert_allclose(out.acceleration, [1.2, 1.6, 0.0])
    assert out.diagnostics["min_separation"] == math.inf
    with pytest.raises(ValueError, match="slot_position"):
        DifferentialGameLaw().compute(inp, {"F": 2.0})
    with pytest.raises(ValueError, match="unknown differential_game parameter"):
        DifferentialGameLaw().compute(inp, {"gain": 2.0, "slot_position": [0, 0, 0], "slot_velocity": [0, 0, 0]})
    with pytest.raises(ValueError, match="slot_velocity must be a finite 3-vector"):
        DifferentialGameSpec(DifferentialGameParams(), [0, 0, 0], [0, 0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"F": 0.0}, "F \\(acceleration limit\\) must be finite and > 0"),
        ({"F": math.inf}, "F \\(acceleration limit\\)"),
        ({"k_drag": -0.1}, "k_drag must be finite and >= 0"),
        ({"mode": "bang"}, "mode must be one of"),
        ({"horizon": 0.0}, "horizon must be finite and > 0"),
        ({"terminal_threshold": -1.0}, "terminal_threshold must be finite and >= 0"),
        ({"linear_gain": 0.0}, "linear_gain must be finite and > 0"),
        ({"linear_damping": -1.0}, "linear_damping must be finite and >= 0"),
        ({"collision_radius": 0.0}, "collision_radius must be finite and > 0"),
        ({"safety_radius": 1.0}, "safety_radius must be finite and > collision_radius"),
        ({"avoidance_weight": -1.0}, "avoidance_weight must be finite and >= 0"),
        ({"avoidance_horizon": math.nan}, "avoidance_horizon must be finite and >= 0"),
        ({"avoidance_margin": -0.1}, "avoidance_margin must be finite and >= 0"),
        ({"F": "fast"}, "F must be a number"),
    ],
)
def test_parameter_validation_messages(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DifferentialGameParams(**kwargs)


def test_input_shape_validation() -> None:
    with pytest.raises(ValueError, match="must share one shape"):
        guidance(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)), ZEM)
    with pytest.raises(ValueError, match=r"x must be \(N, 2\|3\)"):
        guidance(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), ZEM)
    with pytest.raises(ValueError, match="adjacency"):
        guidance(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), ZEM, adjacency=np.eye(3))


# ------------------------------------------------------------ reachability
def test_reachability_for_the_two_thrust_cases() -> None:
    ok = reachability_circle(3.0, 0.5, 3.0, 0.5)
    assert ok.reachable and ok.reason.startswith("reachable")
    assert ok.required_acceleration == pytest.approx(3.0 * 0.5 * math.hypot(0.5, 0.5))
    assert ok.steady_error == 0.0 and ok.margin > 0.0 and ok.terminal_speed == 6.0
    bad = reachability_circle(0.7, 0.5, 3.0, 0.5)
    assert not bad.reachable and bad.reason.startswith("unreachable")
    assert "terminal speed 1.400 m/s < slot speed 1.500 m/s" in bad.reason
    assert bad.steady_radius == pytest.approx(0.7 / (0.5 * math.hypot(0.5, 0.5)))
    assert bad.steady_error > 0.0 and bad.margin < 0.0
    # the experiments' parameters give the same verdicts
    assert sim.default_params(3.0).reachability_circle(3.0, 0.5).reachable
    assert not sim.default_params(0.7).reachability_circle(3.0, 0.5).reachable
    # enough speed but not enough thrust for the turn
    turn = reachability_circle(1.0, 0.1, 3.0, 0.8)
    assert not turn.reachable and "turn costs too much" in turn.reason


def test_reachability_against_an_evading_slot() -> None:
    assert reachability_evader(3.0, 0.5, 1.0, 0.5).reachable  # 6 > 2 m/s
    r = reachability_evader(1.0, 0.5, 3.0, 1.0)
    assert not r.reachable and "2.000 <= slot terminal speed F_d/k_d = 3.000" in r.reason
    assert reachability_evader(1.0, 0.0, 5.0, 1.0).reachable  # no drag: unbounded speed
    assert not reachability_evader(1.0, 0.0, 2.0, 0.0).reachable  # neither has drag: F decides
    assert reachability(3.0, 0.5, radius=3.0, omega=0.5).case == "circle"
    assert reachability(3.0, 0.5, F_d=1.0, k_d=0.5).case == "evader"
    with pytest.raises(ValueError, match="either"):
        reachability(3.0, 0.5)
    with pytest.raises(ValueError, match="both radius and omega"):
        reachability(3.0, 0.5, radius=3.0)
    with pytest.raises(ValueError, match="radius must be"):
        reachability_circle(3.0, 0.5, 0.0, 0.5)


# ------------------------------------------------------------ slots
def test_circle_slot_kinematics_are_consistent() -> None:
    c = CircularSlots([[1.0, 2.0, 5.0], [0.0, 0.0, 0.0]], radius=[3.0, 6.0], omega=[0.5, -0.2], phase=[0.0, 1.0])
    h = 1e-6
    s0, s1, sm = c.at(2.0), c.at(2.0 + h), c.at(2.0 - h)
    np.testing.assert_allclose((s1.position - sm.position) / (2 * h), s0.velocity, atol=1e-6)
    np.testing.assert_allclose((s1.velocity - sm.velocity) / (2 * h), s0.acceleration, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(s0.position[:, :2] - c.centers[:, :2], axis=1), [3.0, 6.0])
    assert s0.position[0, 2] == 5.0
    np.testing.assert_allclose(c.speed, [1.5, 1.2])
    with pytest.raises(ValueError, match="radius"):
        CircularSlots([[0.0, 0.0]], radius=0.0)
    with pytest.raises(ValueError, match="omega must be a scalar or have 2 entries"):
        CircularSlots([[0.0, 0.0], [1.0, 1.0]], omega=[1.0, 2.0, 3.0])


def test_one_trajectory_trailing_offsets() -> None:
    same = one_trajectory([0.0, 0.0, 0.0], 3.0, 0.5, 3)
    s = same.at(4.0)
    np.testing.assert_allclose(s.position, np.broadcast_to(s.position[0], (3, 3)))
    trail = one_trajectory([0.0, 0.0], 3.0, 0.5, 3, spacing=1.5)  # 1.5 m of arc = 1 s apart
    np.testing.assert_allclose(trail.time_offsets, [0.0, 1.0, 2.0])
    base = CircularSlots([0.0, 0.0], 3.0, 0.5)
    np.testing.assert_allclose(trail.at(5.0).position[2], base.at(3.0).position[0])
    assert isinstance(trail, TrailingSlots) and trail.n == 3
    with pytest.raises(ValueError, match="not both"):
        one_trajectory([0.0, 0.0], 3.0, 0.5, 2, time_offsets=[0, 1], spacing=1.0)


# ------------------------------------------------------------ acceptance claims (seed figures)
def test_claim_i_tracking_with_sufficient_and_insufficient_thrust() -> None:
    suf, ins = sim.experiment_tracking(PointMassParams)
    assert suf.passed, suf.metrics
    assert suf.metrics["zem_terminal_late_max_error"] < 0.1
    assert suf.metrics["reachable"] is True
    assert ins.passed, ins.metrics
    assert ins.metrics["reachable"] is False
    assert all(r < 3.0 for r in ins.metrics["steady_radius"])  # a smaller circle
    assert all(s < 0.05 for s in ins.metrics["steady_error_std"])  # constant error
    assert all(abs(d) < 0.05 for d in ins.metrics["steady_error_vs_prediction_rel"])


def test_claim_ii_same_trajectory_keeps_the_safety_radius_and_trails() -> None:
    o = sim.experiment_same_trajectory(PointMassParams)
    assert o.passed, o.metrics
    assert o.metrics["min_separation"] >= 2.0
    assert o.metrics["late_lag_rad_min"] > 0.1


def test_claim_iii_ten_vehicles_no_collision_and_settled() -> None:
    o = sim.experiment_ten_vehicles(PointMassParams)
    assert o.passed, o.metrics
    assert o.metrics["collision_events"] == 0 and o.metrics["min_separation"] > 1.0
    assert o.metrics["late_max_error"] < 0.1


def test_claim_iv_collisions_vs_team_size() -> None:
    o = sim.experiment_team_size(PointMassParams, sizes=(2, 6, 12, 20))
    m = o.metrics
    assert o.passed
    assert all(e == 0 for e in m["events_avoid"])
    assert all(e > 0 for e in m["events_no_avoid"])
    assert m["events_no_avoid"] == sorted(m["events_no_avoid"])  # more vehicles, more collisions


def test_collision_and_settling_metrics() -> None:
    pos = np.zeros((4, 2, 2))
    pos[:, 1, 0] = [3.0, 0.5, 2.0, 1.0]  # enters twice, distance <= 1 counts
    c = sim.collision_stats(pos, 1.0)
    assert (c.events, c.pairs, c.samples, c.min_distance) == (2, 1, 2, 0.5)
    ts = sim.settling_times([0.0, 1.0, 2.0, 3.0], np.array([[1.0, 1.0], [0.05, 1.0], [0.2, 0.05], [0.01, 0.05]]), 0.1)
    assert ts[0] == 3.0 and ts[1] == 2.0
    assert math.isnan(sim.settling_times([0.0, 1.0], np.array([[0.0], [1.0]]), 0.1)[0])
