# Output of a level-2 guidance law (formation control, or the safe command from
# obstacle avoidance). Fields not used by `mode` are NaN.
uint8 MODE_NONE=0
uint8 MODE_HEADING_RATE=1         # fly heading_rate at altitude / airspeed
uint8 MODE_ACCELERATION=2         # track acceleration (ENU) at altitude
uint8 MODE_VELOCITY=3             # track velocity (ENU)
uint8 MODE_HEADING=4              # hold heading at altitude / airspeed
std_msgs/Header header            # stamp = time of the inputs the command was computed from
string vehicle_id
uint8 mode
geometry_msgs/Vector3 acceleration # m/s^2, ENU
geometry_msgs/Vector3 velocity    # m/s, ENU
float64 heading                   # rad, ENU
float64 heading_rate              # rad/s, positive CCW (left turn)
float64 altitude                  # m, ENU z above the map origin
float64 airspeed                  # m/s
string law                        # producing law, e.g. "bearing_circular"
bool modified                     # true if a safety filter changed the command
string reason                     # why it was modified ("" if not)
