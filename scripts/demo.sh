#!/usr/bin/env bash
# The reference mission, set-up included (issue 6): five heterogeneous UAVs (two JSBSim
# fixed-wing MAVs, three JSBSim multirotors) on a reconnaissance mission over an urban
# district - survey the district, localize and then orbit a moving target with the
# bearing-only law, keep watch on a crossroads; one fixed wing loses its engine at
# t = 120 s, FDI reports it, level 3 re-plans, the mission completes. Every level of the
# hierarchy is in the loop, in lockstep (as fast as this machine allows, same result each run).
#
#   scripts/demo.sh [--realtime]            # the reference mission (recon5)
#   scripts/demo.sh --circle [--realtime]   # the spine flight: five MAVs encircle a static target
#
# Writes results/<run>/: plan.md/.json, timeline.md/.json, tracks.png, coverage.png,
# formation.png, separation.png, summary.md/.json (PASS/FAIL per criterion), run.mcap (the
# recording), trajectories.csv (ground truth) and logs/. With --circle: trajectories.png,
# radius_separation.png, summary.md, summary.json, trajectories.csv and logs/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MODE=(--lockstep)
FLIGHT=recon5
for arg in "$@"; do
  case "$arg" in
    --realtime) MODE=(--rtf 1.0);;
    --circle) FLIGHT=circle5;;
    *) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 2;;
  esac
done
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
set -u
RUN="$ROOT/results/$(date +%Y%m%d-%H%M%S)-$FLIGHT"
mkdir -p "$RUN/logs"
if [ "$FLIGHT" = circle5 ]; then
  SCENARIO="$ROOT/uav_sim_bridge/scenarios/circle5.yaml"
  MISSION="$ROOT/uav_level3_planning/missions/orbit_t1.yaml"
  EXTRA=()
else  # every level-3 agent (knowledge fusion localizes the target), and a recording for the analysis
  SCENARIO="$ROOT/uav_sim_bridge/scenarios/recon5.yaml"
  MISSION="$ROOT/uav_level3_planning/missions/recon5.yaml"
  # (--bearing-sigma 2.0 adds the seeds' bearing noise: localization then takes 10-30 s, and in one of four
  # runs the fused fix never reached localize_sigma: not yet the default)
  EXTRA=(--level3-stack --mcap "$RUN/run.mcap")
fi
export ROS_LOG_DIR="$RUN/logs/ros"
# A private DDS domain on this machine only, so the demo and other ROS traffic never mix.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 80) + 10 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "[demo] flying $(basename "$SCENARIO") with mission $(basename "$MISSION") -> $RUN"
start=$(date +%s)
bash "$ROOT/scripts/start_team.sh" "$SCENARIO" "$MISSION" "${MODE[@]}" --record "$RUN" --logs "$RUN/logs" "${EXTRA[@]}" \
  | grep -E "scenario|real-time factor|duration|wrote|error|ERROR" || true
if [ "$FLIGHT" = circle5 ]; then
  python "$ROOT/scripts/analyze_circle.py" --run-dir "$RUN" --scenario "$SCENARIO" --mission "$MISSION"
else
  python "$ROOT/scripts/analyze_recon.py" --run-dir "$RUN" --scenario "$SCENARIO" --mission "$MISSION"
fi
echo "[demo] done in $(( $(date +%s) - start )) s: $RUN/summary.md"
