std_msgs/Header header            # frame_id = "map"
string vehicle_id
ObstacleTrack[] tracks
string most_critical_id           # track with the smallest predicted miss distance ("" if none)
float64 min_time_to_closest_approach # s (inf if none)
float64 min_distance_at_closest_approach # m (inf if none)
