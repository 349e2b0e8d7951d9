"""Scenario obstacles: constant-velocity spheres in the simulator core; bad specs rejected naming file and key."""

from __future__ import annotations

import numpy as np
import pytest

from uav_sim_bridge.scenario import ConfigError, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

SCENARIO = """
name: obstacles
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
obstacles:
  - OBSTACLE
vehicles:
  - {id: uav1, model: unicycle, position: [0.0, 0.0, 80.0], yaw: 0.0, airspeed: 15.0}
"""


def test_obstacles_move_at_constant_velocity_with_their_radius(tmp_path):
    f = tmp_path / "o.yaml"
    f.write_text(
        SCENARIO.replace(
            "OBSTACLE", "{id: ob1, position: [100.0, -50.0, 80.0], radius: 30.0, velocity: [0.0, 10.0, 0.0]}"
        )
    )
    sim = TeamSimulator(load_scenario(f))
    for _ in range(int(round(2.0 * sim.physics_rate))):
        sim.step()
    (ob,) = sim.obstacles()
    assert ob.id == "ob1" and ob.radius == 30.0
    np.testing.assert_allclose(ob.position, [100.0, -50.0 + 10.0 * sim.t, 80.0])
    np.testing.assert_allclose(ob.velocity, [0.0, 10.0, 0.0])
    f.write_text(SCENARIO.replace("OBSTACLE", "{id: ob2, position: [1.0, 2.0, 3.0], radius: 5.0}"))
    (ob,) = TeamSimulator(load_scenario(f)).obstacles()
    np.testing.assert_allclose(ob.velocity, 0.0)


@pytest.mark.parametrize(
    "spec,key",
    [
        ("{id: ob1, position: [0.0, 0.0, 80.0], radius: 0.0}", "radius"),
        ("{id: ob1, position: [0.0, 0.0, 80.0], radius: .nan}", "radius"),
        ("{id: ob1, position: [0.0, 0.0, 80.0]}", "radius"),
        ("{id: ob1, position: [0.0, .nan, 80.0], radius: 3.0}", "position"),
        ("{id: uav1, position: [0.0, 0.0, 80.0], radius: 3.0}", "id"),
        ("{id: ob1, position: [0.0, 0.0, 80.0], radius: 3.0, colour: red}", "colour"),
    ],
)
def test_a_bad_obstacle_is_rejected_naming_file_and_key(tmp_path, spec, key):
    f = tmp_path / "bad_obstacle.yaml"
    f.write_text(SCENARIO.replace("OBSTACLE", spec))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert "bad_obstacle.yaml" in msg and key in msg, msg
