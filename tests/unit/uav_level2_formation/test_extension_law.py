"""A formation law is one class plus its registration (issue 11, deliverable 3; laws/base.py).

A toy law defined here (steer toward the centroid of the neighbours) is registered with
`register_law` and flown by the formation control agent in process (its own context, sim time at 0,
fed through its callbacks): a FormationSpec naming it is accepted through the generic spec check and
the agent publishes the GuidanceCommand the toy law computes. A law with its own `prepare` is asked for
its spec check; an unknown law is refused with the registered names; the registry round trip
(register, duplicate refused unless `replace`, a new instance per `get_law`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.formation_setup import Neighbors, Prepared, SpecView, prepare
from uav_level2_formation.laws import base
from uav_level2_formation.laws.base import (
    FormationLaw,
    GuidanceOutput,
    LawInput,
    PreparesSpec,
    available_laws,
    get_law,
    register_law,
)

BUILT_IN = ("bearing_circular", "consensus_4th_order", "differential_game")
V = 15.0


class ToyCentroidLaw:
    """Turn toward the centroid of the neighbour table: omega = k * (bearing of the centroid), at most omega_max.

    No spec check of its own: the generic one applies (members, and the gain it requires).
    """

    name = "toy_centroid"
    required_gains = ("k",)

    def compute(self, inp: LawInput, spec_params: SpecView) -> GuidanceOutput:
        k = spec_params.gains["k"]
        w_max = spec_params.gains.get("omega_max", 0.3)
        if not inp.neighbor_ids:
            return GuidanceOutput(mode="heading_rate", law=self.name, heading_rate=0.0, altitude=spec_params.altitude)
        c = inp.neighbor_positions.mean(axis=0) - inp.position
        err = math.remainder(math.atan2(c[1], c[0]) - inp.yaw, 2.0 * math.pi)
        rate = max(-w_max, min(w_max, k * err))
        return GuidanceOutput(
            mode="heading_rate", law=self.name, heading_rate=rate, altitude=spec_params.altitude,
            airspeed=spec_params.airspeed, diagnostics={"bearing_error": err},
        )  # fmt: skip


class ToyCheckedLaw(ToyCentroidLaw):
    """The same law with a spec check of its own: k must be positive; it runs at 2 Hz."""

    name = "toy_checked"

    def prepare(self, spec: SpecView, vehicle_id: str) -> Prepared:
        k = spec.gains.get("k", math.nan)
        if not k > 0:
            raise ValueError(f"toy_checked needs a gain k > 0, got {k}")
        return Prepared(spec, self, 0.5, lambda t, nb, own: spec, f"k={k:g}")


@pytest.fixture
def registry(monkeypatch):
    """A private copy of the registry with the toy laws in it (the real one is left as it was)."""
    monkeypatch.setattr(base, "_LAWS", dict(base._LAWS))
    register_law("toy_centroid", ToyCentroidLaw)
    register_law("toy_checked", ToyCheckedLaw)
    return base._LAWS


def test_the_registry_lists_resolves_and_refuses(registry):
    assert available_laws() == (*BUILT_IN, "toy_centroid", "toy_checked")
    for name in available_laws():
        law = get_law(name)
        assert isinstance(law, FormationLaw) and law.name == name
    assert get_law("toy_centroid") is not get_law("toy_centroid")  # a new instance each time
    assert type(get_law("toy_centroid")) is ToyCentroidLaw
    with pytest.raises(
        ValueError,
        match="unknown formation law 'nope'; known laws: bearing_circular, consensus_4th_order, "
        "differential_game, toy_centroid, toy_checked",
    ):
        get_law("nope")
    register_law("toy_centroid", ToyCentroidLaw)  # the same registration again is harmless
    with pytest.raises(ValueError, match="'toy_centroid' is already registered"):
        register_law("toy_centroid", ToyCheckedLaw)
    with pytest.raises(ValueError, match="already registered"):
        register_law("bearing_circular", ToyCentroidLaw)
    register_law("toy_centroid", ToyCheckedLaw, replace=True)
    assert type(get_law("toy_centroid")) is ToyCheckedLaw
    register_law("toy_by_path", "uav_level2_formation.laws.bearing_circular:BearingCircularLaw")
    assert get_law("toy_by_path").name == "bearing_circular"
    with pytest.raises(ValueError, match="module:Class"):
        register_law("bad", "no_colon")
    with pytest.raises(ValueError, match="non-empty name"):
        register_law("", ToyCentroidLaw)
    register_law("broken", object)
    with pytest.raises(TypeError, match="lacks name or compute"):
        get_law("broken")
    with pytest.raises(ValueError, match="lacks name or compute"):  # a spec naming it is refused, not a crash
        prepare(SpecView(law="broken"), "uav1")


def test_the_real_registry_has_the_three_laws_each_with_its_spec_check():
    assert available_laws() == BUILT_IN
    for name in BUILT_IN:
        assert isinstance(get_law(name), PreparesSpec)


def test_the_generic_spec_check_and_a_laws_own_one(registry):
    with pytest.raises(
        ValueError,
        match=r"unknown formation law 'vortex' \(known: bearing_circular, consensus_4th_order, "
        r"differential_game, toy_centroid, toy_checked\)",
    ):
        prepare(SpecView(law="vortex"), "uav1")
    # generic: the required gain, membership, finite gains
    with pytest.raises(ValueError, match=r"toy_centroid needs gain\(s\) \['k'\]"):
        prepare(SpecView(law="toy_centroid"), "uav1")
    with pytest.raises(ValueError, match="vehicle 'uav9' is not a member of formation 'c'"):
        prepare(SpecView(law="toy_centroid", formation_id="c", members=("uav1",), gains={"k": 1.0}), "uav9")
    with pytest.raises(ValueError, match="non-finite gains"):
        prepare(SpecView(law="toy_centroid", gains={"k": math.nan}), "uav1")
    spec = SpecView(law="toy_centroid", formation_id="c", gains={"k": 0.5}, altitude=100.0)
    f = prepare(spec, "uav1")  # no members listed: every vehicle flies it
    assert type(f.law) is ToyCentroidLaw and f.period == 0.0
    assert f.summary == "gains k=0.5 (generic spec check)"
    params = f.params_at(0.0, Neighbors(), np.zeros((2, 2)))
    assert params == spec and params.gains["k"] == 0.5
    with pytest.raises(TypeError):
        params.gains["k"] = 2.0  # type: ignore[index]  # read-only for the law
    # the law's own check is the one asked
    with pytest.raises(ValueError, match="toy_checked needs a gain k > 0, got -1.0"):
        prepare(SpecView(law="toy_checked", gains={"k": -1.0}), "uav1")
    g = prepare(SpecView(law="toy_checked", gains={"k": 2.0}), "uav9")  # its check ignores membership
    assert type(g.law) is ToyCheckedLaw and (g.period, g.summary) == (0.5, "k=2")


# ---- the agent, in process -------------------------------------------------------------------------


@pytest.fixture
def make_agent():
    import rclpy
    import rclpy.context
    from rclpy.parameter import Parameter

    from uav_level2_formation.nodes.formation_control_agent import FormationControlAgent

    made = []

    def make():
        ctx = rclpy.context.Context()
        rclpy.init(args=[], context=ctx)
        made.append((None, ctx))
        node = FormationControlAgent(
            namespace="uav1", context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)]
        )  # sim time without a clock: now = 0, the stamps (0) are fresh
        made[-1] = (node, ctx)
        published: list = []
        node.pub.publish = published.append
        return node, published

    yield make
    for node, ctx in made:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


NEIGHBOURS = {"uav2": (100.0, 100.0), "uav3": (100.0, -50.0)}  # centroid (100, 25): left of the nose


def _feed(node, law: str, gains: dict[str, float]) -> None:
    from uav_team_msgs.msg import FormationSpec, Neighbor, NeighborTable, VehicleState

    st = VehicleState(vehicle_id="uav1", yaw=0.0, airspeed=V, groundspeed=V)
    st.pose.position.z = 100.0
    st.pose.orientation.w = 1.0
    st.twist.linear.x = V
    node._on_state(st)
    rows = []
    for vid, (x, y) in NEIGHBOURS.items():
        nb = Neighbor(vehicle_id=vid, age=0.0)
        nb.position.x, nb.position.y, nb.position.z = x, y, 100.0
        nb.velocity.x = V
        rows.append(nb)
    node._on_neighbors(NeighborTable(vehicle_id="uav1", neighbors=rows))
    spec = FormationSpec(
        law=law, formation_id="toy", members=["uav1", "uav2", "uav3"], gain_names=list(gains),
        gain_values=list(gains.values()), altitude=100.0, airspeed=V,
    )  # fmt: skip
    node._on_spec(spec)


def test_the_agent_flies_a_registered_toy_law(registry, make_agent):
    from uav_team_msgs.msg import GuidanceCommand

    node, published = make_agent()
    _feed(node, "toy_centroid", {"k": 0.5, "omega_max": 0.3})
    assert node.active is not None and type(node.active.law) is ToyCentroidLaw
    node._tick()
    assert len(published) == 1
    out = published[-1]
    # what the toy law computes from the same own state and neighbour table
    want = ToyCentroidLaw().compute(
        LawInput(
            position=[0.0, 0.0, 100.0], velocity=[V, 0.0, 0.0], yaw=0.0, speed=V,
            neighbor_ids=tuple(NEIGHBOURS), neighbor_positions=[[x, y, 100.0] for x, y in NEIGHBOURS.values()],
            neighbor_velocities=[[V, 0.0, 0.0]] * 2, bearing_ids=(),
        ),
        node.active.spec,
    )  # fmt: skip
    assert want.heading_rate == pytest.approx(0.5 * math.atan2(25.0, 100.0))  # inside the 0.3 rad/s limit
    assert out.heading_rate == pytest.approx(want.heading_rate, abs=1e-12)
    assert (out.mode, out.law, out.vehicle_id) == (GuidanceCommand.MODE_HEADING_RATE, "toy_centroid", "uav1")
    assert (out.altitude, out.airspeed) == (100.0, V)
    # the saturation is the spec's gain
    _feed(node, "toy_centroid", {"k": 5.0, "omega_max": 0.3})
    node._tick()
    assert published[-1].heading_rate == pytest.approx(0.3)


def test_the_agent_refuses_an_unknown_or_unflyable_law_and_keeps_the_previous_one(registry, make_agent):
    node, published = make_agent()
    _feed(node, "toy_centroid", {"k": 0.5})
    before = node.active
    assert before is not None
    _feed(node, "vortex", {"k": 0.5})  # unknown: refused (logged with the known names)
    assert node.active is before
    _feed(node, "toy_checked", {"k": -1.0})  # its own check refuses it
    assert node.active is before
    _feed(node, "toy_checked", {"k": 1.0})  # accepted: runs at its own period
    assert type(node.active.law) is ToyCheckedLaw
    assert node.timer.timer_period_ns == pytest.approx(0.5e9)
