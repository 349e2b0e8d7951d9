"""GPS and comm-link faults of /sim/inject_fault, seen where they act.

- /<id>/sim/gps (NavSatFix): fixes near ground truth; GPS loss gives STATUS_NO_FIX with a NaN
  position within one GPS period of the onset and until the fault ends; a bias shifts the
  fixes north-east by its magnitude; a noise fault scales the noise (and the covariance).
- comm_loss: the network emulator, told by /sim/faults, stops delivering every broadcast from
  and to that vehicle while the fault lasts, and delivers them again afterwards.
"""

from __future__ import annotations

import math
import statistics

ORIGIN = (47.397742, 8.545594, 488.0)
SCENARIO = """
name: faults
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
vehicles:
  - {id: uav1, model: unicycle, position: [0.0, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}
  - {id: uav2, model: unicycle, position: [0.0, 300.0, 100.0], yaw: 0.0, airspeed: 15.0}
  - {id: uav3, model: unicycle, position: [0.0, 600.0, 100.0], yaw: 0.0, airspeed: 15.0}
"""
GPS_RATE, PHYSICS_RATE = 10.0, 120.0


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _start_sim(launcher, tmp_path, *params: str) -> None:
    f = tmp_path / "faults.yaml"
    f.write_text(SCENARIO)
    args = ["-p", f"scenario_file:={f}", "-p", f"gps_rate:={GPS_RATE}", "-p", f"physics_rate:={PHYSICS_RATE}"]
    for p in params:
        args += ["-p", p]
    launcher.run("uav_sim_bridge", "sim_bridge", *args, name="sim")


def _inject(probe, vid: str, fault: int, magnitude: float = 0.0, duration: float = 0.0) -> None:
    from uav_team_common import names
    from uav_team_msgs.srv import InjectFault

    req = InjectFault.Request(vehicle_id=vid, fault=fault, magnitude=magnitude, duration=duration)
    res = probe.call(InjectFault, names.INJECT_FAULT_SRV, req)
    assert res.success, res.message


def test_gps_fixes_follow_truth_and_loss_bias_and_noise_faults_show_on_sim_gps(launcher, probe, tmp_path):
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    from uav_sim_bridge.frames import geodetic_to_enu
    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TrackArray

    _start_sim(launcher, tmp_path, "real_time_factor:=2.0", "gps_noise_horizontal:=1.0", "gps_noise_vertical:=2.0")
    gps = probe.subscribe(NavSatFix, names.vehicle_topic("uav1", names.SIM_GPS), names.SENSOR_QOS)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS)
    faults = probe.subscribe(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)

    def true_at(t: float):
        """uav1's ground truth stamped t (GPS and ground truth are both due on the same physics steps)."""
        m = next((m for m in reversed(truth) if abs(_t(m.header.stamp) - t) < 1e-6), None)
        tr = next(x for x in m.tracks if x.track_id == "uav1") if m else None
        return (tr.position.x, tr.position.y, tr.position.z) if tr else None

    def errors(fixes) -> list[tuple[float, float, float]]:
        out = []
        for m in fixes:
            p = true_at(_t(m.header.stamp))
            if p is not None:
                e = geodetic_to_enu(m.latitude, m.longitude, m.altitude, ORIGIN)
                out.append((e[0] - p[0], e[1] - p[1], e[2] - p[2]))
        return out

    def collect(n: int, what: str) -> list:
        k = len(gps)
        probe.spin_until(lambda: len(gps) >= k + n, 30.0, what)
        return gps[k : k + n]

    nominal = errors(collect(20, "20 GPS fixes"))
    assert len(nominal) >= 15 and all(m.status.status == NavSatStatus.STATUS_FIX for m in gps[-20:])
    assert max(math.hypot(e[0], e[1]) for e in nominal) < 5.0 and max(abs(e[2]) for e in nominal) < 10.0
    assert gps[-1].position_covariance[0] == 1.0 and gps[-1].position_covariance[8] == 4.0
    assert gps[-1].header.frame_id == "uav1/base_link"

    _inject(probe, "uav1", FaultReport.FAULT_GPS_LOSS, duration=2.0)
    probe.spin_until(lambda: any(f.fault == FaultReport.FAULT_GPS_LOSS for f in faults), 10.0, "the GPS loss report")
    onset = next(f.onset_time for f in faults if f.fault == FaultReport.FAULT_GPS_LOSS)
    probe.spin_until(lambda: _t(gps[-1].header.stamp) > onset + 2.5, 30.0, "fixes after the GPS loss ended")
    # The fault starts at the physics step its service call is served; a fix sampled in that same step may
    # still have been taken before it (the onset is within one physics step, the acceptance's bound).
    during = [m for m in gps if onset < _t(m.header.stamp) < onset + 2.0]
    assert during and all(m.status.status == NavSatStatus.STATUS_NO_FIX for m in during)
    assert all(math.isnan(m.latitude) and math.isnan(m.altitude) for m in during)
    assert during[0].position_covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN
    first = _t(during[0].header.stamp)
    assert first - onset <= 1.0 / GPS_RATE + 1.0 / PHYSICS_RATE + 1e-6, (onset, first)  # within one GPS period
    after = [m for m in gps if _t(m.header.stamp) >= onset + 2.0 + 1.0 / PHYSICS_RATE]
    assert after and all(m.status.status == NavSatStatus.STATUS_FIX for m in after)

    _inject(probe, "uav1", FaultReport.FAULT_GPS_BIAS, magnitude=30.0, duration=0.0)
    collect(2, "fixes once the bias acts")
    biased = errors(collect(20, "20 biased fixes"))
    east, north = statistics.fmean(e[0] for e in biased), statistics.fmean(e[1] for e in biased)
    assert math.hypot(east - 30.0 / math.sqrt(2.0), north - 30.0 / math.sqrt(2.0)) < 1.5, (east, north)

    _inject(probe, "uav1", FaultReport.FAULT_SENSOR_NOISE, magnitude=10.0, duration=0.0)
    collect(2, "fixes once the noise fault acts")
    noisy = collect(30, "30 noisy fixes")
    assert noisy[-1].position_covariance[0] == 100.0  # (10 x 1 m)^2
    spread = errors(noisy)
    rms = math.sqrt(statistics.fmean((e[0] - east) ** 2 + (e[1] - north) ** 2 for e in spread) / 2.0)
    assert 6.0 < rms < 15.0, rms  # 10 m per axis (1 m nominal)


