"""Seed 002 law, issue 13: first-order hold of held bearings, the law in the target's frame with the
airspeed hold, the agents' normalisation, the predictive filter in the air mass, the scenario API
and the campaign runner's quick mode (laws/bearing_circular.py, avoidance/predictive.py,
scripts/experiments/bearing_circular.py, scripts/campaign_bearing.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

_SCRIPTS = Path(__file__).resolve().parents[3] / "scripts"
for _d in (_SCRIPTS / "experiments", _SCRIPTS):
    if str(_d) not in sys.path:
        sys.path.insert(0, str(_d))

import bearing_circular as exp
import campaign_bearing

from uav_level1_vehicle.core.bearings import bearing_matrix, bearings_to_point
from uav_level2_formation.avoidance.predictive import InterventionCounter, PredictiveConfig, filter_turn_rate
from uav_level2_formation.laws.bearing_circular import (
    BearingCircularParams,
    HeldBearings,
    first_order_hold,
    target_frame_commands,
    team_commands,
    turn_rates,
)
from uav_sim_bridge.models.unicycle import arc_step

V, K = 15.0, 0.1
R = 2.0 * V / (math.pi * K)


def _ring(n: int, phase: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    ang = phase + 2.0 * math.pi * np.arange(n) / n
    return R * np.stack([np.cos(ang), np.sin(ang)], axis=-1), ang + math.pi / 2.0


# ---------------------------------------------------------------- held bearings
def test_first_order_hold_is_exact_on_the_equilibrium_circle_and_the_plain_hold_is_too() -> None:
    p0, h0 = _ring(6)
    w = V / R
    p1, h1 = arc_step(p0, h0, w, V, 1.0)
    p2, h2 = arc_step(p1, h1, w, V, 0.7)
    b0, b1, fresh = bearing_matrix(p0, h0), bearing_matrix(p1, h1), bearing_matrix(p2, h2)
    lam0, lam1 = b0 + h0[:, None], b1 + h1[:, None]
    rate = np.angle(np.exp(1j * (lam1 - lam0))) / 1.0
    foh = first_order_hold(b1, h1[:, None], rate, 0.7, h2[:, None])
    off = ~np.eye(6, dtype=bool)
    np.testing.assert_allclose(foh[off], fresh[off], atol=1e-9)
    # heading-only propagation (rate 0) lags every line of sight by omega * age on the circle
    zoh = first_order_hold(b1, h1[:, None], 0.0, 0.7, h2[:, None])
    np.testing.assert_allclose(np.angle(np.exp(1j * (fresh - zoh)))[off], w * 0.7, atol=1e-9)


def test_held_bearings_track_a_turning_vehicle_between_samples() -> None:
    hb = HeldBearings()
    assert hb.at(0.0, 0.0) == {}
    p, th = np.array([[0.0, -R]]), np.array([0.0])  # on the circle about the origin, heading east (CCW)
    w = V / R
    for t, step in ((0.0, 1.0), (1.0, 0.4)):  # samples at 0 s and 1 s, then 0.4 s on
        hb.sample(t, float(th[0]), {"target": float(bearings_to_point(p, th, np.zeros(2))[0])})
        p, th = arc_step(p, th, w, V, step)
    got = hb.at(1.4, float(th[0]))["target"]
    assert got == pytest.approx(float(bearings_to_point(p, th, np.zeros(2))[0]), abs=1e-9)
    hb.sample(1.0, 0.0, {"target": 0.0})  # re-published (not newer): ignored
    assert hb.sample_time == 1.0 and hb.at(1.4, float(th[0]))["target"] == pytest.approx(got)
    plain = HeldBearings(hold=False)
    plain.sample(0.0, 0.0, {"a": 1.0, "b": math.nan})
    assert plain.at(0.9, 0.5) == {"a": 1.0}  # the seed's plain hold; NaN = not seen, dropped
    with pytest.raises(ValueError, match="finite"):
        hb.sample(math.nan, 0.0, {})


# ---------------------------------------------------------------- the law in the target's frame
def test_without_wind_or_target_motion_the_law_is_eq3_with_the_agents_normalised() -> None:
    rng = np.random.default_rng(1)
    p, th = rng.uniform(-300, 300, (5, 2)), rng.uniform(-math.pi, math.pi, 5)
    at, bm = bearings_to_point(p, th, np.zeros(2)), bearing_matrix(p, th)
    v_g = V * np.stack([np.cos(th), np.sin(th)], axis=-1)
    seed = BearingCircularParams(k=K, rho=2.0, normalize_agents=0.0, lead=0.0)
    c = target_frame_commands(seed, at, bm, th, v_g)
    np.testing.assert_allclose(c.omega, turn_rates(at, bm, K, 2.0), rtol=1e-12)
    np.testing.assert_allclose(c.airspeed, V)
    omega, va = team_commands(BearingCircularParams(k=K, rho=2.0, lead=0.0), at, bm, th, v_g)
    np.testing.assert_allclose(omega, turn_rates(at, bm, K, 2.0 * 2.0 * 4))  # rho_eff = 2 rho n_i
    # the evenly spaced circle stays an equilibrium under the normalisation, for any n
    for n in (2, 7, 20):
        q, h = _ring(n)
        om, _ = team_commands(BearingCircularParams(k=K, rho=0.5), bearings_to_point(q, h, np.zeros(2)),
                              bearing_matrix(q, h), h, V * np.stack([np.cos(h), np.sin(h)], axis=-1))  # fmt: skip
        np.testing.assert_allclose(om, V / R, rtol=1e-9)


def test_the_airspeed_hold_makes_the_speed_relative_to_the_target_v() -> None:
    rng = np.random.default_rng(2)
    th = rng.uniform(-math.pi, math.pi, 50)
    w, vt = np.array([3.2, -2.4]), np.array([-1.0, 2.8])
    v_g = V * np.stack([np.cos(th), np.sin(th)], axis=-1) + w
    at = rng.uniform(0, 2 * math.pi, 50)
    c = target_frame_commands(BearingCircularParams(k=K, lead=0.0), at, np.full((50, 0), np.nan), th, v_g, V, vt)
    rel = c.airspeed[:, None] * np.stack([np.cos(th), np.sin(th)], axis=-1) + w - vt
    np.testing.assert_allclose(np.hypot(rel[:, 0], rel[:, 1]), V, rtol=1e-12)
    np.testing.assert_allclose(c.relative_wind, np.broadcast_to(w - vt, (50, 2)), atol=1e-12)
    lim = BearingCircularParams(k=K, airspeed_min=14.0, airspeed_max=20.0, lead=0.0)
    cl = target_frame_commands(lim, at, np.full((50, 0), np.nan), th, v_g, V, vt)
    assert cl.airspeed.min() >= 14.0 and cl.airspeed.max() <= 20.0 and cl.airspeed.min() == 14.0


@pytest.mark.parametrize("kind", ["constant", "circle"])
def test_one_agent_circles_a_3mps_target_in_a_4mps_wind(kind: str) -> None:
    target = exp.TargetMotion(kind, 3.0, 0.7, radius=200.0)
    spec = exp.ScenarioSpec(n=1, wind=(3.2, -2.4), target=target, duration=700.0, seed=1)
    res = exp.run_scenario(spec)
    rel = res.positions[-300:, 0] - res.target[-300:]
    dev = np.hypot(rel[:, 0], rel[:, 1]) / spec.r_pred - 1.0
    assert np.max(np.abs(dev)) < 0.01, np.max(np.abs(dev))  # measured 0.75 % (circle), well inside 2 %
    # the seed's law (no target frame, no speed hold, heading-relative) loses it
    seed = exp.ScenarioSpec(n=1, wind=(3.2, -2.4), target=target, duration=700.0, seed=1, law=(("ground_frame", 0.0),))
    rel = exp.run_scenario(seed).positions[-300:, 0] - res.target[-300:]
    assert np.max(np.abs(np.hypot(rel[:, 0], rel[:, 1]) / spec.r_pred - 1.0)) > 0.3


def test_twelve_agents_at_rho_half_settle_evenly_spaced_about_a_moving_target_in_wind() -> None:
    spec = exp.ScenarioSpec(n=12, rho=0.5, wind=(2.8, -2.8), target=exp.TargetMotion("constant", 2.0, 2.0),
                            duration=1200.0, seed=3, target_velocity="fused")  # fmt: skip
    v = exp.evaluate(exp.run_scenario(spec))
    assert v["passed"] and v["max_radius_error_pct"] < 2.0 and v["max_gap_error_deg"] < 2.0, v


def test_new_parameters_are_validated() -> None:
    for kw, msg in (
        ({"normalize_agents": -1.0}, "normalize_agents"),
        ({"speed_hold": 0.5}, "speed_hold"),
        ({"target_frame": 2.0}, "target_frame"),
        ({"airspeed_min": 16.0}, "airspeed limits"),
        ({"airspeed_max": 10.0}, "airspeed limits"),
        ({"lead": 2.0}, "lead"),
    ):
        with pytest.raises(ValueError, match=msg):
            BearingCircularParams(**kw)


# ---------------------------------------------------------------- predictive filter in wind
def _circlers(wind: np.ndarray, gap: float) -> tuple[np.ndarray, ...]:
    """Two vehicles circling at 0.15 rad/s in the air mass, the second `gap` rad behind on a 100 m air circle."""
    w = 0.15
    ang = np.array([0.0, -gap])
    pos = np.stack([100 * np.cos(ang), 100 * np.sin(ang), np.full(2, 100.0)], axis=-1)
    psi = ang + math.pi / 2
    vel = np.stack([V * np.cos(psi) + wind[0], V * np.sin(psi) + wind[1], np.zeros(2)], axis=-1)
    return pos, vel, np.full(2, w)


def test_in_wind_the_air_mass_prediction_intervenes_only_on_a_real_conflict() -> None:
    wind = np.array([4.0, 0.0])
    cfg = PredictiveConfig(margin=5.0, trigger=0.0).validate()
    pos, vel, w = _circlers(wind, gap=0.6)  # a constant 59 m chord in the air mass, hence on the ground
    chord = 2 * 100 * math.sin(0.3)
    counter = InterventionCounter()
    for req, real in ((chord - 3.0, False), (chord + 3.0, True)):
        out, why = filter_turn_rate(pos[0], vel[0], w[0], w[0], 0.4, pos[1:], vel[1:], w[1:], [req], cfg, wind=wind)
        counter.record(why)
        assert (why is not None) == real, (req, why)
        if not real:
            assert out == w[0]
    assert counter.as_dict() == {"calls": 2, "interventions": 1, "by_reason": {why.reason: 1}}
    # no wind given = a zero wind: the behaviour before issue 13
    args = (pos[0], vel[0], w[0], w[0] + 0.1, 0.4, pos[1:], vel[1:], w[1:], [chord + 3.0], cfg)
    assert filter_turn_rate(*args) == filter_turn_rate(*args, wind=np.zeros(2))
    with pytest.raises(ValueError, match="trigger"):
        PredictiveConfig(margin=5.0, trigger=6.0).validate()


# ---------------------------------------------------------------- scenario API and campaign
def test_target_motions_are_consistent_and_inputs_are_checked() -> None:
    for m in (exp.TargetMotion("constant", 2.0, 1.0), exp.TargetMotion("circle", 3.0, 0.2, -150.0),
              exp.TargetMotion("waypoints", 2.5, 0.0, waypoints=((300.0, 0.0), (300.0, 400.0)))):  # fmt: skip
        p0, v0, _ = m.state(100.0)
        p1, _, _ = m.state(100.5)
        np.testing.assert_allclose((p1 - p0) / 0.5, v0, atol=0.02 * m.speed + 1e-9)
        assert np.hypot(*v0) == pytest.approx(m.speed)
    for bad, msg in (
        ({"kind": "teleport"}, "target kind"),
        ({"kind": "circle", "speed": 1.0, "radius": 0.0}, "radius"),
        ({"kind": "constant", "speed": -1.0}, "speed"),
    ):
        with pytest.raises(ValueError, match=msg):
            exp.TargetMotion(**bad)
    for bad, msg in (({"n": 0}, "team size"), ({"model": "glider"}, "model"), ({"wind": (20.0, 0.0)}, "wind"),
                     ({"k": 0.1, "R": 90.0}, "not both"), ({"sigma_deg": -1.0}, "sigma")):  # fmt: skip
        with pytest.raises(ValueError, match=msg):
            exp.ScenarioSpec(**bad)
    s = exp.random_scenario(7, "mav")
    assert 2 <= s.n <= 20 and 0.5 <= s.rho <= 5.0 and math.hypot(*s.wind) <= 4.0 and s.target.speed <= 3.0
    assert 2 * s.r_pred * math.sin(math.pi / s.n) >= 1.5 * (exp.SAFETY_RADIUS + PredictiveConfig().margin) - 1e-6
    assert exp.random_scenario(7, "mav") == s  # reproducible from the seed


def test_campaign_quick_mode_prints_the_table_and_the_failing_seeds(capsys: pytest.CaptureFixture[str]) -> None:
    assert campaign_bearing.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "| all | 3 |" in out and "failing seeds" in out and "runs in" in out
