"""uav_team_common.executor: the callback ledger, guarded callbacks, fan-out, and Hosting on real nodes."""

from __future__ import annotations

import asyncio
import os
import time

import pytest

from uav_team_common.executor import (
    CallbackLedger,
    FanOut,
    Guarded,
    callback_name,
    share_groups,
    short_repr,
    takes_message_info,
)


class Shutdown(Exception):
    pass


def test_short_repr_bounds_and_survives_a_broken_repr():
    assert short_repr("x" * 1000, 50).endswith("...") and len(short_repr("x" * 1000, 50)) == 50
    assert "\n" not in short_repr("a\nb")

    class Msg:
        def __repr__(self):
            return "uav_team_msgs.msg.DetectionArray(header=std_msgs.msg.Header(frame_id='map'))"

    assert short_repr(Msg()) == "DetectionArray(header=Header(frame_id='map'))"

    class Bad:
        def __repr__(self):
            raise RuntimeError("no")

    assert "repr failed" in short_repr(Bad())


def test_ledger_logs_the_first_failure_of_each_callback_once_and_counts_all():
    t = [0.0]
    led = CallbackLedger(clock=lambda: t[0])
    led.add_agent("/uav2/sensing_agent")
    lines = []
    for i in range(5):
        t[0] = float(i)
        lines.append(led.record("/uav1/tracker", "_on_detections", ValueError(f"bad {i}"), ({"cov": 1e300},)))
    lines.append(led.record("/uav1/tracker", "_tick", KeyError("k"), ()))
    assert [x is not None for x in lines] == [True, False, False, False, False, True]
    assert "_on_detections" in lines[0] and "1e+300" in lines[0] and "ValueError" in lines[0]
    assert led.total("/uav1/tracker") == 6 and led.total("/uav2/sensing_agent") == 0
    st = {s.name: s for s in led.statuses()}
    assert st["/uav2/sensing_agent"].level == 0
    bad = st["/uav1/tracker"]
    assert bad.level == 1 and "6 callback error(s)" in bad.message and "_tick" in bad.message  # the latest
    vals = dict(bad.values)
    assert vals["errors in _on_detections"] == "5" and vals["errors in _tick"] == "1"


def test_guarded_contains_exceptions_returns_the_fallback_and_passes_shutdown_through():
    led = CallbackLedger()
    logged = []

    def boom(req, resp):
        raise ZeroDivisionError("x")

    g = Guarded(boom, "/a", "boom", led, logged.append, fallback=lambda a: a[1], passthrough=(Shutdown,))
    assert g("req", "RESP") == "RESP" and g("req", "RESP") == "RESP"
    assert len(logged) == 1 and led.total() == 2
    ok = Guarded(lambda x: x * 2, "/a", "ok", led, logged.append)
    assert ok(21) == 42

    def stop():
        raise Shutdown()

    with pytest.raises(Shutdown):
        Guarded(stop, "/a", "stop", led, logged.append, passthrough=(Shutdown,))()
    stopping = [False]
    late = Guarded(boom, "/a", "late", led, logged.append, stopping=lambda: stopping[0])
    late(1, 2)
    stopping[0] = True  # shutting down: a failure (e.g. publish on a dead context) is not contained
    with pytest.raises(ZeroDivisionError):
        late(1, 2)
    assert led.records[("/a", "late")].count == 1
    with pytest.raises(KeyboardInterrupt):  # not an Exception: never swallowed

        def ki():
            raise KeyboardInterrupt

        Guarded(ki, "/a", "ki", led, logged.append)()


def test_guarded_contains_exceptions_of_coroutine_callbacks():
    led = CallbackLedger()

    async def bad(x):
        raise RuntimeError("async")

    out = Guarded(bad, "/a", "bad", led, lambda s: None)(1)
    assert asyncio.run(out) is None and led.total() == 1


def test_fan_out_reaches_every_agent_even_when_one_fails():
    led = CallbackLedger()
    got = []

    def a(m):
        raise ValueError("a")

    f = FanOut([Guarded(a, "/uav1/x", "a", led, lambda s: None), Guarded(got.append, "/uav2/x", "b", led, print)])
    f(1)
    f(2)
    assert got == [1, 2] and led.total("/uav1/x") == 2
    assert callback_name(f.targets[0]) == "a"

    class Wrapper:  # e.g. validate.MessageGuard
        def __init__(self, deliver):
            self.deliver = deliver

        def __call__(self, m):
            return self.deliver(m)

    def _on_detections(m):
        pass

    assert callback_name(Guarded(Wrapper(_on_detections), "/a", "x", led, print)) == "_on_detections"


def test_share_groups_only_team_topics_with_equal_type_and_qos():
    subs = [
        ("/sim/ground_truth", "T", "q", 1),
        ("/sim/ground_truth", "T", "q", 2),
        ("/sim/ground_truth", "T", "other", 3),
        ("/uav1/state", "S", "q", 4),
        ("/uav1/state", "S", "q", 5),
        ("/team/plan", "P", "q", 6),
        ("/team/plan", "P", "q", 7),
        ("/team/plan", "P", "q", 8),
    ]
    assert sorted(share_groups(subs)) == [[1, 2], [6, 7, 8]]


# --- Hosting on real rclpy nodes (in process) ------------------------------------------------------------
@pytest.fixture
def ros():
    rclpy = pytest.importorskip("rclpy")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get("UAV_TEST_DOMAIN_ID", "0")))
    yield rclpy, ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("kind", ["single", "events"])
