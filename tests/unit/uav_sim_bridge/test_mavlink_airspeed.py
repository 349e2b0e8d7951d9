"""mavlink_bridge's status carries the autopilot's VFR_HUD airspeed: asked for, passed on, NaN when stale or absurd."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav
from test_mavlink_link import Bench, FakeAutopilot  # the scripted autopilot of the link's own tests


class HudAutopilot(FakeAutopilot):
    """Also streams VFR_HUD (when asked for it, like ArduPilot and PX4) with a settable airspeed."""

    def __init__(self) -> None:
        super().__init__(mav_type=mav.MAV_TYPE_FIXED_WING)
        self.airspeed = 17.5
        self.hud = True

    def telemetry(self, t: float) -> None:
        super().telemetry(t)
        asked = self.streams or mav.MAVLINK_MSG_ID_VFR_HUD in self.intervals
        if self.hud and asked:
            self.mav.vfr_hud_send(self.airspeed, 18.0, 90, 55, 100.0, 0.0)


def test_the_vfr_hud_airspeed_is_requested_and_reaches_the_status_and_goes_nan_when_stale():
    fake = HudAutopilot()
    b = Bench(fake)
    b.run(3.0)
    assert mav.MAVLINK_MSG_ID_VFR_HUD in fake.intervals  # asked for with SET_MESSAGE_INTERVAL
    s = b.link.status()
    assert s.airspeed == 17.5 and s.throttle == 0.55
    fake.hud = False  # the autopilot stops sending it
    b.run(2.0)
    assert b.link.status().airspeed == 17.5
    b.run(1.5)
    assert math.isnan(b.link.status().airspeed)  # older than AIRSPEED_STALE (3 s): unknown


def test_an_absurd_airspeed_is_not_passed_on():
    fake = HudAutopilot()
    fake.airspeed = -4.0
    b = Bench(fake)
    b.run(3.0)
    assert math.isnan(b.link.status().airspeed)
    fake.airspeed = float("nan")
    b.run(1.0)
    assert math.isnan(b.link.status().airspeed)
