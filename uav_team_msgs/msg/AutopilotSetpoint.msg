# Setpoint from vehicle control to the baseline autopilot (simulated in
# uav_sim_bridge, or PX4/ArduPilot through mavlink_bridge). ENU, SI units.
# Fields not used by `mode` are NaN.
uint8 MODE_HOLD=0                 # hold/loiter at the current position
uint8 MODE_HEADING_ALT_SPEED=1    # fixed-wing: heading (+ yaw-rate feed-forward), altitude, airspeed
uint8 MODE_POSITION=2             # go to position (m, ENU) at airspeed/speed
uint8 MODE_VELOCITY=3             # track velocity (m/s, ENU)
uint8 MODE_TAKEOFF=4              # climb to position.z
uint8 MODE_LAND=5
uint8 MODE_RETURN=6
std_msgs/Header header            # stamp = control tick time (lockstep key)
string vehicle_id
uint8 mode
float64 yaw                       # rad, ENU, CCW from east
float64 yaw_rate                  # rad/s, feed-forward, positive CCW
float64 altitude                  # m, ENU z above the map origin
float64 airspeed                  # m/s
geometry_msgs/Point position      # m, ENU map
geometry_msgs/Vector3 velocity    # m/s, ENU map
