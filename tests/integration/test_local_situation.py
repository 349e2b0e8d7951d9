"""local_situation_awareness_agent in a running pair team: a track of the other vehicle, CPA as ground truth."""

from __future__ import annotations

import bisect
import math

import numpy as np

from helpers.ros_harness import start_pair_team


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class Truth:
    """Ground-truth position and velocity of every object, interpolated in time."""

    def __init__(self, msgs: list) -> None:
        self.rows: dict[str, list[tuple[float, np.ndarray]]] = {}
        for m in sorted(msgs, key=lambda m: _t(m.header.stamp)):
            for tr in m.tracks:
                x = np.array([tr.position.x, tr.position.y, tr.position.z, tr.velocity.x, tr.velocity.y, tr.velocity.z])
                self.rows.setdefault(tr.track_id, []).append((_t(m.header.stamp), x))

    def at(self, obj: str, t: float) -> np.ndarray | None:
        rows = self.rows.get(obj, [])
        ts = [r[0] for r in rows]
        i = bisect.bisect_left(ts, t)
        if i == 0 or i >= len(ts) or ts[i] - ts[i - 1] > 0.15:
            return None
        a = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1 - a) * rows[i - 1][1] + a * rows[i][1]


def _set_parameter(probe, node: str, name: str, value) -> None:
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    res = probe.call(SetParameters, f"{node}/set_parameters", req, timeout=60.0)
    assert res.results[0].successful, res.results[0].reason


def test_the_other_vehicle_is_tracked_and_its_closest_approach_agrees_with_ground_truth(launcher, probe):
    from uav_level2_formation.situation.cpa import closest_approach, closest_approach_sigma
    from uav_team_common import names
    from uav_team_msgs.msg import Detection, LocalSituation, TrackArray

    start_pair_team(launcher)
    # The pair flies 200-600 m apart (centrally symmetric about the target): widen uav1's detector,
    # at run time, beyond its 150-m default.
    _set_parameter(probe, "/uav1/sensing_agent", "sensor_range", 2000.0)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    situations = probe.subscribe(LocalSituation, names.vehicle_topic("uav1", names.LOCAL_SITUATION), names.COMMAND_QOS)

    def tracked() -> list:
        return [s for s in situations if any(tr.track_id == "uav2" for tr in s.tracks)]

    probe.spin_until(lambda: len(tracked()) >= 1, timeout=90.0, what="a LocalSituation with a track of uav2")
    t_first = _t(tracked()[0].header.stamp)
    # 5 s of simulated time to converge (velocity from 20 m/s initial sigma), then 35 s to compare: the
    # pair first flies apart (t* = 0), then spirals in towards its orbit (t* up to ~16 s).
    probe.spin_until(
        lambda: _t(situations[-1].header.stamp) > t_first + 40.0, timeout=120.0, what="40 s of local situations"
    )
    probe.spin_for(0.3)  # the ground truth that brackets the last situations
    gt = Truth(truth)
    checked, closing, worst = 0, 0, (0.0, 0.0, 0.0)
    for s in situations:
        t = _t(s.header.stamp)
        if t < t_first + 5.0:
            continue
        own, other = gt.at("uav1", t), gt.at("uav2", t)
        if own is None or other is None:
            continue
        assert s.vehicle_id == "uav1" and s.header.frame_id == "map"
        by_id = {tr.track_id: tr for tr in s.tracks}
        assert "uav2" in by_id, sorted(by_id)
        tr = by_id["uav2"]
        assert tr.object_class == Detection.CLASS_VEHICLE and tr.radius == 1.0 and 0.0 <= tr.age < 0.5
        c4 = np.array(tr.covariance).reshape(4, 4)
        assert np.all(np.linalg.eigvalsh(0.5 * (c4 + c4.T)) > 0.0)
        # Position: within 4 sigma of the track's own covariance, plus the own GPS error it inherits
        # (the detections are placed through uav1's estimate: 1 m per horizontal axis).
        err = math.hypot(tr.position.x - other[0], tr.position.y - other[1])
        assert err < 4.0 * math.sqrt(c4[0, 0] + c4[1, 1]) + 3.0, (t, err, c4[0, 0], c4[1, 1])
        # Closest approach against the ground truth's, from the same straight-line extrapolation.
        t_true, d_true = closest_approach((other - own)[:3], (other - own)[3:])
        est_v = np.array([tr.velocity.x, tr.velocity.y, tr.velocity.z])
        cov6 = np.diag([4.0, 4.0, 8.0, 1.0, 1.0, 1.0])  # z: two vehicles' 2-m vertical GPS noise
        cov6[np.ix_([0, 1, 3, 4], [0, 1, 3, 4])] = c4
        rel_p = np.array([tr.position.x, tr.position.y, tr.position.z]) - own[:3]
        st, sd = closest_approach_sigma(rel_p, est_v - own[3:], cov6)
        et, ed = tr.time_to_closest_approach - t_true[0], tr.distance_at_closest_approach - d_true[0]
        assert abs(ed) < 4.0 * sd + 5.0, (t, tr.distance_at_closest_approach, d_true[0], sd)
        assert abs(et) < 4.0 * st + 1.0, (t, tr.time_to_closest_approach, t_true[0], st)
        # The summary fields belong to a track of the message.
        if s.most_critical_id:
            crit = by_id[s.most_critical_id]
            assert s.min_distance_at_closest_approach == crit.distance_at_closest_approach
        checked += 1
        closing += int(t_true[0] > 1.0)
        worst = tuple(max(a, b) for a, b in zip(worst, (abs(ed), abs(et), err), strict=True))
    assert checked >= 200 and closing >= 50, (checked, closing)  # approaching geometry, not just diverging
    print(
        f"{checked} situations compared; worst |dd| {worst[0]:.1f} m, |dt| {worst[1]:.2f} s, position {worst[2]:.1f} m"
    )
