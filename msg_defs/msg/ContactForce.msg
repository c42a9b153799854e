# Pantograph -> catenary, once per exchange step k: the contact force held over [t_k, t_k+1).
# Topic: /pantograph_<i>/contact_force. All values SI.

# stamp: simulation time t_k of the step it answers; frame_id: the pantograph's namespace
std_msgs/Header header

# exchange step index k this force answers (the Uplift of the same step)
uint64 step

# N, contact force the pantograph head applies to the wire, upward positive; 0 while separated
float64 force

# true while head and wire are in contact (force > 0)
bool in_contact

# m, height of the pantograph head (same reference as Uplift.height)
float64 head_height

# m/s, vertical velocity of the pantograph head (up positive)
float64 head_velocity
