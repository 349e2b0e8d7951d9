"""The planner: a team -> the processes to start, in order, with their readiness and restart policy."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
import yaml

from uav_team_bringup.planner import LOCKSTEP_DEFAULTS, Endpoint, plan, plan_team, ros_value, vehicle_groups
from uav_team_bringup.teamfile import Hosting, load_team

REPO = Path(__file__).resolve().parents[3]
TEAMS = REPO / "uav_team_bringup" / "teams"
FIVE = [("uav1", "zagi_mav"), ("uav2", "zagi_mav"), ("uav3", "f450"), ("uav4", "f450"), ("uav5", "f450")]


def resolver(kind: str, name: str) -> Path:
    sub = {"scenario": "uav_sim_bridge/scenarios", "mission": "uav_level3_planning/missions"}[kind]
    return REPO / sub / f"{name}.yaml"


def team(*sets: str, file: Path = TEAMS / "default.yaml"):
    return load_team(file, ["scenario=circle5", *sets], resolver=resolver)


def by_name(specs):
    return {s.name: s for s in specs}


def ros_params(argv) -> dict[str, str]:
    out, it = {}, iter(argv)
    for a in it:
        if a == "-p":
            k, _, v = next(it).partition(":=")
            out[k] = v
    return out


def test_the_reference_team_plans_the_five_processes_with_the_simulator_last(tmp_path):
    specs = plan_team(load_team(TEAMS / "recon5.yaml", resolver=resolver), tmp_path)
    assert [s.name for s in specs] == ["network", "level1", "level2", "level3", "sim"]
    sim = specs[-1]
    assert sim.stage == 1 and sim.restart and sim.ends_team  # restarted after a crash, resuming its checkpoint
    assert ros_params(sim.argv)["checkpoint_file"] == str(tmp_path / "sim_checkpoint.json")
    assert "resume" not in ros_params(sim.argv) and ros_params(sim.restart_argv)["resume"] == "true"
    assert sim.restart_argv[: len(sim.argv)] == sim.argv
    assert all(s.stage == 0 and s.restart and not s.ends_team for s in specs[:-1])
    assert sim.argv[:4] == ("ros2", "run", "uav_sim_bridge", "sim_bridge")
    assert ros_params(sim.argv)["lockstep"] == "true"
    l3 = by_name(specs)["level3"]
    assert l3.argv[3] == "level3_stack" and ros_params(l3.argv)["position_wait"] == "30.0"
    assert ros_params(l3.argv)["vehicles"] == "[uav1,uav2,uav3,uav4,uav5]"
    l1 = by_name(specs)["level1"]
    assert l1.argv[4:6] == ("--vehicles", "uav1,uav2,uav3,uav4,uav5")


def test_lockstep_defaults_come_from_one_place_and_only_in_lockstep(tmp_path):
    lock = by_name(plan(team("clock.mode=lockstep"), FIVE, tmp_path))
    real = by_name(plan(team("clock.mode=realtime"), FIVE, tmp_path))
    assert ros_params(lock["level1"].argv)["lockstep_guidance_lag"] == ros_value(
        LOCKSTEP_DEFAULTS["level1"]["lockstep_guidance_lag"]
    )
    assert "lockstep_guidance_lag" not in ros_params(real["level1"].argv)
    assert "lockstep_guidance_lag" not in ros_params(lock["level2"].argv)
    # fdi_agent's wall-time bound: a lockstep run slower than real time is not a stalled loop
    assert ros_params(lock["level2"].argv)["loop_wall_late"] == ros_value(LOCKSTEP_DEFAULTS["level2"]["loop_wall_late"])
    assert "loop_wall_late" not in ros_params(real["level2"].argv)
    # the team file wins over the default
    mine = by_name(
        plan(team("clock.mode=lockstep", "levels.level1.parameters.lockstep_guidance_lag=0.5"), FIVE, tmp_path)
    )
    assert ros_params(mine["level1"].argv)["lockstep_guidance_lag"] == "0.5"


def test_every_process_but_the_simulator_runs_on_simulated_time(tmp_path):
    specs = plan(team("recording.mcap=/tmp/x.mcap", "mavlink.links=['uav1=udpin://127.0.0.1:20001']"), FIVE, tmp_path)
    for s in specs:
        assert (ros_params(s.argv).get("use_sim_time") == "true") == (s.name != "sim"), s.name


def test_readiness_is_every_vehicles_listening_topics(tmp_path):
    specs = by_name(plan(team("mission=orbit_t1"), FIVE, tmp_path, mission_vehicles=["uav1", "uav3"]))
    ids = [v for v, _ in FIVE]
    assert set(specs["level2"].ready) == {
        Endpoint("subscribers", f"/{v}/{t}") for v in ids for t in ("formation/command", "mission/task")
    }
    assert set(specs["level1"].ready) == {
        Endpoint("subscribers", f"/{v}/{t}") for v in ids for t in ("guidance/command", "sim/odom")
    }
    assert set(specs["network"].ready) == {Endpoint("publishers", f"/{v}/comm/rx") for v in ids}
    assert set(specs["level3"].ready) == {Endpoint("subscribers", f"/{v}/fdi/faults") for v in ("uav1", "uav3")}


def test_sharded_levels_split_the_vehicles_and_name_the_processes(tmp_path):
    specs = by_name(plan(team("levels.level1.shards=2", "levels.level2.shards=per_vehicle"), FIVE, tmp_path))
    assert specs["level1_0"].vehicles == ("uav1", "uav2", "uav3") and specs["level1_1"].vehicles == ("uav4", "uav5")
    assert [n for n in specs if n.startswith("level2")] == [f"level2_uav{k}" for k in range(1, 6)]
    assert specs["level2_uav4"].argv[4:6] == ("--vehicles", "uav4")
    assert all(e.topic.startswith("/uav4/") for e in specs["level2_uav4"].ready)


def test_random_shardings_partition_the_vehicles_in_order_into_near_equal_processes():
    rng = random.Random(11)
    for _ in range(500):
        n = rng.randint(1, 60)
        ids = [f"v{k}" for k in range(n)]
        shards = rng.randint(0, 80)
        groups = vehicle_groups(Hosting(shards=shards), ids, "level1")
        assert [v for g in groups for v in g] == ids, (n, shards)
        assert len(groups) == (n if shards == 0 else min(shards, n)), (n, shards)
        sizes = [len(g) for g in groups]
        assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1, (n, shards, sizes)


@pytest.mark.parametrize(
    "hosts, why",
    [
        ([["uav1", "uav2"], ["uav3", "uav4"]], "hosted nowhere"),
        ([["uav1", "uav2", "uav3"], ["uav3", "uav4", "uav5"]], "hosted twice"),
        ([["uav1", "uav2", "uav3", "uav4", "uav5", "uav9"]], "unknown vehicles"),
    ],
)
def test_explicit_hosts_must_host_every_vehicle_once(tmp_path, hosts, why):
    with pytest.raises(ValueError, match=why):
        plan(team(f"levels.level2.hosts={hosts}"), FIVE, tmp_path)


def test_explicit_hosts_give_one_process_per_group(tmp_path):
    specs = by_name(plan(team("levels.level2.hosts=[[uav1, uav3], [uav2, uav4, uav5]]"), FIVE, tmp_path))
    assert specs["level2_0"].vehicles == ("uav1", "uav3") and specs["level2_1"].vehicles == ("uav2", "uav4", "uav5")


def test_per_model_overrides_reach_only_that_models_vehicles_and_that_levels_agents(tmp_path):
    t = team(
        "overrides.f450.vehicle_control_agent.rate=25.0",
        "overrides.f450.fdi_agent.engine_confirm=2.0",
        "overrides.zagi_mav.*.some_flag=true",
    )
    specs = by_name(plan(t, FIVE, tmp_path))
    l1, l2 = specs["level1"], specs["level2"]
    (f1,) = l1.files
    assert l1.argv[-2:] == ("--params-file", f1) and Path(f1).parent == tmp_path / "params"
    c1 = yaml.safe_load(l1.files[f1])
    assert c1 == {
        "/uav3/vehicle_control_agent": {"ros__parameters": {"rate": 25.0}},
        "/uav4/vehicle_control_agent": {"ros__parameters": {"rate": 25.0}},
        "/uav5/vehicle_control_agent": {"ros__parameters": {"rate": 25.0}},
        "/uav1/*": {"ros__parameters": {"some_flag": True}},
        "/uav2/*": {"ros__parameters": {"some_flag": True}},
    }
    c2 = yaml.safe_load(next(iter(l2.files.values())))
    assert {k for k in c2 if "fdi_agent" in k} == {"/uav3/fdi_agent", "/uav4/fdi_agent", "/uav5/fdi_agent"}
    assert not any("vehicle_control" in k for k in c2)
    assert not specs["network"].files and not specs["sim"].files


def test_overrides_for_an_unknown_model_or_agent_are_refused(tmp_path):
    with pytest.raises(ValueError, match="model"):
        plan(team("overrides.no_such_model.fdi_agent.x=1"), FIVE, tmp_path)
    with pytest.raises(ValueError, match="unknown agents"):
        plan(team("overrides.f450.no_such_agent.x=1"), FIVE, tmp_path)


def test_levels_can_be_left_out_and_level3_chosen(tmp_path):
    specs = by_name(plan(team("levels.network=false", "levels.level3=none", "levels.level2=false"), FIVE, tmp_path))
    assert set(specs) == {"level1", "sim"}
    specs = by_name(plan(team("levels.level3=planning", "mission=orbit_t1"), FIVE, tmp_path))
    assert specs["level3"].argv[3] == "mission_planning_agent"
    assert ros_params(specs["level3"].argv)["mission_file"].endswith("orbit_t1.yaml")


def test_recording_records_the_mission_topics_unless_topics_are_named(tmp_path):
    specs = by_name(plan(team("recording.mcap=/tmp/run.mcap"), FIVE, tmp_path))
    rec = specs["recorder"]
    assert not rec.critical and rec.restart
    topics = ros_params(rec.argv)["topics"].strip("[]").split(",")
    assert "/team/plan" in topics and "/uav5/fdi/faults" in topics and "/uav3/mission/status" in topics
    specs = by_name(plan(team("recording.mcap=/tmp/run.mcap", "recording.topics=[/clock]"), FIVE, tmp_path))
    assert ros_params(specs["recorder"].argv)["topics"] == "[/clock]"


def test_mavlink_links_start_a_bridge_with_the_scenarios_origin(tmp_path):
    t = team("mavlink.links=['uav1=udpin://127.0.0.1:20001']", "levels.sim.enabled=false")
    specs = by_name(plan(t, FIVE, tmp_path, origin=(47.0, 8.0, 400.0)))
    p = ros_params(specs["mavlink"].argv)
    assert p["links"] == "[uav1=udpin://127.0.0.1:20001]" and p["origin_lat"] == "47.0"
    assert "sim" not in specs and "use_sim_time" not in p  # real autopilots: wall time
    with pytest.raises(ValueError, match="not in the scenario"):
        plan(team("mavlink.links=['uav9=udpin://127.0.0.1:20001']"), FIVE, tmp_path)


def test_parameter_values_are_written_as_ros_parses_them():
    assert ros_value(True) == "true" and ros_value(0.3) == "0.3" and ros_value(3) == "3"
    assert ros_value(["uav1", "uav2"]) == "[uav1,uav2]"
    assert ros_value("1.0") == "'1.0'"  # a string that looks like a number stays a string
    assert ros_value("/a/b.yaml") == "/a/b.yaml"


def test_a_scenario_without_vehicles_or_with_duplicates_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no vehicles"):
        plan(team(), [], tmp_path)
    with pytest.raises(ValueError, match="duplicate"):
        plan(team(), [("uav1", "f450"), ("uav1", "f450")], tmp_path)


def test_a_simulator_without_checkpoints_is_not_restarted(tmp_path):
    specs = by_name(plan_team(team("levels.sim.parameters={checkpoint_period: 0.0}"), tmp_path))
    assert not specs["sim"].restart and not specs["sim"].restart_argv and specs["sim"].ends_team
    specs = by_name(plan_team(team("levels.sim.parameters={checkpoint_file: /tmp/x.json}"), tmp_path))
    assert not specs["sim"].restart  # a checkpoint file of its own: not resumed by the bring-up
