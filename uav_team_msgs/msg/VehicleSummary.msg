# One vehicle as seen by global situation awareness.
string vehicle_id
string vehicle_model
string[] capabilities
geometry_msgs/Point position      # m, ENU
geometry_msgs/Vector3 velocity    # m/s, ENU
float64 yaw                       # rad, ENU
uint8 health                      # diagnostic_msgs/DiagnosticStatus level
bool available                    # false after a disabling fault or loss
string task_id
float64 endurance_remaining       # s
