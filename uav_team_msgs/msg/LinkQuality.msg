string from_id
string to_id
float64 latency_mean              # s
float64 latency_max               # s
float64 loss_rate                 # [0, 1]
float64 rate                      # Hz, messages delivered per second
float64 bandwidth                 # bytes/s delivered
bool connected
