# Catenary -> pantograph, once per exchange step k: the contact wire at the pantograph's contact point.
# Topic: /pantograph_<i>/uplift. All values SI.

# stamp: simulation time t_k = k * exchange_step; frame_id: "catenary"
std_msgs/Header header

# exchange step index k this state belongs to
uint64 step

# m, position of the contact point along the line, from the line's first anchor
float64 position

# m, contact-wire height at the contact point above the wire's height at the supports (up positive);
# includes the presag and the dynamic uplift
float64 height

# m/s, rate of change of that height as the contact point moves on at the train speed V (up positive):
# the wire's vertical velocity there plus V times its slope, d/dt w(x + V t, t)
float64 velocity
