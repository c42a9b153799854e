# A safe hold (DESIGN §8): the run stops and every actuator holds its last commanded position.
# The catenary sends it on /catenary/safe_hold to every pantograph (a relay forwards it to its controller)
# on a limit breach or a silent peer; a relay sends it on /pantograph_<i>/safe_hold to ask the catenary for
# one (its controller stopped answering).

# stamp: simulation time t_k of the step where it happened; frame_id: the sender ("catenary", "pantograph_<i>")
std_msgs/Header header

# exchange step index k where it happened
uint64 step

# who detected it: "catenary" or "pantograph_<i>"
string source

# why, one of: "limit", "peer silent", "controller silent", "interrupted", "other"
string cause

# one sentence: what was breached or who went silent, with the values (SI)
string reason
