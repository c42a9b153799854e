# Catenary -> anyone: diagnostics of the lock-step exchange. Topic: /catenary/lockstep.

# stamp: simulation time t_k; frame_id: "catenary"
std_msgs/Header header

# exchange step index k reached
uint64 step

# number of pantographs the catenary exchanges with
uint32 pantographs

# messages dropped: for an older step (stale), a later step (early), or a second answer to the same step
uint64 stale
uint64 early
uint64 duplicate

# s, wall-clock time since the first exchange
float64 wall_time

# simulation time advanced per wall-clock second
float64 real_time_factor
