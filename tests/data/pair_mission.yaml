mission_id: pair_orbit
vehicles: [uav1, uav2]
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}
