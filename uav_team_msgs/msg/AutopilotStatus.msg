# Status of the baseline autopilot of one vehicle.
uint8 AUTOPILOT_SIMULATED=0
uint8 AUTOPILOT_PX4=1
uint8 AUTOPILOT_ARDUPILOT=2
uint8 AUTOPILOT_OTHER=3
std_msgs/Header header
string vehicle_id
uint8 autopilot_type
string vehicle_model              # e.g. "zagi_mav", "f450"
string mode                       # autopilot mode name, e.g. "HEADING_ALT_SPEED", "GUIDED"
uint8 setpoint_mode               # AutopilotSetpoint.MODE_* being flown
bool armed
bool link_ok                      # heartbeat within timeout (always true for the simulator)
float64 last_setpoint_age         # s, time since the last setpoint was received
float64 battery_fraction          # [0, 1], NaN if unknown
float64 fuel_fraction             # [0, 1], NaN if not applicable
float64 throttle                  # [0, 1], current throttle command
uint8[] active_faults             # FaultReport.FAULT_* codes currently active (injected or reported)
float64 airspeed                  # m/s, true airspeed measured by the autopilot (pitot/model), NaN if unknown
