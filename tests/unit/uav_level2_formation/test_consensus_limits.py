"""Consensus validator over random specs (issue 13, deliverable 4).

Every verdict carries the margin 1 - rho, the time constant -dt/ln(rho) and
a transient-growth bound; the limits on them are parameters.  The claim
tested: accept / reject agrees with a direct simulation of the team (the
formation forms up -- error below 1 % of the start within 5 max_time_constant,
never more than max_transient_growth times the start) on >= 95 % of random
specs (1-2 links per follower, random gains and sampling times), and every
accepted spec reports tau and the transient bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.laws import consensus as C

TAU_MAX = 40.0  # s, the limit used in this campaign (a parameter of the spec)
GROWTH_MAX = 200.0


def random_spec(seed: int, **limits) -> C.ConsensusParams:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 11))
    a = np.zeros((n + 1, n + 1))
    for i in range(n):
        others = [j for j in range(n + 1) if j != i]
        for j in rng.choice(others, size=int(rng.integers(1, 3)), replace=False):
            a[i, j] = 1.0
    if not a[:n, n].any():
        a[int(rng.integers(n)), n] = 1.0
    beta = np.array(C.DEFAULT_BETA) * np.exp(rng.normal(0.0, 0.4, 4))
    dt = float(rng.uniform(0.05, 0.3))
    offsets = rng.uniform(-20, 20, (n + 1, 1))
    return C.ConsensusParams(adjacency=a, beta=tuple(beta), dt=dt, offsets=offsets, **limits)


def forms_up(p: C.ConsensusParams, seed: int) -> bool:
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-50, 50, (p.n_followers + 1, 1))
    steps = int(math.ceil(5.0 * TAU_MAX / p.dt))
    r = C.simulate(p, x0, steps, force=True)
    e = r.errors.max(axis=1)  # (T,) worst follower position error
    if not np.all(np.isfinite(e)):
        return False
    return bool(e[-1] <= 0.01 * e[0] and e.max() <= GROWTH_MAX * e[0])


def test_accept_reject_agrees_with_direct_simulation_on_random_specs() -> None:
    runs, agree, failing, accepted = 120, 0, [], 0
    for seed in range(runs):
        p = random_spec(seed, max_time_constant=TAU_MAX, max_transient_growth=GROWTH_MAX)
        v = p.validation
        sim_ok = forms_up(p, seed)
        if v.ok:
            accepted += 1
            assert math.isfinite(v.time_constant) and v.time_constant > 0.0, seed
            assert math.isfinite(v.transient_bound) and v.transient_bound >= v.transient_growth >= 1.0, seed
            assert "time constant" in v.message() and "transient" in v.message()
        if v.ok == sim_ok:
            agree += 1
        else:
            failing.append((seed, v.ok, sim_ok, round(v.time_constant, 2), round(v.transient_growth, 1)))
    rate = agree / runs
    assert rate >= 0.95, f"agreement {rate:.3f}; (seed, accepted, formed up, tau s, growth): {failing}"
    assert 0 < accepted < runs  # both verdicts occur


def test_limits_refuse_or_warn_with_the_numbers() -> None:
    base = C.ConsensusParams(C.seed_lattice("fig2"))
    assert base.validation.ok and base.validation.time_constant == pytest.approx(7.93, abs=0.01)
    tight = base.with_changes(max_time_constant=5.0)
    assert not tight.validation.ok
    msg = tight.validation.message()
    assert "time_constant FAILED" in msg and "7.929" in msg and "margin 1 - rho" in msg
    warned = base.with_changes(max_time_constant=5.0, limit_policy="warn")
    assert warned.validation.ok and warned.validation.warnings
    assert "WARNING" in warned.validation.message()
    grow = C.generate_framework(10, 5.0, seed=1, topology="chain2").params(max_transient_growth=1.5)  # growth 2.0
    assert not grow.validation.ok and "transient_growth FAILED" in grow.validation.message()
    margin = base.with_changes(min_stability_margin=0.1)
    assert not margin.validation.ok and "stability_margin FAILED" in margin.validation.message()
    with pytest.raises(ValueError):
        base.with_changes(max_time_constant=0.0)
    with pytest.raises(ValueError):
        base.with_changes(limit_policy="ignore")
    # an unstable spec still reports its numbers
    bad = C.ConsensusParams(C.seed_lattice("fig5"))
    assert not bad.validation.ok and math.isinf(bad.validation.time_constant) and bad.validation.stability_margin < 0


def test_a_near_unit_spectral_radius_is_refused_by_default() -> None:
    # seed lattice fig2 with a tiny position gain: rho = 0.9999.., the slow mode takes hours
    p = C.ConsensusParams(C.seed_lattice("fig2"), beta=(0.001, 5.0, 20.0, 3.0))
    v = p.validation
    assert 0.0 < v.stability_margin < 1e-3
    assert v.time_constant > 1000.0 > C.DEFAULT_MAX_TIME_CONSTANT and not v.ok
    assert [f.condition for f in v.failures] == ["time_constant"]
    assert p.with_changes(limit_policy="warn").validation.ok
