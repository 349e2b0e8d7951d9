"""Adding a vehicle model is one catalog entry (and its factory): the simulator, level 1 and level 3 all take it.

The toy model below lives in this module only: a kinematic fixed wing (the seed-002 unicycle with its own
limits) registered at run time. Then the simulator spawns and steps it from a scenario file, level 1 flies
orders within its envelope, and level 3 plans with its defaults and capabilities. The second half checks
that every existing catalog entry agrees with every consumer, and that no consumer keeps its own list of
model names.
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uav_level1_vehicle.core import envelope as L1
from uav_level1_vehicle.core.vehicle_control import (
    ControllerConfig,
    Order,
    OrderRequest,
    VehicleController,
    VehicleSnapshot,
)
from uav_level3_planning.core import mission as L3
from uav_level3_planning.core.planner import plan_mission
from uav_sim_bridge import checkpoint
from uav_sim_bridge.models.kinematic_vehicles import UnicycleLimits, UnicycleVehicle
from uav_sim_bridge.scenario import ConfigError, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator
from uav_sim_bridge.vehicle_factories import Spawn, resolve_factory
from uav_team_common import vehicle_catalog as cat

ROOT = Path(__file__).resolve().parents[2]
G = 9.80665

# -- the toy model: this block is all a new model needs ------------------------------------------
TOY_LIMITS = UnicycleLimits(max_bank_deg=40.0, min_airspeed=8.0, max_airspeed=16.0, cruise_airspeed=12.0)


def make_toy(s: Spawn) -> UnicycleVehicle:
    """The simulator factory: a unicycle with the toy's limits."""
    v = s.spec
    return UnicycleVehicle(s.origin, v.position, v.yaw, v.airspeed, s.dt, s.wind, limits=TOY_LIMITS)


TOY = cat.VehicleModel(
    name="toy_glider",
    vehicle_class="kinematic",
    factory=f"{__name__}:make_toy",
    flies_as="fixed_wing",
    envelope=cat.EnvelopeLimits(
        min_speed=8.0,
        max_speed=16.0,
        cruise_speed=12.0,
        max_bank_deg=40.0,
        max_climb_rate=2.0,
        max_sink_rate=2.0,
        arrival_tolerance=8.0,
        altitude_tolerance=4.0,
    ),
    planning=cat.PlanningDefaults(speed=11.0, sensors=("camera",)),
    description="a test's kinematic glider",
)
# --------------------------------------------------------------------------------------------------

SCENARIO = """
name: toy
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
wind: [2.0, 0.0, 0.0]
turbulence: 0.5
vehicles:
  - {id: g1, model: toy_glider, position: [0.0, 0.0, 80.0], yaw: 0.0, airspeed: 12.0}
  - {id: uav1, model: unicycle, position: [0.0, 200.0, 80.0], yaw: 0.0, airspeed: 15.0}
"""

MISSION = """
mission_id: toy
vehicles:
  - {id: g1, model: toy_glider, home: [0.0, 0.0]}
  - {id: q1, model: f450, home: [50.0, 0.0]}
tasks:
  - {id: watch, type: orbit_point, point: [300.0, 0.0], radius: 60.0, altitude: 60.0, required: [fixed_wing, camera]}
"""


@pytest.fixture
def toy():
    cat.register_vehicle_model(TOY)
    yield TOY
    cat.unregister_vehicle_model(TOY.name)


def snap(speed=12.0, pos=(0.0, 0.0, 100.0), yaw=0.0):
    v = np.array([speed * math.cos(yaw), speed * math.sin(yaw), 0.0])
    return VehicleSnapshot(0.0, np.array(pos, dtype=float), yaw, yaw, speed, v, None)


def test_the_simulator_spawns_and_steps_the_registered_model(toy, tmp_path):
    f = tmp_path / "toy.yaml"
    f.write_text(SCENARIO)
    sc = load_scenario(f)
    sim = TeamSimulator(sc)
    g = sim.vehicles["g1"]
    assert isinstance(g, UnicycleVehicle) and g.limits is TOY_LIMITS
    assert sim.models["g1"] == "toy_glider" and "g1" in sim.gusts  # wind acts on it: its own gust stream
    assert g.envelope.max_speed == 16.0 and g.envelope.min_speed == 8.0
    x0 = float(sim.states()["g1"].position[0])
    for _ in range(int(2 * sim.physics_rate)):
        sim.step()
    s = sim.states()["g1"]
    assert float(s.position[0]) - x0 == pytest.approx(2 * (12.0 + 2.0), abs=1.0)  # 12 m/s airspeed + 2 m/s wind
    # a fixed-wing start needs an airspeed, and no MAVLink endpoint is simulated for it
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.replace("yaw: 0.0, airspeed: 12.0}", "yaw: 0.0}"))
    with pytest.raises(ConfigError, match="airspeed"):
        load_scenario(bad)
    bad.write_text(SCENARIO.replace("airspeed: 12.0}", "airspeed: 12.0, mavlink_port: 14600}"))
    with pytest.raises(ConfigError, match="MAVLink endpoints are simulated for the JSBSim models zagi_mav, f450"):
        load_scenario(bad)


