# Two MAVs: one orbits target t1 (bearing-only formation of one), the other keeps watch on a point.
# Losing the formation member must hand the formation to the other (tests/integration/test_replan.py).
mission_id: pair_replan
vehicles:
  - {id: uav1, model: zagi_mav}
  - {id: uav2, model: zagi_mav}
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    members: 1
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}
  - {id: watch_w1, type: orbit_point, point: [300.0, 300.0], radius: 80.0, altitude: 100.0}
