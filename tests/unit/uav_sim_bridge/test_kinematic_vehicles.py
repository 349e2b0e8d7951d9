"""The hovering kinematic vehicles (seed 000 point mass, seed 001 chain) as scenario models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.models import setpoint_modes as sm
from uav_sim_bridge.models.kinematic_vehicles import Chain4Vehicle, PointMassVehicle
from uav_sim_bridge.models.multirotor import MultirotorCommand
from uav_sim_bridge.scenario import load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

ORIGIN = (47.397742, 8.545594, 488.0)
SCENARIO = """
name: kinematic
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
wind: [3.0, -2.0, 0.0]
vehicles:
  - {id: pm, model: point_mass, position: [0.0, 0.0, 20.0], yaw: 0.0}
  - {id: ch, model: chain4, position: [50.0, 0.0, 0.0], yaw: 0.0}
"""


def test_point_mass_and_chain4_are_scenario_models_that_start_hovering_or_on_the_ground(tmp_path):
    f = tmp_path / "k.yaml"
    f.write_text(SCENARIO)
    sim = TeamSimulator(load_scenario(f))
    assert isinstance(sim.vehicles["pm"], PointMassVehicle) and isinstance(sim.vehicles["ch"], Chain4Vehicle)
    assert sim.autopilots["pm"].armed and not sim.autopilots["ch"].armed
    assert sim.vehicles["ch"].envelope.can_hover and sim.vehicles["pm"].envelope.can_hover
    assert sim.set_setpoint("ch", sm.Setpoint(sm.MODE_TAKEOFF, position=(math.nan, math.nan, 10.0))) == ""
    for _ in range(int(10 * sim.physics_rate)):
        sim.step()
    s = sim.states()
    assert s["ch"].position == pytest.approx([50.0, 0.0, 10.0], abs=0.05)
    # the point mass holds its start point in the 3.6 m/s wind (velocity-loop integrator)
    assert s["pm"].position == pytest.approx([0.0, 0.0, 20.0], abs=0.5)
    assert np.linalg.norm(s["pm"].velocity) < 0.1 and s["pm"].airspeed == pytest.approx(math.hypot(3.0, 2.0), abs=0.1)


def test_point_mass_flies_at_most_the_envelope_speed_below_its_terminal_speed():
    v = PointMassVehicle(ORIGIN, (0.0, 0.0, 50.0), 0.0, 1.0 / 120.0)
    v.set_command(MultirotorCommand.fly((40.0, 0.0, 0.0)))  # far beyond the envelope
    speeds = []
    for _ in range(20 * 120):
        v.step()
        speeds.append(float(np.linalg.norm(v.state().velocity)))
    assert max(speeds) <= v.limits.max_speed + 0.1  # the autopilot's speed limit (PI overshoot < 1 %)
    assert speeds[-1] == pytest.approx(v.limits.max_speed, abs=0.05)
    assert v.limits.max_speed < v.model.thrust / v.model.drag  # below the seed model's terminal speed F / k


def test_chain4_tilt_is_the_attitude_that_makes_its_acceleration_and_stays_in_the_envelope():
    v = Chain4Vehicle(ORIGIN, (0.0, 0.0, 30.0), math.pi / 2, 1.0 / 120.0)  # facing north
    v.set_command(MultirotorCommand.fly((0.0, 8.0, 0.0), yaw=math.pi / 2))
    tilts = []
    for _ in range(6 * 120):
        v.step()
        s = v.state()
        a_north = float(v._x[1, 2])
        assert float(s.rpy[1]) == pytest.approx(math.atan(a_north / 9.80665), abs=1e-9)  # nose down to speed up
        tilts.append(abs(float(s.rpy[1])))
    assert max(tilts) < v.envelope.max_bank + 1e-9
    assert v.state().velocity == pytest.approx([0.0, 8.0, 0.0], abs=0.05)
