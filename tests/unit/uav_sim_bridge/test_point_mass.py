"""Point-mass team model of seed 000 (x' = v, v' = F u - k v) with exact integration."""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest

from uav_sim_bridge.models.point_mass import (
    PointMassParams,
    PointMassState,
    clip_unit,
    drag_factors,
    exact_step,
    step,
)

F, K = 3.0, 0.5


def closed_form(t: float, f: float, k: float) -> tuple[float, float]:
    """From rest, constant full thrust along one axis: (x(t), v(t)), evaluated in 50-digit decimals."""
    if k == 0.0:
        return 0.5 * f * t * t, f * t
    with localcontext() as ctx:
        ctx.prec = 50
        dt, df, dk = Decimal(t), Decimal(f), Decimal(k)
        decay = (-dk * dt).exp()
        return float(df / dk * (dt - (1 - decay) / dk)), float(df / dk * (1 - decay))


@pytest.mark.parametrize("dt", [0.01, 0.05, 0.5])
def test_constant_thrust_matches_closed_form_and_terminal_speed(dt: float) -> None:
    p = PointMassParams(thrust=F, drag=K)
    s = PointMassState(positions=np.zeros((1, 3)), velocities=np.zeros((1, 3)))
    u = np.array([[1.0, 0.0, 0.0]])
    for t_check in (1.0, 2.0, 5.0, 30.0):
        while s.t < t_check - 1e-9:
            s = step(s, u, dt, p)
        x, v = closed_form(s.t, F, K)
        np.testing.assert_allclose(s.positions[0], [x, 0.0, 0.0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(s.velocities[0], [v, 0.0, 0.0], rtol=1e-10, atol=1e-10)
    assert s.velocities[0, 0] == pytest.approx(p.terminal_speed, rel=1e-6)  # F/k = 6 m/s after 30 s = 15/k


def test_exponential_approach_time_constant() -> None:
    """After one time constant 1/k the speed deficit is e^{-1} of the terminal speed."""
    p = PointMassParams(thrust=F, drag=K)
    x, v = p.advance(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[0.0, 1.0]]), 1.0 / K)
    assert v[0, 1] == pytest.approx(F / K * (1.0 - math.exp(-1.0)), rel=1e-12)
    # the deficit decays exponentially from any initial speed
    _, v2 = p.advance(np.zeros((1, 2)), np.array([[0.0, 10.0]]), np.array([[0.0, 1.0]]), 2.0)
    assert v2[0, 1] - F / K == pytest.approx((10.0 - F / K) * math.exp(-K * 2.0), rel=1e-12)


def test_one_big_step_equals_many_small_steps() -> None:
    p = PointMassParams(thrust=np.array([1.0, 2.0]), drag=np.array([0.2, 0.0]))
    x0 = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 4.0]])
    v0 = np.array([[0.5, -0.5, 0.0], [0.0, 1.0, -1.0]])
    u = clip_unit(np.array([[0.3, 0.4, 0.0], [1.0, 1.0, 1.0]]))
    xb, vb = p.advance(x0, v0, u, 2.0)
    xs, vs = x0, v0
    for _ in range(200):
        xs, vs = p.advance(xs, vs, u, 0.01)
    np.testing.assert_allclose(xb, xs, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(vb, vs, rtol=1e-10, atol=1e-10)


def test_no_drag_and_tiny_drag_are_exact() -> None:
    for k in (0.0, 1e-7, 1e-4, 1e-2):
        x, v = exact_step(np.zeros((1, 1)), np.zeros((1, 1)), np.array([[F]]), k, 3.0)
        xe, ve = closed_form(3.0, F, k)
        assert x[0, 0] == pytest.approx(xe, rel=1e-12)
        assert v[0, 0] == pytest.approx(ve, rel=1e-12)
    phi1, phi2 = drag_factors(np.array([0.0, 1e-6, 1e-3, 1.0]), 2.0)
    np.testing.assert_allclose(phi1[:2], [2.0, 2.0], rtol=1e-6)
    np.testing.assert_allclose(phi2[:2], [2.0, 2.0], rtol=1e-5)
    # both branches agree at the switch
    a1, a2 = drag_factors(np.array([0.999e-3 / 2.0, 1.001e-3 / 2.0]), 2.0)
    assert a1[0] == pytest.approx(a1[1], rel=1e-5) and a2[0] == pytest.approx(a2[1], rel=1e-5)


def test_throttle_is_clipped_to_unit_length_and_shorter_commands_scale_the_force() -> None:
    p = PointMassParams(thrust=2.0, drag=0.0)
    _, v_long = p.advance(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[3.0, 4.0]]), 1.0)
    np.testing.assert_allclose(v_long, [[1.2, 1.6]])  # |a| = F = 2 along (0.6, 0.8)
    _, v_half = p.advance(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[0.5, 0.0]]), 1.0)
    np.testing.assert_allclose(v_half, [[1.0, 0.0]])


def test_per_vehicle_terminal_speeds() -> None:
    p = PointMassParams(thrust=[1.0, 3.0, 2.0], drag=[0.5, 0.5, 0.0])
    np.testing.assert_allclose(p.terminal_speed, [2.0, 6.0, math.inf])
    assert PointMassParams(thrust=1.0, drag=0.25).terminal_speed == 4.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"thrust": 0.0}, "thrust F"),
        ({"thrust": -1.0}, "thrust F"),
        ({"thrust": math.nan}, "thrust F"),
        ({"drag": -0.1}, "drag k"),
        ({"drag": [[0.1]]}, "drag k"),
    ],
)
def test_parameter_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PointMassParams(**kwargs)


def test_state_validation_and_dt() -> None:
    with pytest.raises(ValueError, match="positions must be"):
        PointMassState(positions=np.zeros((2, 4)), velocities=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="same shape"):
        PointMassState(positions=np.zeros((2, 3)), velocities=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dt"):
        exact_step(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)), 0.5, -0.1)
    s = PointMassState(positions=np.zeros((2, 2)), velocities=np.zeros((2, 2)))
    assert not s.positions.flags.writeable and s.n == 2
