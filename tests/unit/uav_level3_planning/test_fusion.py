"""Knowledge fusion core: bearings of several vehicles -> one target track."""

import math

import numpy as np
import pytest

from uav_level3_planning.core.fusion import BearingPool, BearingReport

SIGMA = math.radians(1.0)


def report(vid, obs, target=(0.0, 0.0), t=10.0, sigma=SIGMA):
    b = math.atan2(target[1] - obs[1], target[0] - obs[0])
    return BearingReport(vid, "t1", t, obs, b, sigma)


def test_two_vehicles_triangulate_the_target_and_stale_reports_are_dropped():
    pool = BearingPool(window=1.5)
    pool.add(report("uav1", (-300.0, 0.0)))
    pool.add(report("uav2", (0.0, 400.0)))
    tracks, skipped = pool.fuse(now=10.5)
    (tr,) = tracks
    assert tr.position == pytest.approx([0.0, 0.0], abs=1e-6) and tr.sources == ("uav1", "uav2")
    assert np.all(np.linalg.eigvalsh(tr.covariance) > 0)
    tracks, skipped = pool.fuse(now=20.0)
    assert tracks == [] and skipped == {}


def test_one_observer_or_parallel_lines_are_skipped_with_the_reason():
    pool = BearingPool()
    pool.add(report("uav1", (-300.0, 0.0)))
    assert pool.fuse(10.0)[1] == {"t1": "1 observer(s), need 2"}
    pool.add(report("uav2", (-600.0, 0.0)))  # same line of sight
    tracks, skipped = pool.fuse(10.0)
    assert tracks == [] and "t1" in skipped


def test_bad_reports_and_configuration_are_refused():
    with pytest.raises(ValueError, match="non-finite"):
        BearingPool().add(BearingReport("uav1", "t1", 0.0, (math.nan, 0.0), 0.0, 0.01))
    with pytest.raises(ValueError, match="min_observers"):
        BearingPool(min_observers=1)
