# Level 3 -> one vehicle's local mission planning (reliable, transient local).
std_msgs/Header header
string plan_id
uint32 plan_revision
string vehicle_id
Task[] tasks                      # in execution order
