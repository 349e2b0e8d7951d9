# Spine mission: the whole team orbits target t1 with the bearing-only circular
# law (seed 002). The planner turns `radius` into the gain k = 2V/(pi R).
mission_id: orbit_t1
description: Encircle target t1 with all five UAVs, evenly spaced, R = 100 m
vehicles: [uav1, uav2, uav3, uav4, uav5]
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
tasks:
  - id: orbit_t1
    type: track_target
    target: t1
    formation:
      law: bearing_circular
      radius: 100.0       # m, desired circle radius R = 2V/(pi k)
      rho: 2.0            # pursuit gain on the target bearing: R does not depend on it, but rho = 1
                          # lost the target in 4 % of random 7-UAV starts here (rho = 2: none)
      altitude: 100.0     # m, ENU z
      airspeed: 15.0      # m/s
      max_bank_deg: 30.0  # deg, turn-rate saturation g*tan(bank)/V
