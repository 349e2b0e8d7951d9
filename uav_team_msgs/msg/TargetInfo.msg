# A target the mission is about (as known to the commander / level 3).
string target_id
geometry_msgs/Point position      # m, ENU (estimate or last known)
geometry_msgs/Vector3 velocity    # m/s, ENU
float64 position_sigma            # m, 1-sigma uncertainty (0 = exact)
bool localized
