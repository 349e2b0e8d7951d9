# Mixed team, the simulator's part: two JSBSim zagi_mav (uav1, uav2); they keep watch over two points. The third vehicle
# of the mission, uav3, is a real ArduCopter SITL flown through mavlink_bridge: it is not simulated here
# (scripts/mixed_team_sitl.sh starts it at (0, -150, 0) m). Mission: uav_level3_planning/missions/mixed_pair_sitl.yaml.
name: mixed_pair_sitl
description: Two JSBSim fixed wings of the simulator; uav3 is an ArduCopter SITL linked by mavlink_bridge
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 3
duration: 0.0            # run until stopped
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-120.0, 0.0, 60.0], yaw_deg: 90.0, airspeed: 15.0}
  - {id: uav2, model: zagi_mav, position: [120.0, 0.0, 60.0], yaw_deg: -90.0, airspeed: 15.0}
