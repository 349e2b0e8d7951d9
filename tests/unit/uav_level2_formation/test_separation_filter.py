"""Separation safety filter for heading-rate commands."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.avoidance.separation import SeparationIntervention, filter_heading_rate
from uav_sim_bridge.models.unicycle import arc_step

V = 15.0
W_MAX = 9.80665 * math.tan(math.radians(45.0)) / V  # 0.654 rad/s
R_S = 20.0


def _vel(yaw: float) -> np.ndarray:
    return np.array([V * math.cos(yaw), V * math.sin(yaw), 0.0])


def test_clear_airspace_passes_the_command_through_unchanged() -> None:
    cmd = 0.1234567890123
    nb_pos = np.array([[300.0, 0.0, 0.0], [0.0, 200.0, 0.0], [-50.0, -50.0, 0.0]])
    nb_vel = np.array([_vel(0.0), _vel(math.pi / 2), _vel(-3 * math.pi / 4)])  # all moving away / parallel
    out, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, cmd, nb_pos, nb_vel, R_S, W_MAX)
    assert out is cmd and why is None
    out, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, cmd, np.zeros((0, 3)), np.zeros((0, 3)), R_S, W_MAX)
    assert out is cmd and why is None


def test_a_neighbour_passing_beyond_the_lookahead_is_ignored() -> None:
    # head-on, 400 m apart: closest approach in 13 s, beyond the 5 s look-ahead
    out, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, 0.05, [[400.0, 0.0, 0.0]], [_vel(math.pi)], R_S, W_MAX)
    assert out == 0.05 and why is None


def test_vertical_separation_is_not_a_conflict() -> None:
    out, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, 0.05, [[60.0, 0.0, 50.0]], [_vel(math.pi)], R_S, W_MAX)
    assert out == 0.05 and why is None


def _min_distance(own_omega: float, nb_omega: float, p0, y0, p1, y1, t_end: float = 10.0, dt: float = 0.05) -> float:
    p = np.array([p0, p1], float)
    h = np.array([y0, y1], float)
    best = np.inf
    for _ in range(int(t_end / dt)):
        p, h = arc_step(p, h, np.array([own_omega, nb_omega]), V, dt)
        best = min(best, float(np.linalg.norm(p[0] - p[1])))
    return best


def test_head_on_conflict_turns_away_and_increases_the_miss_distance() -> None:
    own_p, nb_p = np.zeros(3), np.array([100.0, 2.0, 0.0])  # slightly to the left, 3.3 s to go
    out, why = filter_heading_rate(own_p, _vel(0.0), 0.0, 0.0, [nb_p], [_vel(math.pi)], R_S, W_MAX)
    assert isinstance(why, SeparationIntervention)
    assert why.reason == "predicted_conflict" and why.neighbor_index == 0
    assert why.time_to_cpa == pytest.approx(100.0 / 30.0) and why.miss_distance == pytest.approx(2.0)
    assert out < 0.0  # neighbour on the left: turn right
    base = _min_distance(0.0, 0.0, own_p[:2], 0.0, nb_p[:2], math.pi)
    held = _min_distance(out, 0.0, own_p[:2], 0.0, nb_p[:2], math.pi)
    assert base == pytest.approx(2.0, abs=0.1)
    assert held > base + 10.0


def test_dead_ahead_turns_right_so_two_filtered_vehicles_diverge() -> None:
    p = np.array([[0.0, 0.0], [100.0, 0.0]])
    h = np.array([0.0, math.pi])
    best = np.inf
    for _ in range(200):  # 10 s at 20 Hz, both vehicles running the filter, formation command 0
        vel = np.stack([_vel(h[0]), _vel(h[1])])
        pos3 = np.hstack([p, np.zeros((2, 1))])
        w = np.array(
            [
                filter_heading_rate(pos3[i], vel[i], h[i], 0.0, pos3[[1 - i]], vel[[1 - i]], R_S, W_MAX)[0]
                for i in range(2)
            ]
        )
        p, h = arc_step(p, h, w, V, 0.05)
        best = min(best, float(np.linalg.norm(p[0] - p[1])))
    # unfiltered they collide (0 m); the filter releases once the predicted miss
    # reaches R_s, so the minimum sits at about R_s (not a hard guarantee)
    assert best > 0.95 * R_S


def test_inside_the_safety_radius_turns_away_at_the_limit() -> None:
    # neighbour 10 m off the right wing: turn left at full rate, whatever the formation wants
    out, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, -0.3, [[0.0, -10.0, 0.0]], [_vel(0.0)], R_S, W_MAX)
    assert out == pytest.approx(W_MAX)
    assert why.reason == "inside_safety_radius" and why.weight == 1.0 and why.distance == pytest.approx(10.0)


def test_most_threatening_neighbour_is_chosen_and_stale_rows_ignored() -> None:
    nb_p = np.array([[np.nan, 0.0, 0.0], [0.0, 15.0, 0.0], [60.0, -1.0, 0.0]])
    nb_v = np.array([_vel(0.0), _vel(0.0), _vel(math.pi)])
    _, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, 0.0, nb_p, nb_v, R_S, W_MAX)
    assert why.neighbor_index == 2  # predicted 1 m miss beats a parallel neighbour at 15 m


def test_blend_weight_grows_as_the_encounter_approaches() -> None:
    weights = []
    for x in (140.0, 100.0, 60.0, 30.0):
        _, why = filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, 0.0, [[x, 5.0, 0.0]], [_vel(math.pi)], R_S, W_MAX)
        weights.append(why.weight)
    assert all(a < b for a, b in zip(weights[:-1], weights[1:], strict=True))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"safety_radius": 0.0}, "safety_radius must be finite and > 0"),
        ({"omega_max": math.inf}, "omega_max must be finite and > 0"),
        ({"lookahead": -1.0}, "lookahead must be finite and >= 0"),
    ],
)
def test_invalid_parameters_are_rejected(kwargs: dict, message: str) -> None:
    args = {"safety_radius": R_S, "omega_max": W_MAX}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        filter_heading_rate(np.zeros(3), _vel(0.0), 0.0, 0.0, np.zeros((1, 3)), np.zeros((1, 3)), **args)
