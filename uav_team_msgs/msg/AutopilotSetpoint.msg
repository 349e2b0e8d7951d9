# Setpoint from vehicle control to the baseline autopilot (simulated in
# uav_sim_bridge, or PX4/ArduPilot through mavlink_bridge). ENU, SI units.
# Fields not used by `mode` are NaN. Common rules: yaw NaN = face the
# direction of travel (multirotor; a fixed wing always flies its course);
# yaw_rate NaN = no feed-forward; airspeed NaN = the model's cruise speed;
# speeds, bank, climb and sink rates are clipped to the vehicle's envelope.
# Re-sending the mode being flown (at the control rate) updates its targets
# but not the points it latched when it began (hold centre, landing point,
# takeoff heading, return altitude). A setpoint that cannot be flown is
# rejected with a reason and the previous mode goes on.
uint8 MODE_HOLD=0                 # multirotor: hover where it is; fixed wing: loiter (default radius) about the point where the hold began, at that altitude
uint8 MODE_HEADING_ALT_SPEED=1    # yaw (+ yaw_rate feed-forward), altitude, airspeed (multirotor: that heading at that ground speed)
uint8 MODE_POSITION=2             # go to position (z = altitude) at airspeed; multirotor: hover there; fixed wing: loiter about it
uint8 MODE_VELOCITY=3             # track velocity; fixed wing: course atan2(vy,vx), airspeed |v_xy|, climb rate vz; vz NaN: hold altitude
uint8 MODE_TAKEOFF=4              # climb to position.z (x, y unused); multirotor: arms if on the ground, climbs vertically, hovers; fixed wing: airborne only (climbs holding its heading)
uint8 MODE_LAND=5                 # multirotor: descend vertically, disarm on touchdown; fixed wing: descending loiter at the current position down to the ground, then stops
uint8 MODE_RETURN=6               # go home (start position x, y; position x, y if finite) at position.z (NaN: current altitude); multirotor lands there, fixed wing loiters there
std_msgs/Header header            # stamp = control tick time (lockstep key)
string vehicle_id
uint8 mode
float64 yaw                       # rad, ENU, CCW from east
float64 yaw_rate                  # rad/s, feed-forward, positive CCW
float64 altitude                  # m, ENU z above the map origin
float64 airspeed                  # m/s
geometry_msgs/Point position      # m, ENU map
geometry_msgs/Vector3 velocity    # m/s, ENU map
