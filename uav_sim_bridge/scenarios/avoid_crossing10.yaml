# Issue 5 acceptance (safety): ten small fixed-wing MAVs (JSBSim zagi_mav) evenly on a
# 300 m circle about the origin, each heading for the opposite point at 15 m/s, so that all
# ten would reach the centre at the same moment (t = 20 s). The nominal course is flown by
# a test node (tests/integration/test_avoidance_full_stack.py) through formation/command;
# obstacle_avoidance_agent must keep every pair 40 m apart.
name: avoid_crossing10
description: Ten zagi_mav UAVs crossing head-on through one point (obstacle avoidance acceptance)
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 1
duration: 75.0           # s of simulated time
wind: [0.0, 0.0, 0.0]    # m/s, ENU
vehicles:
  - {id: uav1, model: zagi_mav, position: [300.0, 0.0, 100.0], yaw_deg: -180.0, airspeed: 15.0}
  - {id: uav2, model: zagi_mav, position: [242.7, 176.3, 100.0], yaw_deg: -144.0, airspeed: 15.0}
  - {id: uav3, model: zagi_mav, position: [92.7, 285.3, 100.0], yaw_deg: -108.0, airspeed: 15.0}
  - {id: uav4, model: zagi_mav, position: [-92.7, 285.3, 100.0], yaw_deg: -72.0, airspeed: 15.0}
  - {id: uav5, model: zagi_mav, position: [-242.7, 176.3, 100.0], yaw_deg: -36.0, airspeed: 15.0}
  - {id: uav6, model: zagi_mav, position: [-300.0, 0.0, 100.0], yaw_deg: 0.0, airspeed: 15.0}
  - {id: uav7, model: zagi_mav, position: [-242.7, -176.3, 100.0], yaw_deg: 36.0, airspeed: 15.0}
  - {id: uav8, model: zagi_mav, position: [-92.7, -285.3, 100.0], yaw_deg: 72.0, airspeed: 15.0}
  - {id: uav9, model: zagi_mav, position: [92.7, -285.3, 100.0], yaw_deg: 108.0, airspeed: 15.0}
  - {id: uav10, model: zagi_mav, position: [242.7, -176.3, 100.0], yaw_deg: 144.0, airspeed: 15.0}
