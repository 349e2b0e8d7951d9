# One detection of an obstacle or target by a vehicle's sensor.
uint8 CLASS_UNKNOWN=0
uint8 CLASS_TARGET=1
uint8 CLASS_OBSTACLE=2
uint8 CLASS_VEHICLE=3
uint8 object_class
string object_id                  # ground-truth id when known (sim), else ""
geometry_msgs/Point position      # m, ENU map (estimated)
geometry_msgs/Vector3 velocity    # m/s, ENU map (NaN components if unknown)
float64[9] position_covariance    # m^2, row-major 3x3, ENU
float64 range                     # m, from the detecting vehicle
float64 bearing                   # rad, CCW from own heading, [0, 2*pi)
float64 radius                    # m, physical radius of the object (0 if unknown)
float64 confidence                # [0, 1]
