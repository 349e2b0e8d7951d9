"""The coordinated-turn rate a vehicle reports (convert.state_turn_rate) and the neighbour table passing it on."""

import math

import pytest

from uav_level1_vehicle.convert import state_turn_rate
from uav_level1_vehicle.core.neighbors import NeighborTracker, Report
from uav_team_msgs.msg import VehicleState


def _state(roll_deg: float, airspeed: float, groundspeed: float) -> VehicleState:
    m = VehicleState()
    r = math.radians(roll_deg)
    # FLU, yaw 0, pitch 0: q = (x, y, z, w) = (sin(r/2), 0, 0, cos(r/2)); roll > 0 = right wing down
    m.pose.orientation.x, m.pose.orientation.w = math.sin(r / 2), math.cos(r / 2)
    m.airspeed, m.groundspeed = airspeed, groundspeed
    return m


def test_a_right_bank_is_a_clockwise_turn_at_g_tan_bank_over_v():
    assert state_turn_rate(_state(30.0, 15.0, 18.0)) == pytest.approx(-9.80665 * math.tan(math.radians(30)) / 15.0)
    assert state_turn_rate(_state(-20.0, math.nan, 12.0)) == pytest.approx(9.80665 * math.tan(math.radians(20)) / 12.0)
    assert state_turn_rate(_state(0.0, 15.0, 15.0)) == 0.0


def test_no_turn_rate_when_hovering_or_beyond_80_degrees():
    assert math.isnan(state_turn_rate(_state(10.0, math.nan, 0.5)))
    assert math.isnan(state_turn_rate(_state(85.0, 15.0, 15.0)))


def test_the_neighbour_table_passes_the_reported_turn_rate_on():
    tr = NeighborTracker("uav1")
    tr.receive(Report("uav2", 1, 0.0, 0.05, (0.0, 0.0, 100.0), (15.0, 0.0, 0.0), 0.0, -0.2))
    tr.receive(Report("uav3", 1, 0.0, 0.05, (50.0, 0.0, 100.0), (15.0, 0.0, 0.0), 0.0))  # an old sender: no rate
    e2, e3 = sorted(tr.table(0.1), key=lambda e: e.vehicle_id)
    assert e2.turn_rate == -0.2 and math.isnan(e3.turn_rate)
