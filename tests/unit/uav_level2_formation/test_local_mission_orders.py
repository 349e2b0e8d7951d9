"""local_mission_planning_agent's order hand-shake with vehicle control, in process with a fake service.

The race seen on the mixed SITL mission at load 15: the copter stood at its survey's first waypoint, so
the next waypoint's goto was given while the first goto's call was still unanswered; the first answer
was then taken as acknowledging the second order, which was never sent, and the copter hovered at the
first waypoint for the rest of the mission. Every answer now acknowledges only its own order.
"""

from __future__ import annotations

import pytest
from rclpy.task import Future

ROUTE = ((0.0, -150.0, 40.0), (-60.0, -330.0, 40.0), (60.0, -330.0, 40.0))


class FakeClient:
    """vehicle_control/command whose answers the test gives, one future per call."""

    def __init__(self) -> None:
        self.calls: list[tuple[object, Future]] = []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, req) -> Future:
        fut = Future()
        self.calls.append((req, fut))
        return fut


def _answer(fut: Future, accepted: bool = True) -> None:
    from uav_team_msgs.srv import VehicleCommand

    fut.set_result(VehicleCommand.Response(accepted=accepted, message="ok" if accepted else "no"))


@pytest.fixture
def agent():
    import rclpy
    import rclpy.context

    from uav_level2_formation.nodes import local_mission_planning_agent as lmpa

    ctx = rclpy.context.Context()
    rclpy.init(args=[], context=ctx)
    node = None
    try:
        node = lmpa.LocalMissionPlanningAgent(namespace="uav3", context=ctx)  # its own context
        node.cli = FakeClient()
        yield node, lmpa
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _assign(node) -> None:
    from geometry_msgs.msg import Point

    from uav_team_msgs.msg import Task, TaskAssignment

    t = Task(task_id="survey_s", type="survey_area", altitude=40.0, speed=8.0)
    t.route = [Point(x=x, y=y, z=z) for x, y, z in ROUTE]
    node._on_assignment(TaskAssignment(plan_id="p", vehicle_id="uav3", tasks=[t]))


def _state(node, x: float, y: float) -> None:
    from uav_team_msgs.msg import VehicleState

    m = VehicleState()
    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, 40.0
    node._on_state(m)


def test_an_order_given_while_the_previous_is_unanswered_is_sent_when_that_answer_comes(agent):
    node, _ = agent
    _assign(node)
    node._step()  # no position yet: goto the first waypoint
    assert len(node.cli.calls) == 1 and node.cli.calls[0][0].position.x == 0.0
    _state(node, 0.0, -150.0)  # at the first waypoint: the next one is ordered at once
    node._step()
    assert len(node.cli.calls) == 1, "a second call while the first is in flight"
    _answer(node.cli.calls[0][1])  # the first goto's answer
    assert not node.order_acked, "the answer to the first goto acknowledged the second"
    assert len(node.cli.calls) == 2, "the second goto was not sent when the first was answered"
    req = node.cli.calls[1][0]
    assert (req.position.x, req.position.y) == ROUTE[1][:2]
    _answer(node.cli.calls[1][1])
    assert node.order_acked
    node._send_order()  # acknowledged: nothing more
    assert len(node.cli.calls) == 2


def test_a_refused_order_is_retried_and_an_unanswered_call_is_given_up(agent, monkeypatch):
    node, lmpa = agent
    _assign(node)
    node._step()
    _answer(node.cli.calls[0][1], accepted=False)
    assert not node.order_acked
    node._send_order()  # the retry timer's call
    assert len(node.cli.calls) == 2
    node._send_order()  # in flight: not sent twice
    assert len(node.cli.calls) == 2
    monkeypatch.setattr(lmpa, "ACK_TIMEOUT", -1.0)  # as if ACK_TIMEOUT s passed without an answer
    node._send_order()
    assert len(node.cli.calls) == 3
    _answer(node.cli.calls[2][1])
    assert node.order_acked
    _answer(node.cli.calls[1][1])  # the late answer to the same order: harmless
    assert node.order_acked and len(node.cli.calls) == 3
