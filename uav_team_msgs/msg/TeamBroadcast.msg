# What one vehicle's communication agent transmits to the team (10 Hz default).
std_msgs/Header header            # stamp = transmit time; frame_id = "map"
string vehicle_id                 # sender
uint32 seq                        # per-sender sequence number (loss measurement)
geometry_msgs/Point position      # m, ENU map
geometry_msgs/Vector3 velocity    # m/s, ENU map
float64 yaw                       # rad, ENU
float64 turn_rate                 # rad/s, CCW, the sender's yaw rate (from its gyros; NaN if unknown)
string task_id                    # current task ("" if none)
string formation_law              # law currently flown ("" if none)
uint8 health                      # diagnostic_msgs/DiagnosticStatus level (0 OK .. 3 STALE)
float64 battery_fraction          # [0, 1], NaN if unknown
