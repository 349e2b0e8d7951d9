# The default team: every vehicle of the scenario given with --scenario, mission planning of --mission,
# the network emulator, level 1 and level 2 for all vehicles in one process each, real time x1.
# scripts/start_team.sh runs this file. docs/bringup.md describes every key.
name: default
clock: {mode: realtime, real_time_factor: 1.0}
levels:
  network: true
  level1: {shards: 1}
  level2: {shards: 1}
  level3: planning
