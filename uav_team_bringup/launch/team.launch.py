"""ros2 launch uav_team_bringup team.launch.py team:=recon5 [scenario:=...] [mission:=...] [lockstep:=true]
[logs:=DIR] [sets:="key.path=value;key.path=value"]

A thin shell over the same planner as ``ros2 run uav_team_bringup team`` (for machines with ros2 launch):
the planner's stage-0 processes start at once (respawned with the team file's initial back-off when
they die, where the supervisor would double it); ``team --wait-ready`` waits until they listen; then
the simulator starts, and its exit shuts the launch down. Readiness, back-off doubling, give-up and
rejoin detection are the supervisor's (docs/bringup.md); prefer ``ros2 run uav_team_bringup team``.
Not run in this repository's tests (the pip-wheel ROS 2 has no ros2 launch).
"""

from __future__ import annotations

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, ExecuteProcess, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration

ARGS = {
    "team": ("default", "team file: a path or an installed name"),
    "scenario": ("", "scenario (path or installed name), overrides the team file's"),
    "mission": ("", "mission (path or installed name), overrides the team file's"),
    "lockstep": ("", "true / false: overrides the team file's clock.mode"),
    "logs": ("/tmp/uav_team_launch", "directory of the generated parameter files"),
    "sets": ("", "key.path=value overrides, separated by ';'"),
}


def _team(context):
    from uav_team_bringup.planner import plan_team
    from uav_team_bringup.teamfile import default_resolver, load_team

    a = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    path = Path(a["team"])
    if not path.exists() and "/" not in a["team"]:
        path = default_resolver("team", a["team"])
    sets = [s for s in a["sets"].split(";") if s]
    for key in ("scenario", "mission"):
        if a[key]:
            sets.append(f"{key}='{a[key]}'")
    if a["lockstep"]:
        sets.append(f"clock.mode={'lockstep' if a['lockstep'].lower() == 'true' else 'realtime'}")
    team = load_team(path, sets)
    specs = plan_team(team, a["logs"])
    for s in specs:
        for f, text in s.files.items():
            Path(f).parent.mkdir(parents=True, exist_ok=True)
            Path(f).write_text(text)
    delay = team.supervision.backoff_initial
    first = [
        ExecuteProcess(cmd=list(s.argv), name=s.name, output="screen", respawn=s.restart, respawn_delay=delay)
        for s in specs
        if s.stage == 0
    ]
    waiter_cmd = ["ros2", "run", "uav_team_bringup", "team", str(path), "--wait-ready"]
    waiter_cmd += [x for s in sets for x in ("--set", s)]
    waiter = ExecuteProcess(cmd=waiter_cmd, name="wait_ready", output="screen")
    later = [ExecuteProcess(cmd=list(s.argv), name=s.name, output="screen") for s in specs if s.stage == 1]
    actions = [*first, waiter, RegisterEventHandler(OnProcessExit(target_action=waiter, on_exit=later))]
    for s, act in zip([s for s in specs if s.stage == 1], later, strict=True):
        if s.ends_team:
            actions.append(
                RegisterEventHandler(OnProcessExit(target_action=act, on_exit=[EmitEvent(event=Shutdown())]))
            )
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=v, description=d) for k, (v, d) in ARGS.items()]
        + [OpaqueFunction(function=_team)]
    )
