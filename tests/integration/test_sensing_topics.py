"""sensing_agent on its topics: bearing noise and period as configured (issue 4), GPS loss -> dead reckoning."""

from __future__ import annotations

import bisect
import math

import numpy as np

SIM = ("-p", "use_sim_time:=true")
ORIGIN = (47.397742, 8.545594, 488.0)
TARGET = np.array([0.0, 0.0, 0.0])

ONE = """
name: one
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-300.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0}
"""


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Truth:
    """uav1's ground-truth positions from /sim/ground_truth, interpolated in time."""

    def __init__(self, msgs: list) -> None:
        rows = sorted(
            (_t(m.header.stamp), (tr.position.x, tr.position.y, tr.position.z))
            for m in msgs
            for tr in m.tracks
            if tr.track_id == "uav1"
        )
        self.t = [r[0] for r in rows]
        self.p = np.array([r[1] for r in rows]).reshape(-1, 3)

    def at(self, t: float) -> np.ndarray | None:
        i = bisect.bisect_left(self.t, t)
        if i == 0 or i >= len(self.t) or self.t[i] - self.t[i - 1] > 0.15:
            return None  # not bracketed by two consecutive samples
        a = (t - self.t[i - 1]) / (self.t[i] - self.t[i - 1])
        return (1 - a) * self.p[i - 1] + a * self.p[i]


def _start(launcher, tmp_path, *sensing_params: str, rtf: float) -> None:
    scenario = tmp_path / "one.yaml"
    scenario.write_text(ONE)
    launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={scenario}", "-p", f"real_time_factor:={rtf}", name="sim"
    )
    launcher.run("uav_level1_vehicle", "sensing_agent", "-r", "__ns:=/uav1", *SIM, *sensing_params, name="sensing")


def test_published_bearings_have_the_configured_noise_and_sampling_period_over_1000_samples(launcher, probe, tmp_path):
    from uav_team_common import names
    from uav_team_msgs.msg import Bearing, BearingArray, TrackArray

    sigma_deg, period = 2.0, 0.1
    _start(launcher, tmp_path, "-p", f"bearing_sigma_deg:={sigma_deg}", "-p", f"bearing_period:={period}", rtf=5.0)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    bearings = probe.subscribe(BearingArray, names.vehicle_topic("uav1", names.BEARINGS), names.SENSOR_QOS)
    # more samples than needed: a loaded machine drops best-effort ground truth, and only bearings bracketed by
    # two consecutive truth samples are scored
    probe.spin_until(lambda: len(bearings) >= 1600, timeout=180.0, what="1600 bearing samples")
    probe.spin_for(0.3)  # the ground truth that brackets the last samples
    gt = Truth(truth)
    errors, stamps = [], []
    for m in bearings[10:]:  # skip the first ones (the ground truth may not bracket them)
        t = _t(m.header.stamp)
        own = gt.at(t)
        target = [b for b in m.bearings if b.source_type == Bearing.SOURCE_TARGET and b.source_id == "t1"]
        assert m.sampling_period == period and m.sigma == math.radians(sigma_deg)
        if own is None or not target:
            continue
        rel = TARGET - own
        true = math.atan2(rel[1], rel[0]) - m.own_yaw
        errors.append(math.remainder(target[0].bearing - true, 2 * math.pi))
        stamps.append(t)
    assert len(errors) >= 1000, len(errors)
    errors, stamps = errors[:1000], stamps[:1000]
    sigma = math.radians(sigma_deg)
    measured = float(np.std(errors))
    assert abs(measured - sigma) <= 0.10 * sigma, (math.degrees(measured), sigma_deg)
    assert abs(np.mean(errors)) < 0.1 * sigma
    # the period from consecutive published samples; the median is immune to the odd sample the probe's
    # best-effort subscription drops on a loaded machine
    all_stamps = [_t(m.header.stamp) for m in bearings[10:]]
    mean_period = float(np.median(np.diff(all_stamps)))
    assert abs(mean_period - period) <= 0.10 * period, mean_period
    print(
        f"{len(errors)} samples: sigma {math.degrees(measured):.3f} deg (configured {sigma_deg}), period {mean_period:.4f} s"
    )


