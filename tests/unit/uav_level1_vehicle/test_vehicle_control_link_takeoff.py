"""Vehicle control and the autopilot link: every order refused with the reason while the link is down;
a fixed wing's take-off from the ground where the autopilot has one (ArduPilot / PX4), refused where not."""

import math

import numpy as np
import pytest

from uav_level1_vehicle.core.envelope import VehicleType
from uav_level1_vehicle.core.vehicle_control import (
    Order,
    OrderRequest,
    SetpointMode,
    VehicleController,
    VehicleSnapshot,
)

FW, MR = VehicleType.FIXED_WING, VehicleType.MULTIROTOR


def snap(pos=(0.0, 0.0, 50.0), speed=0.0, armed=True, t=0.0):
    return VehicleSnapshot(t, np.array(pos, dtype=float), 0.0, 0.0, speed, np.array([speed, 0.0, 0.0]), armed)


ORDERS = [
    OrderRequest(Order.TAKEOFF, altitude=30.0),
    OrderRequest(Order.GOTO, (40.0, 30.0, 30.0), speed=5.0),
    OrderRequest(Order.ORBIT, (0.0, 0.0, 50.0), radius=60.0, speed=5.0),
    OrderRequest(Order.RTL),
    OrderRequest(Order.LAND),
    OrderRequest(Order.HOLD),
    OrderRequest(Order.FOLLOW_GUIDANCE),
]


@pytest.mark.parametrize("req", ORDERS, ids=lambda r: str(r.order))
def test_every_order_is_refused_with_the_reason_while_the_link_is_down_and_accepted_when_it_is_back(req):
    c = VehicleController(vehicle_type=MR)
    c.set_home((0.0, 0.0, 0.0))
    flying = snap(pos=(0.0, 0.0, 30.0), speed=0.0, armed=True)
    c.set_link(True)
    c.set_link(False, "heartbeat loss")
    ok, why = c.command(req, flying)
    assert not ok and "autopilot link is down" in why and "heartbeat loss" in why
    c.set_link(True)
    ok, why = c.command(req, flying)
    assert ok, why
    assert any("link lost" in e for e in c.drain_events())


def test_unknown_link_state_does_not_refuse():
    c = VehicleController(vehicle_type=MR)
    assert c.link_ok is None
    assert c.command(OrderRequest(Order.TAKEOFF, altitude=30.0), snap(pos=(0, 0, 0), armed=False))[0]


def test_fixed_wing_on_the_ground_takes_off_with_an_autopilot_that_can_and_is_refused_without():
    parked = snap(pos=(0.0, 0.0, 0.2), speed=0.0, armed=False)
    c = VehicleController(vehicle_type=FW)
    ok, why = c.command(OrderRequest(Order.TAKEOFF, altitude=60.0), parked)
    assert not ok and "launch it" in why and "no runway or catapult take-off" in why
    c.set_ground_takeoff(True)
    ok, why = c.command(OrderRequest(Order.TAKEOFF, altitude=60.0), parked)
    assert ok and "the autopilot's take-off to 60 m" in why
    sp = c.update(parked, None)
    assert sp.mode is SetpointMode.TAKEOFF and sp.position is not None and sp.position[2] == 60.0
    # climbing: still the autopilot's take-off; at altitude: complete, the autopilot loiters there
    sp = c.update(snap(pos=(80.0, 0.0, 30.0), speed=20.0, t=10.0), None)
    assert sp.mode is SetpointMode.TAKEOFF and not c.complete
    sp = c.update(snap(pos=(300.0, 50.0, 59.0), speed=20.0, t=30.0), None)
    assert sp.mode is SetpointMode.TAKEOFF and c.complete


def test_airborne_fixed_wing_takeoff_is_still_a_climb_in_a_loiter():
    c = VehicleController(vehicle_type=FW)
    c.set_ground_takeoff(True)
    ok, why = c.command(OrderRequest(Order.TAKEOFF, altitude=150.0), snap(pos=(0, 0, 100.0), speed=16.0))
    assert ok and "loiter" in why
    sp = c.update(snap(pos=(0, 0, 100.0), speed=16.0), None)
    assert sp.mode is SetpointMode.HEADING_ALT_SPEED and math.isclose(sp.altitude, 150.0)


def test_refusal_passes_tells_the_passing_refusals_from_the_lasting_ones():
    """What the SITL tests and scripts/mixed_team_sitl_takeoff.py retry: the link down, the type or the
    state not known yet; not a refusal that waiting cannot change (here: an orbit below the turn radius)."""
    from uav_level1_vehicle.core.vehicle_control import refusal_passes

    req = OrderRequest(Order.TAKEOFF, altitude=30.0)
    c = VehicleController(vehicle_type=MR)
    c.set_home((0.0, 0.0, 0.0))
    c.set_link(True)
    c.set_link(False, "heartbeat loss")
    assert refusal_passes(c.check(req, snap()))
    assert refusal_passes(VehicleController().check(req, snap()))  # the type not known yet
    assert refusal_passes(VehicleController(vehicle_type=MR).check(req, None))  # no state yet
    lasting = VehicleController(vehicle_type=FW).check(
        OrderRequest(Order.ORBIT, (0.0, 0.0, 50.0), radius=1.0, speed=15.0), snap(speed=15.0)
    )
    assert lasting and not refusal_passes(lasting), lasting
