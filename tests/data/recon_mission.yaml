# Heterogeneous planning test mission: two fixed wings, three multirotors, a no-fly zone,
# a building, a hazard; a formation, a survey, a watch orbit and a goto.
mission_id: recon_test
vehicles:
  - {id: uav1, model: zagi_mav, home: [-400.0, -400.0]}
  - {id: uav2, model: zagi_mav, home: [-350.0, -400.0]}
  - {id: quad1, model: f450, endurance: 1500.0, home: [-400.0, -300.0]}
  - {id: quad2, model: f450, endurance: 1500.0, home: [-350.0, -300.0]}
  - {id: quad3, model: f450, capabilities: [multirotor, camera, lidar], home: [-300.0, -300.0]}
targets:
  - {id: t1, position: [300.0, 300.0, 0.0], velocity: [1.0, 0.0, 0.0]}
zones:
  - {id: nfz1, kind: no_fly, polygon: [[-100.0, -250.0], [50.0, -250.0], [50.0, 150.0], [-100.0, 150.0]]}
  - {id: tower, kind: building, center: [120.0, -330.0], radius: 30.0, ceiling: 80.0}
  - {id: sam, kind: hazard, center: [0.0, 350.0], radius: 120.0, hazard_cost: 3.0}
planning: {cell: 20.0, w_hazard: 1.0, margin: 100.0}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    members: 2
    required: [fixed_wing]
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}
  - {id: survey_d1, type: survey_area, area: [[200.0, -400.0], [450.0, -400.0], [450.0, -150.0], [200.0, -150.0]], altitude: 50.0, lane_spacing: 50.0}
  - {id: watch_p1, type: orbit_point, point: [-300.0, 300.0], radius: 40.0, altitude: 60.0, required: [camera]}  # standing watch
  - {id: go_p2, type: goto, point: [400.0, 0.0], altitude: 40.0}
