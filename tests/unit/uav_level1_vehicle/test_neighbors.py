"""Communication core: ages, link quality, latency and expiry of neighbours."""

import math

import pytest

from uav_level1_vehicle.core.neighbors import NeighborTracker, Report


def rep(sender, seq, t, latency=0.05, pos=(1.0, 2.0, 3.0)):
    return Report(sender, seq, t, t + latency, pos, (0.0, 0.0, 0.0), 0.0)


def test_link_quality_counts_the_broadcasts_that_arrived():
    tr = NeighborTracker("uav1", expiry=5.0, window=100)
    for seq in range(1, 101):
        if seq % 4 != 0:  # every 4th lost
            tr.receive(rep("uav2", seq, seq * 0.1))
    (e,) = tr.table(now=10.0)
    assert e.vehicle_id == "uav2" and e.link_quality == pytest.approx(75 / 99, rel=1e-9)
    assert e.latency == pytest.approx(0.05) and e.age == pytest.approx(10.0 - 9.9)


def test_stale_neighbours_expire_and_own_or_invalid_reports_are_ignored():
    tr = NeighborTracker("uav1", expiry=1.0)
    assert not tr.receive(rep("uav1", 1, 0.0))
    assert not tr.receive(rep("uav3", 1, 0.0, pos=(math.nan, 0.0, 0.0)))
    assert tr.rejected == 2
    tr.receive(rep("uav2", 1, 0.0))
    assert [e.vehicle_id for e in tr.table(0.5)] == ["uav2"]
    assert tr.table(1.5) == []


def test_old_and_duplicate_reports_do_not_replace_the_newest():
    tr = NeighborTracker("uav1")
    tr.receive(rep("uav2", 5, 1.0, pos=(5.0, 0.0, 0.0)))
    assert not tr.receive(rep("uav2", 4, 0.9, pos=(4.0, 0.0, 0.0)))
    (e,) = tr.table(1.0)
    assert e.position == (5.0, 0.0, 0.0)


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="expiry"):
        NeighborTracker("uav1", expiry=0.0)
