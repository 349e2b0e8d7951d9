# Spine scenario: five small fixed-wing MAVs (JSBSim zagi_mav) encircle target T1
# with the bearing-only law (seed 002). Start positions drawn once, 2R-6R from
# the target (R = 100 m), headings at random (numpy default_rng(2026)).
name: circle5_wind4
description: circle5 in a steady 4 m/s wind (seed 002 wind study)
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}   # geodetic anchor of the ENU map frame
seed: 1
duration: 700.0          # s of simulated time: in this wind the separation filter stretches the
                         # transient from these starts to ~520 s (scripts/experiments/bearing_circular.py)
wind: [4.0, 0.0, 0.0]    # m/s, ENU: air moving east at 4 m/s (seed 002, "Effect of wind")
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-173.2, -209.2, 100.0], yaw_deg: -11.8, airspeed: 15.0}   # 2.7 R from T1
  - {id: uav2, model: zagi_mav, position: [-213.3, 275.2, 100.0], yaw_deg: 104.6, airspeed: 15.0}   # 3.5 R from T1
  - {id: uav3, model: zagi_mav, position: [247.7, 504.5, 100.0], yaw_deg: 55.0, airspeed: 15.0}   # 5.6 R from T1
  - {id: uav4, model: zagi_mav, position: [312.5, -65.8, 100.0], yaw_deg: 151.1, airspeed: 15.0}   # 3.2 R from T1
  - {id: uav5, model: zagi_mav, position: [7.8, -454.3, 100.0], yaw_deg: 5.5, airspeed: 15.0}   # 4.5 R from T1
