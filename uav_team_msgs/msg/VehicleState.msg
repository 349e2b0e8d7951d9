# Estimated state of one vehicle, as produced by its sensing agent.
# Frames: REP 103/105. Position and velocity in the ENU `map` frame anchored at
# the scenario's geodetic origin; attitude as the rotation map <- base_link (FLU).
std_msgs/Header header            # stamp = measurement time; frame_id = "map"
string vehicle_id                 # e.g. "uav1"
geometry_msgs/Pose pose           # m, ENU map; orientation quaternion map<-base_link (FLU)
geometry_msgs/Twist twist         # linear: m/s, ENU ground velocity; angular: rad/s, body FLU
float64 yaw                       # rad, ENU heading of the body x axis, CCW from east, (-pi, pi]
float64 course                    # rad, ENU direction of the ground velocity, CCW from east
float64 airspeed                  # m/s, true airspeed (NaN if unknown)
float64 groundspeed               # m/s, horizontal ground speed
float64[9] position_covariance    # m^2, row-major 3x3, ENU
bool gps_valid                    # false during a GPS dropout: position is dead-reckoned
