# Three ArduCopter SITL instances (tests/integration/test_sitl_copters.py, homes 0, 15 and 30 m east of
# the origin, up at 20 m) ordered by level 3 into one formation that level 2 flies: the bearing-only
# circular law about target t1, 60 m north, at radius 80 m, 8 m/s (on a smaller circle the three would sit
# inside obstacle avoidance's 40 m safety radius of each other).
mission_id: sitl_copters_formation
description: Three SITL copters encircle t1 with the bearing-only circular law
vehicles:
  - {id: uav1, model: f450, speed: 8.0}
  - {id: uav2, model: f450, speed: 8.0}
  - {id: uav3, model: f450, speed: 8.0}
targets:
  - {id: t1, position: [15.0, 60.0, 0.0]}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    formation: {law: bearing_circular, radius: 80.0, rho: 2.0, altitude: 20.0, airspeed: 8.0}
