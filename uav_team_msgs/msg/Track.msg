# A fused target / obstacle track (knowledge fusion).
string track_id
uint8 object_class                # Detection.CLASS_*
std_msgs/Header header            # stamp = time of the estimate
geometry_msgs/Point position      # m, ENU
geometry_msgs/Vector3 velocity    # m/s, ENU
float64[9] position_covariance    # m^2, row-major 3x3, ENU
float64[9] velocity_covariance    # m^2/s^2, row-major 3x3, ENU
string[] sources                  # vehicle / ground-sensor ids that contributed
uint32 n_updates
float64 radius                    # m, physical radius of the object (0 if unknown or a point)
