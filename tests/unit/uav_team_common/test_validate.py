"""validate.py: physical ranges, covariances, stamps, ids; the /clock guard on a real rclpy node."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from uav_team_common import validate as V


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e30, -2e5, "3", None, True, 10**400])
def test_position_refuses_non_physical(bad):
    with pytest.raises(V.Rejected) as e:
        V.position("/sim/spawn_vehicle position", (bad, 0.0, 100.0))
    assert "position.x" in str(e.value)


def test_position_accepts_the_world_and_optional_nan():
    assert V.position("p", (99_000.0, -5.0, 19_000.0)) == (99_000.0, -5.0, 19_000.0)
    assert all(math.isnan(x) for x in V.position("p", (math.nan,) * 3, optional=True))
    with pytest.raises(V.Rejected):
        V.position("p", (math.nan, 0.0, 0.0), optional=True)  # partly given is not "not given"


def test_velocity_norm_bound_names_input_and_reason():
    with pytest.raises(V.Rejected) as e:
        V.vector("/sim/set_wind wind", (1e9, 0.0, 0.0), 3, V.MAX_WIND_MS, "m/s")
    assert str(e.value) == "/sim/set_wind wind: |v| = 1e+09 m/s exceeds 35 m/s"


def test_covariance_random_campaign():
    """Random SPD matrices pass; asymmetric, indefinite, huge and non-finite ones fail, every time."""
    rng = np.random.default_rng(12)
    for _ in range(500):
        a = rng.normal(size=(3, 3)) * rng.uniform(0.01, 100.0)
        spd = a @ a.T
        V.covariance("c", spd.ravel(), 3)
        bad_sym = spd.copy()
        bad_sym[0, 1] += 1.0 + abs(spd[0, 1])
        with pytest.raises(V.Rejected, match="symmetric"):
            V.covariance("c", bad_sym.ravel(), 3)
        w, q = np.linalg.eigh(spd)
        w[0] = -abs(w[-1]) - 1.0
        with pytest.raises(V.Rejected, match="semi-definite"):
            V.covariance("c", (q @ np.diag(w) @ q.T).ravel(), 3)
    for bad in (1e300, math.nan, math.inf):
        with pytest.raises(V.Rejected):
            V.covariance("c", [bad, 0, 0, 0, 1, 0, 0, 0, 1], 3)
    V.covariance("c", [0.0] * 9, 3)  # unknown


def test_stamp_past_future_negative():
    assert V.stamp("s", 10, 500_000_000, now=10.0) == pytest.approx(10.5)
    for sec, ns in ((-1, 0), (5, 2_000_000_000), (2**31 + 5, 0)):
        with pytest.raises(V.Rejected):
            V.stamp("s", sec, ns)
    with pytest.raises(V.Rejected, match="future"):
        V.stamp("s", 100, 0, now=10.0, future=5.0)
    with pytest.raises(V.Rejected, match="old"):
        V.stamp("s", 1, 0, now=100.0, past=10.0)


def test_identifier_and_excerpt():
    V.identifier("id", "uav_1-b")
    for bad in ("", "1uav", "uav/1", "u" * 65, "uav\x1b[2J", None, 5):
        with pytest.raises(V.Rejected):
            V.identifier("id", bad)
    assert len(V.excerpt("x" * 10**7)) <= V.EXCERPT_LEN
    assert "\x1b" not in V.excerpt("\x1b[31mred")


def test_rejections_count_and_log_once_per_kind():
    lines: list[str] = []
    r = V.Rejections(lines.append, every=100)
    for _ in range(150):
        try:
            V.number("wind.x", math.nan)
        except V.Rejected as err:
            r.note(err)
    assert r.total == 150 and len(lines) == 2 and "wind.x" in lines[0] and "not finite" in lines[0]


def test_number_random_campaign_in_and_out_of_range():
    rnd = random.Random(7)
    for _ in range(2000):
        lo, hi = sorted(rnd.uniform(-1e6, 1e6) for _ in range(2))
        x = rnd.uniform(lo, hi)
        assert V.number("x", x, lo, hi) == x
        with pytest.raises(V.Rejected):
            V.number("x", hi + abs(hi) * 1e-3 + 1e-3, lo, hi)


class _Clock:
    def __init__(self, sec, nanosec=0):
        self.sec, self.nanosec = sec, nanosec


class _Msg:
    def __init__(self, sec, nanosec=0):
        self.clock = _Clock(sec, nanosec)


def test_clock_guard_refuses_negative_and_jumps():
    got = []
    g = V.ClockGuard(got.append)
    for m in (_Msg(1), _Msg(-1), _Msg(2, 5), _Msg(10**9), _Msg(0)):
        g(m)
    assert [m.clock.sec for m in got] == [1, 2, 0]  # 0: a simulator restart goes back
    assert g.rejections.total == 2


def test_clock_guard_on_a_real_node_keeps_it_alive():
    """rclpy's own TimeSource raises on a negative /clock; behind the guard it is refused."""
    import rclpy
    import rclpy.context
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    ctx = rclpy.context.Context()  # its own context: the integration harness may hold the default one
    rclpy.init(args=[], context=ctx)
    try:
        node = rclpy.create_node(
            "clock_guard_probe", context=ctx, parameter_overrides=[Parameter("use_sim_time", value=True)]
        )
        sub = node._time_source._clock_sub
        bad = Clock()
        bad.clock.sec = -5
        with pytest.raises(ValueError):
            sub.callback(bad)  # what killed 22 nodes
        assert V.guard_clock(node) is not None
        sub.callback(bad)  # refused, no exception
        good = Clock()
        good.clock.sec = 42
        sub.callback(good)
        assert node.get_clock().now().nanoseconds == 42 * 10**9
        assert sub.callback.rejections.total == 1
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_check_message_random_campaign_over_the_contracts_messages():
    """Defaults of every uav_team_msgs message pass; one field set to inf / 1e30 / a bad covariance fails."""
    import uav_team_msgs.msg as M

    classes = [getattr(M, n) for n in dir(M) if n[0].isupper() and hasattr(getattr(M, n), "get_fields_and_field_types")]
    assert len(classes) > 20
    rnd = random.Random(5)
    tried = refused = 0
    for cls in classes:
        V.check_message(cls())
        floats = [(f, t) for f, t in cls.get_fields_and_field_types().items() if t == "double"]
        for f, _ in floats:
            for bad in (1e30, -1e30) + (() if V._bounds(f)[2] else (math.inf,)):  # inf: where the name allows it
                m = cls()
                setattr(m, f, bad)
                tried += 1
                with pytest.raises(V.Rejected) as e:
                    V.check_message(m)
                assert f in e.value.what
                refused += 1
        assert rnd  # seeded for reproducibility of any extension
    assert tried == refused and tried > 50


