"""Missions from hostile files: team size, ids, positions, infeasible no-fly zones, submit directories."""

from __future__ import annotations

import os

import pytest

from uav_level3_planning.core.mission import MAX_VEHICLES, allowed_mission_file, load_mission
from uav_team_common.config_reader import ConfigError

HEAD = "mission_id: m\nvehicles: [{vehicles}]\n"
TASK = "tasks:\n  - {{id: watch, type: orbit_point, point: [{x}, 0], radius: 60, altitude: 80}}\n"


def _write(tmp_path, text: str):
    f = tmp_path / "m.yaml"
    f.write_text(text)
    return f


def test_team_size_limit_and_ids(tmp_path):
    many = ", ".join(f"uav{i}" for i in range(MAX_VEHICLES + 1))
    with pytest.raises(ConfigError, match="exceed the limit"):
        load_mission(_write(tmp_path, HEAD.format(vehicles=many) + TASK.format(x=0)))
    for bad in ("'1uav'", "'uav/1'", "'" + "u" * 100 + "'"):
        with pytest.raises(ConfigError, match="vehicle id"):
            load_mission(_write(tmp_path, HEAD.format(vehicles=bad) + TASK.format(x=0)))
    assert load_mission(_write(tmp_path, HEAD.format(vehicles="uav1") + TASK.format(x=0))).vehicles == ("uav1",)


def test_positions_within_the_world(tmp_path):
    text = HEAD.format(vehicles="uav1") + "targets:\n  - {id: t1, position: [1.0e+30, 0, 0]}\n" + TASK.format(x=0)
    with pytest.raises(ConfigError, match="targets\\[0\\].position"):
        load_mission(_write(tmp_path, text))


def test_a_no_fly_zone_over_the_task_is_refused_with_the_reason(tmp_path):
    zone = "zones:\n  - {id: everything, kind: no_fly, center: [0, 0], radius: 50000}\n"
    with pytest.raises(ConfigError) as e:
        load_mission(_write(tmp_path, HEAD.format(vehicles="uav1") + zone + TASK.format(x=100)))
    assert "no feasible plan" in str(e.value) and "'watch'" in str(e.value) and "'everything'" in str(e.value)
    # the same zone elsewhere, or above the task's altitude, leaves the mission feasible
    far = "zones:\n  - {id: far, kind: no_fly, center: [0, 0], radius: 500}\n"
    load_mission(_write(tmp_path, HEAD.format(vehicles="uav1") + far + TASK.format(x=2000)))
    high = "zones:\n  - {id: high, kind: no_fly, center: [0, 0], radius: 50000, floor: 200, ceiling: 400}\n"
    load_mission(_write(tmp_path, HEAD.format(vehicles="uav1") + high + TASK.format(x=100)))


def test_submit_reads_only_configured_directories(tmp_path):
    ok_dir = tmp_path / "missions"
    ok_dir.mkdir()
    f = ok_dir / "m.yaml"
    f.write_text(HEAD.format(vehicles="uav1") + TASK.format(x=0))
    assert allowed_mission_file(str(f), [ok_dir]) == f.resolve()
    for bad in ("/etc/passwd", "/dev/zero", str(ok_dir / ".." / "x.yaml"), "", "a\0b"):
        with pytest.raises(ConfigError) as e:
            allowed_mission_file(bad, [ok_dir])
        assert "root:" not in str(e.value)
    link = ok_dir / "link.yaml"
    os.symlink("/etc/passwd", link)
    with pytest.raises(ConfigError, match="not in a mission directory"):
        allowed_mission_file(str(link), [ok_dir])
    with pytest.raises(ConfigError, match="not a regular file"):
        allowed_mission_file(str(ok_dir), [tmp_path])
