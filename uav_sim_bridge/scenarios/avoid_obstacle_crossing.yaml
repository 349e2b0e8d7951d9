# Issue 5 acceptance (safety): a moving obstacle crosses a formation. Five small fixed-wing
# MAVs (JSBSim zagi_mav) fly east in line abreast, 60 m apart, at 15 m/s; the obstacle, a
# 30 m sphere at their altitude moving north at 10 m/s, would cross the middle vehicle's
# path at x = 400 m the moment it gets there (t = 26.7 s). obstacle_avoidance_agent must keep
# every vehicle out of its radius (tests/integration/test_avoidance_full_stack.py).
name: avoid_obstacle_crossing
description: A moving 30 m obstacle crossing a line-abreast formation of five zagi_mav (obstacle avoidance acceptance)
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 1
duration: 55.0           # s of simulated time
wind: [0.0, 0.0, 0.0]    # m/s, ENU
obstacles:
  - {id: obstacle1, position: [400.0, -266.7, 100.0], radius: 30.0, velocity: [0.0, 10.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [0.0, -120.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav2, model: zagi_mav, position: [0.0, -60.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav3, model: zagi_mav, position: [0.0, 0.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav4, model: zagi_mav, position: [0.0, 60.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav5, model: zagi_mav, position: [0.0, 120.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