def test_hosting_contains_a_failing_subscription_and_reports_it(ros, kind):
    rclpy, ctx = ros
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64

    from uav_team_common.executor import Hosting, make_executor

    bad = rclpy.create_node("bad_agent", namespace="/uav1", context=ctx)
    good = rclpy.create_node("good_agent", namespace="/uav2", context=ctx)
    src = rclpy.create_node("source", context=ctx)
    got = []

    def poison(m):
        if m.data > 1e200:
            raise ValueError("covariance too large")

    bad.create_subscription(Float64, "/sim/ground_truth_test", poison, 10)
    good.create_subscription(Float64, "/sim/ground_truth_test", lambda m: got.append(m.data), 10)
    n_handlers = sum(len(list(n.waitables)) for n in (bad, good))
    hosting = Hosting([bad, good], period=0.2)
    assert hosting.shared == 1  # one reader of the team topic for both agents
    assert hosting.removed_handlers >= n_handlers - 0  # the default QoS-event handlers went
    assert all(not list(n.waitables) for n in (bad, good))
    diags = []
    src.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = src.create_publisher(Float64, "/sim/ground_truth_test", 10)
    ex = make_executor(kind, context=ctx)
    for n in (bad, good, src):
        ex.add_node(n)
    deadline = time.monotonic() + 10.0
    i = 0
    while time.monotonic() < deadline and not (len(got) >= 6 and any(_warn(d) for d in diags)):
        pub.publish(Float64(data=1e300 if i % 2 else 1.0))
        i += 1
        ex.spin_once(timeout_sec=0.05)
    assert len(got) >= 6, f"the healthy agent stopped receiving ({got})"
    assert 1e300 in got  # it got the message that the other agent failed on
    warn = next(d for d in diags if _warn(d))
    st = {s.name: s for s in warn.status}
    assert st["/uav2/good_agent"].level == b"\x00"
    assert st["/uav1/bad_agent"].level == b"\x01" and "ValueError" in st["/uav1/bad_agent"].message
    assert hosting.ledger.total("/uav1/bad_agent") >= 1
    ex.shutdown()
    for n in (bad, good, src):
        n.destroy_node()


def test_wrappers_keep_a_callbacks_wish_for_the_message_info():
    import functools

    from uav_team_common.validate import MessageGuard, Rejections

    def with_info(topic, msg, info):
        return info

    def plain(msg):
        return msg

    ledger = CallbackLedger()
    two = functools.partial(with_info, "/t")
    assert takes_message_info(two) and not takes_message_info(plain) and not takes_message_info(lambda m, i=None: 0)
    assert takes_message_info(Guarded(two, "a", "cb", ledger, print))
    assert not takes_message_info(Guarded(plain, "a", "cb", ledger, print))
    assert takes_message_info(MessageGuard(Guarded(two, "a", "cb", ledger, print), "/t", Rejections(None)))


def test_hosted_and_guarded_subscription_gets_source_time_and_sequence_number(ros):
    """The recorder's case: a raw subscription whose callback takes (data, info), behind the runtime's input
    guard and the hosting's containment, still gets rclpy's MessageInfo (it got the message only)."""
    rclpy, ctx = ros
    from std_msgs.msg import Float64

    from uav_team_common.executor import Hosting, make_executor
    from uav_team_common.validate import guard_node

    node = rclpy.create_node("recorder_like", namespace="/sim", context=ctx)
    src = rclpy.create_node("source_info", context=ctx)
    infos = []
    node.create_subscription(Float64, "/sim/info_test", lambda data, info: infos.append(info), 10, raw=True)
    node.create_subscription(Float64, "/sim/info_test2", lambda m, info: infos.append(info), 10)
    guard_node(node)
    Hosting([node], period=0.5)
    pub = src.create_publisher(Float64, "/sim/info_test", 10)
    pub2 = src.create_publisher(Float64, "/sim/info_test2", 10)
    ex = make_executor("single", context=ctx)
    for n in (node, src):
        ex.add_node(n)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and len(infos) < 6:
        pub.publish(Float64(data=1.0))
        pub2.publish(Float64(data=2.0))
        ex.spin_once(timeout_sec=0.05)
    assert len(infos) >= 6 and all(isinstance(i, dict) for i in infos), infos[:3]
    assert all(i["source_timestamp"] > 0 and i["publication_sequence_number"] >= 1 for i in infos), infos[:3]
    ex.shutdown()
    for n in (node, src):
        n.destroy_node()


def _warn(d) -> bool:
    return any(s.level == b"\x01" for s in d.status)


def test_runtime_node_defaults_drop_only_the_type_description_service(monkeypatch):
    rclpy = pytest.importorskip("rclpy")
    from uav_team_common import runtime

    monkeypatch.setenv("UAV_EXECUTOR", "bogus")
    with pytest.raises(runtime.AgentConfigError):
        runtime.executor_kind()
    monkeypatch.setenv("UAV_EXECUTOR", "events")
    assert runtime.executor_kind() == "events"
    ctx = rclpy.Context()
    # the user's arguments after the defaults: a stack's own options stay outside --ros-args
    args = ["prog", *runtime.NODE_DEFAULTS, "--vehicles", "uav1", "--ros-args", "-p", "x:=1"]
    rclpy.init(args=args, context=ctx, domain_id=int(os.environ.get("UAV_TEST_DOMAIN_ID", "0")))
    try:
        assert rclpy.utilities.remove_ros_args(args)[1:] == ["--vehicles", "uav1"]
        node = rclpy.create_node("defaults_probe", context=ctx, automatically_declare_parameters_from_overrides=True)
        names = {s.srv_name.rsplit("/", 1)[-1] for s in node.services}
        assert "get_type_description" not in names
        assert {"get_parameters", "set_parameters", "list_parameters", "describe_parameters"} <= names
        assert node.get_parameter("x").value == 1
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
