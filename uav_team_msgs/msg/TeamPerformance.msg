std_msgs/Header header
string formation_id
float64 formation_error           # m, RMS distance of members from their slots / circle
float64 radius_mean               # m, circular formation: mean radius about the centre
float64 radius_predicted          # m, 2V/(pi k) for the bearing law (NaN otherwise)
float64 max_gap_error             # deg, circular formation: worst |gap - 360/n|
float64 convergence_time          # s since formation start (NaN until converged)
bool converged
float64 min_separation            # m, minimum inter-vehicle distance over the run
float64 current_min_separation    # m, now
string[] min_separation_pair
uint32 collisions                 # count of separations below the collision distance
float64 coverage                  # [0, 1], surveyed fraction of the survey area
uint32 tasks_total
uint32 tasks_completed
string[] recommendations          # e.g. "replan: coverage stalled"
