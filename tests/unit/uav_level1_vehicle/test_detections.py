"""Sensing core: the detector's range, misses, false alarms and noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.detections import CLASS_UNKNOWN, DetectorModel, WorldObjects, detect

OWN = np.array([10.0, -20.0, 100.0])


def world() -> WorldObjects:
    pos = OWN + np.array([[100.0, 0.0, 0.0], [0.0, 140.0, 0.0], [0.0, 0.0, -149.0], [160.0, 0.0, 0.0], [90, 90, 0]])
    return WorldObjects(
        ("uav2", "t1", "o1", "far", "uav3"),
        np.array([3, 1, 2, 3, 3]),
        pos,
        np.tile([5.0, 0.0, 0.0], (5, 1)),
        np.array([0.0, 0.0, 12.0, 0.0, 0.0]),
    )


def test_everything_within_range_and_nothing_beyond_is_detected_with_exact_geometry():
    d = detect(OWN, 0.0, OWN, world(), DetectorModel(150.0, 0.0, 0.0, 0.0, 0.0), np.random.default_rng(0))
    assert d.ids == ("uav2", "t1", "o1", "uav3")  # "far" at 160 m is out; o1 149 m below is in (3-D range)
    assert list(d.classes) == [3, 1, 2, 3] and list(d.radii) == [0.0, 0.0, 12.0, 0.0]
    assert d.ranges == pytest.approx([100.0, 140.0, 149.0, math.hypot(90.0, 90.0)])
    assert d.bearings[:2] == pytest.approx([0.0, math.pi / 2]) and d.bearings[3] == pytest.approx(math.pi / 4)
    assert d.positions == pytest.approx(world().positions[[0, 1, 2, 4]])
    assert not d.false_alarm.any() and d.position_variance == 0.0
    heading_north = detect(
        OWN, math.pi / 2, OWN, world(), DetectorModel(150.0, 0.0, 0.0, 0.0, 0.0), np.random.default_rng(0)
    )
    assert heading_north.bearings[0] == pytest.approx(3 * math.pi / 2)  # east is to the right


def test_misses_false_alarms_and_noise_have_the_configured_statistics():
    model = DetectorModel(
        150.0, miss_probability=0.25, false_alarm_probability=0.1, position_sigma=2.0, velocity_sigma=0.5
    )
    rng = np.random.default_rng(1)
    est = OWN + np.array([3.0, -4.0, 0.0])  # the own estimate is off by (3, -4, 0)
    w = world()
    seen, fa, rel_err, vel_err, n = 0, [], [], [], 4000
    for _ in range(n):
        d = detect(OWN, 0.3, est, w, model, rng)
        real = ~d.false_alarm
        seen += int(np.sum(np.array(d.ids)[real] == "uav2"))
        for k in np.flatnonzero(real):
            i = w.ids.index(d.ids[k])
            rel_err.append(d.positions[k] - est - (w.positions[i] - OWN))
            vel_err.append(d.velocities[k] - w.velocities[i])
        for k in np.flatnonzero(d.false_alarm):
            fa.append(d.positions[k] - est)
            assert d.classes[k] == CLASS_UNKNOWN and d.ids[k] == "" and np.all(np.isnan(d.velocities[k]))
    assert seen / n == pytest.approx(0.75, abs=0.025)  # 3.6 sigma of the binomial
    assert len(fa) / n == pytest.approx(0.1, abs=0.015)
    fa = np.array(fa)
    assert np.all(np.linalg.norm(fa, axis=1) <= 150.0)
    # Uniform in the sphere: the fraction inside half the radius is 1/8.
    assert np.mean(np.linalg.norm(fa, axis=1) < 75.0) == pytest.approx(0.125, abs=0.04)
    assert np.std(rel_err, axis=0) == pytest.approx([2.0] * 3, rel=0.05)
    assert np.mean(rel_err, axis=0) == pytest.approx([0.0] * 3, abs=0.1)  # relative geometry is unbiased
    assert np.std(vel_err, axis=0) == pytest.approx([0.5] * 3, rel=0.05)


def test_seeded_scans_are_reproducible():
    model = DetectorModel(150.0, 0.3, 0.5, 1.0, 0.3)
    a = [detect(OWN, 0.0, OWN, world(), model, np.random.default_rng(9)) for _ in range(2)]
    assert a[0].ids == a[1].ids and np.array_equal(a[0].positions, a[1].positions)


@pytest.mark.parametrize(
    ("model", "message"),
    [
        (DetectorModel(miss_probability=1.5), "miss_probability"),
        (DetectorModel(false_alarm_probability=-0.1), "false_alarm_probability"),
        (DetectorModel(max_range=math.inf, false_alarm_probability=0.1), "finite max_range"),
        (DetectorModel(position_sigma=-1.0), "position_sigma"),
    ],
)
def test_a_bad_model_is_refused(model, message):
    with pytest.raises(ValueError, match=message):
        model.validate()
