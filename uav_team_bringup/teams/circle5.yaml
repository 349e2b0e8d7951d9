# The spine flight: five JSBSim MAVs encircle a static target with the bearing-only law, lockstep.
name: circle5
scenario: circle5
mission: orbit_t1
clock: {mode: lockstep}
levels:
  network: true
  level1: {shards: 1}
  level2: {shards: 1}
  level3: planning
