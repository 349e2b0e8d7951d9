# A plan for the team, offered for approval and then executed (transient local).
uint8 STATE_PROPOSED=0
uint8 STATE_APPROVED=1
uint8 STATE_REJECTED=2
uint8 STATE_EXECUTING=3
uint8 STATE_COMPLETED=4
uint8 STATE_ABORTED=5
std_msgs/Header header
string plan_id
uint32 revision
string mission_id
uint8 state
TaskAssignment[] assignments      # one per vehicle
float64 total_cost                # planner's cost (sum of marginal route costs)
string reason                     # why this revision exists ("initial", "engine out uav3", ...)
