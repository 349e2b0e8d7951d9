"""Consensus formation on the 4th-order model (seed 001, ARCHITECTURE.md §6.2).

Where the numbers come from (seed 001, "Analysis of 4th Order UAV Multi-agent
Systems"; the extraction lost the figures, the matrices survive as captions):

* Fig. 2 lattice ``[0,1,0,0,0; 0,0,0,0,1; 0,0,0,1,0; 0,0,0,0,1; 0,0,0,0,0]``
  (Sec. III-A-i): "successful formation following".
* Fig. 5 lattice ``[0,1,1,1,1; 0,0,1,0,0; 0,0,0,1,0; 0,0,0,0,1; 0,0,0,0,0]``
  (Sec. III-A-ii, the running text calls the plot "Fig 3"; the printed last
  row has six zeros, a typo): UAV1 "performs erratically ... rest of the agents
  maintain their structure"; the Sec. IV modification (same matrix) fixes it.
* beta = [1, 5, 20, 3] = the "default values" (Plot 7, convergence 47 s);
  beta2 = 10 converges faster (Plot 8, ~36 s); beta1 = 0 never converges
  (Plot 11); dt = 0.3 "no convergence" (Sec. III-B-ii, Plot 5); Td = 0.2 s.
* The seed prints B_bar's last entry as dt/2; with it neither the Fig. 5
  failure at Td = 0.2 s nor the dt = 0.3 s failure happens, with the exact
  ZOH value dt both do -- so dt is the reading that makes the seed true
  (:func:`test_the_report_half_step_would_not_reproduce_the_seed`).

The slot geometry and start positions are not in the seed: they come from
``generate_framework(4, 5.0, seed=0)`` (a V, 5 m spacing), whose adjacency
is exactly the Fig. 2 lattice.  The leader flies at 1 m/s along x.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from uav_level2_formation.laws.base import FormationLaw, LawInput, available_laws, get_law
from uav_level2_formation.laws.consensus import (
    DEFAULT_BETA,
    DEFAULT_DT,
    LAW_NAME,
    ConsensusAgentParams,
    ConsensusLaw,
    ConsensusParams,
    InvalidFormationSpec,
    chain_matrices,
    continuous_max_real_part,
    generate_framework,
    max_stable_dt,
    sampled_spectral_radius,
    seed_lattice,
    simulate,
    stable_lambda_interval,
    team_control,
    validate_spec,
)
from uav_sim_bridge.models.chain4 import discrete_matrices
from uav_sim_bridge.models.chain4 import step as chain_step

FW = generate_framework(4, 5.0, seed=0)
SECONDS = 200.0
TOL = 0.1  # m, "in formation" (2 % of the slot spacing)


def x0_moving_leader(fw=FW, speed: float = 1.0) -> np.ndarray:
    x0 = fw.initial_state()
    x0[-1, 0, 1] = speed  # leader: 1 m/s along +x, u = 0
    return x0


def spec(lattice: str = "fig2", **kw) -> ConsensusParams:
    return ConsensusParams(seed_lattice(lattice), offsets=FW.offsets, **kw)


def run(p: ConsensusParams, force: bool = False, seconds: float = SECONDS):
    return simulate(p, x0_moving_leader(), int(round(seconds / p.dt)), force=force)


def numbers_in(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)]


# ------------------------------------------------------------------ reconstruction of the seed data
def test_seed_lattices_and_defaults() -> None:
    assert DEFAULT_BETA == (1.0, 5.0, 20.0, 3.0)
    assert DEFAULT_DT == 0.2
    for name in ("fig2", "fig5", "fig6", "fig8"):
        a = seed_lattice(name)
        assert a.shape == (5, 5) and not a[-1].any() and not np.diag(a).any()
    np.testing.assert_array_equal(seed_lattice("fig5")[0], [0, 1, 1, 1, 1])
    # the framework generator reproduces Fig. 2 for N = 4 (and the Fig. 6 path as "chain")
    np.testing.assert_array_equal(FW.adjacency, seed_lattice("fig2"))
    np.testing.assert_array_equal(generate_framework(4, topology="chain").adjacency, seed_lattice("fig6"))
    with pytest.raises(ValueError, match="known"):
        seed_lattice("fig3")


def test_consensus_matrices_equal_the_simulator_model() -> None:
    for dt in (0.1, 0.2, 0.3):
        for conv in ("zoh", "report"):
            a1, b1 = chain_matrices(dt, conv)
            a2, b2 = discrete_matrices(dt, conv)
            np.testing.assert_array_equal(a1, a2)
            np.testing.assert_array_equal(b1, b2)


# ------------------------------------------------------------------ acceptance: Fig. 2 converges
def test_fig2_lattice_is_valid_and_converges() -> None:
    p = spec("fig2")
    v = validate_spec(p)
    assert v.ok, v.message()
    np.testing.assert_allclose(v.eigenvalues, [1, 1, 1, 1])  # two directed 2-chains: H unit upper triangular
    np.testing.assert_allclose(v.spectral_radii, 0.97510, atol=5e-5)
    assert v.lambda_min == pytest.approx(1.0)
    assert v.lambda_bound == pytest.approx(25.0 / 291.0)  # beta1^2/(beta1 beta2 beta3 - beta0 beta3^2)
    r = run(p)
    assert not r.forced and not r.diverged
    assert r.max_error[0] > 20.0
    assert r.max_error[-1] < 1e-6
    t_conv = r.convergence_time(TOL)
    assert t_conv is not None and 30.0 < t_conv < 60.0  # measured 41.4 s (seed Plot 7: 47 s)


# ------------------------------------------------------------------ acceptance: Fig. 5
def test_fig5_lattice_at_td_02_is_flagged_by_the_sampled_condition() -> None:
    p = spec("fig5", dt=0.2)
    v = validate_spec(p)
    assert not v.ok
    np.testing.assert_allclose(v.eigenvalues, [1, 1, 1, 4])  # UAV1 listens to 4 agents: lambda = 4
    assert [f.condition for f in v.failures] == ["sampled_spectral_radius"]  # continuous conditions hold
    f = v.failures[0]
    assert f.value == pytest.approx(1.8786, abs=1e-4) and f.bound == 1.0
    assert f.margin == pytest.approx(1.0 - f.value)
    assert v.spectral_radii[-1] == pytest.approx(f.value)
    assert "lambda = 4" in f.message and "1.8786" in f.message and "bound 1" in f.message
    # the hint: lambda = 4 needs dt < 0.167 s
    assert max_stable_dt(DEFAULT_BETA, 4.0) == pytest.approx(0.1673, abs=1e-3)
    with pytest.raises(InvalidFormationSpec, match="sampled_spectral_radius"):
        run(p)


def test_fig5_forced_diverges_in_uav1_only() -> None:
    r = run(spec("fig5"), force=True, seconds=60.0)
    assert r.forced and r.diverged
    e = r.errors
    assert e[-1, 0] > 1e6 * e[0, 0]  # UAV1 blows up (rho = 1.88 per step)
    assert np.all(e[-1, 1:] < 0.5)  # the others are upstream of it and keep converging
    # growth rate of UAV1 equals the predicted spectral radius
    k = np.arange(100, 200)
    rate = np.exp(np.polyfit(k, np.log(e[k, 0]), 1)[0])
    assert rate == pytest.approx(1.8786, rel=0.02)


def test_fig5_with_leader_connected_option_is_valid_and_converges() -> None:
    p = spec("fig5", leader_connected_option=True)
    a = p.effective_adjacency()
    np.testing.assert_array_equal(a[0], [0, 0, 0, 0, 1])  # UAV1 keeps only its leader link
    np.testing.assert_array_equal(a[1:], seed_lattice("fig5")[1:])
    v = validate_spec(p)
    assert v.ok, v.message()
    np.testing.assert_allclose(v.eigenvalues, [1, 1, 1, 1])
    r = run(p)
    assert not r.diverged and r.max_error[-1] < 1e-6
    assert r.convergence_time(TOL) is not None


# ------------------------------------------------------------------ acceptance: sampling time, beta
def test_default_beta_at_dt_03_is_flagged_and_diverges() -> None:
    p = spec("fig2", dt=0.3)
    v = validate_spec(p)
    assert [f.condition for f in v.failures] == ["sampled_spectral_radius"]
    assert v.failures[0].value == pytest.approx(1.0270, abs=1e-4)
    assert math.isnan(stable_lambda_interval(DEFAULT_BETA, 0.3)[0])  # no real lambda is stable at 0.3 s
    assert max_stable_dt(DEFAULT_BETA, 1.0) == pytest.approx(0.2822, abs=1e-3)
    r = run(p, force=True)
    assert r.diverged and r.convergence_time(TOL) is None


def test_beta1_zero_is_rejected() -> None:
    v = validate_spec(spec("fig2", beta=(1.0, 0.0, 20.0, 3.0)))
    assert not v.ok
    names = {f.condition for f in v.failures}
    assert {"beta1_positive", "rh_denominator", "rh_lambda_seed"} <= names
    b1 = v.check("beta1_positive")
    assert b1.value == 0.0 and b1.bound == 0.0 and not b1.passed
    assert v.check("rh_denominator").value == pytest.approx(-9.0)  # 0*20*3 - 1*9
    assert math.isinf(v.check("rh_lambda_seed").bound)
    with pytest.raises(InvalidFormationSpec, match="beta1_positive FAILED"):
        run(spec("fig2", beta=(1.0, 0.0, 20.0, 3.0)))
    r = run(spec("fig2", beta=(1.0, 0.0, 20.0, 3.0)), force=True)
    assert r.convergence_time(TOL) is None and r.max_error[-1] > r.max_error[0]  # grows: no convergence


def test_beta2_10_converges_faster_than_beta2_20() -> None:
    r20 = run(spec(beta=(1.0, 5.0, 20.0, 3.0)))
    r10 = run(spec(beta=(1.0, 5.0, 10.0, 3.0)))
    assert r10.validation.ok and r20.validation.ok
    assert r10.validation.spectral_radii.max() < r20.validation.spectral_radii.max()  # 0.9463 < 0.9751
    for tol in (TOL, 0.001):
        t10, t20 = r10.convergence_time(tol), r20.convergence_time(tol)
        assert t10 is not None and t20 is not None
        assert t10 < 0.7 * t20  # measured 22.0 vs 41.4 s at 0.1 m (seed: ~36 vs 47 s)


def test_the_report_half_step_would_not_reproduce_the_seed() -> None:
    """With the printed B_bar[3] = dt/2 both seed failures disappear: the ZOH dt is the consistent reading."""
    assert validate_spec(spec("fig5", b_convention="report")).ok
    assert validate_spec(spec("fig2", dt=0.3, b_convention="report")).ok
    assert not validate_spec(spec("fig5")).ok and not validate_spec(spec("fig2", dt=0.3)).ok


# ------------------------------------------------------------------ validator details
def test_messages_contain_condition_value_and_bound() -> None:
    v = validate_spec(spec("fig5", beta=(1.0, 5.0, 3.0, -3.0)))
    assert not v.ok
    for f in v.failures:
        assert f.message.startswith(f"{f.condition} FAILED")
        assert f"value {f.value:.6g}" in f.message and f"bound {f.bound:.6g}" in f.message
        assert f"margin {f.margin:+.4g}" in f.message
        assert f.margin <= 0.0
    for c in v.checks:
        assert c.passed == (c.margin > 0.0 or (c.condition == "leader_reachable" and c.margin >= 0.0))
    assert "beta3_positive" in {f.condition for f in v.failures}
    text = str(InvalidFormationSpec(v))
    assert all(f.condition in text for f in v.failures)


def test_continuous_bound_is_the_routh_hurwitz_boundary() -> None:
    beta = (1.0, 5.0, 3.0, 3.0)  # seed Plot 9: beta2 = 3, "by a small margin"
    bound = 25.0 / (45.0 - 9.0)
    assert continuous_max_real_part(beta, bound * 1.001) < 0.0 < continuous_max_real_part(beta, bound * 0.999)
    # a weighted Fig. 2 lattice scaled below the bound fails rh_lambda_seed with the right numbers
    p = ConsensusParams(0.5 * seed_lattice("fig2"), beta=beta, offsets=FW.offsets)
    v = validate_spec(p)
    f = v.check("rh_lambda_seed")
    assert not f.passed and f.value == pytest.approx(0.5) and f.bound == pytest.approx(bound)
    assert f.margin == pytest.approx(0.5 - bound)


def test_team_closed_loop_spectrum_is_the_union_over_lambda() -> None:
    """Directed lattice with complex lambda: per-lambda radii equal the full team closed loop."""
    a = np.zeros((5, 5))
    a[0, 1] = a[1, 2] = a[2, 0] = 1.0  # directed 3-cycle 1 -> 2 -> 3 -> 1
    a[0, 4] = 1.0
    a[3, 2] = a[3, 4] = 1.0
    p = ConsensusParams(a, beta=(1.0, 5.0, 10.0, 3.0), dt=0.1)
    v = validate_spec(p)
    assert np.any(np.abs(v.eigenvalues.imag) > 0.1)
    assert "continuous_roots_complex_lambda" in {c.condition for c in v.checks}
    am, bm = chain_matrices(0.1)
    h = p.interaction_matrix()
    closed = np.kron(np.eye(4), am) - np.kron(h, np.outer(bm, p.beta))
    rho_team = np.abs(np.linalg.eigvals(closed)).max()
    assert v.spectral_radii.max() == pytest.approx(rho_team, rel=1e-9)
    assert v.ok == (rho_team < 1.0 and v.continuous_max_real.max() < 0.0)


def test_follower_without_a_path_to_the_leader_is_rejected() -> None:
    a = seed_lattice("fig2")
    a[1, 4] = 0.0  # UAV2 loses its leader link: UAV1 and UAV2 are cut off
    v = validate_spec(ConsensusParams(a))
    c = v.check("leader_reachable")
    assert not c.passed and c.value == 2.0 and c.bound == 4.0
    assert "uav1" in c.message and "uav2" in c.message
    assert v.lambda_min == pytest.approx(0.0, abs=1e-12)


def test_sampled_radius_grows_with_lambda_and_dt() -> None:
    lam = np.array([1.0, 4.0, 10.0])
    assert np.all(np.diff(sampled_spectral_radius(DEFAULT_BETA, lam, 0.2)) >= 0.0)
    lo, hi = stable_lambda_interval(DEFAULT_BETA, 0.2)
    assert lo < 1.0 < hi < 4.0  # Fig. 2's lambda = 1 inside, Fig. 5's lambda = 4 outside
    assert (
        sampled_spectral_radius(DEFAULT_BETA, hi * 0.99, 0.2)
        < 1.0
        < sampled_spectral_radius(DEFAULT_BETA, hi * 1.01, 0.2)
    )


# ------------------------------------------------------------------ params
def test_params_validation() -> None:
    a = seed_lattice("fig2")
    bad = a.copy()
    bad[4, 0] = 1.0
    with pytest.raises(ValueError, match="leader"):
        ConsensusParams(bad)
    bad = a.copy()
    bad[1, 1] = 1.0
    with pytest.raises(ValueError, match="diagonal"):
        ConsensusParams(bad)
    with pytest.raises(ValueError, match=">= 0"):
        ConsensusParams(-a)
    with pytest.raises(ValueError, match="offsets"):
        ConsensusParams(a, offsets=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="beta"):
        ConsensusParams(a, beta=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="dt"):
        ConsensusParams(a, dt=0.0)
    p = ConsensusParams(a, offsets=np.ones((4, 2)))  # one offset per follower, as FormationSpec.offsets
    np.testing.assert_array_equal(p.offsets[-1], [0, 0])
    assert p.agent_ids == ("uav1", "uav2", "uav3", "uav4", "uav5") and p.leader_id == "uav5"


def test_from_follower_adjacency_and_from_mapping() -> None:
    a = seed_lattice("fig5")
    p1 = ConsensusParams.from_follower_adjacency(a[:4, :4], a[:4, 4], leader_connected_option=True)
    np.testing.assert_array_equal(p1.adjacency, a)
    p2 = ConsensusParams.from_mapping(
        {
            "adjacency": a.reshape(-1).tolist(),
            "adjacency_size": 5,
            "beta0": 1.0,
            "beta1": 5.0,
            "beta2": 10.0,
            "beta3": 3.0,
            "dt": 0.1,
            "members": ["a", "b", "c", "d"],
            "leader": "lead",
            "leader_connected_option": True,
        }
    )
    np.testing.assert_array_equal(p2.adjacency, a)
    assert p2.beta == (1.0, 5.0, 10.0, 3.0) and p2.dt == 0.1 and p2.agent_ids[-1] == "lead"
    with pytest.raises(ValueError, match="unknown"):
        ConsensusParams.from_mapping({"adjacency": a, "gain": 1.0})
    with pytest.raises(ValueError, match="missing"):
        ConsensusParams.from_mapping({"adjacency": a, "beta0": 1.0})


# ------------------------------------------------------------------ simulation details
def test_simulation_is_the_exact_chain_under_team_control() -> None:
    p = spec("fig2")
    r = simulate(p, x0_moving_leader(), 5)
    for k in range(5):
        u = team_control(p, r.X[k])
        np.testing.assert_allclose(r.U[k], u)
        np.testing.assert_allclose(r.X[k + 1, :-1], chain_step(r.X[k, :-1], u, p.dt), rtol=1e-12)
        np.testing.assert_allclose(r.X[k + 1, -1], chain_step(r.X[k, -1], 0.0, p.dt), rtol=1e-12)
    assert not r.X.flags.writeable


def test_prescribed_leader_trajectory_array_and_callable() -> None:
    p = spec("fig2")
    steps = 300
    free = simulate(p, x0_moving_leader(), steps)
    arr = simulate(p, x0_moving_leader(), steps, leader_trajectory=free.X[:, -1])
    np.testing.assert_allclose(arr.X, free.X, rtol=1e-12, atol=1e-12)

    def turning(t: float) -> np.ndarray:  # smooth 90 deg turn, radius 50 m, 1 m/s, after 100 s
        w = 1.0 / 50.0
        if t < 100.0:
            return np.array([[t, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
        ph = w * (t - 100.0)
        c, s = math.cos(ph), math.sin(ph)
        return np.array([[100.0 + 50 * s, c, -w * s, -w * w * c], [50 * (1 - c), s, w * c, -w * w * s]])

    r = simulate(p, x0_moving_leader(), int(300 / p.dt), leader_trajectory=turning)
    np.testing.assert_allclose(r.X[-1, -1], turning(r.t[-1]), atol=1e-12)
    assert not r.diverged
    assert r.max_error[-1] < 0.5  # tracks the turning leader with a small lag


def test_positions_only_initial_state_and_shape_errors() -> None:
    p = spec("fig2")
    r = simulate(p, FW.start_positions, 3)
    assert r.X.shape == (4, 5, 2, 4) and np.all(r.X[0, :, :, 1:] == 0.0)
    with pytest.raises(ValueError, match="X0"):
        simulate(p, np.zeros((4, 2)), 3)
    with pytest.raises(ValueError, match="leader trajectory"):
        simulate(p, FW.start_positions, 3, leader_trajectory=np.zeros((3, 2, 4)))


@pytest.mark.parametrize("topology", ["wedge", "chain", "chain2"])
def test_generated_framework_of_10_followers_converges(topology: str) -> None:
    fw = generate_framework(10, 5.0, seed=1, topology=topology)
    again = generate_framework(10, 5.0, seed=1, topology=topology)
    np.testing.assert_array_equal(fw.start_positions, again.start_positions)  # deterministic
    assert fw.adjacency.shape == (11, 11) and fw.offsets.shape == (11, 2)
    d = np.linalg.norm(fw.start_positions[:, None] - fw.start_positions[None], axis=-1)
    assert d[np.triu_indices(11, 1)].min() >= 2.5  # spacing / 2
    links = (fw.adjacency[:-1] > 0).sum(axis=1)
    assert set(links.tolist()) <= ({1} if topology != "chain2" else {1, 2})
    p = fw.params()
    if topology == "chain":
        # a 10-follower single chain converges (~76 s) only through a huge transient: a 33 m start error
        # peaks near 57 km at t = 20 s (position-error gain ~7000); the validator refuses it by default
        assert [f.condition for f in p.validation.failures] == ["transient_growth"], p.validation.message()
        assert p.validation.transient_growth > 1000.0
        p = fw.params(max_transient_growth=math.inf)
    assert p.validation.ok, p.validation.message()
    r = simulate(p, x0_moving_leader(fw), int(200 / p.dt))
    assert r.convergence_time(TOL) is not None  # wedge/chain2 ~42 s, chain ~76 s (seed: ~50 s)


# ------------------------------------------------------------------ the per-vehicle law
def _law_input(p: ConsensusParams, x: np.ndarray, i: int) -> LawInput:
    others = [j for j in range(p.n_followers + 1) if j != i]
    return LawInput(
        position=[*x[i, :, 0], 100.0],
        velocity=[*x[i, :, 1], 0.0],
        yaw=0.0,
        speed=15.0,
        neighbor_ids=tuple(p.agent_ids[j] for j in others),
        neighbor_positions=[[*x[j, :, 0], 100.0] for j in others],
        neighbor_velocities=[[*x[j, :, 1], 0.0] for j in others],
        bearings=np.full(len(others), np.nan),
    )


@pytest.mark.parametrize("option", [False, True])
def test_law_matches_the_team_simulation(option: bool) -> None:
    assert LAW_NAME in available_laws()
    law = get_law(LAW_NAME)
    assert isinstance(law, ConsensusLaw) and isinstance(law, FormationLaw)
    p = spec("fig5", leader_connected_option=option, dt=0.1, altitude=80.0)
    r = simulate(p, x0_moving_leader(), 40)
    x = r.X[40]
    u_team = team_control(p, x)
    x_next = chain_step(x[:-1], u_team, p.dt)
    for i in range(p.n_followers):
        agent = ConsensusAgentParams(
            p,
            p.agent_ids[i],
            own_higher=x[i, :, 2:],
            neighbor_higher={p.agent_ids[j]: x[j, :, 2:] for j in range(5) if j != i},
        )
        out = law.compute(_law_input(p, x, i), agent)
        assert out.mode == "acceleration" and out.law == LAW_NAME and out.altitude == 80.0
        np.testing.assert_allclose([out.diagnostics["u_x"], out.diagnostics["u_y"]], u_team[i], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out.acceleration[:2], x_next[i, :, 2], rtol=1e-9, atol=1e-9)
        assert out.acceleration[2] == 0.0
        assert out.diagnostics["missing_neighbors"] == "" and out.diagnostics["higher_derivatives_assumed_zero"] == ""


def test_law_reports_missing_links_and_refuses_bad_specs() -> None:
    law = ConsensusLaw()
    p = spec("fig2")
    x = x0_moving_leader()
    inp = _law_input(p, x, 0)
    only_leader = LawInput(position=inp.position, velocity=inp.velocity, yaw=0.0, speed=15.0)
    out = law.compute(only_leader, ConsensusAgentParams(p, "uav1"))
    assert out.diagnostics["missing_neighbors"] == "uav2" and out.diagnostics["n_links"] == 0
    np.testing.assert_array_equal(out.acceleration, 0.0)
    out = law.compute(inp, {"adjacency": seed_lattice("fig2"), "offsets": FW.offsets, "self_id": "uav1"})
    assert out.diagnostics["higher_derivatives_assumed_zero"] == "uav2" and out.diagnostics["n_links"] == 1
    with pytest.raises(ValueError, match="leader"):
        ConsensusAgentParams(p, "uav5")
    with pytest.raises(ValueError, match="not in the formation"):
        ConsensusAgentParams(p, "uav9")
    with pytest.raises(InvalidFormationSpec, match="sampled_spectral_radius"):
        law.compute(inp, ConsensusAgentParams(spec("fig5"), "uav1"))
