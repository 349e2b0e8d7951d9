# Two MAVs keep watch over two points for 240 s each, then the mission completes (the plan is
# published COMPLETED). The fault campaign's kill -9 part (scripts/fault_campaign.py --full) kills
# each process kind of the team during it and checks that the mission still completes.
mission_id: pair_watch
vehicles:
  - {id: uav1, model: zagi_mav}
  - {id: uav2, model: zagi_mav}
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
tasks:
  - {id: watch_w, type: orbit_point, point: [-300.0, 250.0], radius: 100.0, altitude: 100.0, duration: 240.0}
  - {id: watch_e, type: orbit_point, point: [300.0, 250.0], radius: 100.0, altitude: 100.0, duration: 240.0}
