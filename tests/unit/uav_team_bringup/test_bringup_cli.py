"""The `team` command line: --help, one-line errors with status 2, --plan without starting anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from uav_team_bringup.cli import main

REPO = Path(__file__).resolve().parents[3]
SCENARIO = REPO / "uav_sim_bridge" / "scenarios" / "circle5.yaml"
MISSION = REPO / "uav_level3_planning" / "missions" / "orbit_t1.yaml"


def test_help_answers(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0 and "TEAMFILE" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv", [[], ["t.yaml", "--bogus"], ["t.yaml", "--rtf", "fast"], ["t.yaml", "--lockstep", "--realtime"]]
)
def test_bad_arguments_give_one_line_and_status_2(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "see --help" in err


def test_a_bad_team_file_gives_one_line_and_status_2(tmp_path, capsys):
    f = tmp_path / "t.yaml"
    f.write_text(f"scenario: {SCENARIO}\nclock: {{mode: warp}}\n")
    assert main([str(f), "--plan"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "clock.mode" in err


def test_plan_prints_the_processes_with_command_line_overrides(tmp_path, capsys):
    f = tmp_path / "t.yaml"
    f.write_text("name: t\n")
    rc = main([str(f), "--scenario", str(SCENARIO), "--mission", str(MISSION), "--lockstep", "--plan",
               "--logs", str(tmp_path / "logs"), "--set", "levels.level2.shards=2"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "lockstep_guidance_lag:=0.3" in out and "level2_0" in out and "level2_1" in out
    assert out.index("sim (stage 1") > out.index("level3 (stage 0")
    assert not (tmp_path / "logs").exists()  # nothing started, nothing written
