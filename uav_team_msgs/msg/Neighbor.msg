# One entry of a vehicle's neighbour table.
string vehicle_id
geometry_msgs/Point position      # m, ENU map, as last received
geometry_msgs/Vector3 velocity    # m/s, ENU map
float64 yaw                       # rad, ENU
float64 turn_rate                 # rad/s, CCW, as the neighbour reported it (NaN if unknown)
float64 age                       # s, now - stamp of the last received broadcast
float64 link_quality              # [0, 1], fraction of expected broadcasts received
float64 latency                   # s, mean one-way latency over the window