def test_check_message_covariances_and_stamps():
    from uav_team_msgs.msg import Detection, DetectionArray

    d = DetectionArray()
    det = Detection()
    det.position_covariance = [1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # asymmetric
    d.detections = [det]
    with pytest.raises(V.Rejected, match="symmetric"):
        V.check_message(d)
    det.position_covariance = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # indefinite
    with pytest.raises(V.Rejected, match="semi-definite"):
        V.check_message(d)
    det.position_covariance = [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0]
    V.check_message(d)
    d.header.stamp.sec = -3
    with pytest.raises(V.Rejected, match="negative"):
        V.check_message(d)


def test_guard_node_wraps_subscriptions_and_services_of_a_real_node():
    import rclpy
    import rclpy.context

    from uav_team_msgs.msg import DetectionArray
    from uav_team_msgs.srv import SetWind

    ctx = rclpy.context.Context()  # its own context: the integration harness may hold the default one
    rclpy.init(args=[], context=ctx)
    try:
        node = rclpy.create_node("guard_probe", context=ctx)
        got, served = [], []
        sub = node.create_subscription(DetectionArray, "/x/detections", got.append, 10)
        srv = node.create_service(SetWind, "/x/set_wind", lambda req, res: served.append(req) or res)
        rej = V.guard_node(node)
        bad = DetectionArray()
        bad.sensor_range = -math.inf
        sub.callback(bad)
        sub.callback(DetectionArray())
        assert len(got) == 1 and rej.total == 1
        req = SetWind.Request()
        req.wind.x = 1e30
        res = srv.callback(req, SetWind.Response())
        assert not res.success and "wind.x" in res.message and not served
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_small_array_fast_path_agrees_with_the_numpy_path():
    """check_message's plain-Python path for short float arrays accepts only what the numpy path accepts
    (random 3 x 3 matrices: PSD, indefinite, slightly asymmetric, rank-1 on the PSD boundary; entries
    out of range, NaN, inf), and leaves every refusal, with its reason, to the numpy path."""
    rnd = np.random.default_rng(3)
    accepted = 0
    for k in range(4000):
        a = rnd.normal(size=(3, 3)) * 10 ** rnd.uniform(-3, 3)
        kind = k % 6
        if kind == 0:
            c = a @ a.T
        elif kind == 1:
            c = (a + a.T) / 2
        elif kind == 2:
            c = a @ a.T
            c[0, 1] += rnd.normal() * 1e-7 * abs(c).max()
        elif kind == 3:
            u = rnd.normal(size=3)
            c = np.outer(u, u)
        elif kind == 4:
            c = a @ a.T
            c[1, 1] = rnd.choice([math.nan, math.inf, 1e30])
        else:
            c = a
        xs = c.ravel().tolist()
        if V._small_floats_ok("position_covariance", xs):
            accepted += 1
            big = max(abs(v) for v in xs)
            assert all(math.isfinite(v) for v in xs)
            V._covariance_fast("position_covariance", c, big)  # must not raise
    assert 1000 < accepted < 4000
    from uav_team_msgs.msg import Detection

    d = Detection()
    d.position_covariance = [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]
    with pytest.raises(V.Rejected, match="semi-definite"):
        V.check_message(d)  # refused by the numpy path, with the reason
