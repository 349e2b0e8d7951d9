"""Bad configuration is refused before anything starts, with the file and the key named."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
GOOD = (DATA / "pair.yaml").read_text()

BAD_SCENARIOS = {
    "missing_key": (GOOD.replace("name: pair\n", ""), "name", "required key is missing"),
    "wrong_type": (
        GOOD.replace("airspeed: 15.0}\n  - {id: uav2", "airspeed: fast}\n  - {id: uav2"),
        "vehicles[0].airspeed",
        "expected a number",
    ),
    "nan": (
        GOOD.replace("position: [300.0, 0.0, 100.0]", "position: [300.0, .nan, 100.0]"),
        "vehicles[1].position",
        "finite",
    ),
    "unknown_model": (
        GOOD.replace("model: zagi_mav, position: [-300", "model: cessna, position: [-300"),
        "vehicles[0].model",
        "expected one of",
    ),
    "typo_key": (GOOD.replace("seed: 3", "sed: 3"), "sed", "unknown key"),
    "malformed_yaml": (GOOD.replace("targets:", "targets: [\n"), "", "malformed YAML"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_is_rejected_naming_file_and_key(launcher, probe, tmp_path, case):
    from rosgraph_msgs.msg import Clock

    from uav_team_common.names import CLOCK, CLOCK_QOS

    text, key, reason = BAD_SCENARIOS[case]
    f = tmp_path / f"{case}.yaml"
    f.write_text(text)
    clocks = probe.subscribe(Clock, CLOCK, CLOCK_QOS)
    sim = launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={f}", name="sim")
    rc = sim.wait(timeout=60.0)
    out = sim.output()
    assert rc == 2, out
    line = next(ln for ln in out.splitlines() if "refusing to start" in ln)
    assert str(f) in line and reason in line and (not key or f": {key}:" in line), line
    probe.spin_for(0.5)
    assert not clocks, "the simulator published /clock although its scenario was rejected"


def test_bad_mission_is_rejected_naming_file_and_key(launcher, tmp_path):
    f = tmp_path / "mission.yaml"
    text = (DATA / "pair_mission.yaml").read_text().replace("radius: 100.0", "radius: 20.0")
    f.write_text(text)
    l3 = launcher.run("uav_level3_planning", "mission_planning_agent", "-p", f"mission_file:={f}", name="l3")
    assert l3.wait(timeout=60.0) == 2, l3.output()
    assert f"{f}: tasks[0].formation.radius: 20 m is below the minimum turn radius" in l3.output()


def test_out_of_range_parameter_is_refused_with_its_name(launcher):
    vc = launcher.run(
        "uav_level1_vehicle", "vehicle_control_agent", "-r", "__ns:=/uav1", "-p", "max_bank_deg:=95.0", name="vc"
    )
    assert vc.wait(timeout=60.0) == 2, vc.output()
    assert "parameter 'max_bank_deg': 95.0 deg is above the maximum 80.0 deg" in vc.output()


def test_agent_outside_a_vehicle_namespace_is_refused(launcher):
    s = launcher.run("uav_level1_vehicle", "sensing_agent", name="sensing")
    assert s.wait(timeout=60.0) == 2, s.output()
    assert "must run in a vehicle namespace like /uav1" in s.output()


def test_teardown_leaves_no_node_process(ros_env, tmp_path):
    """The harness's stop() ends the whole process group of a running node."""
    from helpers.ros_harness import Launcher

    lch = Launcher(tmp_path)
    p = lch.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")
    assert p.alive()
    lch.stop_all()
    assert not p.alive(), "sim_bridge survived SIGTERM/SIGKILL of its process group"
    assert p.proc.poll() is not None
    assert shutil.which("ros2")
