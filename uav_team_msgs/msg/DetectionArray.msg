std_msgs/Header header            # stamp = measurement time; frame_id = "map"
string vehicle_id                 # detecting vehicle
float64 sensor_range              # m, maximum detection range
Detection[] detections
