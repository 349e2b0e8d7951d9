# Mixed team: uav1, uav2 are JSBSim fixed wings of sim_bridge (scenario mixed_pair_sitl), uav3 an
# ArduCopter SITL through mavlink_bridge (scripts/mixed_team_sitl.sh). The plan does not care which is
# which: the auction gives each task to a vehicle with the capabilities it needs. Every task is finite,
# so the mission completes (the plan is published COMPLETED) once all three are done:
# - watch_w, watch_e: keep watch 60 s over two points north of the launch area (orbit, radius 70 m, at
#   60 m); fixed wings only;
# - survey_s: a 120 x 120 m field south of the launch area, lanes 40 m apart, at 40 m; multirotors only.
# The copter's survey is 100 m or more from the wings' circles and 20 m below them.
mission_id: mixed_pair_sitl
description: Two simulated fixed wings keep watch, one SITL copter surveys a field; the mission completes
vehicles:
  - {id: uav1, model: zagi_mav}
  - {id: uav2, model: zagi_mav}
  - {id: uav3, model: f450, speed: 8.0}
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
tasks:
  - {id: watch_w, type: orbit_point, point: [-150.0, 120.0], radius: 70.0, altitude: 60.0, duration: 60.0, required: [fixed_wing]}
  - {id: watch_e, type: orbit_point, point: [150.0, 120.0], radius: 70.0, altitude: 60.0, duration: 60.0, required: [fixed_wing]}
  - id: survey_s
    type: survey_area
    area: [[-60.0, -330.0], [60.0, -330.0], [60.0, -210.0], [-60.0, -210.0]]
    altitude: 40.0
    lane_spacing: 40.0
    swath: 50.0
    required: [multirotor]