def test_comm_loss_cuts_a_vehicle_off_the_network_emulator_while_it_lasts(launcher, probe, tmp_path):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, TeamBroadcast

    _start_sim(launcher, tmp_path)
    launcher.run("uav_sim_bridge", "network_emulator", "-p", "vehicles:=[uav1, uav2, uav3]", name="net")
    team = ("uav1", "uav2", "uav3")
    deep = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1000)
    heard: dict[str, list] = {
        v: probe.subscribe(TeamBroadcast, names.vehicle_topic(v, names.COMM_RX), deep) for v in team
    }
    faults = probe.subscribe(FaultReport, names.SIM_FAULTS, names.EVENT_QOS)
    pub = probe.node.create_publisher(TeamBroadcast, names.TEAM_BROADCAST, names.SENSOR_QOS)
    seq = [0]

    def round_() -> None:
        """Every vehicle broadcasts once (what their communication agents would send)."""
        seq[0] += 1
        for i, v in enumerate(team):
            m = TeamBroadcast(vehicle_id=v, seq=seq[0], battery_fraction=math.nan)
            m.header.stamp = probe.node.get_clock().now().to_msg()
            m.position.y = 300.0 * i
            pub.publish(m)

    def links(since: int) -> set[tuple[str, str]]:
        return {(m.vehicle_id, r) for r, box in heard.items() for m in box if m.seq > since}

    def rounds(n: int) -> int:
        """n rounds of broadcasts 50 ms apart; the seq before them."""
        first = seq[0]
        for _ in range(n):
            round_()
            probe.spin_for(0.05)
        probe.spin_for(0.3)
        return first

    everyone = {(s, r) for s in team for r in team if s != r}
    probe.spin_until(
        lambda: pub.get_subscription_count() > 0 and all(probe.node.count_publishers(
            names.vehicle_topic(v, names.COMM_RX)) > 0 for v in team),
        60.0,
        "network_emulator",
    )  # fmt: skip
    probe.spin_until(lambda: links(rounds(5)) == everyone, 30.0, "every link delivering")

    _inject(probe, "uav2", FaultReport.FAULT_COMM_LOSS, duration=8.0)
    probe.spin_until(lambda: any(f.fault == FaultReport.FAULT_COMM_LOSS for f in faults), 10.0, "the comm_loss report")
    without_uav2 = {("uav1", "uav3"), ("uav3", "uav1")}
    probe.spin_until(lambda: links(rounds(5)) == without_uav2, 10.0, "uav2 cut off (nothing from or to it)")
    assert links(rounds(20)) == without_uav2  # and it stays cut off while the fault lasts

    probe.spin_until(
        lambda: any(f.fault == FaultReport.FAULT_COMM_LOSS and not f.active for f in faults),
        30.0,
        "the end of the comm_loss fault",
    )
    probe.spin_until(lambda: links(rounds(5)) == everyone, 10.0, "uav2 heard and hearing again")
