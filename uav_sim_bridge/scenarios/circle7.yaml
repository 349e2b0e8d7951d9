# Seed 002 Fig. 6 study: seven small fixed-wing MAVs (JSBSim zagi_mav) encircle target T1
# with the bearing-only law; scripts/experiments/bearing_circular.py removes uav4 at 300 s and
# adds uav8 at 600 s at [-107.6, -197.5, 100.0], yaw_deg 53.0 (2.2 R from T1). Start positions drawn
# once, 1.5R-3R from the target (R = 100 m), headings at random (numpy default_rng(0)).
name: circle7
description: Seven zagi_mav UAVs, bearing-only circle; the experiment removes and adds one (seed 002 Fig. 6)
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}   # geodetic anchor of the ENU map frame
seed: 1
duration: 900.0          # s of simulated time
wind: [0.0, 0.0, 0.0]    # m/s, ENU
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-31.5, -243.5, 100.0], yaw_deg: 82.7, airspeed: 15.0}   # 2.5 R from T1
  - {id: uav2, model: zagi_mav, position: [-183.4, -51.6, 100.0], yaw_deg: -116.8, airspeed: 15.0}   # 1.9 R from T1
  - {id: uav3, model: zagi_mav, position: [143.3, -61.9, 100.0], yaw_deg: 130.7, airspeed: 15.0}   # 1.6 R from T1
  - {id: uav4, model: zagi_mav, position: [61.3, -139.6, 100.0], yaw_deg: 14.9, airspeed: 15.0}   # 1.5 R from T1
  - {id: uav5, model: zagi_mav, position: [272.0, 4.7, 100.0], yaw_deg: -72.1, airspeed: 15.0}   # 2.7 R from T1
  - {id: uav6, model: zagi_mav, position: [179.3, -224.0, 100.0], yaw_deg: -27.8, airspeed: 15.0}   # 2.9 R from T1
  - {id: uav7, model: zagi_mav, position: [235.6, 50.5, 100.0], yaw_deg: -169.8, airspeed: 15.0}   # 2.4 R from T1
