# State of the MPPI controller, published once per control step.

uint8 OK=0
uint8 STALE_INPUT=1
uint8 NO_PLAN=2
uint8 STOPPED=3
uint8 DONE=4

std_msgs/Header header

# Name (file stem) of the dynamics model in use, e.g. "kbm" or "piaug".
string model_name
uint32 num_samples
uint32 horizon

# Wall time of the whole solve and of the encoding of the shared state (NN_OPT), in ms.
float32 solve_time_ms
float32 encode_time_ms

float32 min_cost
float32 mean_cost
# Effective sample size of the importance weights, 1 / sum(w^2).
float32 effective_sample_size

# Index of the waypoint being pursued and the distance to it in metres.
int32 waypoint_index
float32 waypoint_distance

# The command published in this step.
float32 throttle
float32 steer

# One of the constants above, and a human-readable reason when it is not OK.
uint8 status
string reason
