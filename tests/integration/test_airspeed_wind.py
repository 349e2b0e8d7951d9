"""The estimate's airspeed is the autopilot's measured true airspeed (AutopilotStatus.airspeed), right in wind,
and FDI raises no alarm in a 4 m/s wind (6-DOF pair team, full stack).

Before AutopilotStatus carried the airspeed, VehicleState.airspeed was always NaN and FDI and obstacle avoidance
used the ground speed, which in a 4 m/s wind swings by +-4 m/s around a circle and read as an energy loss.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from helpers.ros_harness import DATA, start_pair_team


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _start_windy_pair(launcher, tmp_path) -> None:
    """The pair team of helpers.ros_harness.start_pair_team in circle5_wind4's wind: 4 m/s from the west."""
    scenario = tmp_path / "pair_wind4.yaml"
    text = (DATA / "pair.yaml").read_text().replace("duration: 0.0", "duration: 0.0\nwind: [4.0, 0.0, 0.0]")
    assert "wind: [4.0" in text
    scenario.write_text(text)
    start_pair_team(launcher, scenario=scenario)


def test_airspeed_is_finite_and_within_a_metre_per_second_of_truth_in_wind_and_fdi_stays_quiet(
    launcher, probe, tmp_path
):
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotStatus, FaultReport, TaskStatus, VehicleState

    ids = ("uav1", "uav2")
    _start_windy_pair(launcher, tmp_path)
    states = {v: probe.subscribe(VehicleState, names.vehicle_topic(v, names.STATE), names.SENSOR_QOS) for v in ids}
    status = {
        v: probe.subscribe(AutopilotStatus, names.vehicle_topic(v, names.AUTOPILOT_STATUS), names.COMMAND_QOS)
        for v in ids
    }
    alarms = {v: probe.subscribe(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), names.EVENT_QOS) for v in ids}
    for v in ids:
        probe.wait_for_message(
            TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), names.COMMAND_QOS, timeout=90.0,
            where=lambda m: m.current_order == "follow_guidance",
        )  # fmt: skip
    t_formation = _t(status["uav1"][-1].header.stamp)
    probe.spin_until(
        lambda: _t(status["uav1"][-1].header.stamp) > t_formation + 50.0, 120.0, "50 s of formation flight in wind"
    )
    report = []
    for v in ids:
        truth = [(_t(m.header.stamp), m.airspeed) for m in status[v]]
        assert all(math.isfinite(a) and a > 5.0 for _, a in truth), "the simulator's status must carry the airspeed"
        est = sorted((_t(m.header.stamp), m.airspeed, m.groundspeed) for m in states[v])
        times = [e[0] for e in est]
        err, wind_effect, samples = [], [], []
        for t, a in truth:
            if t < t_formation + 10.0:  # the wind estimate needs the first turn
                continue
            i = bisect.bisect_left(times, t)
            near = [est[j] for j in (i - 1, i) if 0 <= j < len(est) and abs(est[j][0] - t) <= 0.011]
            if near:
                assert math.isfinite(near[0][1]), near
                err.append(near[0][1] - a)
                samples.append((round(t, 2), round(a, 2), round(near[0][1], 2), round(near[0][2], 2)))
                wind_effect.append(near[0][2] - a)
        err, wind_effect = np.array(err), np.array(wind_effect)
        report.append(
            f"{v}: {err.size} pairs, airspeed error mean {err.mean():+.2f} max |{np.abs(err).max():.2f}| m/s; "
            f"ground speed - airspeed in [{wind_effect.min():+.1f}, {wind_effect.max():+.1f}] m/s"
        )
        worst = int(np.argmax(np.abs(err)))
        report.append(f"worst (t, true, estimated, ground speed): {samples[max(0, worst - 2) : worst + 3]}")
        assert err.size > 100, report
        assert np.abs(err).mean() < 0.3 and np.abs(err).max() < 1.0, report
        assert np.abs(wind_effect).max() > 3.0, report  # the ground speed would have been this far off
    print("\n".join(report))
    assert not any(alarms.values()), [d.description for box in alarms.values() for d in box]
