"""From a FormationSpec to the law one vehicle flies; bad specs are refused with the reason."""

import math

import numpy as np
import pytest

from uav_level2_formation.formation_setup import Neighbors, SpecView, prepare
from uav_level2_formation.laws.base import LawInput

FIG2 = (  # seed 001 Fig. 2: chains 1 -> 2 -> L and 3 -> 4 -> L (leader last)
    0, 1, 0, 0, 0,
    0, 0, 0, 0, 1,
    0, 0, 0, 1, 0,
    0, 0, 0, 0, 1,
    0, 0, 0, 0, 0,
)  # fmt: skip


def consensus_spec(**kw):
    base = dict(
        law="consensus_4th_order",
        formation_id="v",
        members=("uav1", "uav2", "uav3", "uav4"),
        leader="uav5",
        adjacency=tuple(float(a) for a in FIG2),
        adjacency_size=5,
        offsets=((-10.0, 10.0, 0.0), (-5.0, 5.0, 0.0), (-10.0, -10.0, 0.0), (-5.0, -5.0, 0.0)),
        gains={"beta0": 1.0, "beta1": 5.0, "beta2": 20.0, "beta3": 3.0},
        dt=0.2,
        altitude=100.0,
    )
    base.update(kw)
    return SpecView(**base)


def inp(pos=(0.0, 0.0, 100.0), vel=(15.0, 0.0, 0.0), nb=None):
    nb = nb or Neighbors()
    return LawInput(
        position=np.array(pos), velocity=np.array(vel), yaw=0.0, speed=15.0,
        neighbor_ids=nb.ids, neighbor_positions=nb.positions, neighbor_velocities=nb.velocities, bearing_ids=(),
    )  # fmt: skip


def test_consensus_spec_is_validated_and_runs_at_its_dt():
    f = prepare(consensus_spec(), "uav2")
    assert f.period == pytest.approx(0.2)
    nb = Neighbors(("uav5",), np.array([[20.0, 0.0, 100.0]]), np.array([[15.0, 0.0, 0.0]]))
    out = f.law.compute(inp(nb=nb), f.params_at(0.0, nb, np.zeros((2, 2))))
    assert out.mode == "acceleration" and out.law == "consensus_4th_order"
    assert out.acceleration[0] > 0  # behind its slot (leader + (-5, 5)): pulled forward


def test_unstable_sampled_consensus_spec_is_rejected_with_the_spectral_radius():
    fig5 = (0, 1, 1, 1, 1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0)
    with pytest.raises(ValueError, match="spectral"):
        prepare(consensus_spec(adjacency=tuple(map(float, fig5))), "uav1")


def test_differential_game_slot_follows_the_leader_or_a_circle():
    spec = SpecView(
        law="differential_game", formation_id="g", members=("uav2",), leader="uav1",
        offsets=((-30.0, 0.0, 0.0),), gains={"F": 5.0, "k_drag": 0.1},
    )  # fmt: skip
    f = prepare(spec, "uav2")
    with pytest.raises(LookupError, match="leader 'uav1'"):
        f.params_at(0.0, Neighbors(), np.zeros((2, 2)))
    nb = Neighbors(("uav1",), np.array([[100.0, 0.0, 100.0]]), np.array([[15.0, 0.0, 0.0]]))
    out = f.law.compute(inp(nb=nb), f.params_at(0.0, nb, np.zeros((2, 2))))
    assert out.mode == "acceleration" and out.acceleration[0] > 0  # slot at x = 70 m ahead
    circle = SpecView(
        law="differential_game", formation_id="c", members=("a", "b"), center=(0.0, 0.0, 50.0),
        gains={"F": 3.0, "k_drag": 0.5, "slot_radius": 3.0, "slot_rate": 0.5},
    )  # fmt: skip
    slot = prepare(circle, "b").params_at(0.0, Neighbors(), np.zeros((2, 2)))
    assert slot.slot_position == pytest.approx([-3.0, 0.0, 50.0])  # member 2 of 2: phase pi


def test_bearing_spec_and_bad_specs_are_refused_with_reasons():
    ok = SpecView(
        law="bearing_circular", gains={"k": 0.0955, "rho": 2.0, "omega_max": 0.38}, altitude=100.0, airspeed=15.0
    )
    assert "predicted R=100.0 m" in prepare(ok, "uav1").summary
    with pytest.raises(ValueError, match="unknown formation law 'vortex'"):
        prepare(SpecView(law="vortex"), "uav1")
    with pytest.raises(ValueError, match="non-finite gains"):
        prepare(SpecView(law="bearing_circular", gains={"k": math.nan}), "uav1")
    with pytest.raises(ValueError, match="needs gain 'F'"):
        prepare(SpecView(law="differential_game", members=("uav1",)), "uav1")
    with pytest.raises(ValueError, match="not a member"):
        prepare(consensus_spec(), "uav9")
    with pytest.raises(ValueError, match="needs a leader"):
        prepare(consensus_spec(leader=""), "uav1")
