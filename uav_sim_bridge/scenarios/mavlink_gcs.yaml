# A ground station's view of the simulator: one F450 (ArduCopter semantics) and one Zagi-class
# flying wing (ArduPlane semantics), each on its own simulated MAVLink endpoint (udp, 127.0.0.1).
#
#   ros2 run uav_sim_bridge sim_bridge --ros-args -p scenario_file:=mavlink_gcs.yaml
#   mavproxy.py --master=udpout:127.0.0.1:14560     # quad1 (system 1): mode guided; arm throttle; takeoff 20
#   mavproxy.py --master=udpout:127.0.0.1:14570     # wing1 (system 2): arm throttle; mode takeoff; guided LAT LON 60; rtl
#   QGroundControl: Application Settings > Comm Links > Add: UDP, server 127.0.0.1:14560 (and :14570)
#
# The endpoints are UDP servers (as MAVProxy's udpin): the ground station sends first, its 1 Hz
# heartbeat is enough. Ports follow SITL's 10-per-instance stride from 14560 (QGC keeps 14550).
# These vehicles are flown by their ground station, not by ROS setpoints; /sim/ground_truth and
# /<id>/sim/odom still publish them. uav_sim_bridge/mavlink_endpoint.py documents the semantics.
name: mavlink_gcs
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
seed: 1
duration: 0.0            # run until stopped
vehicles:
  - {id: quad1, model: f450, position: [0.0, 0.0, 0.0], yaw_deg: 90.0, mavlink_port: 14560}
  - {id: wing1, model: zagi_mav, position: [-200.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0, mavlink_port: 14570}
