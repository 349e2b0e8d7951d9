"""params.declare / on_set: read-only unless live; live ones applied, logged, or refused with the reason."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")


@pytest.fixture
def node():
    from rclpy.context import Context
    from rclpy.node import Node

    ctx = Context()
    rclpy.init(context=ctx, args=["--ros-args", "-p", "rate:=4"])
    n = Node("param_probe", context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _params():
    from uav_team_common.params import Param

    return (
        Param("rate", 10.0, "Loop rate", "Hz", 0.1, 100.0),
        Param("gain", 0.5, "A gain", "", 0.0, 5.0),
        Param("name", "x", "A fixed name"),
    )


def _set(node, **values):
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter(k, value=v) for k, v in values.items()])


def test_read_only_by_default_and_rclpy_refuses_a_set_with_the_reason(node):
    from uav_team_common.params import declare

    p = declare(node, _params())
    assert p["rate"] == 4.0  # `-p rate:=4` arrives as an integer and is converted before the lock
    res = _set(node, rate=5.0, name="y")
    assert not res[0].successful and "read-only" in res[0].reason
    assert not res[1].successful and "read-only" in res[1].reason
    assert node.get_parameter("rate").value == 4.0
    d = node.describe_parameter("rate")
    assert d.read_only and "start-up" in d.additional_constraints


def test_a_live_parameter_is_applied_and_logged_and_a_bad_one_refused(node):
    from uav_team_common.params import declare, on_set

    seen = {}

    def apply_gain(v):
        if v > 2.0:
            raise ValueError("no more than 2 while flying")
        seen["gain"] = v

    declare(node, _params(), live=("rate", "gain"))
    on_set(node, _params(), {"rate": lambda v: seen.__setitem__("rate", v), "gain": apply_gain})
    assert all(r.successful for r in _set(node, rate=20.0, gain=1.5))
    assert seen == {"rate": 20.0, "gain": 1.5}
    assert node.get_parameter("rate").value == 20.0
    res = _set(node, gain=3.0)  # the handler refuses: the value stays
    assert not res[0].successful and "no more than 2" in res[0].reason
    assert node.get_parameter("gain").value == 1.5 and seen["gain"] == 1.5
    res = _set(node, rate=500.0)  # out of range: rclpy's own descriptor refuses
    assert not res[0].successful
    assert not _set(node, name="z")[0].successful  # not live


def test_atomic_request_rolls_back_when_one_change_is_refused(node):
    from rclpy.parameter import Parameter

    from uav_team_common.params import declare, on_set

    seen = {}

    def apply_gain(v):
        if v > 2.0:
            raise ValueError("too high")
        seen["gain"] = v

    declare(node, _params(), live=("rate", "gain"))
    on_set(node, _params(), {"rate": lambda v: seen.__setitem__("rate", v), "gain": apply_gain})
    res = node.set_parameters_atomically([Parameter("rate", value=30.0), Parameter("gain", value=4.0)])
    assert not res.successful
    assert seen["rate"] == 4.0  # rolled back to the value before the request
    assert node.get_parameter("rate").value == 4.0


def test_a_live_parameter_without_a_handler_is_a_programming_error(node):
    from uav_team_common.params import declare, on_set

    declare(node, _params(), live=("rate", "gain"))
    with pytest.raises(RuntimeError, match="without a handler"):
        on_set(node, _params(), {"rate": lambda v: None})
    with pytest.raises(ValueError, match="not declared"):
        declare(node, (), live=("nope",))
