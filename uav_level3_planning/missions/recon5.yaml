# Reference reconnaissance mission (issue 6; seed 000's five heterogeneous UAVs on a
# reconnaissance and surveillance mission over an urban area). Flown with the scenario
# uav_sim_bridge/scenarios/recon5.yaml by scripts/demo.sh and
# tests/integration/test_reference_mission.py.
#
# Map (ENU m): a 400 x 350 m district, x 0..400, y 50..400, with four buildings (boxes:
# footprint polygon + roof height `ceiling`) that the multirotors overfly at 50 m; a hazard
# zone (hz1) between the launch area and the watch point, a no-fly zone (nfz1) west of it.
# Tasks:
# - track_t1: the two fixed wings first localize the moving ground target t1 (its last
#   report is `position`; they fly there and orbit it while knowledge_fusion_agent
#   triangulates the team's bearings) and, once the fused fix is better than 5 m (1 sigma),
#   orbit it with the bearing-only law (seed 002), R = 100 m;
# - survey_west / survey_east: the district in two sectors, lawnmower lanes 50 m apart, a
#   60 m camera swath (50 m altitude, ~62 deg field of view); multirotors only;
# - watch_p1: keep watch on a crossroads for 150 s (orbit, radius 40 m).
# Multirotors fly at 10 m/s (their envelope's maximum); their endurance (300 s of battery for the mission) keeps one quad from taking both
# sectors. Buildings and the no-fly zone are blocked for every planned transit; the hazard
# costs w_hazard * hazard_cost per metre inside.
mission_id: recon5
description: Survey a district, localize and orbit a moving target, keep watch on a crossroads
vehicles:
  - {id: uav1, model: zagi_mav, home: [-380.0, -400.0]}
  - {id: uav2, model: zagi_mav, home: [20.0, -420.0]}
  - {id: uav3, model: f450, speed: 10.0, endurance: 300.0, home: [-40.0, -80.0]}
  - {id: uav4, model: f450, speed: 10.0, endurance: 300.0, home: [20.0, -80.0]}
  - {id: uav5, model: f450, speed: 10.0, endurance: 300.0, home: [-100.0, -80.0]}
targets:
  - {id: t1, position: [-200.0, -230.0, 0.0], velocity: [0.8, 0.0, 0.0]}   # last report
zones:
  - {id: b1, kind: building, polygon: [[60.0, 120.0], [110.0, 120.0], [110.0, 160.0], [60.0, 160.0]], ceiling: 35.0}
  - {id: b2, kind: building, polygon: [[200.0, 100.0], [240.0, 100.0], [240.0, 180.0], [200.0, 180.0]], ceiling: 40.0}
  - {id: b3, kind: building, polygon: [[120.0, 260.0], [180.0, 260.0], [180.0, 300.0], [120.0, 300.0]], ceiling: 30.0}
  - {id: b4, kind: building, polygon: [[290.0, 250.0], [330.0, 250.0], [330.0, 330.0], [290.0, 330.0]], ceiling: 45.0}
  - {id: hz1, kind: hazard, center: [-120.0, 120.0], radius: 70.0, hazard_cost: 4.0}
  - {id: nfz1, kind: no_fly, polygon: [[-300.0, 20.0], [-220.0, 20.0], [-220.0, 100.0], [-300.0, 100.0]]}
planning: {cell: 20.0, w_hazard: 1.0, margin: 100.0}
tasks:
  - id: track_t1
    type: track_target
    target: t1
    members: 2
    required: [fixed_wing]
    localize_sigma: 5.0     # m, 1-sigma of the fused fix before the orbit starts
    formation: {law: bearing_circular, radius: 100.0, rho: 2.0, altitude: 100.0, airspeed: 15.0}
  - id: survey_west
    type: survey_area
    area: [[0.0, 50.0], [200.0, 50.0], [200.0, 400.0], [0.0, 400.0]]
    altitude: 50.0
    lane_spacing: 50.0
    swath: 60.0
    required: [multirotor, camera]
  - id: survey_east
    type: survey_area
    area: [[200.0, 50.0], [400.0, 50.0], [400.0, 400.0], [200.0, 400.0]]
    altitude: 50.0
    lane_spacing: 50.0
    swath: 60.0
    required: [multirotor, camera]
  - {id: watch_p1, type: orbit_point, point: [-250.0, 250.0], radius: 40.0, altitude: 50.0, duration: 150.0}
