# The pair team (tests/data/pair.yaml) for the live-view and console tests: uav1 flies to a
# watch point around a building and a no-fly zone, uav2 orbits the target t1 alone; a hazard
# zone to draw. Routes are planned (modified A*), so /team/markers has every kind of object.
mission_id: live_view
description: Watch a point beyond a building, orbit t1
vehicles:
  - {id: uav1, model: zagi_mav}
  - {id: uav2, model: zagi_mav}
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
zones:
  - {id: b1, kind: building, polygon: [[-250.0, 100.0], [-200.0, 100.0], [-200.0, 160.0], [-250.0, 160.0]], ceiling: 40.0}
  - {id: nfz1, kind: no_fly, polygon: [[-150.0, 150.0], [-100.0, 150.0], [-100.0, 220.0], [-150.0, 220.0]]}
  - {id: hz1, kind: hazard, center: [150.0, 200.0], radius: 50.0, hazard_cost: 2.0}
planning: {cell: 20.0, w_hazard: 1.0, margin: 150.0}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    members: 1
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}
  - {id: watch_p1, type: orbit_point, point: [-220.0, 300.0], radius: 60.0, altitude: 100.0, duration: 600.0}
