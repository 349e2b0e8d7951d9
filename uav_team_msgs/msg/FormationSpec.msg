# Which formation law a group flies, with whom, and with what gains.
string LAW_BEARING_CIRCULAR=bearing_circular   # seed 002
string LAW_DIFFERENTIAL_GAME=differential_game # seed 000
string LAW_CONSENSUS=consensus_4th_order       # seed 001
string law
string formation_id
string[] members                  # vehicle ids in this formation
string leader                     # leader id (consensus, pursuit); "" if none
uint32 adjacency_size             # n: adjacency is n x n over `members` (+ leader last, if any)
float64[] adjacency               # row-major a_ij (a_ij > 0: i listens to j)
geometry_msgs/Point[] offsets     # m, ENU formation offsets delta_i, one per member
string target_id                  # target the formation is centred on (bearing law: the bearing source)
geometry_msgs/Point center        # m, ENU: target / formation centre (as planned)
bool has_center                   # false: bearing law with a free centre (rho = 1)
string[] gain_names               # e.g. ["k", "rho"], ["beta0".."beta3"], ["F", "k_drag"]
float64[] gain_values             # same length as gain_names
float64 dt                        # s, sampling time of the law (consensus validator uses it)
float64 altitude                  # m, ENU z the formation flies at
float64 airspeed                  # m/s
bool leader_connected_option      # seed 001: a follower connected to the leader ignores the others
