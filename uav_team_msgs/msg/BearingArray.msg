# All bearings one vehicle measured at one sampling instant.
std_msgs/Header header            # stamp = measurement time; frame_id = "<id>/base_link"
string vehicle_id                 # measuring vehicle
float64 own_yaw                   # rad, ENU yaw of the measuring vehicle at measurement time
float64 sigma                     # rad, standard deviation of the bearing noise
float64 sampling_period           # s, period between bearing samples
Bearing[] bearings
