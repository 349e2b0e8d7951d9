"""/sim/set_wind with turbulence (issue 3, deliverable 3): the real sim_bridge accepts sigma_w > 0, the
aircraft's true airspeed in autopilot/status starts to fluctuate, and a negative intensity is refused
with the reason (the turbulence then goes on unchanged)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "data"


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_set_wind_with_turbulence_makes_the_airspeed_fluctuate_and_a_negative_one_is_refused(launcher, probe):
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotStatus
    from uav_team_msgs.srv import SetWind

    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")
    status = probe.subscribe(AutopilotStatus, names.vehicle_topic("uav1", names.AUTOPILOT_STATUS), names.COMMAND_QOS)
    probe.spin_until(lambda: bool(status), 60.0, "uav1 autopilot/status")

    def airspeeds_over(duration: float, what: str) -> np.ndarray:
        """The airspeeds of the next `duration` s of sim time (after 2 s for the change to act)."""
        t0 = _t(status[-1].header.stamp)
        probe.spin_until(lambda: _t(status[-1].header.stamp) > t0 + 2.0 + duration, 3.0 * duration + 30.0, what)
        return np.array([m.airspeed for m in status if t0 + 2.0 <= _t(m.header.stamp) <= t0 + 2.0 + duration])

    calm = airspeeds_over(8.0, "8 s of calm flight")

    req = SetWind.Request(turbulence=1.5)  # sigma_w, m/s ("moderate"); no steady wind
    res = probe.call(SetWind, names.SET_WIND_SRV, req)
    assert res.success, res.message
    assert "turbulence sigma_w 1.5 m/s" in res.message, res.message
    rough = airspeeds_over(15.0, "15 s of flight in turbulence")

    bad = probe.call(SetWind, names.SET_WIND_SRV, SetWind.Request(turbulence=-1.0))
    assert not bad.success and "turbulence" in bad.message and "-1" in bad.message, bad.message  # names field and value
    still = airspeeds_over(8.0, "8 s after the refused call")

    report = (
        f"airspeed std: calm {calm.std():.3f} m/s ({calm.size} msgs), sigma_w 1.5: {rough.std():.3f} m/s "
        f"({rough.size}), after the refusal {still.std():.3f} m/s"
    )
    print(report)
    assert calm.size > 20 and rough.size > 40 and still.size > 20, report
    assert calm.std() < 0.05, report  # trimmed level flight: ~0 in still air
    assert rough.std() > 0.2, report  # the gusts (sigma_u = 1.9 m/s at 100 m) reach the air data
    assert still.std() > 0.2, report  # the refusal changed nothing: still turbulent
