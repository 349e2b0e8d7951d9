"""TeamSimulator core: mixed vehicle models, run-time changes, multirate schedule."""

import math

import numpy as np
import pytest

from uav_sim_bridge.models.setpoint_modes import MODE_HEADING_ALT_SPEED, Setpoint, check_setpoint
from uav_sim_bridge.models.types import HeadingAltSpeedCommand
from uav_sim_bridge.scenario import GeodeticOrigin, Scenario, TargetSpec, VehicleSpec
from uav_sim_bridge.sim_core import Periodic, TeamSimulator

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def scenario(*vehicles, wind=(0.0, 0.0, 0.0)):
    return Scenario(
        "t", "<test>", ORIGIN, 0, 0.0, tuple(vehicles), (TargetSpec("t1", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),), wind
    )


def test_periodic_fires_at_the_mean_rate_within_one_step():
    p = Periodic(50.0, 120.0)
    fired = [k for k in range(1200) if p.due(k)]
    assert len(fired) == 500
    gaps = np.diff(fired)
    assert set(gaps) <= {2, 3}


def test_unicycle_tracks_a_turning_heading_reference_on_radius_v_over_omega():
    sim = TeamSimulator(scenario(VehicleSpec("u1", "unicycle", (0.0, 0.0, 100.0), 0.0, 15.0)))
    w, dt = 0.15, 1.0 / sim.physics_rate
    pts = []
    for k in range(int(80 * sim.physics_rate)):
        sim.set_command("u1", HeadingAltSpeedCommand(yaw=w * k * dt, yaw_rate=w, altitude=100.0, airspeed=15.0))
        sim.step()
        pts.append(sim.states()["u1"].position[:2].copy())
    pts = np.array(pts)
    center = np.array([0.0, 15.0 / w])  # left turn from the origin heading east
    r = np.linalg.norm(pts - center, axis=1)
    assert r == pytest.approx(15.0 / w, rel=1e-6)


def test_mixed_team_spawn_remove_and_wind():
    sim = TeamSimulator(scenario(VehicleSpec("a", "zagi_mav", (0.0, 0.0, 100.0), 0.0, 15.0)))
    sim.add_vehicle(VehicleSpec("b", "unicycle", (100.0, 0.0, 100.0), math.pi / 2, 15.0))
    with pytest.raises(ValueError, match="already exists"):
        sim.add_vehicle(VehicleSpec("b", "unicycle", (0.0, 0.0, 0.0), 0.0, 15.0))
    with pytest.raises(ValueError, match="unknown model"):
        sim.add_vehicle(VehicleSpec("c", "cessna", (0.0, 0.0, 0.0), 0.0, 15.0))
    with pytest.raises(ValueError, match="non-finite"):
        sim.add_vehicle(VehicleSpec("c", "unicycle", (0.0, math.nan, 0.0), 0.0, 15.0))
    sim.set_wind((0.0, 4.0, 0.0))
    for _ in range(120):
        sim.step()
    s = sim.states()
    assert set(s) == {"a", "b"}
    assert s["b"].velocity[1] == pytest.approx(15.0 + 4.0)  # heading north with a 4 m/s wind from the south
    sim.remove_vehicle("a")
    assert set(sim.states()) == {"b"}
    with pytest.raises(ValueError, match="no vehicle 'a'"):
        sim.remove_vehicle("a")


def test_targets_move_with_constant_velocity_and_bad_setpoints_are_named():
    sim = TeamSimulator(scenario(VehicleSpec("u1", "unicycle", (0.0, 0.0, 100.0), 0.0, 15.0)))
    for _ in range(240):
        sim.step()
    (t1,) = sim.targets()
    assert t1.position == pytest.approx([2.0, 0.0, 0.0])
    assert "non-finite yaw" in check_setpoint(Setpoint(MODE_HEADING_ALT_SPEED, math.nan, 0.0, 100.0, 15.0))
    assert "negative" in check_setpoint(Setpoint(MODE_HEADING_ALT_SPEED, 0.0, 0.0, 100.0, -1.0))


def test_multirotor_in_a_mixed_team_flies_the_heading_speed_setpoint():
    sim = TeamSimulator(
        scenario(
            VehicleSpec("mav", "zagi_mav", (0.0, 0.0, 100.0), 0.0, 15.0),
            VehicleSpec("quad", "f450", (50.0, 0.0, 30.0), 0.0, 0.0),
        )
    )
    sim.set_command("quad", HeadingAltSpeedCommand(yaw=math.pi / 2, yaw_rate=0.0, altitude=40.0, airspeed=5.0))
    for _ in range(int(15 * sim.physics_rate)):
        sim.step()
    q = sim.states()["quad"]
    assert q.velocity[:2] == pytest.approx([0.0, 5.0], abs=0.3)  # 5 m/s north
    assert q.position[2] == pytest.approx(40.0, abs=1.0)


def test_engine_out_and_stuck_aileron_act_from_the_next_physics_step():
    sim = TeamSimulator(scenario(VehicleSpec("a", "zagi_mav", (0.0, 0.0, 100.0), 0.0, 15.0)))
    for _ in range(60):
        sim.step()
    v = sim.vehicles["a"]
    f = sim.inject_fault("a", "engine_out")
    assert f.onset == pytest.approx(sim.t)
    sim.step()
    assert v.aircraft.last_command.throttle == 0.0  # no thrust from the first step after injection
    assert sim.active_faults("a")[0].fault == "engine_out"
    speeds = []
    for _ in range(int(3 * sim.physics_rate)):
        sim.step()
        speeds.append(sim.states()["a"].airspeed)
    assert v.throttle > 0.9  # the autopilot asks for full throttle in vain
    sim.inject_fault("a", "surface_stuck", magnitude=0.3, duration=0.5)
    sim.step()
    assert v.aircraft.last_command.aileron == pytest.approx(0.3)
    for _ in range(int(0.6 * sim.physics_rate)):
        sim.step()
    assert [x.fault for x in sim.active_faults("a")] == ["engine_out"]  # the stuck aileron cleared


def test_fault_requests_are_checked():
    sim = TeamSimulator(scenario(VehicleSpec("u", "unicycle", (0.0, 0.0, 100.0), 0.0, 15.0)))
    with pytest.raises(ValueError, match="no vehicle 'x'"):
        sim.inject_fault("x", "engine_out")
    with pytest.raises(ValueError, match="unknown fault"):
        sim.inject_fault("u", "meteor")
    with pytest.raises(ValueError, match="not modelled for unicycle"):
        sim.inject_fault("u", "engine_out")
    assert sim.inject_fault("u", "heartbeat_loss").fault == "heartbeat_loss"
