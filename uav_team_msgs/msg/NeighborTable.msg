std_msgs/Header header            # stamp = table time; frame_id = "map"
string vehicle_id                 # owner of the table
Neighbor[] neighbors              # only entries younger than the expiry age
