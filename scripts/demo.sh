#!/usr/bin/env bash
# The reference flight, set-up included: five JSBSim small MAVs encircle a
# target with the bearing-only law (seed 002), every level of the hierarchy in
# the loop, in lockstep (as fast as this machine allows, same result each run).
#
#   scripts/demo.sh [--realtime]
#
# Writes results/<run>/: trajectories.png, radius_separation.png, summary.md,
# summary.json, trajectories.csv (the raw time series) and logs/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MODE=(--lockstep)
[ "${1:-}" = "--realtime" ] && MODE=(--rtf 1.0)
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
set -u
SCENARIO="$ROOT/uav_sim_bridge/scenarios/circle5.yaml"
MISSION="$ROOT/uav_level3_planning/missions/orbit_t1.yaml"
RUN="$ROOT/results/$(date +%Y%m%d-%H%M%S)-circle5"
mkdir -p "$RUN/logs"
export ROS_LOG_DIR="$RUN/logs/ros"
# A private DDS domain on this machine only, so the demo and other ROS traffic never mix.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 80) + 10 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[demo] flying $(basename "$SCENARIO") with mission $(basename "$MISSION") -> $RUN"
start=$(date +%s)
bash "$ROOT/scripts/start_team.sh" "$SCENARIO" "$MISSION" "${MODE[@]}" --record "$RUN" --logs "$RUN/logs" \
  | grep -E "scenario|real-time factor|duration|wrote|error|ERROR" || true
python "$ROOT/scripts/analyze_circle.py" --run-dir "$RUN" --scenario "$SCENARIO" --mission "$MISSION"
echo "[demo] done in $(( $(date +%s) - start )) s: $RUN/summary.md"
