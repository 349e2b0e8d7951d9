"""A safety filter is one class plus its registration (issue 11, deliverable 3; avoidance/base.py).

A toy filter defined here (turn right at the limit when anything is inside the safety radius) is
registered with `register_filter` and flown by the obstacle avoidance agent in process (its own
context, sim time at 0, fed through its callbacks, `method:=toy`): its output is published and the
intervention counted. The two registered filters through the protocol give exactly what their
functions give (pure, and through the agent), and a `method` that is not registered is refused with
the registered names.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level2_formation.avoidance import base
from uav_level2_formation.avoidance.base import (
    FilterInput,
    FilterOutput,
    SafetyFilter,
    available_filters,
    get_filter,
    register_filter,
)
from uav_level2_formation.avoidance.predictive import PredictiveConfig, filter_turn_rate
from uav_level2_formation.avoidance.separation import filter_heading_rate

G = 9.80665
V = 15.0
W_MAX = G * math.tan(math.radians(30.0)) / V  # the agent's default bank limit at 15 m/s


class ToyFilter:
    """Turn right at the limit while any vehicle or obstacle is inside the safety radius (horizontally)."""

    name = "toy"
    parameters: tuple[str, ...] = ()

    def filter(self, inp: FilterInput) -> FilterOutput:
        pts = np.vstack([inp.neighbor_positions, inp.obstacle_positions])
        ids = inp.neighbor_ids + inp.obstacle_ids
        d = np.hypot(pts[:, 0] - inp.position[0], pts[:, 1] - inp.position[1])
        if d.size == 0 or d.min() >= inp.safety_radius:
            return FilterOutput(inp.omega_cmd)
        j = int(np.argmin(d))
        return FilterOutput(-inp.omega_max, True, f"toy: {ids[j]} within {inp.safety_radius:g} m ({d[j]:.1f} m)")


@pytest.fixture
def registry(monkeypatch):
    """A private copy of the registry with the toy filter in it (the real one is left as it was)."""
    monkeypatch.setattr(base, "_FILTERS", dict(base._FILTERS))
    register_filter("toy", ToyFilter)
    return base._FILTERS


def test_the_registry_lists_resolves_and_refuses(registry):
    assert available_filters() == ("predictive", "blend", "toy")
    for name in available_filters():
        f = get_filter(name)
        assert isinstance(f, SafetyFilter) and f.name == name
    assert get_filter("predictive") is not get_filter("predictive")  # a new instance each time
    with pytest.raises(ValueError, match="unknown safety filter 'nope'; known filters: predictive, blend, toy"):
        get_filter("nope")
    register_filter("toy", ToyFilter)  # the same registration again is harmless
    with pytest.raises(ValueError, match="already registered"):
        register_filter("toy", ".predictive:PredictiveFilter")
    with pytest.raises(ValueError, match="module:Class"):
        register_filter("bad", "no_colon")
    register_filter("broken", object)
    with pytest.raises(TypeError, match="lacks name, parameters or filter"):
        get_filter("broken")


def test_the_real_registry_has_the_two_filters():
    assert available_filters()[:2] == ("predictive", "blend")


def _heading(yaw: float) -> list[float]:
    return [V * math.cos(yaw), V * math.sin(yaw), 0.0]


# Own vehicle at the origin heading east; (neighbour rows, obstacle rows, command).
CASES = {
    "clear": ([], [], 0.05),
    "head_on": ([("uav2", [300.0, 5.0, 0.0], _heading(math.pi), 0.0)], [], 0.05),
    "crossing_turning": ([("uav2", [150.0, -120.0, 3.0], _heading(math.pi / 2), 0.1)], [], -0.1),
    "inside_radius": ([("uav2", [20.0, 10.0, 0.0], _heading(0.3), math.nan)], [], 0.2),
    "obstacle_ahead": ([], [("trk1", [120.0, 0.0, 0.0], 30.0)], 0.0),
    "mixed": (
        [("uav2", [200.0, 40.0, 0.0], _heading(-2.8), math.nan), ("uav3", [-50.0, -300.0, 0.0], _heading(1.6), 0.05)],
        [("trk1", [90.0, -60.0, 0.0], 15.0)],
        0.3,
    ),
}


def _input(case: str, params: dict | None = None) -> FilterInput:
    nbs, obs, cmd = CASES[case]
    return FilterInput(
        position=[0.0, 0.0, 100.0],
        velocity=_heading(0.0),
        yaw=0.0,
        speed=V,
        turn_rate=0.02,
        omega_cmd=cmd,
        omega_max=W_MAX,
        neighbor_ids=[n[0] for n in nbs],
        neighbor_positions=[np.add(n[1], [0.0, 0.0, 100.0]) for n in nbs],
        neighbor_velocities=[n[2] for n in nbs],
        neighbor_turn_rates=[n[3] for n in nbs],
        obstacle_ids=[o[0] for o in obs],
        obstacle_positions=[np.add(o[1], [0.0, 0.0, 100.0]) for o in obs],
        obstacle_velocities=np.zeros((len(obs), 3)),
        obstacle_radii=[o[2] for o in obs],
        safety_radius=40.0,
        obstacle_clearance=10.0,
        params=params or {},
    )


@pytest.mark.parametrize("case", sorted(CASES))
def test_predictive_through_the_protocol_is_filter_turn_rate(case):
    params = {"horizon": 12.0, "margin": 10.0, "turn_delay": 0.5, "turn_tau": 1.0, "n_candidates": 11}
    config = PredictiveConfig(horizon=12.0, margin=10.0, delay=0.5, tau=1.0, n_candidates=11)
    for p, c in ((params, config), ({}, PredictiveConfig())):
        inp = _input(case, p)
        got = get_filter("predictive").filter(inp)
        k = len(inp.obstacle_ids)
        want, why = filter_turn_rate(
            inp.position, inp.velocity, 0.02, inp.omega_cmd, W_MAX,
            np.vstack([inp.neighbor_positions, inp.obstacle_positions]),
            np.vstack([inp.neighbor_velocities, inp.obstacle_velocities]),
            np.concatenate([inp.neighbor_turn_rates, np.zeros(k)]),
            np.concatenate([np.full(len(inp.neighbor_ids), 40.0), inp.obstacle_radii + 10.0]),
            c,
        )  # fmt: skip
        assert got.heading_rate == want and got.intervened is (why is not None) and got.record == why
        assert bool(got.reason) is got.intervened
        if why is not None:
            ids = inp.neighbor_ids + inp.obstacle_ids
            assert got.reason.startswith(f"{why.reason}: {ids[why.threat_index]} at ")
    assert get_filter("predictive").filter(_input("head_on")).intervened  # the cases do exercise it
    assert get_filter("predictive").filter(_input("obstacle_ahead")).intervened


@pytest.mark.parametrize("case", sorted(CASES))
def test_blend_through_the_protocol_is_filter_heading_rate(case):
    for p, kw in (({"lookahead": 12.0}, {"lookahead": 12.0}), ({}, {})):
        inp = _input(case, p)
        got = get_filter("blend").filter(inp)
        want, why = filter_heading_rate(
            inp.position, inp.velocity, 0.0, inp.omega_cmd, inp.neighbor_positions, inp.neighbor_velocities,
            40.0, W_MAX, **kw,
        )  # fmt: skip
        assert got.heading_rate == want and got.intervened is (why is not None) and got.record == why
        if why is not None:
            assert got.reason.startswith(f"{why.reason}: {inp.neighbor_ids[why.neighbor_index]} at ")
    assert get_filter("blend").filter(_input("inside_radius", {"lookahead": 8.0})).intervened
    assert get_filter("blend").filter(_input("head_on", {"lookahead": 12.0})).intervened  # the lookahead is used
    assert not get_filter("blend").filter(_input("head_on")).intervened
    assert not get_filter("blend").filter(_input("obstacle_ahead")).intervened  # it does not see obstacles


def test_filter_input_checks_shapes():
    with pytest.raises(ValueError, match=r"neighbor_positions must have shape \(1, 3\)"):
        FilterInput([0, 0, 0], [1, 0, 0], 0.0, 1.0, 0.0, 0.5, neighbor_ids=["a"], neighbor_positions=np.zeros((2, 3)))
    inp = FilterInput([0, 0, 0], [1, 0, 0], 0.0, 1.0, 0.0, 0.5, neighbor_ids=["a"], neighbor_positions=[1, 2, 3],
                      neighbor_velocities=[0, 0, 0])  # fmt: skip
    assert inp.neighbor_positions.shape == (1, 3) and math.isnan(inp.neighbor_turn_rates[0])
    assert not inp.neighbor_positions.flags.writeable
    with pytest.raises(TypeError):
        inp.params["x"] = 1  # type: ignore[index]


# ---- the agent, in process -------------------------------------------------------------------------


@pytest.fixture
def make_agent():
    import rclpy
    import rclpy.context
    from rclpy.parameter import Parameter

    from uav_level2_formation.nodes.obstacle_avoidance_agent import ObstacleAvoidanceAgent

    made = []

    def make(method: str):
        ctx = rclpy.context.Context()
        rclpy.init(args=[], context=ctx)
        made.append((None, ctx))
        node = ObstacleAvoidanceAgent(
            namespace="uav1",
            context=ctx,
            parameter_overrides=[Parameter("method", value=method), Parameter("use_sim_time", value=True)],
        )  # sim time without a clock: now = 0, so nothing is extrapolated
        made[-1] = (node, ctx)
        published: list = []
        node.pub.publish = published.append
        return node, published

    yield make
    for node, ctx in made:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _state():
    from uav_team_msgs.msg import VehicleState

    st = VehicleState(vehicle_id="uav1", yaw=0.0, airspeed=V, groundspeed=V)
    st.pose.position.z = 100.0
    st.pose.orientation.w = 1.0
    st.twist.linear.x = V
    return st


def _table(x: float, y: float, heading: float, turn_rate: float = math.nan):
    from uav_team_msgs.msg import Neighbor, NeighborTable

    nb = Neighbor(vehicle_id="uav2", turn_rate=turn_rate, age=0.0)
    nb.position.x, nb.position.y, nb.position.z = x, y, 100.0
    nb.velocity.x, nb.velocity.y = V * math.cos(heading), V * math.sin(heading)
    return NeighborTable(vehicle_id="uav1", neighbors=[nb])


def _command(rate: float):
    from uav_team_msgs.msg import GuidanceCommand

    return GuidanceCommand(vehicle_id="uav1", mode=GuidanceCommand.MODE_HEADING_RATE, heading_rate=rate, law="x")


def test_the_agent_flies_a_registered_toy_filter_and_counts_its_interventions(registry, make_agent):
    node, published = make_agent("toy")
    assert type(node.safety_filter) is ToyFilter
    node._on_state(_state())
    node._on_neighbor_table(_table(30.0, 5.0, math.pi))  # 30.4 m away, inside the 40 m radius
    cmd = _command(0.1)
    node._on_command(cmd)
    out = published[-1]
    assert out is not cmd and out.modified
    assert out.heading_rate == pytest.approx(-W_MAX)
    assert out.reason == "toy: uav2 within 40 m (30.4 m)"
    assert (out.law, out.vehicle_id, out.mode) == ("x", "uav1", cmd.mode)
    assert node.interventions == 1
    # far away: the command passes untouched and nothing is counted
    node._on_neighbor_table(_table(300.0, 0.0, math.pi))
    cmd = _command(0.1)
    node._on_command(cmd)
    assert published[-1] is cmd and not cmd.modified
    assert node.interventions == 1


def test_an_unregistered_method_is_refused_with_the_registered_names(registry, make_agent):
    with pytest.raises(ValueError, match="parameter 'method': expected one of predictive, blend, toy, got 'nope'"):
        make_agent("nope")


@pytest.mark.parametrize("method", ["predictive", "blend"])
def test_the_agent_publishes_what_the_registered_filters_compute(make_agent, method):
    from uav_level1_vehicle.convert import state_turn_rate

    node, published = make_agent(method)
    st = _state()
    node._on_state(st)
    node._on_neighbor_table(_table(200.0, 8.0, math.pi, turn_rate=0.03))  # head-on, reported turn rate
    cmd = _command(0.05)
    node._on_command(cmd)
    out = published[-1]
    own_p, own_v = np.array([0.0, 0.0, 100.0]), np.array([V, 0.0, 0.0])
    nb_p, nb_v = [[200.0, 8.0, 100.0]], [[-V, V * math.sin(math.pi), 0.0]]
    if method == "predictive":
        want, why = filter_turn_rate(
            own_p, own_v, state_turn_rate(st), 0.05, W_MAX, nb_p, nb_v, [0.03], [40.0], PredictiveConfig()
        )
    else:
        want, why = filter_heading_rate(own_p, own_v, 0.0, 0.05, nb_p, nb_v, 40.0, W_MAX, lookahead=8.0)
    assert why is not None, "the case must make the filter act"
    assert out.modified and out.heading_rate == want and out.reason.startswith(f"{why.reason}: uav2 at ")
    assert node.interventions == 1


def test_live_parameters_reach_the_filter(make_agent):
    from rclpy.parameter import Parameter

    node, _ = make_agent("blend")
    assert node.params["lookahead"] == 8.0 and node.params["safety_radius"] == 40.0
    assert all(r.successful for r in node.set_parameters([Parameter("lookahead", value=3.0)]))
    assert node.params["lookahead"] == 3.0 and node.lookahead == 3.0
    assert not node.set_parameters([Parameter("horizon", value=20.0)])[0].successful  # read-only stays so
    assert node.params["horizon"] == 15.0