def test_level1_flies_orders_within_the_models_envelope(toy):
    assert L1.vehicle_type_for_model("toy_glider") is L1.VehicleType.FIXED_WING
    c = VehicleController(ControllerConfig())
    assert c.set_vehicle_model("toy_glider") is L1.VehicleType.FIXED_WING
    env = c.envelope
    assert (env.min_speed, env.max_speed, env.cruise_speed, env.max_bank_deg) == (8.0, 16.0, 12.0, 40.0)
    c.set_home((0.0, 0.0, 100.0))
    ok, why = c.command(OrderRequest(Order.GOTO, (400.0, 0.0, 100.0), speed=9.0), snap())  # below the zagi's 14
    assert ok, why
    ok, why = c.command(OrderRequest(Order.GOTO, (400.0, 0.0, 100.0), speed=18.0), snap())
    assert not ok and why == "speed 18 m/s outside the fixed-wing envelope [8, 16] m/s"
    # 12^2 / (g tan 40 deg) = 17.5 m at its cruise speed: a 25 m orbit is fine (the zagi_mav needs 39.7 m)
    ok, why = c.command(OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=25.0), snap())
    assert ok, why
    ok, why = c.command(OrderRequest(Order.ORBIT, (400.0, 0.0, 100.0), radius=15.0), snap())
    assert not ok and "minimum turn radius 17.5 m" in why
    # a configured limit other than the type's default overrides the model's; the rest stay the model's
    c2 = VehicleController(ControllerConfig(fixed_wing=replace(L1.FIXED_WING, min_speed=10.0, cruise_speed=12.0)))
    c2.set_vehicle_model("toy_glider")
    assert (c2.envelope.min_speed, c2.envelope.max_speed, c2.envelope.max_bank_deg) == (10.0, 16.0, 40.0)
    # an override that contradicts the model: the type's configured envelope, and the reason
    c3 = VehicleController(ControllerConfig(fixed_wing=replace(L1.FIXED_WING, min_speed=17.0, cruise_speed=18.0)))
    with pytest.raises(ValueError, match="contradicts the model's"):
        c3.set_vehicle_model("toy_glider")
    assert c3.vehicle_type is L1.VehicleType.FIXED_WING and c3.envelope.min_speed == 17.0


