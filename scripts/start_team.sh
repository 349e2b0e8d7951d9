#!/usr/bin/env bash
# Start a simulated team from a scenario and a mission: a thin wrapper of the bring-up,
#   ros2 run uav_team_bringup team default --scenario SCENARIO --mission MISSION ...
# (uav_team_bringup/teams/default.yaml: network emulator, level-1/2 stacks for every vehicle of the
# scenario, level-3 mission planning). The supervisor starts every process in its own process group,
# waits until the team listens, then starts the simulator, restarts a process that dies, and ends when
# the simulator ends (its scenario duration; exit status: the simulator's) or on Ctrl-C / SIGTERM.
#
#   scripts/start_team.sh SCENARIO MISSION [--lockstep] [--rtf X] [--record DIR] [--logs DIR] [--duration S]
#                         [--level3-stack] [--mcap FILE] [--bearing-sigma DEG] [-- TEAM-OPTIONS...]
#
# SCENARIO / MISSION: YAML paths (a bare scenario name is looked up in share/uav_sim_bridge/scenarios).
# --level3-stack: every level-3 agent (level3_stack) instead of mission planning alone. --mcap FILE:
# record the mission's topics (plan, tasks, status, faults, tracks, performance, ground truth).
# --bearing-sigma DEG: Gaussian noise of the sensing agents' bearings (default: the agent's own).
# After --, options go to `team` as they are (e.g. --set levels.level2.shards=per_vehicle; team --help).
# Source scripts/env.sh first. docs/bringup.md describes the team file and the supervision.
set -euo pipefail

usage() { sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
[ $# -ge 2 ] || usage
SCENARIO="$1"; MISSION="$2"; shift 2
ARGS=(--scenario "$SCENARIO" --mission "$MISSION" --logs "${ROS_LOG_DIR:-/tmp}/uav_team_$$")
while [ $# -gt 0 ]; do
  case "$1" in
    --lockstep) ARGS+=(--lockstep); shift;;
    --rtf) [ $# -ge 2 ] || usage; ARGS+=(--rtf "$2"); shift 2;;
    --record) [ $# -ge 2 ] || usage; ARGS+=(--record "$2"); shift 2;;
    --logs) [ $# -ge 2 ] || usage; ARGS+=(--logs "$2"); shift 2;;
    --duration) [ $# -ge 2 ] || usage; ARGS+=(--duration "$2"); shift 2;;
    --level3-stack) ARGS+=(--level3 full); shift;;
    --mcap) [ $# -ge 2 ] || usage; ARGS+=(--mcap "$2"); shift 2;;
    --bearing-sigma) [ $# -ge 2 ] || usage; ARGS+=(--set "levels.level1.parameters.bearing_sigma_deg=$2"); shift 2;;
    --) shift; ARGS+=("$@"); break;;
    *) usage;;
  esac
done
command -v ros2 >/dev/null || { echo "ros2 not found: source scripts/env.sh first" >&2; exit 2; }
exec ros2 run uav_team_bringup team default "${ARGS[@]}"
