"""sim_core.mavlink_setpoint: a MAVLink client's intent on a fixed wing as the ArduPlane-like setpoint mode."""

from __future__ import annotations

import math

import numpy as np

from uav_sim_bridge.mavlink_endpoint import VehicleIntent
from uav_sim_bridge.models import setpoint_modes as sm
from uav_sim_bridge.sim_core import mavlink_setpoint


def _intent(kind, **kw):
    return VehicleIntent(armed=kw.pop("armed", True), mode=kw.pop("mode", "GUIDED"), kind=kind, **kw)


def test_each_intent_kind_maps_to_its_fixed_wing_mode():
    tgt = np.array([100.0, 400.0, 140.0])
    assert mavlink_setpoint(_intent("takeoff", altitude=140.0, target_enu=tgt)).mode == sm.MODE_TAKEOFF
    assert mavlink_setpoint(_intent("takeoff", altitude=140.0)).position[2] == 140.0
    sp = mavlink_setpoint(_intent("position", target_enu=tgt, speed=17.0))
    assert sp.mode == sm.MODE_POSITION and sp.position == (100.0, 400.0, 140.0) and sp.airspeed == 17.0
    sp = mavlink_setpoint(_intent("rtl", mode="RTL", target_enu=np.array([0.0, 0.0, 200.0])))
    assert sp.mode == sm.MODE_RETURN and sp.position == (0.0, 0.0, 200.0) and math.isnan(sp.airspeed)
    assert mavlink_setpoint(_intent("land", mode="AUTO")).mode == sm.MODE_LAND
    sp = mavlink_setpoint(_intent("velocity", velocity_enu=np.array([10.0, 5.0, 0.0]), altitude=120.0))
    assert sp.mode == sm.MODE_VELOCITY and sp.velocity == (10.0, 5.0, 0.0) and sp.altitude == 120.0
    assert mavlink_setpoint(_intent("hold", mode="LOITER", target_enu=tgt)).mode == sm.MODE_HOLD
    # disarmed (the simulated plane starts flying): it keeps loitering
    assert mavlink_setpoint(_intent("position", armed=False, target_enu=tgt)).mode == sm.MODE_HOLD
    for kind in ("position", "rtl", "velocity", "takeoff"):  # without the data the kind needs: hold
        assert mavlink_setpoint(_intent(kind)).mode == sm.MODE_HOLD


def test_every_mapped_setpoint_passes_the_setpoint_check():
    tgt = np.array([100.0, 400.0, 140.0])
    intents = [
        _intent("takeoff", altitude=140.0),
        _intent("position", target_enu=tgt),
        _intent("rtl", target_enu=tgt),
        _intent("land"),
        _intent("velocity", velocity_enu=np.array([10.0, 0.0, 0.0]), altitude=100.0),
        _intent("hold"),
    ]
    for it in intents:
        assert sm.check_setpoint(mavlink_setpoint(it)) == "", it
