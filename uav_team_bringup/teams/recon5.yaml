# The reference reconnaissance mission (scripts/demo.sh): five heterogeneous UAVs over an urban district,
# every level-3 agent, lockstep, the mission topics recorded (demo.sh adds --mcap and --record).
name: recon5
scenario: recon5          # share/uav_sim_bridge/scenarios/recon5.yaml: the world and the vehicles
mission: recon5           # share/uav_level3_planning/missions/recon5.yaml
clock: {mode: lockstep}
levels:
  network: true
  level1: {shards: 1}
  level2: {shards: 1}
  level3: full            # level3_stack: planning, knowledge fusion, situation, performance, QoS
