"""The team file reader: strict keys and types, --set overrides, names resolved, hostile files refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from uav_team_bringup.teamfile import apply_sets, load_team, read_raw
from uav_team_common.config_reader import ConfigError

REPO = Path(__file__).resolve().parents[3]
TEAMS = REPO / "uav_team_bringup" / "teams"


def resolver(kind: str, name: str) -> Path:
    sub = {"scenario": "uav_sim_bridge/scenarios", "mission": "uav_level3_planning/missions"}[kind]
    return REPO / sub / f"{name}.yaml"


def write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "team.yaml"
    f.write_text(text)
    return f


def test_the_reference_team_file_reads_with_the_scenario_and_mission_by_name():
    t = load_team(TEAMS / "recon5.yaml", resolver=resolver)
    assert t.name == "recon5" and t.lockstep and t.level3 == "full"
    assert t.scenario == REPO / "uav_sim_bridge/scenarios/recon5.yaml"
    assert t.mission == REPO / "uav_level3_planning/missions/recon5.yaml"
    assert t.network.enabled and t.level1.shards == 1 and t.level2.shards == 1


def test_every_installed_team_file_reads(tmp_path):
    files = sorted(TEAMS.glob("*.yaml"))
    assert len(files) >= 3
    for f in files:
        t = load_team(f, ["scenario=circle5"], resolver=resolver)
        assert t.scenario is not None and t.scenario.exists(), f


def test_relative_paths_are_relative_to_the_team_file(tmp_path):
    t = load_team(write(tmp_path, "scenario: sub/s.yaml\nmission: ../m.yaml\n"), resolver=resolver)
    assert t.scenario == tmp_path / "sub/s.yaml" and t.mission == tmp_path / "../m.yaml"


def test_sets_override_nested_keys_with_yaml_values(tmp_path):
    f = write(tmp_path, "scenario: circle5\nlevels: {network: true, level1: {shards: 1}}\n")
    t = load_team(
        f,
        ["clock.mode=lockstep", "levels.level1.shards=per_vehicle", "levels.network=false",
         "levels.level1.parameters.bearing_sigma_deg=2.0", "levels.level2.remap.comm/rx=/team/comm/broadcast"],
        resolver=resolver,
    )  # fmt: skip
    assert t.lockstep and t.level1.shards == 0 and not t.network.enabled
    assert t.level1.parameters == {"bearing_sigma_deg": 2.0}
    assert t.level2.remap == {"comm/rx": "/team/comm/broadcast"}


@pytest.mark.parametrize(
    "text, where",
    [
        ("scenario: circle5\nclok: {mode: lockstep}\n", "unknown key"),
        ("scenario: circle5\nclock: {mode: fast}\n", "clock.mode: expected one of lockstep, realtime"),
        ("scenario: circle5\nclock: {real_time_factor: 1.0e+9}\n", "clock.real_time_factor: must be <= 1000"),
        ("scenario: circle5\nclock: {real_time_factor: .nan}\n", "expected a finite number"),
        ("scenario: circle5\nlevels: {level1: {shards: -1}}\n", "levels.level1.shards"),
        ("scenario: circle5\nlevels: {level1: {shards: 100000}}\n", "levels.level1.shards"),
        ("scenario: circle5\nlevels: {level1: {hosts: [[uav1], []]}}\n", "levels.level1.hosts[1]"),
        ("scenario: circle5\nlevels: {level1: {parameters: {rate: {a: 1}}}}\n", "levels.level1.parameters.rate"),
        ("scenario: circle5\nlevels: {level1: {parameters: {'bad name': 1}}}\n", "expected a parameter name"),
        ("scenario: circle5\nlevels: {level3: sometimes}\n", "levels.level3.stack: expected one of"),
        ("scenario: circle5\nlevels: {network: {shards: 2}}\n", "levels.network"),
        ("scenario: circle5\nmavlink: {links: [uav1]}\n", "mavlink.links[0]"),
        ("scenario: circle5\nrecording: {topics: [team/plan]}\n", "recording.topics[0]"),
        ("scenario: circle5\nsupervision: {backoff_initial: 5.0, backoff_max: 1.0}\n", "supervision.backoff_max"),
        ("scenario: circle5\noverrides: {f450: {'bad agent!': {rate: 1}}}\n", "overrides.f450"),
        ("clock: {mode: lockstep}\n", "scenario: required key is missing"),
        ("scenario: circle5\nscenario: recon5\n", "duplicate key 'scenario'"),
        ("a: &x [1, 2]\nb: *x\nscenario: circle5\n", "aliases"),
        ("- 1\n- 2\n", "expected a mapping at the top level"),
        ("scenario: [\n", "malformed YAML"),
    ],
)
def test_a_bad_team_file_is_refused_with_the_key_and_the_reason(tmp_path, text, where):
    with pytest.raises(ConfigError) as e:
        load_team(write(tmp_path, text), resolver=resolver)
    assert where in str(e.value)
    assert len(str(e.value)) < 400  # a short message, never the whole file


def test_an_oversized_team_file_is_refused_before_it_is_parsed(tmp_path):
    f = tmp_path / "big.yaml"
    f.write_text("scenario: circle5\n" + "#" * (2 << 20))
    with pytest.raises(ConfigError, match="larger than"):
        read_raw(f)


@pytest.mark.parametrize("bad", ["noequals", "a..b=1", "clock.mode=[", "=3"])
def test_a_bad_set_is_refused(bad):
    with pytest.raises(ConfigError):
        apply_sets({}, [bad])


def test_set_into_a_scalar_is_refused():
    with pytest.raises(ConfigError, match="not a mapping"):
        apply_sets({"clock": 3}, ["clock.mode=lockstep"])
