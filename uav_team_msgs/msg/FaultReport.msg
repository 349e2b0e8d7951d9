uint8 FAULT_NONE=0
uint8 FAULT_ENGINE_OUT=1
uint8 FAULT_SURFACE_STUCK=2
uint8 FAULT_GPS_LOSS=3
uint8 FAULT_GPS_BIAS=4
uint8 FAULT_SENSOR_NOISE=5
uint8 FAULT_COMM_LOSS=6
uint8 FAULT_HEARTBEAT_LOSS=7
uint8 FAULT_BATTERY_LOW=8
uint8 SEVERITY_INFO=0
uint8 SEVERITY_WARNING=1
uint8 SEVERITY_CRITICAL=2
uint8 ACTION_NONE=0
uint8 ACTION_DEGRADED=1
uint8 ACTION_LEAVE_FORMATION=2
uint8 ACTION_RETURN=3
uint8 ACTION_LAND=4
std_msgs/Header header            # stamp = detection time
string vehicle_id
uint8 fault
uint8 severity
bool active                       # false: the fault has cleared
float64 residual                  # value of the residual that crossed the threshold (units per fault)
float64 threshold                 # the threshold it crossed
float64 onset_time                # s, estimated onset (sim/ROS time)
uint8 action                      # reconfiguration taken
bool replan_requested
string description
