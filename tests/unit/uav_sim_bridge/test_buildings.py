"""Buildings as boxes, collisions with them and the ground, and the scenario keys of the world (motions, buildings)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.buildings import Building, collisions
from uav_sim_bridge.scenario import ConfigError, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator


def test_a_rotated_box_contains_what_is_inside_it():
    b = Building("b1", (100.0, 50.0), (40.0, 10.0), 30.0, math.radians(90.0))  # long side now north-south
    inside = [[100.0, 65.0, 10.0], [104.0, 50.0, 29.0]]
    outside = [[115.0, 50.0, 10.0], [100.0, 50.0, 31.0], [100.0, 50.0, -0.5]]
    assert b.contains(inside).all() and not b.contains(outside).any()
    with pytest.raises(ValueError, match="size"):
        Building("b2", (0.0, 0.0), (0.0, 5.0), 10.0)


def test_collisions_name_the_building_or_the_ground():
    b = Building("tower", (0.0, 0.0), (10.0, 10.0), 50.0)
    got = collisions(["uav1", "uav2", "uav3"], [[1.0, 1.0, 20.0], [100.0, 0.0, -3.0], [100.0, 0.0, 20.0]], (b,), -1.0)
    assert got == {"uav1": "building tower", "uav2": "ground"}


WORLD = """
name: world
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
targets:
  - {id: t1, position: [0.0, 0.0, 0.0], waypoints: [[100.0, 0.0, 0.0]], speed: 2.0}
  - {id: t2, position: [50.0, 0.0, 0.0], circle: {center: [0.0, 0.0, 0.0], radius: 50.0, speed: 5.0, clockwise: true}}
obstacles:
  - {id: ob1, position: [0.0, 0.0, 100.0], radius: 10.0, waypoints: [[0.0, 100.0, 100.0]], speed: 10.0, loop: true}
buildings:
  - {id: b1, center: [200.0, 0.0], size: [20.0, 20.0], height: 150.0}
vehicles:
  - {id: uav1, model: unicycle, position: [0.0, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}
"""


def test_targets_and_obstacles_follow_their_motions_and_a_vehicle_flying_into_a_building_is_reported(tmp_path):
    f = tmp_path / "world.yaml"
    f.write_text(WORLD)
    sim = TeamSimulator(load_scenario(f))
    assert sim.check_collisions() == []
    steps_per_s = int(round(sim.physics_rate))
    for _ in range(10 * steps_per_s):
        sim.step()
    t1, t2 = sim.targets()
    np.testing.assert_allclose(t1.position, [20.0, 0.0, 0.0], atol=1e-6)  # 2 m/s along the leg for 10 s
    assert math.hypot(*t2.position[:2]) == pytest.approx(50.0) and t2.position[1] < 0.0  # clockwise from east
    (ob1,) = sim.obstacles()
    np.testing.assert_allclose(ob1.position, [0.0, 100.0, 100.0], atol=1e-6)  # 100 m in 10 s: at the waypoint
    hits = []
    for _ in range(5 * steps_per_s):  # the unicycle flies east at 15 m/s into b1 (x = 190 m at t = 12.7 s)
        sim.step()
        hits += sim.check_collisions()
    assert hits == [("uav1", "building b1")], hits


@pytest.mark.parametrize(
    "replace,key",
    [
        ("waypoints: [[100.0, 0.0, 0.0]], speed: 2.0}", "speed"),  # waypoints without a speed
        ("speed: 2.0}", "velocity"),  # waypoints and a velocity
        ("size: [20.0, 20.0]", "size"),
        ("height: 150.0", "height"),
        ("radius: 50.0, speed: 5.0", "radius"),
    ],
)
def test_bad_world_keys_are_rejected_naming_file_and_key(tmp_path, replace, key):
    bad = {
        "waypoints: [[100.0, 0.0, 0.0]], speed: 2.0}": "waypoints: [[100.0, 0.0, 0.0]]}",
        "speed: 2.0}": "speed: 2.0, velocity: [1.0, 0.0, 0.0]}",
        "size: [20.0, 20.0]": "size: [20.0, 0.0]",
        "height: 150.0": "height: -3.0",
        "radius: 50.0, speed: 5.0": "radius: .nan, speed: 5.0",
    }[replace]
    f = tmp_path / "bad_world.yaml"
    f.write_text(WORLD.replace(replace, bad, 1))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert "bad_world.yaml" in msg and key in msg, msg
