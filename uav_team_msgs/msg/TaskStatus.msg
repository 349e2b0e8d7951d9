uint8 STATE_PENDING=0
uint8 STATE_ACTIVE=1
uint8 STATE_COMPLETED=2
uint8 STATE_FAILED=3
uint8 STATE_ABORTED=4
uint8 STATE_REPLACED=5
std_msgs/Header header
string vehicle_id
string plan_id
string task_id
uint8 state
float64 progress                  # [0, 1]
string current_order              # order level 1 is executing, e.g. "follow_guidance"
string message                    # human-readable detail
