#!/usr/bin/env bash
# The reference mission, set-up included (issue 6): five heterogeneous UAVs (two JSBSim
# fixed-wing MAVs, three JSBSim multirotors) on a reconnaissance mission over an urban
# district - survey the district, localize and then orbit a moving target with the
# bearing-only law, keep watch on a crossroads; one fixed wing loses its engine at
# t = 120 s, FDI reports it, level 3 re-plans, the mission completes. Every level of the
# hierarchy is in the loop, in lockstep (as fast as this machine allows, same result each run).
#
#   scripts/demo.sh [--realtime] [--no-setup]            # the reference mission (recon5)
#   scripts/demo.sh --circle [--realtime] [--no-setup]   # the spine flight: five MAVs encircle a static target
#   scripts/demo.sh --verdict RUN_DIR                     # the verdict of a finished run again
#
# The team comes from its team file (uav_team_bringup/teams/recon5.yaml or circle5.yaml) through the
# bring-up (ros2 run uav_team_bringup team), which starts the simulator only once the whole team listens.
# --no-setup: skip scripts/setup.sh (an already built workspace). Exit status 0 when the verdict is PASS,
# 1 when it is FAIL (or the team could not be flown), 2 for bad arguments.
# Writes results/<run>/: plan.md/.json, timeline.md/.json, tracks.png, coverage.png,
# formation.png, separation.png, summary.md/.json (PASS/FAIL per criterion), run.mcap (the
# recording), trajectories.csv (ground truth) and logs/ (one per process, events.jsonl: supervision).
# With --circle: trajectories.png, radius_separation.png, summary.md, summary.json, trajectories.csv, logs/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 2; }

verdict() {  # RUN_DIR: print the verdict of its summary.json; status 0 on PASS, 1 on FAIL or no summary
  python3 - "$1/summary.json" <<'PY'
import json, sys
try:
    s = json.load(open(sys.argv[1]))
except (OSError, ValueError) as e:
    print(f"[demo] verdict FAIL: no readable summary ({e})")
    sys.exit(1)
ok = s["verdict"] == "PASS" if "verdict" in s else bool(s.get("all_pass"))
print(f"[demo] verdict {'PASS' if ok else 'FAIL'}: {sys.argv[1]}")
sys.exit(0 if ok else 1)
PY
}

MODE=(--lockstep)
FLIGHT=recon5
SETUP=true
while [ $# -gt 0 ]; do
  case "$1" in
    --realtime) MODE=(--realtime --rtf 1.0); shift;;
    --circle) FLIGHT=circle5; shift;;
    --no-setup) SETUP=false; shift;;
    --verdict) [ $# -eq 2 ] || usage; verdict "$2"; exit $?;;
    *) usage;;
  esac
done
[ "$SETUP" = true ] && bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
set -u
RUN="$ROOT/results/$(date +%Y%m%d-%H%M%S)-$FLIGHT"
mkdir -p "$RUN/logs"
SCENARIO="$ROOT/uav_sim_bridge/scenarios/$FLIGHT.yaml"
if [ "$FLIGHT" = circle5 ]; then
  MISSION="$ROOT/uav_level3_planning/missions/orbit_t1.yaml"
  EXTRA=()
else  # every level-3 agent (knowledge fusion localizes the target: in the team file), and a recording
  MISSION="$ROOT/uav_level3_planning/missions/recon5.yaml"
  # (levels.level1.parameters.bearing_sigma_deg=2.0 adds the seeds' bearing noise: localization then takes
  # 10-30 s, and in one of four runs the fused fix never reached localize_sigma: not yet the default)
  EXTRA=(--mcap "$RUN/run.mcap")
fi
export ROS_LOG_DIR="$RUN/logs/ros"
# A private DDS domain on this machine only, so the demo and other ROS traffic never mix.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 80) + 10 ))}"
case "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" in  # env.sh's loopback profile confines DDS (docs/security.md)
  *fastdds_loopback.xml) export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT;;
  *) export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST;;
esac
echo "[demo] flying $FLIGHT (team file uav_team_bringup/teams/$FLIGHT.yaml) -> $RUN"
start=$(date +%s)
set +e
ros2 run uav_team_bringup team "$ROOT/uav_team_bringup/teams/$FLIGHT.yaml" --scenario "$SCENARIO" \
  --mission "$MISSION" "${MODE[@]}" --record "$RUN" --logs "$RUN/logs" --events "$RUN/logs/events.jsonl" "${EXTRA[@]}" \
  | grep --line-buffered -E "vehicles|listens|died|rejoined|give|ended|fatal|warning|error"
team_rc=${PIPESTATUS[0]}
set -e
grep -hE "scenario|real-time factor|duration|wrote|error|ERROR" "$RUN/logs/sim.log" || true
[ "$team_rc" = 0 ] || echo "[demo] the team ended with status $team_rc (logs: $RUN/logs)" >&2
if [ "$FLIGHT" = circle5 ]; then
  python "$ROOT/scripts/analyze_circle.py" --run-dir "$RUN" --scenario "$SCENARIO" --mission "$MISSION" || true
else
  python "$ROOT/scripts/analyze_recon.py" --run-dir "$RUN" --scenario "$SCENARIO" --mission "$MISSION" || true
fi
echo "[demo] done in $(( $(date +%s) - start )) s: $RUN/summary.md"
verdict "$RUN" || exit 1
[ "$team_rc" = 0 ] || exit 1