def test_level3_plans_with_the_models_defaults_and_capabilities(toy, tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(MISSION)
    m = L3.load_mission(f)
    g = m.info("g1")
    assert g.capabilities == frozenset({"fixed_wing", "camera"}) and g.speed == 11.0
    assert g.min_turn_radius == pytest.approx(11.0**2 / (G * math.tan(math.radians(40.0))))
    plan = plan_mission(m, {"g1": (0.0, 0.0), "q1": (50.0, 0.0)})
    assert plan.unassigned == ()
    assert [p.task.id for p in plan.assignments["g1"]] == ["watch"]  # the only capable vehicle


def test_an_unregistered_model_is_refused_everywhere_naming_the_known_ones(tmp_path):
    with pytest.raises(ValueError, match=r"unknown model 'toy_glider' \(known: zagi_mav, f450, unicycle"):
        cat.vehicle_model("toy_glider")
    f = tmp_path / "toy.yaml"
    f.write_text(SCENARIO)
    with pytest.raises(ConfigError, match="expected one of zagi_mav, f450, unicycle, point_mass, chain4"):
        load_scenario(f)
    assert L1.vehicle_type_for_model("toy_glider") is None
    f.write_text(MISSION)
    with pytest.raises(ConfigError, match=r"unknown model 'toy_glider' \(known: zagi_mav, f450, unicycle\)"):
        L3.load_mission(f)


def test_registration_checks_an_entry():
    with pytest.raises(ValueError, match="already registered"):
        cat.register_vehicle_model(cat.vehicle_model("zagi_mav"))
    with pytest.raises(ValueError, match="envelope exactly when flies_as"):
        replace(TOY, envelope=None)
    with pytest.raises(ValueError, match="factory must be"):
        replace(TOY, factory="no_colon")
    with pytest.raises(ValueError, match="hovers exactly when it flies as a multirotor"):
        replace(TOY, hovering=True)
    with pytest.raises(ValueError, match="plans only for models level 1 flies"):
        replace(TOY, flies_as=None, envelope=None)
    with pytest.raises(ValueError, match="cruise speed"):
        replace(TOY.envelope, cruise_speed=20.0)


# -- the catalog agrees with every consumer -------------------------------------------------------
MODELS = tuple(cat.vehicle_models().values())


@pytest.mark.parametrize("m", MODELS, ids=lambda m: m.name)
def test_every_catalog_model_is_read_alike_by_the_simulator_level1_and_level3(m, tmp_path):
    # simulator: the scenario accepts it; airspeed 0 only for a hovering model; a MAVLink port only if served
    resolve_factory(m)  # the factory resolves (not called here: JSBSim models take a while)
    f = tmp_path / "s.yaml"
    body = f"""
name: one
origin: {{lat: 47.4, lon: 8.5, alt: 488.0}}
duration: 0.0
vehicles:
  - {{id: v1, model: {m.name}, position: [0.0, 0.0, 50.0], yaw: 0.0{{extra}}}}
"""
    f.write_text(body.replace("{extra}", ", airspeed: 15.0"))
    assert load_scenario(f).vehicles[0].model == m.name
    f.write_text(body.replace("{extra}", ""))
    if m.hovering:
        assert load_scenario(f).vehicles[0].airspeed == 0.0
    else:
        with pytest.raises(ConfigError, match="airspeed"):
            load_scenario(f)
    f.write_text(body.replace("{extra}", ", airspeed: 15.0, mavlink_port: 14600"))
    if m.mavlink:
        assert load_scenario(f).vehicles[0].mavlink_port == 14600
    else:
        with pytest.raises(ConfigError, match="MAVLink endpoints are simulated"):
            load_scenario(f)
    # level 1: the vehicle type and envelope
    vt = L1.vehicle_type_for_model(m.name)
    assert vt == (None if m.flies_as is None else L1.VehicleType(m.flies_as))
    if m.envelope is not None:
        c = VehicleController(ControllerConfig())
        c.set_vehicle_model(m.name)
        assert c.envelope == L1.envelope_from_limits(m.envelope)
    # level 3: the planning defaults
    if m.planning is None:
        with pytest.raises(ValueError, match="no planning defaults"):
            L3.model_defaults(m.name)
    else:
        d = L3.model_defaults(m.name)
        assert d["speed"] == m.planning.speed and tuple(d["capabilities"]) == m.capabilities
        assert d["max_bank_deg"] == m.planning_bank_deg
    # checkpoint: a resumable model hovers in the checkpoint exactly when the catalog says it hovers
    if m.name in checkpoint.RESUMABLE_MODELS:
        assert (m.name in checkpoint.HOVER_MODELS) == m.hovering


def test_todays_models_keep_todays_values():
    z, f, u, p, c = (cat.vehicle_model(n) for n in ("zagi_mav", "f450", "unicycle", "point_mass", "chain4"))
    assert list(cat.vehicle_models()) == ["zagi_mav", "f450", "unicycle", "point_mass", "chain4"]
    assert [m.name for m in MODELS if m.hovering] == ["f450", "point_mass", "chain4"]
    assert [m.name for m in MODELS if m.mavlink] == ["zagi_mav", "f450"]
    assert [m.name for m in MODELS if not m.wind] == ["chain4"]
    assert L1.FIXED_WING == L1.Envelope() == L1.envelope_from_limits(z.envelope) == L1.envelope_from_limits(u.envelope)
    assert L1.MULTIROTOR == L1.Envelope(0.0, 10.0, 5.0, 30.0, 3.0, 2.0, 2.0, 1.0)
    assert p.flies_as is None and c.flies_as is None  # guidance only: level 1 refuses orders, level 3 plans none
    assert (z.planning.speed, u.planning.speed, f.planning.speed) == (15.0, 15.0, 8.0)
    assert (z.planning_bank_deg, u.planning_bank_deg, f.planning_bank_deg) == (30.0, 30.0, 0.0)
    assert checkpoint.RESUMABLE_MODELS == ("zagi_mav", "unicycle", "f450", "point_mass")
    assert checkpoint.HOVER_MODELS == ("f450", "point_mass")


#: The consumers of the catalog: none spells a model name (checkpoint.py keys the internal state it
#: saves per model: its keys must be catalog models, checked above and here).
CONSUMERS = (
    "uav_sim_bridge/uav_sim_bridge/scenario.py",
    "uav_sim_bridge/uav_sim_bridge/sim_core.py",
    "uav_sim_bridge/uav_sim_bridge/nodes/sim_bridge.py",
    "uav_level1_vehicle/uav_level1_vehicle/core/envelope.py",
    "uav_level1_vehicle/uav_level1_vehicle/core/vehicle_control.py",
    "uav_level1_vehicle/uav_level1_vehicle/nodes/vehicle_control_agent.py",
    "uav_level3_planning/uav_level3_planning/core/mission.py",
    "uav_level2_formation/uav_level2_formation/nodes/fdi_agent.py",
)


@pytest.mark.parametrize("path", CONSUMERS)
def test_no_consumer_keeps_a_private_model_list(path):
    names = set(cat.vehicle_models())
    tree = ast.parse((ROOT / path).read_text())
    spelled = sorted(
        f"{n.value!r} (line {n.lineno})"
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in names
    )
    assert not spelled, f"{path} spells model names {spelled}: read the vehicle catalog instead"
    assert not names & set(L1.GENERIC_MODEL_TYPES)  # level 1's generic names are not catalog models
    assert set(checkpoint.INTERNALS) <= names