def test_gps_no_fix_gives_gps_valid_false_and_a_dead_reckoned_position(launcher, probe, tmp_path):
    """The probe is the GPS receiver (remapped, so a simulator GPS cannot interfere): fixes from the
    ground truth, then NO_FIX. Within 1 s the estimate says gps_valid false; the position goes on
    from the last fix with the INS velocity and stays near the truth (velocity noise only)."""
    import pymap3d
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray, VehicleState

    _start(launcher, tmp_path, "-r", "sim/gps:=test/gps", "-p", "gps_timeout:=0.5", rtf=1.0)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    states = probe.subscribe(VehicleState, names.vehicle_topic("uav1", names.STATE), names.SENSOR_QOS)
    gps = probe.node.create_publisher(NavSatFix, "/uav1/test/gps", names.SENSOR_QOS)
    probe.spin_until(lambda: len(states) > 10 and len(truth) > 2, timeout=60.0, what="state and ground truth")
    assert all(s.gps_valid for s in states)  # no receiver yet: the no-GPS mode

    def send(has_fix: bool) -> None:
        m = truth[-1]
        uav = next(tr for tr in m.tracks if tr.track_id == "uav1")
        f = NavSatFix()
        f.header.stamp = m.header.stamp
        f.header.frame_id = "uav1/gps"
        if has_fix:
            f.status.status = NavSatStatus.STATUS_FIX
            f.latitude, f.longitude, f.altitude = pymap3d.enu2geodetic(
                uav.position.x, uav.position.y, uav.position.z, *ORIGIN
            )
            f.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
            f.position_covariance = [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0]
        else:
            f.status.status = NavSatStatus.STATUS_NO_FIX
            f.latitude = f.longitude = f.altitude = float("nan")
        gps.publish(f)

    def feed(seconds: float, has_fix: bool) -> None:
        """One GPS message per ground-truth message (10 Hz) for `seconds` of simulated time."""
        t_end = _t(truth[-1].header.stamp) + seconds
        sent = None
        while _t(truth[-1].header.stamp) < t_end:
            if truth[-1] is not sent:
                sent = truth[-1]
                send(has_fix)
            probe.executor.spin_once(timeout_sec=0.02)

    feed(3.0, True)
    with_fix = states[-50:]
    assert all(s.gps_valid for s in with_fix)
    c = with_fix[-1].position_covariance  # the fix's per axis, not the no-GPS 0.25 m^2
    assert 4.0 <= c[0] < 4.1 and 4.0 <= c[4] < 4.1 and 9.0 <= c[8] < 9.1, list(c)
    t_loss = _t(truth[-1].header.stamp)
    n0 = len(states)
    feed(5.0, False)
    after = states[n0:]
    invalid = [s for s in after if not s.gps_valid]
    assert invalid, "gps_valid never went false"
    assert _t(invalid[0].header.stamp) - t_loss <= 1.0
    assert all(not s.gps_valid for s in after if _t(s.header.stamp) > t_loss + 1.0)
    gt = Truth(truth)
    last = next(s for s in reversed(after) if gt.at(_t(s.header.stamp)) is not None)
    p = last.pose.position
    err = np.linalg.norm(np.array([p.x, p.y, p.z]) - gt.at(_t(last.header.stamp)))
    assert err < 3.0, err  # 5 s of dead reckoning on a velocity with 0.1 m/s white noise
    cov = last.position_covariance[0]
    assert cov > 4.0 + (0.5 * 4.0) ** 2  # the sigma grows with the time since the last fix
    print(
        f"GPS loss flagged {_t(invalid[0].header.stamp) - t_loss:.2f} s after NO_FIX; dead-reckoning error {err:.2f} m"
    )
