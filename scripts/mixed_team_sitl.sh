#!/usr/bin/env bash
# A mixed team: two JSBSim fixed wings of sim_bridge and one real ArduCopter SITL (through mavlink_bridge)
# flying one level-3 mission together (uav_level3_planning/missions/mixed_pair_sitl.yaml): the wings keep
# watch over two points, the copter surveys a field; every task is finite, so the mission completes.
#
#   scripts/mixed_team_sitl.sh [SECONDS]   # wait up to SECONDS (default 400) for the mission to complete
#
# Exit 0 once level 3 reports the mission complete (then everything is stopped), 1 if it did not
# complete within SECONDS or a step failed, 2 without SITL binaries.
# Needs the ArduPilot SITL binaries: $UAV_ARDUPILOT_SITL or ../shared/sitl/ardupilot (see docs/mavlink.md).
# Real time throughout (the simulator at real-time factor 1, SITL at speedup 1): the levels run on the
# simulator's clock and the SITL copter in real time. Logs: $RUN_DIR (default /tmp/mixed_team_sitl).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
secs="${1:-400}"
sitl="${UAV_ARDUPILOT_SITL:-$here/../shared/sitl/ardupilot}"
[ -x "$sitl/sitl.sh" ] || { echo "no ArduPilot SITL at $sitl: set UAV_ARDUPILOT_SITL (docs/mavlink.md)" >&2; exit 2; }
run="${RUN_DIR:-/tmp/mixed_team_sitl}"; mkdir -p "$run"
cd "$here"; set +u; source scripts/env.sh; set -u
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_LOG_DIR="$run/ros"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -TERM -- "-$p" 2>/dev/null || true; done; sleep 3
            for p in "${pids[@]}"; do kill -KILL -- "-$p" 2>/dev/null || true; done; }
trap cleanup EXIT INT TERM
start() { local name=$1; shift; setsid "$@" > "$run/$name.log" 2>&1 & pids+=($!); }
read -r lat lon alt < <(python -c "from uav_sim_bridge import frames; print(*frames.enu_to_geodetic(0.0, -150.0, 0.0, (47.397742, 8.545594, 488.0)))")
SITL_SPEEDUP=1 start sitl "$sitl/sitl.sh" copter 2 "$lat" "$lon" "$alt" 0 "$run/sitl-copter-2"
st=(-p use_sim_time:=true)
start bridge ros2 run uav_sim_bridge mavlink_bridge --ros-args -p "links:=['uav3=tcp://127.0.0.1:5780']" "${st[@]}"
start level1 ros2 run uav_level1_vehicle level1_stack --vehicles uav1,uav2,uav3 --ros-args "${st[@]}"
start sim ros2 run uav_sim_bridge sim_bridge --ros-args -p "scenario_file:=$here/uav_sim_bridge/scenarios/mixed_pair_sitl.yaml" -p real_time_factor:=1.0
echo "waiting for the SITL copter's EKF, then take-off of uav3 to 60 m (logs: $run)"
# level 2 starts after the take-off: with no task yet it orders a hold, which would end the climb
python scripts/mixed_team_sitl_takeoff.py uav3 60.0 & wait $! || { echo "uav3 did not take off" >&2; exit 1; }
start level2 ros2 run uav_level2_formation level2_stack --vehicles uav1,uav2,uav3 --ros-args "${st[@]}"
start level3 ros2 run uav_level3_planning mission_planning_agent --ros-args "${st[@]}" \
  -p "mission_file:=$here/uav_level3_planning/missions/mixed_pair_sitl.yaml"
echo "mission running: waiting up to $secs s for it to complete"
done_line="mission mixed_pair_sitl complete"
end=$((SECONDS + secs))
until grep -q "$done_line" "$run/level3.log" 2>/dev/null; do
  [ "$SECONDS" -lt "$end" ] || { grep -h "proposed plan\|task '" "$run/level3.log" || true
                                 echo "the mission did not complete in $secs s (logs: $run)" >&2; exit 1; }
  sleep 2 & wait $!
done
grep -h "proposed plan\|task '\|$done_line" "$run/level3.log"
