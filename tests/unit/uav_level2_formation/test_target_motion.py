"""The bearing law's target velocity from the local situation's target track (issue 13, deliverable 2).

Core (situation/target_motion.py): the track seen in the target bearing is chosen; stale, uncertain,
implausibly fast, wrong-class and off-bearing tracks are refused. Node (formation_control_agent, in
process with its own context, fed through its callbacks): with `target_velocity_from_track` the law's
input carries the track's velocity and the law flies in the target's frame; without it, neither.
"""

from __future__ import annotations

import math

import pytest

from uav_level2_formation.situation.target_motion import TargetMotionConfig, TrackView, target_velocity


def _track(x=100.0, y=0.0, vx=1.0, vy=2.0, var=0.1, age=0.2, cls=1) -> TrackView:
    return TrackView(cls, x, y, vx, vy, var, var, age)


def test_the_track_in_the_target_bearing_is_chosen_and_implausible_ones_refused():
    own, yaw = (0.0, 0.0), math.pi / 2  # heading north; the target east of us is at bearing -90 deg
    b = -math.pi / 2
    assert target_velocity([_track()], own, yaw, b) == (1.0, 2.0)
    # the one nearer the bearing wins; another target 30 deg off is not this one
    off = _track(x=100 * math.cos(math.radians(30)), y=100 * math.sin(math.radians(30)), vx=9.0)
    assert target_velocity([off, _track()], own, yaw, b) == (1.0, 2.0)
    assert target_velocity([off], own, yaw, b) is None
    # refused: stale, uncertain, too fast, not a target, non-finite, negative variance, no bearing
    assert target_velocity([_track(age=3.0)], own, yaw, b) is None
    assert target_velocity([_track(var=9.0)], own, yaw, b) is None
    assert target_velocity([_track(vx=40.0)], own, yaw, b) is None
    assert target_velocity([_track(cls=2)], own, yaw, b) is None
    assert target_velocity([_track(vx=math.nan)], own, yaw, b) is None
    assert target_velocity([_track(var=-1.0)], own, yaw, b) is None
    assert target_velocity([_track()], own, yaw, None) is None
    # the limits are the configuration's
    assert target_velocity([_track(age=3.0)], own, yaw, b, TargetMotionConfig(max_age=5.0)) == (1.0, 2.0)


@pytest.fixture
def make_agent():
    import rclpy
    import rclpy.context
    from rclpy.parameter import Parameter

    from uav_level2_formation.nodes.formation_control_agent import FormationControlAgent

    made = []

    def make(use: bool):
        ctx = rclpy.context.Context()
        rclpy.init(args=[], context=ctx)
        node = FormationControlAgent(
            namespace="uav1",
            context=ctx,
            parameter_overrides=[Parameter("target_velocity_from_track", value=use)],
        )
        made.append((node, ctx))
        return node

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _feed(node, now: float) -> None:
    from builtin_interfaces.msg import Time

    from uav_team_msgs.msg import Bearing, BearingArray, FormationSpec, LocalSituation, ObstacleTrack, VehicleState

    stamp = Time(sec=int(now), nanosec=int((now % 1) * 1e9))
    st = VehicleState(vehicle_id="uav1", yaw=math.pi / 2, airspeed=15.0, groundspeed=15.0)
    st.header.stamp = stamp
    st.pose.position.z = 100.0
    st.pose.orientation.w = 1.0
    st.twist.linear.y = 15.0
    node._on_state(st)
    spec = FormationSpec(
        law=FormationSpec.LAW_BEARING_CIRCULAR, formation_id="f", members=["uav1"], target_id="t1",
        has_center=True, gain_names=["k", "rho", "omega_max"], gain_values=[0.2, 2.0, 0.5], altitude=100.0,
        airspeed=15.0,
    )  # fmt: skip
    node._on_spec(spec)
    ba = BearingArray()
    ba.header.stamp = stamp
    ba.bearings = [Bearing(source_type=Bearing.SOURCE_TARGET, source_id="t1", bearing=-math.pi / 2)]
    node._on_bearings(ba)
    sit = LocalSituation(vehicle_id="uav1")
    sit.header.stamp = stamp
    tr = ObstacleTrack(track_id="trk3", object_class=1, age=0.1)
    tr.position.x, tr.velocity.x, tr.velocity.y = 100.0, 1.5, -2.5
    tr.covariance[10] = tr.covariance[15] = 0.2
    sit.tracks = [tr]
    node._on_situation(sit)


@pytest.mark.parametrize("use", [True, False])
def test_formation_agent_gives_the_law_the_target_tracks_velocity(make_agent, use):
    node = make_agent(use)
    _feed(node, 10.0)
    got = node._inputs(10.0)
    assert not isinstance(got, str), got
    inp, params = got
    assert inp.target_velocity == ((1.5, -2.5) if use else None)
    out = node.active.law.compute(inp, params)
    assert out.diagnostics["target_velocity_used"] is use
