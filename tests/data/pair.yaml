# Two MAVs for graph and wiring tests (not a formation study).
name: pair
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 3
duration: 0.0            # run until stopped
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
vehicles:
  - {id: uav1, model: zagi_mav, position: [-300.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0}
  - {id: uav2, model: zagi_mav, position: [300.0, 0.0, 100.0], yaw_deg: -90.0, airspeed: 15.0}
