# Global situation awareness: the world model.
std_msgs/Header header            # frame_id = "map"
VehicleSummary[] vehicles
Track[] targets
Track[] threats
Zone[] zones
geometry_msgs/Point[] predicted_target_positions # m, ENU, one per target, at stamp + prediction_horizon
float64 prediction_horizon        # s
