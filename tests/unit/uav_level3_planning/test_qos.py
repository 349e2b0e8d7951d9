"""QoS assessment: per-link figures, partitions, isolated vehicles, stale states, mission quality."""

import math

import pytest

from uav_level3_planning.core.qos import Observed, QosConfig, assess, components


def _full(vs, q=1.0, lat=0.05, age=0.1):
    return [Observed(a, b, age, q, lat) for a in vs for b in vs if a != b]


def test_a_healthy_team_has_quality_one_and_no_alert():
    vs = ["uav1", "uav2", "uav3"]
    a = assess(vs, _full(vs), {v: 0.1 for v in vs})
    assert a.mission_quality == pytest.approx(1.0) and a.alerts == () and a.components == (tuple(vs),)
    assert all(lk.connected and lk.rate == pytest.approx(10.0) for lk in a.links) and len(a.links) == 6


def test_loss_latency_partition_isolation_and_stale_state_are_alerted():
    vs = ["uav1", "uav2", "uav3", "uav4"]
    obs = [o for o in _full(["uav1", "uav2"], q=0.6, lat=0.8)] + [Observed("uav3", "uav4", 0.1, 1.0, 0.05)]
    obs.append(Observed("uav4", "uav3", 5.0, 1.0, 0.05))  # stale: that direction is down, the link is still up
    a = assess(vs, obs, {"uav1": 0.1, "uav2": 0.1, "uav3": 3.2}, QosConfig(max_loss=0.3, max_latency=0.5))
    text = "\n".join(a.alerts)
    assert "link uav1->uav2: loss 40% above 30%" in text and "latency 800 ms" in text
    assert "team partitioned: uav1,uav2 | uav3,uav4" in text
    assert "uav3: state estimate 3.2 s old" in text and "uav4: no state estimate yet" in text
    # 2 reachable pairs of 6, mean loss of the up links (0.4, 0.4, 0.0) = 0.267
    assert a.mission_quality == pytest.approx(2 / 6 * (1 - 0.8 / 3))
    down = next(lk for lk in a.links if (lk.from_id, lk.to_id) == ("uav4", "uav3"))
    assert not down.connected and down.loss_rate == 1.0 and down.rate == 0.0


def test_isolated_vehicle_and_components():
    assert components(["a", "b", "c"], [("a", "b")]) == [("a", "b"), ("c",)]
    a = assess(["a", "b", "c"], _full(["a", "b"]), {"a": 0, "b": 0, "c": 0})
    assert any("c is isolated" in x for x in a.alerts)
    assert math.isnan(next(lk.latency_mean for lk in a.links if lk.from_id == "c"))
    with pytest.raises(ValueError, match="max_loss"):
        QosConfig(max_loss=0.0).validate()
