# Reference reconnaissance mission (issue 6, seed 000's five heterogeneous UAVs over an urban
# area): two JSBSim fixed-wing MAVs (zagi_mav) and three JSBSim multirotors (f450) over a
# 600 x 700 m urban map. The map itself (buildings as boxes, a hazard zone, a no-fly zone) and
# the tasks are in the mission, uav_level3_planning/missions/recon5.yaml: the simulator flies
# vehicles and targets and injects faults; buildings are what the planner routes around and
# what the analysis checks every vehicle against.
#
# The ground target t1 drives east at 0.8 m/s along y = -250 m, away from the buildings; the
# mission only knows its last reported position (-200, -230), 22 m off: level 3 localizes it
# from the team's bearings (knowledge_fusion_agent) before the orbit starts.
# At t = 120 s the engine of uav2 (one of the two fixed wings orbiting t1) fails: fdi_agent
# reports it, level 3 re-plans without uav2, the mission completes with the other four.
# No wind (the sensing agent's airspeed is groundspeed-based for now; see issue notes).
name: recon5
description: Reference reconnaissance mission - 2 zagi_mav + 3 f450 over an urban district, moving target, engine out
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}   # geodetic anchor of the ENU map frame
seed: 5
duration: 300.0          # s of simulated time (the mission completes at about 200 s)
wind: [0.0, 0.0, 0.0]    # m/s, ENU
targets:
  - {id: t1, position: [-180.0, -250.0, 0.0], velocity: [0.8, 0.0, 0.0]}   # a vehicle on a road, 0.8 m/s east
vehicles:
  - {id: uav1, model: zagi_mav, position: [-380.0, -400.0, 100.0], yaw_deg: 40.0, airspeed: 15.0}   # SW of t1
  - {id: uav2, model: zagi_mav, position: [20.0, -420.0, 100.0], yaw_deg: 140.0, airspeed: 15.0}   # SE of t1
  - {id: uav3, model: f450, position: [-40.0, -80.0, 50.0], yaw_deg: 90.0}   # hovering at 50 m
  - {id: uav4, model: f450, position: [20.0, -80.0, 50.0], yaw_deg: 90.0}
  - {id: uav5, model: f450, position: [-100.0, -80.0, 50.0], yaw_deg: 90.0}
events:
  - {t: 120.0, vehicle: uav2, fault: engine_out}   # permanent
