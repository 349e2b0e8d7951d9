"""4th-order discrete chain model (seed 001 eqs. (1)-(3), ARCHITECTURE.md §6.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from uav_sim_bridge.models.chain4 import (
    Chain4Model,
    attitude_from_chain,
    constant_input_solution,
    discrete_matrices,
    rollout,
    step,
)

A_CONT = np.diag([1.0, 1.0, 1.0], k=1)  # r' = v, v' = a, a' = j, j' = u
B_CONT = np.array([0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("dt", [0.05, 0.2, 0.3, 1.7])
def test_matrices_are_the_exact_zero_order_hold_discretisation(dt: float) -> None:
    a, b = discrete_matrices(dt)
    # Van Loan: expm([[A, B], [0, 0]] dt) = [[A_bar, B_bar], [0, 1]]
    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4] = A_CONT, B_CONT
    e = expm(m * dt)
    np.testing.assert_allclose(a, e[:4, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b, e[:4, 4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(b, [dt**4 / 24, dt**3 / 6, dt**2 / 2, dt])
    assert not a.flags.writeable and not b.flags.writeable


def test_report_convention_keeps_the_printed_half_step() -> None:
    a_z, b_z = discrete_matrices(0.2, "zoh")
    a_r, b_r = discrete_matrices(0.2, "report")
    np.testing.assert_array_equal(a_z, a_r)
    np.testing.assert_allclose(b_r, [*b_z[:3], 0.1])


def test_constant_input_matches_the_closed_form_over_many_steps() -> None:
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=(5, 2, 4))  # 5 agents x 2 axes, vectorised
    u = rng.normal(size=(5, 2))
    dt, k = 0.2, 137
    x = x0
    for _ in range(k):
        x = step(x, u, dt)
    np.testing.assert_allclose(x, constant_input_solution(x0, u, k * dt), rtol=1e-10, atol=1e-9)
    # and the closed form itself: r(t) = r0 + v t + a t^2/2 + j t^3/6 + u t^4/24
    t = k * dt
    r, v, acc, j = (x0[..., i] for i in range(4))
    np.testing.assert_allclose(
        x[..., 0], r + v * t + acc * t**2 / 2 + j * t**3 / 6 + u * t**4 / 24, rtol=1e-10, atol=1e-9
    )


def test_closed_form_over_a_time_vector_and_one_big_step() -> None:
    x0 = np.array([1.0, -2.0, 0.5, 0.1])
    ts = np.array([0.0, 0.3, 2.0])
    out = constant_input_solution(x0, 0.7, ts)
    assert out.shape == (3, 4)
    np.testing.assert_allclose(out[0], x0)
    np.testing.assert_allclose(out[2], step(x0, 0.7, 2.0), rtol=1e-13)
    # step of dt = two steps of dt/2 with the same held input (exactness)
    np.testing.assert_allclose(step(x0, 0.7, 0.6), step(step(x0, 0.7, 0.3), 0.7, 0.3), rtol=1e-13)


def test_rollout_and_model_agree_with_step() -> None:
    rng = np.random.default_rng(0)
    x0 = rng.normal(size=(3, 2, 4))
    us = rng.normal(size=(20, 3, 2))
    traj = rollout(x0, us, 0.1)
    assert traj.shape == (21, 3, 2, 4)
    model = Chain4Model(dt=0.1)
    x = x0
    for k in range(20):
        x = model.step(x, us[k])
        np.testing.assert_allclose(traj[k + 1], x, rtol=1e-13)
    np.testing.assert_allclose(model.rollout(x0, us), traj)
    np.testing.assert_array_equal(model.A, discrete_matrices(0.1)[0])


def test_scalar_input_broadcasts_over_the_batch() -> None:
    x0 = np.zeros((4, 2, 4))
    out = step(x0, 1.0, 0.5)
    np.testing.assert_allclose(out[..., 3], 0.5)
    np.testing.assert_allclose(out[..., 0], 0.5**4 / 24)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_bad_dt_is_rejected(dt: float) -> None:
    with pytest.raises(ValueError, match="dt"):
        discrete_matrices(dt)
    with pytest.raises(ValueError, match="dt"):
        Chain4Model(dt=dt)


def test_bad_shapes_and_conventions_are_rejected() -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        step(np.zeros((2, 3)), 0.0, 0.1)
    with pytest.raises(ValueError, match="b_convention"):
        discrete_matrices(0.1, "euler")  # type: ignore[arg-type]


def test_attitude_from_chain_is_the_tilt_of_the_acceleration() -> None:
    g = 9.80665
    theta, rate = attitude_from_chain(np.array([[0.0, 0.0, g, 0.2 * g], [0.0, 0.0, 0.01, 0.001]]))
    assert theta[0] == pytest.approx(math.pi / 4)
    assert rate[0] == pytest.approx(0.1)  # 0.2 g / (g (1 + 1))
    assert theta[1] == pytest.approx(0.01 / g, rel=1e-6)  # small-angle model theta ~ r''/g
