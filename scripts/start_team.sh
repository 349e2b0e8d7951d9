#!/usr/bin/env bash
# Start a simulated team: sim_bridge + network_emulator + the level-1/2 stacks for
# every vehicle of the scenario + level-3 mission planning, all with `ros2 run`, and wait until
# the simulator ends (its scenario duration) or Ctrl-C. Every process gets its
# own process group and is stopped with SIGTERM when this script ends.
#
#   scripts/start_team.sh SCENARIO MISSION [--lockstep] [--rtf X] [--record DIR] [--logs DIR] [--duration S]
#                         [--level3-stack] [--mcap FILE] [--bearing-sigma DEG]
#
# SCENARIO / MISSION: YAML paths (a bare scenario name is looked up in
# share/uav_sim_bridge/scenarios). --level3-stack: every level-3 agent (level3_stack:
# planning, knowledge fusion, situation, performance, QoS) instead of mission planning
# alone. --mcap FILE: record the mission's topics (plan, tasks, status, faults, tracks,
# performance, ground truth) with the recorder. --bearing-sigma DEG: Gaussian noise of the
# sensing agents' bearings (default: the agent's own). Source scripts/env.sh first.
set -euo pipefail

usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }
[ $# -ge 2 ] || usage
SCENARIO="$1"; MISSION="$2"; shift 2
LOCKSTEP=false; RTF=1.0; RECORD=""; LOGS="${ROS_LOG_DIR:-/tmp}/uav_team_$$"; DURATION=-1.0; L3STACK=false; MCAP=""; SENSING=()
while [ $# -gt 0 ]; do
  case "$1" in
    --lockstep) LOCKSTEP=true; shift;;
    --rtf) RTF="$2"; shift 2;;
    --record) RECORD="$2"; shift 2;;
    --logs) LOGS="$2"; shift 2;;
    --duration) DURATION="$2"; shift 2;;
    --level3-stack) L3STACK=true; shift;;
    --mcap) MCAP="$2"; shift 2;;
    --bearing-sigma) SENSING=(-p "bearing_sigma_deg:=$2"); shift 2;;
    *) usage;;
  esac
done
command -v ros2 >/dev/null || { echo "ros2 not found: source scripts/env.sh first" >&2; exit 2; }
mkdir -p "$LOGS"

# Vehicles come from the scenario; validate it before starting anything.
VEHICLES="$(python3 - "$SCENARIO" <<'PY'
import sys
from pathlib import Path
from ament_index_python.packages import get_package_share_directory
from uav_sim_bridge.scenario import ConfigError, load_scenario
p = Path(sys.argv[1])
if not p.exists() and not p.is_absolute():
    p = Path(get_package_share_directory("uav_sim_bridge")) / "scenarios" / p
try:
    print(",".join(load_scenario(p).vehicle_ids()))
except ConfigError as e:
    print(f"scenario rejected: {e}", file=sys.stderr)
    sys.exit(2)
PY
)"

PIDS=()
cleanup() {
  for pid in "${PIDS[@]}"; do kill -TERM -- "-$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 -- "-$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL -- "-$pid" 2>/dev/null || true
  done
}
trap cleanup EXIT
trap 'exit 130' INT TERM

start() {  # name, command...
  local name="$1"; shift
  setsid "$@" >"$LOGS/$name.log" 2>&1 < /dev/null &
  PIDS+=("$!")
}
SIM=(-p use_sim_time:=true)
VLIST="[$VEHICLES]"
start network ros2 run uav_sim_bridge network_emulator --ros-args "${SIM[@]}" -p vehicles:="$VLIST"
PACE=()
[ "$LOCKSTEP" = true ] && PACE=(-p lockstep_guidance_lag:=0.3)  # level 2 paces the lockstep run too
start level1 ros2 run uav_level1_vehicle level1_stack --vehicles "$VEHICLES" --ros-args "${SIM[@]}" "${PACE[@]}" \
  "${SENSING[@]}"
start level2 ros2 run uav_level2_formation level2_stack --vehicles "$VEHICLES" --ros-args "${SIM[@]}"
if [ -n "$MCAP" ]; then
  TOPICS="/team/plan,/team/tracks,/team/performance,/sim/ground_truth,/sim/faults"
  for v in ${VEHICLES//,/ }; do TOPICS="$TOPICS,/$v/mission/task,/$v/mission/status,/$v/fdi/faults"; done
  start recorder ros2 run uav_sim_bridge recorder --ros-args "${SIM[@]}" -p output:="$MCAP" -p topics:="[$TOPICS]"
fi
if [ "$L3STACK" = true ]; then
  start level3 ros2 run uav_level3_planning level3_stack --ros-args "${SIM[@]}" -p mission_file:="$MISSION" \
    -p vehicles:="$VLIST" -p position_wait:=30.0
else
  start level3 ros2 run uav_level3_planning mission_planning_agent --ros-args "${SIM[@]}" -p mission_file:="$MISSION"
fi
echo "[team] vehicles $VEHICLES; logs in $LOGS"
set +e
ros2 run uav_sim_bridge sim_bridge --ros-args -p scenario_file:="$SCENARIO" -p lockstep:=$LOCKSTEP \
  -p real_time_factor:="$RTF" -p duration:="$DURATION" ${RECORD:+-p record_dir:="$RECORD"} 2>&1 | tee "$LOGS/sim.log"
rc=${PIPESTATUS[0]}
set -e
for i in "${!PIDS[@]}"; do
  kill -0 -- "-${PIDS[$i]}" 2>/dev/null || echo "[team] warning: a stack process ended early; see $LOGS" >&2
done
exit "$rc"
