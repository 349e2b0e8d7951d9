# A tracked obstacle or threat around one vehicle (local situation awareness).
string track_id
uint8 object_class                # Detection.CLASS_*
geometry_msgs/Point position      # m, ENU map (filtered)
geometry_msgs/Vector3 velocity    # m/s, ENU map (filtered)
float64[16] covariance            # row-major 4x4 of [x, y, vx, vy]: m^2, m^2/s, m^2/s^2
float64 radius                    # m, physical radius incl. margin
float64 time_to_closest_approach  # s, >= 0 (0 if diverging)
float64 distance_at_closest_approach # m
float64 age                       # s since the last update
