"""``ros2 run uav_team_bringup team TEAMFILE [options]``: plan a team from its team file and run it supervised.

TEAMFILE is a path or the name of an installed team file (share/uav_team_bringup/teams: ``default``,
``recon5``, ``circle5``). Options override the file; ``--set key.path=value`` overrides any key
(the value is YAML), e.g. ``--set levels.level1.parameters.bearing_sigma_deg=2.0``. ``--plan`` prints the
processes and exits. Exit status: the simulator's (0 when its duration ends), 1 when the team could not be
started or kept running, 2 for a bad team file or arguments, 128+N when stopped by signal N.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from uav_team_common.config_reader import ConfigError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: {message} (see --help)", file=sys.stderr)
        sys.exit(2)


def parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="team",
        description=__doc__.split("\n\n", 1)[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("teamfile", help="team file (YAML path) or the name of an installed one (e.g. default)")
    p.add_argument("--scenario", help="scenario (path or installed name): overrides the team file's")
    p.add_argument("--mission", help="mission (path or installed name): overrides the team file's")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="lockstep simulation (as fast as the team answers)")
    mode.add_argument("--realtime", action="store_true", help="real time (at --rtf)")
    p.add_argument("--rtf", type=float, help="real-time factor (real time only)")
    p.add_argument("--duration", type=float, help="s of simulated time (default: the scenario's)")
    p.add_argument("--level3", choices=("full", "planning", "none"), help="level 3: every agent, planning, or none")
    p.add_argument("--mcap", help="record the mission topics (or recording.topics) to this MCAP file")
    p.add_argument("--record", metavar="DIR", help="the simulator's trajectory CSV directory")
    p.add_argument("--logs", metavar="DIR", help="one log file per process (default: $ROS_LOG_DIR/uav_team_PID)")
    p.add_argument("--events", metavar="FILE", help="append supervision events as JSON lines")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="override a key")
    p.add_argument("--plan", action="store_true", help="print the processes that would run, and exit")
    p.add_argument(
        "--wait-ready",
        action="store_true",
        help="start nothing: wait until the team's stage-0 processes listen, exit 0 (1 on timeout); for team.launch.py",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    from uav_team_bringup.planner import describe, plan_team
    from uav_team_bringup.teamfile import default_resolver, load_team

    args = parser().parse_args(sys.argv[1:] if argv is None else argv)
    sets: list[str] = []
    if args.scenario:
        sets.append(f"scenario={_quoted(_path_arg(args.scenario))}")
    if args.mission:
        sets.append(f"mission={_quoted(_path_arg(args.mission))}")
    if args.lockstep:
        sets.append("clock.mode=lockstep")
    if args.realtime:
        sets.append("clock.mode=realtime")
    if args.rtf is not None:
        sets.append(f"clock.real_time_factor={args.rtf!r}")
    if args.duration is not None:
        sets.append(f"clock.duration={args.duration!r}")
    if args.level3:
        sets.append(f"levels.level3={args.level3}")
    if args.mcap:
        sets.append(f"recording.mcap={_quoted(str(Path(args.mcap).resolve()))}")
    if args.record:
        sets.append(f"recording.record_dir={_quoted(str(Path(args.record).resolve()))}")
    sets += args.sets
    try:
        path = Path(args.teamfile)
        if not path.exists() and "/" not in args.teamfile and not args.teamfile.endswith(".yaml"):
            path = default_resolver("team", args.teamfile)
        team = load_team(path, sets)
        logs = Path(args.logs or Path(os.environ.get("ROS_LOG_DIR", "/tmp")) / f"uav_team_{os.getpid()}").resolve()
        specs = plan_team(team, logs)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"team: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 (e.g. a package not found by the resolver)
        print(f"team: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    if args.plan:
        print(describe(specs))
        return 0

    import rclpy

    from uav_team_bringup.supervisor import Supervisor, wait_ready

    rclpy.init(args=[])
    node = rclpy.create_node("_team_bringup", namespace="/team")
    try:
        if args.wait_ready:
            return wait_ready(specs, node, team.supervision.ready_timeout)
        sup = Supervisor(specs, team.supervision, logs, Path(args.events) if args.events else None, graph=node)
        vehicles = ",".join(next((s.vehicles for s in specs if s.level == "sim"), ()))
        mode = "lockstep" if team.lockstep else f"real time x{team.real_time_factor:g}"
        print(f"[team] {team.name}: vehicles {vehicles}; {mode}; {len(specs)} processes; logs in {logs}", flush=True)
        return sup.run()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _path_arg(s: str) -> str:
    """A path given on the command line is relative to the working directory; a bare name (``circle5`` or
    ``circle5.yaml`` that is no file here) is an installed one."""
    if "/" not in s and s.endswith(".yaml") and not Path(s).exists():
        return s[: -len(".yaml")]
    return str(Path(s).resolve()) if "/" in s or s.endswith(".yaml") else s


def _quoted(s: str) -> str:
    return "'" + s.replace("'", "''") + "'"


if __name__ == "__main__":
    sys.exit(main())
