"""Predictive separation filter (avoidance/predictive.py): decisions, inputs, and closed-loop teams.

The closed-loop runs fly lagged unicycles (constant speed, turn rate through a
dead time and a first-order lag, *not* the filter's own numbers) that all run
the filter on their own nominal command with the others' true states, at 10 Hz.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.avoidance.predictive import (
    REASON_CONFLICT,
    PredictiveConfig,
    TurnRateEstimator,
    filter_turn_rate,
)

V = 15.0
W_MAX = 9.80665 * math.tan(math.radians(30.0)) / V  # 0.377 rad/s
R_S = 40.0


def _one(own_p, own_v, w_own, cmd, tp, tv, tw, req):
    return filter_turn_rate(own_p, own_v, w_own, cmd, W_MAX, tp, tv, tw, req, PredictiveConfig())


def test_clear_airspace_returns_the_very_same_command():
    cmd = 0.1234
    out, why = _one([0, 0, 100], [V, 0, 0], 0.0, cmd, [[0, 500, 100]], [[V, 0, 0]], [0.0], [R_S])
    assert out is cmd and why is None
    out, why = _one([0, 0, 100], [V, 0, 0], 0.0, cmd, np.zeros((0, 3)), np.zeros((0, 3)), [], [])
    assert out is cmd and why is None


def test_head_on_is_a_right_turn_and_a_receding_vehicle_is_ignored():
    out, why = _one([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[300, 0, 100]], [[-V, 0, 0]], [0.0], [R_S])
    assert why is not None and why.reason == REASON_CONFLICT
    assert out < 0.0, "head-on: both prefer the right turn"
    assert why.nominal_clearance < 0 and 9.0 < why.nominal_time < 11.0  # 300 m at 30 m/s closing
    assert why.clearance >= PredictiveConfig().margin
    out, why = _one([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[-100, 0, 100]], [[-V, 0, 0]], [0.0], [R_S])
    assert why is None and out == 0.0


def test_vertical_separation_counts():
    out, why = _one([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[300, 0, 160]], [[-V, 0, 0]], [0.0], [R_S])
    assert why is None, "60 m above: clear of 40 + 15 m"


def test_a_turning_vehicle_is_predicted_on_its_arc():
    """A vehicle ahead-left flying the other way, turning left into our path: a conflict only if its turn counts."""
    w = 0.2  # rad/s, left turn (radius 75 m) from heading west: it swings south across our track
    args = ([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[150, 100, 100]], [[-V, 0, 0]])
    out, why = _one(*args, [w], [R_S])
    assert why is not None, "its arc crosses our track"
    out0, why0 = _one(*args, [0.0], [R_S])
    assert why0 is None, "straight, it passes 100 m away"


def test_obstacles_keep_their_own_required_distance():
    # a 30 m obstacle 60 m to the side of the track, static: clear for 40 m vehicles, not for radius 30 + 40 clearance
    args = ([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[150, 60, 100]], [[0, 0, 0]], [0.0])
    assert _one(*args, [40.0])[1] is None
    out, why = _one(*args, [70.0])
    assert why is not None and out < 0.0, "turn away from the obstacle on the left"


def test_bad_rows_are_ignored_and_bad_inputs_rejected():
    nan = math.nan
    out, why = _one(
        [0, 0, 100], [V, 0, 0], nan, 0.0, [[nan, 0, 100], [300, 0, 100]], [[-V, 0, 0], [nan, 0, 0]], [0, 0], [R_S, R_S]
    )
    assert why is None and out == 0.0
    with pytest.raises(ValueError, match="disagree"):
        _one([0, 0, 100], [V, 0, 0], 0.0, 0.0, [[300, 0, 100]], [[-V, 0, 0]], [0.0, 0.0], [R_S])
    with pytest.raises(ValueError, match="omega_max"):
        filter_turn_rate([0, 0, 0], [V, 0, 0], 0.0, 0.0, 0.0, [[1, 0, 0]], [[0, 0, 0]], [0], [R_S])
    for bad in (dict(horizon=0.0), dict(step=-1.0), dict(margin=math.nan), dict(n_candidates=4), dict(step=20.0)):
        with pytest.raises(ValueError):
            PredictiveConfig(**bad).validate()


def test_turn_rate_estimator():
    est = TurnRateEstimator()
    assert math.isnan(est.rate("a"))
    w = 0.3
    for k in range(30):
        t = 0.1 * k
        est.update("a", t, V * math.cos(w * t), V * math.sin(w * t))
        est.update("a", t, V * math.cos(w * t), V * math.sin(w * t))  # a re-published sample: ignored
    assert est.rate("a") == pytest.approx(w, rel=0.02)
    est.update("a", 10.0, V, 0.0)  # after a gap: restarted, unknown
    assert math.isnan(est.rate("a"))
    est.forget(set())
    assert math.isnan(est.rate("a"))


# ----------------------------------------------------------------------------- closed loop
def _lagged_team(p0, chi0, goals, use_filter, duration=100.0, delay=0.6, tau=1.0, dt=0.05, control=0.1):
    """n lagged unicycles flying to their goals; returns (min separation, arrival times or None)."""
    n = len(chi0)
    p = np.array(p0, dtype=float)
    chi = np.array(chi0, dtype=float)
    w = np.zeros(n)
    queue = [np.zeros(n)] * max(1, int(round(delay / dt)))  # dead time
    cmd = np.zeros(n)
    cfg = PredictiveConfig()
    dmin, arrived = math.inf, [None] * n
    for s in range(int(duration / dt)):
        t = s * dt
        vel = np.column_stack([V * np.cos(chi), V * np.sin(chi), np.zeros(n)])
        if s % int(round(control / dt)) == 0:
            for i in range(n):
                want = math.atan2(goals[i][1] - p[i, 1], goals[i][0] - p[i, 0])
                nom = float(np.clip(0.5 * ((want - chi[i] + math.pi) % (2 * math.pi) - math.pi), -W_MAX, W_MAX))
                if use_filter:
                    o = [j for j in range(n) if j != i]
                    nom, _ = filter_turn_rate(
                        p[i], vel[i], w[i], nom, W_MAX, p[o], vel[o], w[o], np.full(n - 1, R_S), cfg
                    )
                cmd[i] = nom
        queue.append(cmd.copy())
        w += (queue.pop(0) - w) * (1 - math.exp(-dt / tau))
        chi += w * dt
        p[:, :2] += np.column_stack([V * np.cos(chi), V * np.sin(chi)]) * dt
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        np.fill_diagonal(d, np.inf)
        dmin = min(dmin, float(d.min()))
        for i in range(n):
            if arrived[i] is None and math.dist(p[i, :2], goals[i]) < 30.0:
                arrived[i] = t
    return dmin, arrived


def _crossing(n, r0=300.0, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    a = 2 * math.pi * np.arange(n) / n
    p = np.column_stack([r0 * np.cos(a), r0 * np.sin(a), np.full(n, 100.0)])
    p[:, :2] += rng.uniform(-jitter, jitter, (n, 2))
    chi = np.arctan2(-p[:, 1], -p[:, 0])
    return p, chi, [(-x, -y) for x, y in p[:, :2]]


@pytest.mark.parametrize("jitter,seed", [(0.0, 0), (30.0, 1), (30.0, 2)])
def test_ten_lagged_unicycles_crossing_through_one_point_keep_the_safety_radius(jitter, seed):
    p, chi, goals = _crossing(10, jitter=jitter, seed=seed)
    dmin, arrived = _lagged_team(p, chi, goals, use_filter=True, duration=150.0)
    assert dmin >= R_S, f"minimum separation {dmin:.1f} m < {R_S} m"
    assert all(a is not None for a in arrived), f"not every vehicle reached its goal in 150 s: {arrived}"
    dmin0, _ = _lagged_team(p, chi, goals, use_filter=False, duration=40.0)
    assert dmin0 < 5.0, "without the filter they collide (the scenario is a real test)"
